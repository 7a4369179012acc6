// The factorisation kept across warm starts (DenseQpSolver keeps J and R of the last solve and
// edits them to the next warm start) against fresh factorisations and cold solves, and the
// range-space iterations (QpSettings::range_space) warm-started the same way against cold solves.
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

QpSettings WithRangeSpace(bool on) {
  QpSettings s;
  s.range_space = on;
  return s;
}

// Replays a closed-loop MPC sequence twice: warm-started from the previous active set and cold
// by a second solver (Goldfarb-Idnani, H passed anew). Every step must give the cold answer.
// Goldfarb-Idnani's kept factorisation must stay exact; with range_space, the range-space
// iterations must answer every step whose warm start is small enough for them
// (SetConstraints after SetHessian forms the dual weights).
void ExpectWarmReplayMatchesCold(const std::string& problem, int horizon, int steps,
                                 int min_constrained, bool range_space) {
  SCOPED_TRACE(problem + " N=" + std::to_string(horizon) +
               (range_space ? " range space" : " Goldfarb-Idnani"));
  const QpSequence seq = RecordClosedLoopQps(MakeStandardMpc(problem, horizon, true), steps);
  const int n = static_cast<int>(seq.H.rows());
  const int m = static_cast<int>(seq.A.rows());
  DenseQpSolver warm(n, m, WithRangeSpace(range_space));
  DenseQpSolver cold(n, m, WithRangeSpace(false));
  ASSERT_TRUE(warm.SetHessian(seq.H));
  ASSERT_TRUE(cold.SetHessian(seq.H));
  ASSERT_TRUE(warm.SetConstraints(seq.A));
  std::vector<ActiveConstraint> previous;
  int constrained = 0;
  for (int k = 0; k < static_cast<int>(seq.steps.size()); ++k) {
    const RecordedQp& s = seq.steps[k];
    const QpResult& c = cold.Solve(s.h, seq.A, s.lower, s.upper, s.lower_bound, s.upper_bound);
    ASSERT_EQ(c.status, QpStatus::kSolved) << "step " << k;
    const Eigen::VectorXd z_cold = c.z;
    const QpResult& w = warm.Solve(s.h, s.lower, s.upper, s.lower_bound, s.upper_bound, previous);
    ASSERT_EQ(w.status, QpStatus::kSolved) << "step " << k;
    EXPECT_LE((w.z - z_cold).cwiseAbs().maxCoeff(), 1e-9) << "step " << k;
    if (range_space) {
      // Range space while the warm start has at most 2n/3 constraints (no hand-over here).
      EXPECT_EQ(w.range_space, 3 * static_cast<int>(previous.size()) <= 2 * n) << "step " << k;
    } else {
      EXPECT_FALSE(w.range_space);
      EXPECT_LE(FactorizationError(warm), 1e-10) << "step " << k;
    }
    constrained += !w.active_set.empty();
    previous = w.active_set;
  }
  EXPECT_GE(constrained, min_constrained);  // the loop meets its constraints
}

// Regression: with the factorisation kept, this closed loop (Crazyflie hover, N = 15, state
// bounds) reported step 67 and every later step infeasible: rounding-level entries of the kept
// J (1e-169) underflowed in the rotations' sqrt(a^2 + b^2) and put NaN into J.
TEST(DenseQpWarmStart, CrazyflieStateBoundLoopMatchesColdSolves) {
  for (bool range_space : {false, true}) {
    ExpectWarmReplayMatchesCold("crazyflie-hover", 15, 120, 50, range_space);
  }
}

TEST(DenseQpWarmStart, OtherClosedLoopsMatchColdSolves) {
  for (bool range_space : {false, true}) {
    ExpectWarmReplayMatchesCold("crazyflie-hover", 10, 120, 20, range_space);
    ExpectWarmReplayMatchesCold("attitude", 15, 120, 20, range_space);
    ExpectWarmReplayMatchesCold("pendulum", 15, 120, 5, range_space);
  }
}

// Random sequences sharing H and A (a closed loop's shape: h and the bounds drift), each solve
// warm-started from the previous active set or from a perturbed one. After every solve the
// answer must be a fresh solver's cold answer and, where Goldfarb-Idnani answered, its kept
// factorisation must satisfy J'HJ = I and J'N_W = [R; 0]. 10,000 solves each without and with
// the range-space iterations (which must answer most solved steps, and hand over the others).
void ExpectRandomWarmSequencesMatchCold(bool range_space) {
  SCOPED_TRACE(range_space ? "range space" : "Goldfarb-Idnani");
  std::mt19937 rng(20261218);
  std::uniform_int_distribution<int> size_n(2, 10);
  std::uniform_int_distribution<int> size_m(0, 14);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  int solves = 0;
  int solved = 0;
  int infeasible = 0;
  int with_active = 0;
  int by_range_space = 0;
  int small_warm_start = 0;  // solved steps whose warm start the range space takes (<= 2n/3)
  while (solves < 10000) {
    const int n = size_n(rng);
    const int m = size_m(rng);
    const bool with_bounds = uni(rng) < 0.7;
    const QpProblem base = testing::RandomSmallQp(n, m, with_bounds, false, rng);
    DenseQpSolver warm(n, m, WithRangeSpace(range_space));
    ASSERT_TRUE(warm.SetHessian(base.H));
    ASSERT_TRUE(warm.SetConstraints(base.A));
    std::vector<ActiveConstraint> previous;
    for (int step = 0; step < 20; ++step, ++solves) {
      QpProblem p = base;
      p.h += 2.0 * testing::RandomMatrix(n, 1, rng);
      const double shift = 0.3 * gauss(rng);
      for (int i = 0; i < m; ++i) {
        if (std::isfinite(p.l[i])) p.l[i] += shift;
        if (std::isfinite(p.u[i])) p.u[i] += shift;
      }
      if (uni(rng) < 0.05 && m >= 2) {  // now and then an infeasible pair of rows
        p.l[0] = 1e3;
        p.u[0] = kInf;
      }
      std::vector<ActiveConstraint> start = previous;
      if (!start.empty() && uni(rng) < 0.3) start.erase(start.begin());
      if (uni(rng) < 0.3) start.push_back({static_cast<int>(uni(rng) * (n + m)), uni(rng) < 0.5});
      DenseQpSolver cold(n, m, WithRangeSpace(false));
      const QpResult& c = cold.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub);
      const QpResult& w = warm.Solve(p.h, p.l, p.u, p.lb, p.ub, start);
      ASSERT_EQ(w.status, c.status) << "n " << n << " m " << m << " step " << step;
      by_range_space += w.range_space;
      if (!w.range_space) {
        ASSERT_LE(FactorizationError(warm), 1e-9) << "n " << n << " m " << m << " step " << step;
      }
      if (c.status == QpStatus::kSolved) {
        ++solved;
        small_warm_start += 3 * static_cast<int>(start.size()) <= 2 * n;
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
  EXPECT_GT(solved, 5000);
  EXPECT_GT(infeasible, 100);
  EXPECT_GT(with_active, 4000);
  if (range_space) {
    // Most of those it takes: the rest have equality rows (left to the factorisation) or hand
    // over.
    EXPECT_GT(by_range_space, small_warm_start / 2);
  } else {
    EXPECT_EQ(by_range_space, 0);
  }
}

TEST(DenseQpWarmStart, KeptFactorizationMatchesFreshOneOnRandomSequences) {
  ExpectRandomWarmSequencesMatchCold(false);
}

TEST(DenseQpWarmStart, RangeSpaceIterationsMatchColdSolvesOnRandomSequences) {
  ExpectRandomWarmSequencesMatchCold(true);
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
