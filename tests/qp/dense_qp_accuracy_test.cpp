// Accuracy on the active set (iterative refinement), complementarity in the final check, and
// Farkas certificates that must prove infeasibility beyond the tolerances: semidefinite, badly
// scaled, feasible problems written for the test, on which the factorisation's error on the
// active set exceeds the primal tolerance.

#include <gtest/gtest.h>

#include <random>

#include "epc/qp/dense_qp_solver.hpp"
#include "qp/qp_test_problems.hpp"

namespace epc {
namespace {

struct Tally {
  int solved = 0;
  int inaccurate = 0;
  int infeasible = 0;
  int other = 0;
  int refined = 0;
  int total = 0;
};

// Solves `count` instances of the family, checking every kSolved answer independently.
Tally SolveFamily(int n, int me, int mi, unsigned seed, int count) {
  std::mt19937 rng(seed);
  Tally tally;
  for (int trial = 0; trial < count; ++trial) {
    const testing::QpProblem p = testing::RandomSemidefiniteScaledQp(n, me, mi, 1, 4.0, rng);
    QpSettings settings;
    settings.max_iterations = 10000;
    DenseQpSolver solver(n, p.m(), settings);
    EXPECT_TRUE(solver.SetHessian(p.H));
    EXPECT_TRUE(solver.proximal());
    solver.SetConstraints(p.A);
    const QpResult& r = solver.Solve(p.h, p.l, p.u, p.lb, p.ub);
    ++tally.total;
    tally.refined += r.refinements > 0;
    switch (r.status) {
      case QpStatus::kSolved: {
        ++tally.solved;
        EXPECT_LE(r.residuals.primal, settings.primal_tolerance) << "trial " << trial;
        EXPECT_LE(r.residuals.complementarity, settings.primal_tolerance) << "trial " << trial;
        EXPECT_LE(r.residuals.stationarity, settings.stationarity_tolerance) << "trial " << trial;
        const testing::KktResiduals kkt = testing::ComputeKkt(p, r.z, r.lambda, r.mu);
        EXPECT_LE(kkt.primal, 1e-7) << "trial " << trial;
        EXPECT_LE(kkt.stationarity, 1e-7) << "trial " << trial;
        EXPECT_LE(kkt.dual, 0.0) << "trial " << trial;
        break;
      }
      case QpStatus::kInaccurate:
        ++tally.inaccurate;
        EXPECT_FALSE(r.has_certificate);
        break;
      case QpStatus::kInfeasible:
        ++tally.infeasible;
        break;
      default:
        ++tally.other;
    }
  }
  return tally;
}

TEST(DenseQpSolverAccuracy, FeasibleSemidefiniteScaledProblemsAreSolvedNotInfeasible) {
  // Without refinement most of these end kInaccurate (active rows off by 1e-8 after the
  // proximal mode's far iterates) or falsely kInfeasible (a dependent constraint violated only by
  // that error); every instance is feasible by construction.
  for (const int n : {6, 8, 10}) {
    const Tally t = SolveFamily(n, 2, 5, 900 + n, 100);
    EXPECT_EQ(t.infeasible, 0) << "n = " << n;
    EXPECT_EQ(t.other, 0) << "n = " << n;
    EXPECT_GE(t.solved, 95) << "n = " << n << ", inaccurate " << t.inaccurate;
    EXPECT_GE(t.refined, 20) << "n = " << n << ": the refinement path was not exercised";
  }
}

TEST(DenseQpSolverAccuracy, InfeasibleVariantStillProvesInfeasibility) {
  // The same family with a contradictory pair of rows (a'z = b and a'z <= b - 1): the certificate
  // proves infeasibility far beyond the tolerance.
  std::mt19937 rng(77);
  int proved = 0;
  for (int trial = 0; trial < 30; ++trial) {
    testing::QpProblem p = testing::RandomSemidefiniteScaledQp(8, 2, 5, 1, 4.0, rng);
    const int m = p.m();
    p.A.conservativeResize(m + 1, Eigen::NoChange);
    p.A.row(m) = p.A.row(0);
    p.l.conservativeResize(m + 1);
    p.u.conservativeResize(m + 1);
    p.l[m] = -testing::kInf;
    p.u[m] = p.u[0] - std::max(1.0, std::abs(p.u[0]));
    DenseQpSolver solver(8, m + 1);
    ASSERT_TRUE(solver.SetHessian(p.H));
    solver.SetConstraints(p.A);
    const QpResult& r = solver.Solve(p.h, p.l, p.u, p.lb, p.ub);
    ASSERT_EQ(r.status, QpStatus::kInfeasible) << "trial " << trial;
    ASSERT_TRUE(r.has_certificate);
    // A'y + y_mu = 0 and sum y b < 0, as qp_types.hpp states.
    const Eigen::VectorXd combination = p.A.transpose() * r.ray_lambda + r.ray_mu;
    const double size = (p.A.cwiseAbs().transpose() * r.ray_lambda.cwiseAbs()).maxCoeff() +
                        r.ray_mu.cwiseAbs().maxCoeff();
    EXPECT_LE(combination.cwiseAbs().maxCoeff(), 1e-12 * size);
    double value = 0.0;
    for (int i = 0; i <= m; ++i) {
      const double y = r.ray_lambda[i];
      if (y != 0.0) value += y * (y > 0.0 ? p.u[i] : p.l[i]);
    }
    for (int j = 0; j < 8; ++j) {
      const double y = r.ray_mu[j];
      if (y != 0.0) value += y * (y > 0.0 ? p.ub[j] : p.lb[j]);
    }
    EXPECT_LT(value, 0.0);
    ++proved;
  }
  EXPECT_EQ(proved, 30);
}

}  // namespace
}  // namespace epc
