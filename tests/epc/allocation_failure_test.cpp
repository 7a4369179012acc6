// A failed allocation in the KKT query of the EPC controller (its construction, the experience
// elements and the laws of Sec. 3.4) is a clean std::bad_alloc: nothing is left pointing at freed
// memory, so the objects are destroyed without a double free (what a memory limit such as `ulimit
// -v` used to turn into "free(): double free detected"). The C allocator is made to fail after K
// successful allocations (testing/allocation_counter.hpp), K swept over every allocation of the
// call.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <new>
#include <optional>
#include <vector>

#include "epc/controllers/epc/experience_database.hpp"
#include "epc/controllers/epc/kkt_query.hpp"
#include "epc/controllers/epc/robust/chance_constraint_tube.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/qp/dense_qp_solver.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

using testing::AllocationCounter;
using testing::SweepAllocationFailures;

TEST(AllocationFailure, KktLawsOfAFailedAllocationLeaveTheElementUsable) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation failure injection unavailable (sanitizer or non-glibc build)";
  }
  const StandardMpc s = MakeStandardMpc("attitude", 15, true);
  CondensedQpBuilder builder(s.problem);
  AffineModel model = s.model;
  MpcStepData data;
  data.model = &model;
  data.x0 = s.initial_state;
  data.x_nominal = s.x_nominal;
  data.u_nominal = s.u_nominal;
  data.reference = s.target_state.replicate(1, s.problem.horizon);
  CondensedQp qp;
  builder.Build(data, &qp);
  const ConstraintLayout layout{s.problem.num_state_rows(), s.problem.num_variables()};
  DenseQpSolver solver(layout.num_variables, layout.num_state_rows);
  solver.SetHessian(qp.H);
  const QpResult& r =
      solver.Solve(qp.h, qp.SB, qp.state_lower, qp.state_upper, qp.input_lower, qp.input_upper);
  ASSERT_EQ(r.status, QpStatus::kSolved);
  std::vector<int> rows;
  ToOneSidedRows(r.active_set, layout, &rows);
  ASSERT_FALSE(rows.empty());

  // A law computed into an element that already holds a (smaller) law: its matrices are
  // reallocated, the case that left Minv/R pointing at freed memory.
  auto fresh = [&](KktQuery* query, ExperienceElement* e) {
    query->SetStructure(qp);
    query->SetOffsets(qp);
    e->SetRows(std::span<const int>(rows.data(), 1), layout);
    ASSERT_TRUE(query->ComputeLaw(e));
  };
  long total = 0;
  {
    KktQuery query(layout);
    ExperienceElement e;
    fresh(&query, &e);
    AllocationCounter counter;
    e.SetRows(rows, layout);
    query.ComputeLaw(&e);
    total = counter.Stop();
  }
  ASSERT_GT(total, 0);
  const long failures = SweepAllocationFailures(total, 1, [&](auto&& guarded) {
    KktQuery query(layout);
    ExperienceElement e;
    fresh(&query, &e);
    bool ok = false;
    guarded([&] {
      e.SetRows(rows, layout);  // the signs grow from one row to the whole set
      ok = query.ComputeLaw(&e);
    });
    if (!ok) {
      e.SetRows(rows, layout);
      // The failed law is marked stale and the element still evaluates (the setup path) and
      // takes a law once memory is back.
      EXPECT_NE(e.law_version, query.model_version());
      query.Evaluate(&e, true);
      EXPECT_TRUE(query.ComputeLaw(&e));
    }
  });
  EXPECT_GT(failures, 0);
}

TEST(AllocationFailure, KktQueryConstructionFailsCleanly) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation failure injection unavailable (sanitizer or non-glibc build)";
  }
  const ConstraintLayout layout{300, 80};
  long total = 0;
  {
    AllocationCounter counter;
    KktQuery query(layout);
    total = counter.Stop();
  }
  const long failures = SweepAllocationFailures(total, 1, [&](auto&& guarded) {
    std::optional<KktQuery> query;
    guarded([&] { query.emplace(layout); });
  });
  EXPECT_EQ(failures, total);
}

// The tube of Robust EPC (Ch. 5): its construction, the ancillary gains (5.16) and belief
// propagations (5.3) whose sensor changes its number of channels between updates (the
// measurement workspaces and their factorization change size).
TEST(AllocationFailure, ChanceConstraintTubeFailsCleanlyWhenItsSensorChanges) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation failure injection unavailable (sanitizer or non-glibc build)";
  }
  const StandardMpc s = MakeStandardMpc("attitude", 10, true);
  const int n = s.problem.state_size;
  for (const double reuse : {0.0, 0.05}) {  // and with the reuse tests (tube.reuse_tolerance)
    SCOPED_TRACE(reuse);
    TubeSettings settings;
    settings.process_noise_std = Eigen::VectorXd::Constant(n, 1e-3);
    settings.reuse_tolerance = reuse;
    const Eigen::MatrixXd Sigma0 = 1e-4 * Eigen::MatrixXd::Identity(n, n);
    const Eigen::MatrixXd C3 = Eigen::MatrixXd::Identity(n, n).topRows(3);
    const Eigen::MatrixXd C2 = Eigen::MatrixXd::Identity(n, n).bottomRows(2);
    const Eigen::MatrixXd V3 = 1e-4 * Eigen::MatrixXd::Identity(3, 3);
    const Eigen::MatrixXd V2 = 1e-4 * Eigen::MatrixXd::Identity(2, 2);
    const auto updates = [&](ChanceConstraintTube* tube) {
      tube->SetModel(s.model.A, s.model.B);
      tube->Update(Sigma0, C3, V3);
      tube->Update(Sigma0, C2, V2);
      tube->Update(Sigma0, Eigen::MatrixXd(0, n), Eigen::MatrixXd(0, 0));
      tube->Update(Sigma0, C3, V3);
      tube->Update(Sigma0, C3, V3);  // kept when reuse_tolerance > 0
    };
    ChanceConstraintTube reference(s.problem, settings);
    updates(&reference);
    long total = 0;
    {
      AllocationCounter counter;
      ChanceConstraintTube tube(s.problem, settings);
      updates(&tube);
      total = counter.Stop();
    }
    ASSERT_GT(total, 0);
    const long failures = SweepAllocationFailures(total, 1, [&](auto&& guarded) {
      std::optional<ChanceConstraintTube> tube;
      guarded([&] {
        tube.emplace(s.problem, settings);
        updates(&*tube);
      });
      if (!tube) return;
      updates(&*tube);  // memory is back: the same tube as one that never failed
      EXPECT_EQ(tube->state_delta(), reference.state_delta());
      EXPECT_EQ(tube->input_delta(), reference.input_delta());
    });
    EXPECT_GT(failures, 0);
  }
}

}  // namespace
}  // namespace epc
