// The solve path allocates nothing once the workspace is set up.
//
// Two guards: Eigen's EIGEN_RUNTIME_NO_MALLOC switch (asserts in debug builds in every file that
// defines it, the solver's included), and a counter on the C allocator itself, interposed below,
// that sees every malloc of the process (Eigen, std::vector, operator new) in every build type.

#define EIGEN_RUNTIME_NO_MALLOC

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cstddef>
#include <random>
#include <vector>

#include "epc/mpc/closed_loop_qps.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/qp/dense_qp_solver.hpp"
#include "epc/qp/soft_qp_solver.hpp"
#include "qp/qp_test_problems.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

// Counts allocations between construction and Stop(); gtest assertions go after Stop().
// Eigen's own switch as well as the process-wide counter.
class AllocationCounter {
 public:
  AllocationCounter() { Eigen::internal::set_is_malloc_allowed(false); }
  ~AllocationCounter() { Stop(); }
  long Stop() {
    Eigen::internal::set_is_malloc_allowed(true);
    return counter_.Stop();
  }

 private:
  testing::AllocationCounter counter_;
};

TEST(DenseQpSolverNoMalloc, CounterSeesAllocations) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  volatile int size = 64;
  long count = 0;
  {
    AllocationCounter counter;
    Eigen::internal::set_is_malloc_allowed(true);  // this allocation is intended
    std::vector<double>* v = new std::vector<double>(size, 1.0);
    const double sum = (*v)[size - 1];
    delete v;
    count = counter.Stop();
    EXPECT_EQ(sum, 1.0);
  }
  EXPECT_GE(count, 2);
}

TEST(DenseQpSolverNoMalloc, ColdWarmAndFailingSolvesDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  std::mt19937 rng(7);
  const testing::QpProblem p = testing::RandomMpcQp(4, 2, 12, rng);
  const int n = p.n();
  const int m = p.m();
  DenseQpSolver solver(n, m);
  // Problems derived from p, prepared before counting.
  Eigen::VectorXd h2 = p.h + 0.1 * testing::RandomMatrix(n, 1, rng);
  Eigen::VectorXd l_bad = p.l;
  l_bad[0] = std::numeric_limits<double>::quiet_NaN();
  Eigen::VectorXd lb_infeasible = p.lb;
  Eigen::VectorXd ub_infeasible = p.ub;
  lb_infeasible[0] = 2.0;
  ub_infeasible[0] = 1.0;
  Eigen::MatrixXd A_contradict = p.A;
  Eigen::VectorXd l_contradict = p.l, u_contradict = p.u;
  A_contradict.row(1) = -A_contradict.row(0);
  // Row 0: a'z >= 10; row 1 = -row 0: -a'z >= -6, i.e. a'z <= 6.
  l_contradict[0] = 10.0;
  u_contradict[0] = testing::kInf;
  l_contradict[1] = -6.0;
  u_contradict[1] = testing::kInf;
  Eigen::VectorXd l_eq = p.l, u_eq = p.u;
  l_eq[3] = u_eq[3] = 0.5 * (p.l[3] + p.u[3]);
  const Eigen::MatrixXd H_negative = -p.H;
  std::vector<ActiveConstraint> warm;
  warm.reserve(n);
  QpSettings limited;
  limited.max_iterations = 2;
  DenseQpSolver limited_solver(n, m, limited);
  limited_solver.SetHessian(p.H);
  // First solve outside the counter to size everything the way a real loop would.
  warm = solver.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub).active_set;
  ASSERT_EQ(solver.result().status, QpStatus::kSolved);
  ASSERT_GT(warm.size(), 3u);

  DenseQpSolver fixed_rows(n, m);  // SetConstraints once, then solves without A
  fixed_rows.SetHessian(p.H);
  fixed_rows.SetConstraints(p.A);
  fixed_rows.Solve(p.h, p.l, p.u, p.lb, p.ub);
  // The proximal-point mode (H made singular by a zero column) and the final check with no
  // tolerance to spare (every solve then refactorises and reports kInaccurate).
  Eigen::MatrixXd H_singular = p.H;
  H_singular.row(0).setZero();
  H_singular.col(0).setZero();
  DenseQpSolver proximal(n, m);
  ASSERT_TRUE(proximal.SetHessian(H_singular));
  ASSERT_TRUE(proximal.proximal());
  proximal.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub);
  QpSettings strict;
  strict.stationarity_tolerance = 1e-300;
  DenseQpSolver strict_solver(n, m, strict);
  strict_solver.SetHessian(p.H);
  strict_solver.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub);
  QpStatus cold = QpStatus::kBadInput, reuse = cold, warm_status = cold, bad = cold,
           infeasible_bounds = cold, infeasible_rows = cold, equality = cold, limit = cold,
           bad_hessian = cold, fixed_cold = cold, fixed_warm = cold, fixed_new_rows = cold,
           proximal_status = cold, inaccurate = cold;
  long count = 0;
  {
    AllocationCounter counter;
    cold = solver.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub).status;
    reuse = solver.Solve(h2, p.A, p.l, p.u, p.lb, p.ub).status;
    warm_status = solver.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub, warm).status;
    bad = solver.Solve(p.h, p.A, l_bad, p.u, p.lb, p.ub).status;
    infeasible_bounds = solver.Solve(p.h, p.A, p.l, p.u, lb_infeasible, ub_infeasible).status;
    infeasible_rows =
        solver.Solve(p.h, A_contradict, l_contradict, u_contradict, p.lb, p.ub).status;
    equality = solver.Solve(p.h, p.A, l_eq, u_eq, p.lb, p.ub, warm).status;
    limit = limited_solver.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub).status;
    bad_hessian = solver.Solve(H_negative, p.h, p.A, p.l, p.u, p.lb, p.ub).status;
    fixed_cold = fixed_rows.Solve(h2, p.l, p.u, p.lb, p.ub).status;
    fixed_warm = fixed_rows.Solve(p.h, p.l, p.u, p.lb, p.ub, warm).status;  // kept factorisation
    fixed_rows.SetConstraints(A_contradict);
    fixed_new_rows = fixed_rows.Solve(p.h, l_contradict, u_contradict, p.lb, p.ub, warm).status;
    proximal_status = proximal.Solve(h2, p.A, p.l, p.u, p.lb, p.ub).status;
    inaccurate = strict_solver.Solve(h2, p.A, p.l, p.u, p.lb, p.ub, warm).status;
    count = counter.Stop();
  }
  EXPECT_EQ(count, 0);
  EXPECT_EQ(cold, QpStatus::kSolved);
  EXPECT_EQ(reuse, QpStatus::kSolved);
  EXPECT_EQ(warm_status, QpStatus::kSolved);
  EXPECT_EQ(bad, QpStatus::kBadInput);
  EXPECT_EQ(infeasible_bounds, QpStatus::kInfeasible);
  EXPECT_EQ(infeasible_rows, QpStatus::kInfeasible);
  EXPECT_EQ(equality, QpStatus::kSolved);
  EXPECT_EQ(limit, QpStatus::kIterationLimit);
  EXPECT_EQ(bad_hessian, QpStatus::kBadInput);
  EXPECT_EQ(fixed_cold, QpStatus::kSolved);
  EXPECT_EQ(fixed_warm, QpStatus::kSolved);
  EXPECT_EQ(fixed_new_rows, QpStatus::kInfeasible);
  EXPECT_EQ(proximal_status, QpStatus::kSolved);
  EXPECT_GE(proximal.result().proximal_iterations, 1);
  EXPECT_EQ(inaccurate, QpStatus::kInaccurate);
  EXPECT_EQ(strict_solver.result().refactorizations, 1);
}

