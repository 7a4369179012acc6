// A failed allocation in DenseQpSolver::Setup (issue 29, item 1) is a clean std::bad_alloc: the
// solver is left empty and destroyable, and a later Setup makes it usable again. The C allocator
// fails after K successful allocations (testing/allocation_counter.hpp), K swept over every
// allocation of the call, with the solver already holding a workspace (the case where resizing
// in place left a freed pointer behind).

#include <gtest/gtest.h>

#include <memory>
#include <new>
#include <random>
#include <stdexcept>

#include "epc/qp/dense_qp_solver.hpp"
#include "epc/qp/soft_qp_solver.hpp"
#include "qp/qp_test_problems.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

TEST(DenseQpAllocationFailure, SetupFailsCleanlyAndCanBeRepeated) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation failure injection unavailable (sanitizer or non-glibc build)";
  }
  std::mt19937 rng(29);
  const testing::QpProblem small = testing::RandomMpcQp(3, 2, 4, rng);
  const testing::QpProblem large = testing::RandomMpcQp(4, 2, 10, rng);
  const int n = large.n();
  const int m = large.m();
  DenseQpSolver reference(n, m);
  const QpResult expected =
      reference.Solve(large.H, large.h, large.A, large.l, large.u, large.lb, large.ub);
  ASSERT_EQ(expected.status, QpStatus::kSolved);
  auto used_solver = [&] {
    DenseQpSolver solver(small.n(), small.m());
    EXPECT_EQ(solver.Solve(small.H, small.h, small.A, small.l, small.u, small.lb, small.ub).status,
              QpStatus::kSolved);
    return solver;
  };
  long total = 0;
  {
    DenseQpSolver solver = used_solver();
    testing::AllocationCounter counter;
    solver.Setup(n, m);
    total = counter.Stop();
  }
  ASSERT_GT(total, 10);
  long failures = 0;
  for (long allowed = 0; allowed <= total; ++allowed) {
    DenseQpSolver solver = used_solver();
    bool failed = false;
    {
      testing::AllocationFailure limit(allowed);
      try {
        solver.Setup(n, m);
      } catch (const std::bad_alloc&) {
        failed = true;
      }
      limit.Stop();
    }
    failures += failed;
    if (failed) {
      // Empty, as default-constructed: every use asks for Setup.
      EXPECT_EQ(solver.num_variables(), 0) << "allowed " << allowed;
      EXPECT_THROW(solver.SetHessian(large.H), std::invalid_argument) << "allowed " << allowed;
      solver.Setup(n, m);
    }
    const QpResult& r =
        solver.Solve(large.H, large.h, large.A, large.l, large.u, large.lb, large.ub);
    ASSERT_EQ(r.status, QpStatus::kSolved) << "allowed " << allowed;
    EXPECT_LE((r.z - expected.z).cwiseAbs().maxCoeff(), 1e-12) << "allowed " << allowed;
  }  // each solver destroyed here: a dangling pointer would abort the test
  EXPECT_EQ(failures, total);  // every allocation of Setup can fail, none is swallowed
}

TEST(DenseQpAllocationFailure, SoftSolverSetupFailsCleanlyAndCanBeRepeated) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation failure injection unavailable (sanitizer or non-glibc build)";
  }
  // The soft-constrained solver of (3.12)-(3.13), as LinearMpc builds it: its augmented
  // workspace and its inner solver, re-set for a larger problem.
  std::mt19937 rng(31);
  const testing::QpProblem small = testing::RandomMpcQp(3, 2, 4, rng);
  const testing::QpProblem large = testing::RandomMpcQp(4, 2, 10, rng);
  const int n = large.n();
  const int m = large.m();
  SoftConstraintSettings soft;
  soft.rows = {0, 1};
  SoftConstraintSettings small_soft;
  small_soft.rows = {0};
  SoftQpSolver reference(n, m, soft);
  const SoftQpResult expected =
      reference.Solve(large.H, large.h, large.A, large.l, large.u, large.lb, large.ub);
  ASSERT_EQ(expected.status, QpStatus::kSolved);
  auto used_solver = [&] {
    auto solver = std::make_unique<SoftQpSolver>(small.n(), small.m(), small_soft);
    EXPECT_EQ(solver->Solve(small.H, small.h, small.A, small.l, small.u, small.lb, small.ub).status,
              QpStatus::kSolved);
    return solver;
  };
  long total = 0;
  {
    auto solver = used_solver();
    testing::AllocationCounter counter;
    solver->Setup(n, m, soft);
    total = counter.Stop();
  }
  ASSERT_GT(total, 10);
  long failures = 0;
  for (long allowed = 0; allowed <= total; ++allowed) {
    auto solver = used_solver();
    bool failed = false;
    {
      testing::AllocationFailure limit(allowed);
      try {
        solver->Setup(n, m, soft);
      } catch (const std::bad_alloc&) {
        failed = true;
      }
      limit.Stop();
    }
    failures += failed;
    if (failed) {
      EXPECT_EQ(solver->num_variables(), 0) << "allowed " << allowed;
      EXPECT_THROW(solver->SetHessian(large.H), std::invalid_argument) << "allowed " << allowed;
      solver->Setup(n, m, soft);
    }
    const SoftQpResult& r =
        solver->Solve(large.H, large.h, large.A, large.l, large.u, large.lb, large.ub);
    ASSERT_EQ(r.status, QpStatus::kSolved) << "allowed " << allowed;
    EXPECT_LE((r.z - expected.z).cwiseAbs().maxCoeff(), 1e-12) << "allowed " << allowed;
  }  // each solver destroyed here: a dangling pointer would abort the test
  EXPECT_EQ(failures, total);
}

}  // namespace
}  // namespace epc
