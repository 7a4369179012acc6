// A failed allocation in the linear MPC's building blocks (the Riccati recursion, the condensed
// QP of Sec. 2.2, the linear MPC and LQR controllers) is a clean std::bad_alloc: nothing is left
// pointing at freed memory, so every object is destroyed without a double free, and a call made
// once memory is back gives the result of a call that never failed. The C allocator fails after
// K successful allocations (testing/allocation_counter.hpp), K swept over every allocation.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <vector>

#include "epc/controllers/baselines/linear_mpc.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/mpc/riccati.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

using testing::AllocationCounter;
using testing::SweepAllocationFailures;

#define EPC_REQUIRE_ALLOCATION_FAILURES()                                                      \
  if (!testing::AllocationCountingAvailable()) {                                               \
    GTEST_SKIP() << "allocation failure injection unavailable (sanitizer or non-glibc build)"; \
  }

MpcStepData StepData(const StandardMpc& s) {
  MpcStepData d;
  d.model = &s.model;
  d.x0 = s.initial_state;
  d.x_nominal = s.x_nominal;
  d.u_nominal = s.u_nominal;
  d.reference = s.target_state.replicate(1, s.problem.horizon);
  return d;
}

TEST(AllocationFailure, RiccatiGainsOfAFailedAllocationAreRecomputedExactly) {
  EPC_REQUIRE_ALLOCATION_FAILURES();
  // A workspace first used on a single-input problem, then on three inputs: every matrix of it
  // (and its factorization) changes size, the case that left Eigen storage at freed memory.
  const StandardMpc small = MakeStandardMpc("pendulum", 6, false);
  const StandardMpc s = MakeStandardMpc("attitude", 12, false);
  std::vector<Eigen::MatrixXd> reference;
  Eigen::MatrixXd reference_P;
  RiccatiWorkspace reference_ws;
  ASSERT_TRUE(FiniteHorizonLqrGains(s.problem, s.model.A, s.model.B, &reference, &reference_P,
                                    &reference_ws));
  const auto warmed = [&](std::vector<Eigen::MatrixXd>* gains, Eigen::MatrixXd* P,
                          RiccatiWorkspace* ws) {
    ASSERT_TRUE(FiniteHorizonLqrGains(small.problem, small.model.A, small.model.B, gains, P, ws));
  };
  long total = 0;
  {
    std::vector<Eigen::MatrixXd> gains;
    Eigen::MatrixXd P;
    RiccatiWorkspace ws;
    warmed(&gains, &P, &ws);
    AllocationCounter counter;
    FiniteHorizonLqrGains(s.problem, s.model.A, s.model.B, &gains, &P, &ws);
    total = counter.Stop();
  }
  ASSERT_GT(total, 0);
  const long failures = SweepAllocationFailures(total, 1, [&](auto&& guarded) {
    std::vector<Eigen::MatrixXd> gains;
    Eigen::MatrixXd P;
    RiccatiWorkspace ws;
    warmed(&gains, &P, &ws);
    guarded([&] { FiniteHorizonLqrGains(s.problem, s.model.A, s.model.B, &gains, &P, &ws); });
    ASSERT_TRUE(FiniteHorizonLqrGains(s.problem, s.model.A, s.model.B, &gains, &P, &ws));
    ASSERT_EQ(gains.size(), reference.size());
    for (std::size_t k = 0; k < gains.size(); ++k) EXPECT_EQ(gains[k], reference[k]) << k;
    EXPECT_EQ(P, reference_P);
  });
  EXPECT_GT(failures, 0);
}

TEST(AllocationFailure, ACondensedQpRebuiltForAnotherHorizonSurvivesAFailedAllocation) {
  EPC_REQUIRE_ALLOCATION_FAILURES();
  // Small enough that every block is in the allocator's per-thread cache, whose double-free
  // check then catches a dangling matrix at once.
  const StandardMpc shorter = MakeStandardMpc("pendulum", 4, true);
  const StandardMpc s = MakeStandardMpc("pendulum", 8, true);
  const MpcStepData short_data = StepData(shorter), data = StepData(s);
  CondensedQp reference;
  CondensedQpBuilder(s.problem).Build(data, &reference);
  long total = 0;
  {
    CondensedQp qp;
    CondensedQpBuilder(shorter.problem).Build(short_data, &qp);
    CondensedQpBuilder builder(s.problem);
    AllocationCounter counter;
    builder.Build(data, &qp);
    total = counter.Stop();
  }
  ASSERT_GT(total, 0);
  const long failures = SweepAllocationFailures(total, 1, [&](auto&& guarded) {
    CondensedQp qp;
    CondensedQpBuilder(shorter.problem).Build(short_data, &qp);
    std::optional<CondensedQpBuilder> builder;
    guarded([&] {
      builder.emplace(s.problem);
      builder->Build(data, &qp);
    });
    if (!builder) builder.emplace(s.problem);
    builder->Build(data, &qp);
    EXPECT_EQ(qp.H, reference.H);
    EXPECT_EQ(qp.SB, reference.SB);
    EXPECT_EQ(qp.h, reference.h);
    EXPECT_EQ(qp.state_upper, reference.state_upper);
    EXPECT_EQ(qp.input_lower, reference.input_lower);
  });
  EXPECT_GT(failures, 0);
}

// Construction and the first steps of a controller: every allocation among them fails in turn.
template <class Make>
void SweepControllerSteps(const StandardMpc& s, const Make& make) {
  ControllerInput in;
  in.x = s.initial_state;
  in.reference = s.target_state.replicate(1, s.problem.horizon);
  const auto steps = [&](Controller* c) {
    for (int k = 0; k < 3; ++k) c->Compute(in);
  };
  Eigen::VectorXd reference_u;
  long total = 0;
  {
    AllocationCounter counter;
    std::unique_ptr<Controller> c = make();
    steps(c.get());
    total = counter.Stop();
    reference_u = c->Compute(in).u;
  }
  ASSERT_GT(total, 0);
  const long failures = SweepAllocationFailures(total, 1, [&](auto&& guarded) {
    std::unique_ptr<Controller> c;
    guarded([&] {
      c = make();
      steps(c.get());
    });
    if (c == nullptr) return;
    steps(c.get());  // memory is back: the controller still computes
    EXPECT_TRUE(c->Compute(in).u.allFinite());
  });
  EXPECT_GT(failures, 0);
  EXPECT_TRUE(reference_u.allFinite());
}

TEST(AllocationFailure, LinearMpcFailsCleanlyAtEveryAllocationOfItsSetupAndSteps) {
  EPC_REQUIRE_ALLOCATION_FAILURES();
  const StandardMpc s = MakeStandardMpc("attitude", 10, true);
  SweepControllerSteps(s, [&] {
    return std::make_unique<LinearMpc>(
        LinearMpcSetup{s.problem, s.model, s.x_nominal, s.u_nominal});
  });
}

TEST(AllocationFailure, FiniteHorizonLqrFailsCleanlyAtEveryAllocationOfItsSetupAndSteps) {
  EPC_REQUIRE_ALLOCATION_FAILURES();
  const StandardMpc s = MakeStandardMpc("attitude", 10, false);
  SweepControllerSteps(s, [&] {
    return std::make_unique<FiniteHorizonLqr>(
        LinearMpcSetup{s.problem, s.model, s.x_nominal, s.u_nominal});
  });
}

}  // namespace
}  // namespace epc