TEST(DenseQpSolverNoMalloc, RefinementAndRestartsDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  // Semidefinite, badly scaled instances: found (outside the counter) one whose solve refines the
  // active set and one whose solve restarts after a certificate that proves nothing; solved again
  // inside it, the same path runs (same H, same data, no warm start).
  std::mt19937 rng(905);
  std::vector<testing::QpProblem> problems;
  std::vector<DenseQpSolver> solvers;
  problems.reserve(2);
  solvers.reserve(2);
  bool have_refined = false;
  bool have_restart = false;
  for (int trial = 0; trial < 400 && !(have_refined && have_restart); ++trial) {
    testing::QpProblem p = testing::RandomSemidefiniteScaledQp(8, 2, 5, 1, 4.0, rng);
    DenseQpSolver solver(p.n(), p.m());
    solver.SetHessian(p.H);
    solver.SetConstraints(p.A);
    const QpResult& r = solver.Solve(p.h, p.l, p.u, p.lb, p.ub);
    const bool refined = r.refinements > 0 && r.refactorizations == 0;
    const bool restart = r.refactorizations > 0;
    if ((refined && !have_refined) || (restart && !have_restart)) {
      have_refined |= refined;
      have_restart |= restart;
      problems.push_back(std::move(p));
      solvers.push_back(std::move(solver));
    }
  }
  ASSERT_TRUE(have_refined);
  ASSERT_TRUE(have_restart);
  std::vector<QpStatus> first(2), again(2, QpStatus::kBadInput);
  for (int i = 0; i < 2; ++i) first[i] = solvers[i].result().status;
  long count = 0;
  {
    AllocationCounter counter;
    for (int i = 0; i < 2; ++i) {
      const testing::QpProblem& p = problems[i];
      again[i] = solvers[i].Solve(p.h, p.l, p.u, p.lb, p.ub).status;
    }
    count = counter.Stop();
  }
  EXPECT_EQ(count, 0);
  EXPECT_EQ(again, first);
}

