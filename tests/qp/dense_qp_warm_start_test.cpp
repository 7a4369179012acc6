// The factorisation kept across warm starts (DenseQpSolver keeps J and R of the last solve and
// edits them to the next warm start) against fresh factorisations and cold solves, and the
// range-space iterations (QpSettings::range_space) and the bound elimination
// (QpSettings::eliminate_bounds) warm-started the same way against cold solves.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "epc/mpc/closed_loop_qps.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/qp/dense_qp_solver.hpp"
#include "qp/qp_test_problems.hpp"

namespace epc {
namespace {

using testing::kInf;
using testing::QpProblem;

// Largest entry of J'HJ - I and J'N_W - [R; 0], relative to the size of the factors.
double FactorizationError(const DenseQpSolver& solver) {
  const DenseQpSolver::FactorizationResidual r = solver.CheckFactorization();
  return std::max(r.orthogonality, r.triangular);
}

// Which of the solver's iterations may answer: the Goldfarb-Idnani factorisation alone, with the
// range space first, with the bound elimination, or both (the default settings).
enum class Path { kFactorisation, kRangeSpace, kBoundElimination, kDefault };

QpSettings ForPath(Path path) {
  QpSettings s;
  s.range_space = path == Path::kRangeSpace || path == Path::kDefault;
  s.eliminate_bounds = path == Path::kBoundElimination || path == Path::kDefault;
  return s;
}

const char* Name(Path path) {
  switch (path) {
    case Path::kFactorisation:
      return " Goldfarb-Idnani";
    case Path::kRangeSpace:
      return " range space";
    case Path::kBoundElimination:
      return " bound elimination";
    case Path::kDefault:
      return " default";
  }
  return "";
}

constexpr Path kAllPaths[] = {Path::kFactorisation, Path::kRangeSpace, Path::kBoundElimination,
                              Path::kDefault};

bool HoldsARow(const std::vector<ActiveConstraint>& set, int m) {
  return std::any_of(set.begin(), set.end(),
                     [m](const ActiveConstraint& c) { return c.index < m; });
}

// Replays a closed-loop MPC sequence twice: warm-started from the previous active set and cold
// by a second solver (Goldfarb-Idnani, H passed anew). Every step must give the cold answer, and
// the path that answers must be the one the settings choose (no hand-over in these loops): the
// range space while the warm start has at most 2n/3 constraints (SetConstraints after SetHessian
// forms the dual weights), the bound elimination otherwise while neither the warm start nor the
// answer holds a row, the factorisation beyond, whose kept J and R must stay exact.
void ExpectWarmReplayMatchesCold(const std::string& problem, int horizon, bool state_bounds,
                                 int steps, int min_constrained, Path path) {
  SCOPED_TRACE(problem + " N=" + std::to_string(horizon) + (state_bounds ? " state rows" : "") +
               Name(path));
  const QpSequence seq =
      RecordClosedLoopQps(MakeStandardMpc(problem, horizon, state_bounds), steps);
  const int n = static_cast<int>(seq.H.rows());
  const int m = static_cast<int>(seq.A.rows());
  const QpSettings settings = ForPath(path);
  DenseQpSolver warm(n, m, settings);
  DenseQpSolver cold(n, m, ForPath(Path::kFactorisation));
  ASSERT_TRUE(warm.SetHessian(seq.H));
  ASSERT_TRUE(cold.SetHessian(seq.H));
  ASSERT_TRUE(warm.SetConstraints(seq.A));
  std::vector<ActiveConstraint> previous;
  int constrained = 0;
  int eliminated = 0;
  for (int k = 0; k < static_cast<int>(seq.steps.size()); ++k) {
    const RecordedQp& s = seq.steps[k];
    const QpResult& c = cold.Solve(s.h, seq.A, s.lower, s.upper, s.lower_bound, s.upper_bound);
    ASSERT_EQ(c.status, QpStatus::kSolved) << "step " << k;
    const Eigen::VectorXd z_cold = c.z;
    const QpResult& w = warm.Solve(s.h, s.lower, s.upper, s.lower_bound, s.upper_bound, previous);
    ASSERT_EQ(w.status, QpStatus::kSolved) << "step " << k;
    EXPECT_LE((w.z - z_cold).cwiseAbs().maxCoeff(), 1e-9) << "step " << k;
    const bool range_space = settings.range_space && 3 * static_cast<int>(previous.size()) <= 2 * n;
    // The elimination starts from bounds only and hands over when a row joins.
    const bool eliminated_bounds = settings.eliminate_bounds && !range_space &&
                                   !HoldsARow(previous, m) && !HoldsARow(w.active_set, m);
    EXPECT_EQ(w.range_space, range_space) << "step " << k;
    EXPECT_EQ(w.eliminated_bounds, eliminated_bounds) << "step " << k;
    if (!range_space && !eliminated_bounds) {
      EXPECT_LE(FactorizationError(warm), 1e-10) << "step " << k;
    }
    eliminated += w.eliminated_bounds;
    constrained += !w.active_set.empty();
    previous = w.active_set;
  }
  EXPECT_GE(constrained, min_constrained);  // the loop meets its constraints
  if (path == Path::kBoundElimination && !state_bounds) {
    EXPECT_EQ(eliminated, steps);
  }
}

// Regression: with the factorisation kept, this closed loop (Crazyflie hover, N = 15, state
// bounds) reported step 67 and every later step infeasible: rounding-level entries of the kept
// J (1e-169) underflowed in the rotations' sqrt(a^2 + b^2) and put NaN into J.
TEST(DenseQpWarmStart, CrazyflieStateBoundLoopMatchesColdSolves) {
  for (Path path : {Path::kFactorisation, Path::kRangeSpace, Path::kDefault}) {
    ExpectWarmReplayMatchesCold("crazyflie-hover", 15, true, 120, 50, path);
  }
}

TEST(DenseQpWarmStart, OtherClosedLoopsMatchColdSolves) {
  for (Path path : {Path::kFactorisation, Path::kRangeSpace, Path::kDefault}) {
    ExpectWarmReplayMatchesCold("crazyflie-hover", 10, true, 120, 20, path);
    ExpectWarmReplayMatchesCold("attitude", 15, true, 120, 20, path);
    ExpectWarmReplayMatchesCold("pendulum", 15, true, 120, 5, path);
  }
}

// Input bounds only: the bound elimination answers every step the range space does not (all of
// them without the range space, cold starts included), and the attitude loop holds nearly all of
// its 45 inputs at their bounds for its first 30 steps.
TEST(DenseQpWarmStart, InputBoundLoopsMatchColdSolvesOnEveryPath) {
  for (Path path : kAllPaths) {
    ExpectWarmReplayMatchesCold("attitude", 15, false, 200, 60, path);
    ExpectWarmReplayMatchesCold("crazyflie-hover", 10, false, 120, 5, path);
    ExpectWarmReplayMatchesCold("pendulum", 15, false, 120, 5, path);
  }
}

// Random sequences sharing H and A (a closed loop's shape: h and the bounds drift), each solve
// warm-started from the previous active set or from a perturbed one. After every solve the
// answer must be a fresh Goldfarb-Idnani solver's cold answer and, where Goldfarb-Idnani
// answered, its kept factorisation must satisfy J'HJ = I and J'N_W = [R; 0]. 10,000 solves per
// path. With bounds_only, every row has both sides infinite (rows that constrain nothing must not
// keep the bound elimination out) and the bounds drift instead of the rows.
void ExpectRandomWarmSequencesMatchCold(Path path, bool bounds_only) {
  SCOPED_TRACE(std::string(Name(path)) + (bounds_only ? ", bounds only" : ""));
  const QpSettings settings = ForPath(path);
  std::mt19937 rng(bounds_only ? 20261225 : 20261218);
  std::uniform_int_distribution<int> size_n(2, bounds_only ? 14 : 10);
  std::uniform_int_distribution<int> size_m(0, 14);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  int solves = 0;
  int solved = 0;
  int infeasible = 0;
  int with_active = 0;
  int by_range_space = 0;
  int by_elimination = 0;
  int small_warm_start = 0;  // solved steps whose warm start the range space takes (<= 2n/3)
  int eliminable = 0;        // solved bounds-only steps the range space leaves to the elimination
  while (solves < 10000) {
    const int n = size_n(rng);
    const int m = size_m(rng);
    const bool with_bounds = bounds_only || uni(rng) < 0.7;
    QpProblem base = testing::RandomSmallQp(n, m, with_bounds, false, rng);
    if (bounds_only) {
      base.l.setConstant(-kInf);
      base.u.setConstant(kInf);
    }
    const bool equality_bound = with_bounds && (base.lb.array() == base.ub.array()).any();
    DenseQpSolver warm(n, m, settings);
    ASSERT_TRUE(warm.SetHessian(base.H));
    ASSERT_TRUE(warm.SetConstraints(base.A));
    std::vector<ActiveConstraint> previous;
    for (int step = 0; step < 20; ++step, ++solves) {
      QpProblem p = base;
      p.h += 2.0 * testing::RandomMatrix(n, 1, rng);
      const double shift = 0.3 * gauss(rng);
      Eigen::VectorXd& l = bounds_only ? p.lb : p.l;
      Eigen::VectorXd& u = bounds_only ? p.ub : p.u;
      l.array() += shift;  // infinite sides stay infinite
      u.array() += shift;
      if (!bounds_only && uni(rng) < 0.05 && m >= 2) {  // now and then an infeasible pair of rows
        p.l[0] = 1e3;
        p.u[0] = kInf;
      }
      std::vector<ActiveConstraint> start = previous;
      if (!start.empty() && uni(rng) < 0.3) start.erase(start.begin());
      if (uni(rng) < 0.3) start.push_back({static_cast<int>(uni(rng) * (n + m)), uni(rng) < 0.5});
      DenseQpSolver cold(n, m, ForPath(Path::kFactorisation));
      const QpResult& c = cold.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub);
      const QpResult& w = warm.Solve(p.h, p.l, p.u, p.lb, p.ub, start);
      ASSERT_EQ(w.status, c.status) << "n " << n << " m " << m << " step " << step;
      by_range_space += w.range_space;
      by_elimination += w.eliminated_bounds;
      if (w.eliminated_bounds) {
        // Only to an active set of inequality bounds.
        ASSERT_FALSE(equality_bound);
        ASSERT_FALSE(HoldsARow(w.active_set, m));
      }
      if (!w.range_space && !w.eliminated_bounds) {
        ASSERT_LE(FactorizationError(warm), 1e-9) << "n " << n << " m " << m << " step " << step;
      }
      if (c.status == QpStatus::kSolved) {
        ++solved;
        const bool small = 3 * static_cast<int>(start.size()) <= 2 * n;
        small_warm_start += small;
        eliminable += bounds_only && !equality_bound && !(settings.range_space && small);
        const double scale = 1.0 + c.z.cwiseAbs().maxCoeff();
        ASSERT_LE((w.z - c.z).cwiseAbs().maxCoeff(), 1e-9 * scale)
            << "n " << n << " m " << m << " step " << step;
        with_active += !w.active_set.empty();
        previous = w.active_set;
      } else {
        ++infeasible;
      }
    }
  }
  // The sequences exercise both outcomes and non-trivial active sets.
  EXPECT_GT(solved, bounds_only ? 9000 : 5000);
  if (!bounds_only) {
    EXPECT_GT(infeasible, 100);
  }
  EXPECT_GT(with_active, 4000);
  if (settings.range_space) {
    // Most of those it takes: the rest have equality rows (left to the factorisation) or hand
    // over.
    EXPECT_GT(by_range_space, small_warm_start / 2);
  } else {
    EXPECT_EQ(by_range_space, 0);
  }
  if (!settings.eliminate_bounds) {
    EXPECT_EQ(by_elimination, 0);
  } else if (bounds_only) {
    // Every step it takes but the rare hand-over (a direction lost to cancellation).
    EXPECT_GT(eliminable, 2000);
    EXPECT_GE(by_elimination, eliminable - eliminable / 100);
  }
}

TEST(DenseQpWarmStart, KeptFactorizationMatchesFreshOneOnRandomSequences) {
  ExpectRandomWarmSequencesMatchCold(Path::kFactorisation, false);
}

TEST(DenseQpWarmStart, RangeSpaceIterationsMatchColdSolvesOnRandomSequences) {
  ExpectRandomWarmSequencesMatchCold(Path::kRangeSpace, false);
}

TEST(DenseQpWarmStart, DefaultPathsMatchColdSolvesOnRandomSequences) {
  ExpectRandomWarmSequencesMatchCold(Path::kDefault, false);
}

TEST(DenseQpWarmStart, BoundEliminationMatchesColdSolvesOnRandomBoundSequences) {
  for (Path path : kAllPaths) ExpectRandomWarmSequencesMatchCold(path, true);
}

// Two rows with one normal and crossing sides (x + y >= 1, x + y <= 0): in the range space the
// second is dependent on the first with no multiplier to block the dual step, so the solve goes
// to the factorisation, which proves infeasibility with a certificate. The feasible solves
// around it stay in the range space.
TEST(DenseQpWarmStart, RangeSpaceHandsAnInfeasibleProblemToTheFactorisation) {
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(2, 2);
  Eigen::MatrixXd A(2, 2);
  A << 1.0, 1.0, 1.0, 1.0;
  const Eigen::VectorXd h = Eigen::Vector2d(0.5, -0.25);
  const Eigen::VectorXd none(0);
  DenseQpSolver solver(2, 2);
  ASSERT_TRUE(solver.SetHessian(H));
  ASSERT_TRUE(solver.SetConstraints(A));
  const Eigen::VectorXd l_ok = Eigen::Vector2d(1.0, -kInf), u_ok = Eigen::Vector2d(kInf, 2.0);
  const QpResult& first = solver.Solve(h, l_ok, u_ok, none, none);
  ASSERT_EQ(first.status, QpStatus::kSolved);
  EXPECT_TRUE(first.range_space);
  EXPECT_NEAR(first.z.sum(), 1.0, 1e-12);  // the unconstrained optimum sums to -0.25
  const std::vector<ActiveConstraint> warm = first.active_set;
  const Eigen::VectorXd l_bad = Eigen::Vector2d(1.0, -kInf), u_bad = Eigen::Vector2d(kInf, 0.0);
  const QpResult& bad = solver.Solve(h, l_bad, u_bad, none, none, warm);
  EXPECT_EQ(bad.status, QpStatus::kInfeasible);
  EXPECT_FALSE(bad.range_space);
  ASSERT_TRUE(bad.has_certificate);
  // A' y = 0 and the support value is negative (qp_types.hpp).
  EXPECT_LE((A.transpose() * bad.ray_lambda + bad.ray_mu).cwiseAbs().maxCoeff(), 1e-12);
  double support = 0.0;
  for (int i = 0; i < 2; ++i) {
    const double y = bad.ray_lambda[i];
    support += y > 0.0 ? y * u_bad[i] : (y < 0.0 ? y * l_bad[i] : 0.0);
  }
  EXPECT_LT(support, 0.0);
  const QpResult& again = solver.Solve(h, l_ok, u_ok, none, none, warm);
  ASSERT_EQ(again.status, QpStatus::kSolved);
  EXPECT_TRUE(again.range_space);
  EXPECT_NEAR(again.z.sum(), 1.0, 1e-12);
}

// min 1/2 |z|^2 - 5 (z_0 + z_1 + z_2) with z <= 1 and z_0 + z_1 + z_2 <= 2.5, warm-started from
// the three upper bounds (more than 2n/3, so not the range space): the bound elimination finds
// them dual feasible, then the row violated, and hands over to the factorisation from there,
// which ends at z = 2.5/3 (1, 1, 1) with the row alone active. The next warm start holds the row
// and goes to the factorisation directly.
TEST(DenseQpWarmStart, BoundEliminationHandsOverWhenARowJoins) {
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(3, 3);
  const Eigen::MatrixXd A = Eigen::RowVector3d(1.0, 1.0, 1.0);
  const Eigen::VectorXd h = Eigen::Vector3d::Constant(-5.0);
  const Eigen::VectorXd l = Eigen::VectorXd::Constant(1, -kInf);
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 2.5);
  const Eigen::VectorXd lb = Eigen::Vector3d::Constant(-1.0);
  const Eigen::VectorXd ub = Eigen::Vector3d::Constant(1.0);
  DenseQpSolver solver(3, 1);
  ASSERT_TRUE(solver.SetHessian(H));
  ASSERT_TRUE(solver.SetConstraints(A));
  const std::vector<ActiveConstraint> bounds = {{1, true}, {2, true}, {3, true}};
  const QpResult& r = solver.Solve(h, l, u, lb, ub, bounds);
  ASSERT_EQ(r.status, QpStatus::kSolved);
  EXPECT_FALSE(r.eliminated_bounds);
  EXPECT_FALSE(r.range_space);
  EXPECT_LE((r.z - Eigen::Vector3d::Constant(2.5 / 3.0)).cwiseAbs().maxCoeff(), 1e-12);
  ASSERT_EQ(r.active_set.size(), 1u);
  EXPECT_EQ(r.active_set[0], (ActiveConstraint{0, true}));
  EXPECT_GE(r.iterations, 1);
  const std::vector<ActiveConstraint> with_row = r.active_set;
  const QpResult& again = solver.Solve(h, l, u, lb, ub, with_row);
  ASSERT_EQ(again.status, QpStatus::kSolved);
  EXPECT_FALSE(again.eliminated_bounds);
  EXPECT_EQ(again.iterations, 0);
  // Without the row's bound, the elimination answers from the same warm start: all three at 1.
  const Eigen::VectorXd free_row = Eigen::VectorXd::Constant(1, kInf);
  const QpResult& bounds_only = solver.Solve(h, l, free_row, lb, ub, bounds);
  ASSERT_EQ(bounds_only.status, QpStatus::kSolved);
  EXPECT_TRUE(bounds_only.eliminated_bounds);
  EXPECT_EQ(bounds_only.z, ub);
  EXPECT_EQ(bounds_only.iterations, 0);
}