// The bound elimination on an input-bounded closed loop (attitude, N = 15, 45 inputs, most at
// their bounds early on): its cold start, warm starts on the kept J_F, a fresh J_F after another
// path answered, and its hand-over to the factorisation after a final check that cannot pass.
TEST(DenseQpSolverNoMalloc, BoundEliminationDoesNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  const QpSequence seq = RecordClosedLoopQps(MakeStandardMpc("attitude", 15, false), 40);
  const int n = static_cast<int>(seq.H.rows());
  QpSettings no_range_space;
  no_range_space.range_space = false;
  QpSettings strict = no_range_space;
  strict.stationarity_tolerance = 1e-300;
  DenseQpSolver loop(n, 0);                  // default settings: range space, then the elimination
  DenseQpSolver only(n, 0, no_range_space);  // the elimination from the cold start on
  DenseQpSolver failing(n, 0, strict);
  for (DenseQpSolver* s : {&loop, &only, &failing}) {
    ASSERT_TRUE(s->SetHessian(seq.H));
    ASSERT_TRUE(s->SetConstraints(seq.A));
  }
  std::vector<ActiveConstraint> warm, warm_only;
  warm.reserve(n);
  warm_only.reserve(n);
  const RecordedQp& first = seq.steps[0];
  // One pass outside the counter, as a real loop's first steps would size everything.
  only.Solve(first.h, first.lower, first.upper, first.lower_bound, first.upper_bound);
  failing.Solve(first.h, first.lower, first.upper, first.lower_bound, first.upper_bound);
  int eliminated = 0;
  int solved = 0;
  long count = 0;
  {
    AllocationCounter counter;
    for (const RecordedQp& s : seq.steps) {
      const QpResult& a = loop.Solve(s.h, s.lower, s.upper, s.lower_bound, s.upper_bound, warm);
      solved += a.status == QpStatus::kSolved;
      eliminated += a.eliminated_bounds;
      warm.assign(a.active_set.begin(), a.active_set.end());
      const QpResult& b =
          only.Solve(s.h, s.lower, s.upper, s.lower_bound, s.upper_bound, warm_only);
      solved += b.status == QpStatus::kSolved;
      eliminated += b.eliminated_bounds;
      warm_only.assign(b.active_set.begin(), b.active_set.end());
    }
    failing.Solve(first.h, first.lower, first.upper, first.lower_bound, first.upper_bound, warm);
    count = counter.Stop();
  }
  EXPECT_EQ(count, 0);
  EXPECT_EQ(solved, 2 * static_cast<int>(seq.steps.size()));
  EXPECT_GT(eliminated, static_cast<int>(seq.steps.size()));  // all of `only`'s and some more
  EXPECT_EQ(failing.result().status, QpStatus::kInaccurate);
  EXPECT_FALSE(failing.result().eliminated_bounds);
}

TEST(SoftQpSolverNoMalloc, SoftSolvesDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  std::mt19937 rng(8);
  testing::QpProblem p = testing::RandomMpcQp(3, 2, 8, rng);
  p.l[0] = 100.0;  // infeasible as a hard problem
  SoftConstraintSettings soft;
  for (int i = 0; i < p.m(); i += 2) soft.rows.push_back(i);
  soft.linear_weight = 1.0;
  SoftQpSolver solver(p.n(), p.m(), soft);
  std::vector<ActiveConstraint> warm = solver.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub).active_set;
  ASSERT_EQ(solver.result().status, QpStatus::kSolved);
  warm.reserve(p.n() + p.m());
  const Eigen::VectorXd h2 = p.h * 1.1;
  QpStatus cold = QpStatus::kBadInput, reuse = cold, warm_status = cold, fixed = cold;
  bool rows_ok = false;
  long count = 0;
  {
    AllocationCounter counter;
    cold = solver.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub).status;
    reuse = solver.Solve(h2, p.A, p.l, p.u, p.lb, p.ub).status;
    warm_status = solver.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub, warm).status;
    rows_ok = solver.SetConstraints(p.A);
    fixed = solver.Solve(h2, p.l, p.u, p.lb, p.ub, warm).status;
    count = counter.Stop();
  }
  EXPECT_EQ(count, 0);
  EXPECT_EQ(cold, QpStatus::kSolved);
  EXPECT_EQ(reuse, QpStatus::kSolved);
  EXPECT_EQ(warm_status, QpStatus::kSolved);
  EXPECT_TRUE(rows_ok);
  EXPECT_EQ(fixed, QpStatus::kSolved);
}

}  // namespace
}  // namespace epc