TEST(DenseQpWarmStart, ChangedRowsDiscardTheKeptFactorization) {
  std::mt19937 rng(5);
  const QpProblem p = testing::RandomMpcQp(3, 2, 6, rng);
  QpProblem q = p;
  q.A.row(0) *= -1.5;  // a different A of the same size
  std::swap(q.l[0], q.u[0]);
  q.l[0] *= -1.5;
  q.u[0] *= -1.5;
  DenseQpSolver solver(p.n(), p.m());
  DenseQpSolver cold(p.n(), p.m());
  ASSERT_TRUE(solver.SetHessian(p.H));
  std::vector<ActiveConstraint> previous;
  for (int k = 0; k < 6; ++k) {
    const QpProblem& r = k % 2 == 0 ? p : q;
    const QpResult& c = cold.Solve(r.H, r.h, r.A, r.l, r.u, r.lb, r.ub);
    ASSERT_EQ(c.status, QpStatus::kSolved);
    const QpResult& w = solver.Solve(r.h, r.A, r.l, r.u, r.lb, r.ub, previous);
    ASSERT_EQ(w.status, QpStatus::kSolved);
    EXPECT_LE((w.z - c.z).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LE(FactorizationError(solver), 1e-10);
    previous = w.active_set;
  }
}

TEST(DenseQpWarmStart, SolveWithoutRowsNeedsSetConstraints) {
  std::mt19937 rng(6);
  const QpProblem p = testing::RandomMpcQp(3, 1, 4, rng);
  DenseQpSolver solver(p.n(), p.m());
  ASSERT_TRUE(solver.SetHessian(p.H));
  EXPECT_THROW(solver.Solve(p.h, p.l, p.u, p.lb, p.ub), std::invalid_argument);
  EXPECT_THROW(solver.SetConstraints(Eigen::MatrixXd::Zero(p.m() + 1, p.n())),
               std::invalid_argument);
  Eigen::MatrixXd A_nan = p.A;
  A_nan(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(solver.SetConstraints(A_nan));
  EXPECT_EQ(solver.Solve(p.h, p.l, p.u, p.lb, p.ub).status, QpStatus::kBadInput);
  ASSERT_TRUE(solver.SetConstraints(p.A));
  const Eigen::VectorXd z = solver.Solve(p.h, p.l, p.u, p.lb, p.ub).z;
  EXPECT_EQ(solver.result().status, QpStatus::kSolved);
  EXPECT_EQ(solver.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub).z, z);  // same rows, same answer
  // With no rows there is nothing to set.
  DenseQpSolver bounds_only(p.n(), 0);
  ASSERT_TRUE(bounds_only.SetHessian(p.H));
  const Eigen::VectorXd none(0);
  EXPECT_EQ(bounds_only.Solve(p.h, none, none, p.lb, p.ub).status, QpStatus::kSolved);
}

}  // namespace
}  // namespace epc
