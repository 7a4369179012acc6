// The paths of DenseQpSolver that the standard test set exercises (issue 27), on small problems
// written for them: semidefinite Hessians (proximal-point mode), dependent equalities, badly
// scaled rows, the final check before kSolved, and infeasibility certificates.

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "epc/qp/dense_qp_solver.hpp"
#include "qp/qp_test_problems.hpp"

namespace epc {
namespace {

using testing::kInf;
using testing::QpProblem;

const QpResult& SolveProblem(DenseQpSolver& solver, const QpProblem& p) {
  return solver.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub);
}

QpProblem Empty(int n, int m) {
  QpProblem p;
  p.H = Eigen::MatrixXd::Zero(n, n);
  p.h = Eigen::VectorXd::Zero(n);
  p.A = Eigen::MatrixXd::Zero(m, n);
  p.l = Eigen::VectorXd::Constant(m, -kInf);
  p.u = Eigen::VectorXd::Constant(m, kInf);
  return p;
}

// The certificate of qp_types.hpp, checked independently of the solver: A'y + y_mu = 0 and a
// negative support value sum_{y>0} y u + sum_{y<0} y l. Returns the support value relative to
// |y|, and the relative residual of A'y + y_mu in *balance.
double SupportValue(const QpProblem& p, const QpResult& r, double* balance) {
  const int n = p.n();
  const int m = p.m();
  Eigen::VectorXd sum = r.ray_mu;
  if (m > 0) sum += p.A.transpose() * r.ray_lambda;
  double size = r.ray_mu.cwiseAbs().maxCoeff();
  if (m > 0) {
    size = std::max(size, (p.A.cwiseAbs().transpose() * r.ray_lambda.cwiseAbs()).maxCoeff());
  }
  *balance = sum.cwiseAbs().maxCoeff() / std::max(size, 1e-300);
  double value = 0.0;
  auto add = [&](double y, double lo, double up) {
    if (y > 0.0) value += y * up;  // up finite: the solver uses an upper side only if it is
    if (y < 0.0) value += y * lo;
  };
  for (int k = 0; k < m; ++k) add(r.ray_lambda[k], p.l[k], p.u[k]);
  for (int j = 0; j < n; ++j) {
    add(r.ray_mu[j], p.lb.size() > 0 ? p.lb[j] : -kInf, p.ub.size() > 0 ? p.ub[j] : kInf);
  }
  const double y_max =
      std::max(r.ray_mu.cwiseAbs().maxCoeff(), m > 0 ? r.ray_lambda.cwiseAbs().maxCoeff() : 0.0);
  return value / y_max;
}

TEST(DenseQpRobustness, SingularHessianIsSolvedByTheProximalMode) {
  // min 1/2 z0^2 - z0 + z1 + 0 z2 s.t. z1 >= -1, 0 <= z2 <= 1, z1 + z2 <= 3: H = diag(1, 0, 0)
  // (a zero diagonal, found before any factorisation). Solution z = (1, -1, anything in [0, 1]),
  // objective -1.5.
  QpProblem p = Empty(3, 1);
  p.H(0, 0) = 1.0;
  p.h << -1.0, 1.0, 0.0;
  p.A << 0.0, 1.0, 1.0;
  p.u << 3.0;
  p.lb = Eigen::Vector3d(-kInf, -1.0, 0.0);
  p.ub = Eigen::Vector3d(kInf, kInf, 1.0);
  DenseQpSolver solver(3, 1);
  const QpResult& r = SolveProblem(solver, p);
  ASSERT_EQ(r.status, QpStatus::kSolved);
  EXPECT_TRUE(solver.proximal());
  EXPECT_GE(r.proximal_iterations, 1);
  EXPECT_NEAR(r.z[0], 1.0, 1e-6);
  EXPECT_NEAR(r.z[1], -1.0, 1e-9);
  EXPECT_NEAR(r.objective, -1.5, 1e-6);
  const testing::KktResiduals kkt = testing::ComputeKkt(p, r.z, r.lambda, r.mu);
  EXPECT_LE(kkt.Max(), 1e-7);
  EXPECT_LE(r.residuals.stationarity, solver.settings().stationarity_tolerance);

  // Refused when the mode is off; a positive definite H does not use it.
  QpSettings off;
  off.proximal = QpProximal::kOff;
  DenseQpSolver strict(3, 1, off);
  EXPECT_FALSE(strict.SetHessian(p.H));
  EXPECT_EQ(SolveProblem(strict, p).status, QpStatus::kBadInput);
  p.H = Eigen::Matrix3d::Identity();
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kSolved);
  EXPECT_FALSE(solver.proximal());
  EXPECT_EQ(solver.result().proximal_iterations, 0);
}

TEST(DenseQpRobustness, RankDeficientHessianWithoutZeroDiagonal) {
  // H = v v' (rank one, every diagonal entry positive): the Cholesky pivot finds it singular.
  // min 1/2 (z0 + z1)^2 + z0 - z1 over the box [-1, 2]^2: along z0 + z1 = s the linear term is
  // z0 - z1, smallest at z0 = -1, z1 = 2 (s = 1), objective 0.5 - 3 = -2.5.
  QpProblem p = Empty(2, 0);
  p.H << 1.0, 1.0, 1.0, 1.0;
  p.h << 1.0, -1.0;
  p.lb = Eigen::Vector2d::Constant(-1.0);
  p.ub = Eigen::Vector2d::Constant(2.0);
  DenseQpSolver solver(2, 0);
  const QpResult& r = SolveProblem(solver, p);
  ASSERT_EQ(r.status, QpStatus::kSolved);
  EXPECT_TRUE(solver.proximal());
  EXPECT_NEAR(r.z[0], -1.0, 1e-9);
  EXPECT_NEAR(r.z[1], 2.0, 1e-9);
  EXPECT_NEAR(r.objective, -2.5, 1e-9);
}

TEST(DenseQpRobustness, LinearProgramAndUnboundedProblem) {
  // H = 0: min -z0 - 2 z1 s.t. z0 + z1 <= 1, z >= 0; the vertex (0, 1), objective -2.
  QpProblem p = Empty(2, 1);
  p.h << -1.0, -2.0;
  p.A << 1.0, 1.0;
  p.u << 1.0;
  p.lb = Eigen::Vector2d::Zero();
  p.ub = Eigen::Vector2d::Constant(kInf);
  DenseQpSolver solver(2, 1);
  const QpResult& r = SolveProblem(solver, p);
  ASSERT_EQ(r.status, QpStatus::kSolved);
  EXPECT_NEAR(r.z[0], 0.0, 1e-9);
  EXPECT_NEAR(r.z[1], 1.0, 1e-9);
  EXPECT_NEAR(r.objective, -2.0, 1e-9);
  // Without the row the problem is unbounded: never reported solved.
  p.u << kInf;
  QpSettings few;
  few.max_iterations = 50;
  DenseQpSolver limited(2, 1, few);
  const QpResult& unbounded = SolveProblem(limited, p);
  EXPECT_EQ(unbounded.status, QpStatus::kIterationLimit);
  EXPECT_TRUE(unbounded.z.allFinite());
}

TEST(DenseQpRobustness, RandomSemidefiniteQpsMeetTheKktConditions) {
  // H = G'G with G of rank n/2 on random feasible instances with rows and bounds.
  std::mt19937 rng(11);
  int solved = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 8;
    QpProblem p = testing::RandomSmallQp(n, 6, true, false, rng);
    const Eigen::MatrixXd G = testing::RandomMatrix(n / 2, n, rng);
    p.H = G.transpose() * G;
    p.lb = p.lb.cwiseMax(-3.0);  // bounded: every variable boxed
    p.ub = p.ub.cwiseMin(3.0);
    p.lb = p.lb.cwiseMin(p.ub);
    DenseQpSolver solver(n, 6);
    const QpResult& r = SolveProblem(solver, p);
    ASSERT_TRUE(solver.proximal()) << "trial " << trial;
    ASSERT_NE(r.status, QpStatus::kBadInput) << "trial " << trial;
    if (r.status != QpStatus::kSolved) continue;
    ++solved;
    const testing::KktResiduals kkt = testing::ComputeKkt(p, r.z, r.lambda, r.mu);
    EXPECT_LE(kkt.stationarity, 1e-7) << "trial " << trial;
    EXPECT_LE(kkt.primal, 1e-9) << "trial " << trial;
    EXPECT_LE(kkt.dual, 1e-9) << "trial " << trial;
  }
  EXPECT_GE(solved, 25);
}

TEST(DenseQpRobustness, DependentEqualities) {
  // Rows a, b and a + b as equalities: consistent when c = l_a + l_b, else infeasible.
  std::mt19937 rng(5);
  QpProblem p = Empty(4, 3);
  p.H = testing::RandomSpd(4, 0.5, 2.0, rng);
  p.h = testing::RandomMatrix(4, 1, rng);
  p.A.row(0) = testing::RandomMatrix(1, 4, rng);
  p.A.row(1) = testing::RandomMatrix(1, 4, rng);
  p.A.row(2) = p.A.row(0) + p.A.row(1);
  p.l << 0.3, -0.7, -0.4;
  p.u = p.l;
  DenseQpSolver solver(4, 3);
  const QpResult& r = SolveProblem(solver, p);
  ASSERT_EQ(r.status, QpStatus::kSolved);
  const testing::KktResiduals kkt = testing::ComputeKkt(p, r.z, r.lambda, r.mu);
  EXPECT_LE(kkt.Max(), 1e-9);
  p.l[2] = p.u[2] = -0.3;  // contradicts rows 0 and 1
  const QpResult& bad = SolveProblem(solver, p);
  ASSERT_EQ(bad.status, QpStatus::kInfeasible);
  ASSERT_TRUE(bad.has_certificate);
  EXPECT_EQ(bad.infeasible_constraint, 2);
  double balance = 0.0;
  EXPECT_LT(SupportValue(p, bad, &balance), -1e-3);
  EXPECT_LE(balance, 1e-12);
  EXPECT_TRUE(bad.z.allFinite());
}

TEST(DenseQpRobustness, DependentEqualitiesUnderAnIllConditionedHessian) {
  // cond(H) = 1e10: the optimum on the independent equalities carries an error of order
  // cond eps |z|, which the consistency test of the dependent row allows for. Every answer is
  // either solved within the tolerances (checked independently) or reported inaccurate; none is
  // infeasible. (The absolute consistency test called 4 of these 20 infeasible; now 16 are
  // solved and 4 inaccurate.)
  std::mt19937 rng(17);
  int solved = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 12;
    QpProblem p = Empty(n, 4);
    p.H = testing::RandomSpd(n, 1e-6, 1e4, rng);
    p.h = 100.0 * testing::RandomMatrix(n, 1, rng);
    p.A.topRows(3) = testing::RandomMatrix(3, n, rng);
    p.A.row(3) = 0.3 * p.A.row(0) - 2.0 * p.A.row(1) + p.A.row(2);
    const Eigen::VectorXd zf = 10.0 * testing::RandomMatrix(n, 1, rng);
    p.l = p.A * zf;
    p.u = p.l;
    DenseQpSolver solver(n, 4);
    const QpResult& r = SolveProblem(solver, p);
    ASSERT_NE(r.status, QpStatus::kInfeasible) << "trial " << trial;
    ASSERT_TRUE(r.status == QpStatus::kSolved || r.status == QpStatus::kInaccurate)
        << ToString(r.status) << " trial " << trial;
    if (r.status != QpStatus::kSolved) continue;
    ++solved;
    const Eigen::VectorXd residual = p.A * r.z - p.l;
    for (int k = 0; k < 4; ++k) {  // relative to 1 + |bound|, both scaled by the row norm
      EXPECT_LE(std::abs(residual[k]) / (p.A.row(k).norm() + std::abs(p.l[k])), 1e-9)
          << "trial " << trial;
    }
  }
  EXPECT_GE(solved, 5);
}

TEST(DenseQpRobustness, BadlyScaledRows) {
  // Row norms from 1e-4 to 1e4 (QFORPLAN's spread is 0.07 to 7583): the answer and the
  // infeasibility verdict do not depend on the scaling of the rows.
  std::mt19937 rng(23);
  for (int trial = 0; trial < 20; ++trial) {
    const bool infeasible = trial % 4 == 3;
    QpProblem p = testing::RandomSmallQp(6, 8, true, infeasible, rng);
    DenseQpSolver reference(6, 8);
    const QpResult ref = SolveProblem(reference, p);
    for (int k = 0; k < p.m(); ++k) {
      const double s = std::pow(10.0, -4.0 + 8.0 * k / (p.m() - 1));
      p.A.row(k) *= s;
      p.l[k] *= s;
      p.u[k] *= s;
    }
    DenseQpSolver solver(6, 8);
    const QpResult& r = SolveProblem(solver, p);
    ASSERT_EQ(r.status, ref.status) << "trial " << trial;
    if (r.status != QpStatus::kSolved) continue;
    EXPECT_LE((r.z - ref.z).cwiseAbs().maxCoeff(), 1e-7 * (1.0 + ref.z.cwiseAbs().maxCoeff()))
        << "trial " << trial;
    const testing::KktResiduals kkt = testing::ComputeKkt(p, r.z, r.lambda, r.mu);
    EXPECT_LE(kkt.primal, 1e-9) << "trial " << trial;
    EXPECT_LE(kkt.stationarity, 1e-9) << "trial " << trial;
  }
}

TEST(DenseQpRobustness, InfeasibleProblemsCarryCertificates) {
  std::mt19937 rng(29);
  int certified = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const QpProblem p = testing::RandomSmallQp(5, 6, trial % 2 == 0, true, rng);
    DenseQpSolver solver(5, 6);
    const QpResult& r = SolveProblem(solver, p);
    ASSERT_EQ(r.status, QpStatus::kInfeasible) << "trial " << trial;
    EXPECT_TRUE(r.z.allFinite()) << "trial " << trial;
    ASSERT_GE(r.infeasible_constraint, 0) << "trial " << trial;
    if (!r.has_certificate) continue;
    ++certified;
    double balance = 0.0;
    EXPECT_LT(SupportValue(p, r, &balance), 0.0) << "trial " << trial;
    EXPECT_LE(balance, 1e-9) << "trial " << trial;
  }
  EXPECT_EQ(certified, 40);
  // Crossing bounds of one constraint: no ray, the constraint is named.
  QpProblem p = Empty(2, 0);
  p.H.setIdentity();
  p.lb = Eigen::Vector2d(0.0, 1.0);
  p.ub = Eigen::Vector2d(1.0, 0.5);
  DenseQpSolver solver(2, 0);
  const QpResult& r = SolveProblem(solver, p);
  EXPECT_EQ(r.status, QpStatus::kInfeasible);
  EXPECT_FALSE(r.has_certificate);
  EXPECT_EQ(r.infeasible_constraint, 1);
}

TEST(DenseQpRobustness, FinalCheckCatchesAnInaccurateActiveRow) {
  // Nearly parallel active rows under a badly conditioned H: the kept factorisation loses
  // accuracy, and rounding would leave an active row or the stationarity condition outside the
  // tolerances. With no refactorisation allowed, every answer is either within the tolerances
  // by an independent check or reported kInaccurate with residuals that the independent check
  // confirms; with one allowed, the fresh factorisation recovers some of those.
  std::mt19937 rng(31);
  int inaccurate = 0;
  int recovered = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const int n = 10;
    const int m = 10;
    QpProblem p = Empty(n, m);
    p.H = testing::RandomSpd(n, 1e-9, 1e3, rng);
    p.h = 1e3 * testing::RandomMatrix(n, 1, rng);
    const Eigen::MatrixXd base = testing::RandomMatrix(1, n, rng);
    for (int k = 0; k < m; ++k) {
      p.A.row(k) = base + 1e-6 * testing::RandomMatrix(1, n, rng);
    }
    const Eigen::VectorXd zf = testing::RandomMatrix(n, 1, rng);
    p.l = p.A * zf;  // every row passes through zf: many active at once
    QpSettings no_retry;
    no_retry.max_refactorizations = 0;
    DenseQpSolver solver(n, m, no_retry);
    const QpResult& r = SolveProblem(solver, p);
    ASSERT_TRUE(r.status == QpStatus::kSolved || r.status == QpStatus::kInaccurate ||
                r.status == QpStatus::kIterationLimit)
        << ToString(r.status);
    const testing::KktResiduals kkt = testing::ComputeKkt(p, r.z, r.lambda, r.mu);
    Eigen::VectorXd row_violation = (p.l - p.A * r.z).cwiseMax(0.0);
    double rounding = 0.0;  // two evaluations of A z differ by up to n eps |A| |z|
    for (int k = 0; k < m; ++k) {
      const double norm = p.A.row(k).norm();
      const double relative = 1.0 + std::abs(p.l[k]) / norm;  // the final check's scaling
      row_violation[k] /= norm * relative;
      rounding = std::max(
          rounding, n * 1.2e-16 * p.A.row(k).cwiseAbs().dot(r.z.cwiseAbs()) / (norm * relative));
    }
    const double primal = row_violation.maxCoeff();
    if (r.status == QpStatus::kSolved) {
      EXPECT_LE(primal, no_retry.primal_tolerance) << "trial " << trial;
      EXPECT_LE(kkt.stationarity, no_retry.stationarity_tolerance) << "trial " << trial;
    } else if (r.status == QpStatus::kInaccurate) {
      ++inaccurate;
      EXPECT_NEAR(r.residuals.primal, primal, 1e-15 + rounding)
          << "trial " << trial << " stationarity " << r.residuals.stationarity << " vs "
          << kkt.stationarity;
      EXPECT_TRUE(r.residuals.primal > no_retry.primal_tolerance ||
                  r.residuals.complementarity > no_retry.primal_tolerance ||
                  r.residuals.stationarity > no_retry.stationarity_tolerance);
      DenseQpSolver retrying(n, m);
      const QpResult& again = SolveProblem(retrying, p);
      if (again.status == QpStatus::kSolved) {
        ++recovered;
        EXPECT_GE(again.refactorizations, 1);
        const Eigen::VectorXd v = (p.l - p.A * again.z).cwiseMax(0.0);
        for (int k = 0; k < m; ++k) {
          const double norm = p.A.row(k).norm();
          // This evaluation of A z has its own rounding (as for kInaccurate above); the refined
          // answers of this family have |z| up to 1e9, where it exceeds the tolerance.
          const double own_rounding = n * 1.2e-16 * p.A.row(k).cwiseAbs().dot(again.z.cwiseAbs()) /
                                      (norm + std::abs(p.l[k]));
          EXPECT_LE(v[k] / (norm + std::abs(p.l[k])), 1e-9 + own_rounding);
        }
      }
    }
  }
  RecordProperty("inaccurate", inaccurate);
  RecordProperty("recovered", recovered);
  EXPECT_GE(inaccurate, 1);  // the path is exercised
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

// |H z + h|_inf / (1 + max(|H z|_inf, |h|_inf)): the final check's stationarity at a point with
// no active constraint, computed apart from the solver.
double UnconstrainedStationarity(const QpProblem& p, const Eigen::VectorXd& z) {
  const Eigen::VectorXd hz = p.H * z;
  const double scale = std::max(hz.cwiseAbs().maxCoeff(), p.h.cwiseAbs().maxCoeff());
  return (hz + p.h).cwiseAbs().maxCoeff() / (1.0 + scale);
}

TEST(DenseQpRobustness, UnconstrainedOptimumBoundHoldsForEveryH) {
  // The final check skips H z at an unconstrained optimum when beta |h| meets the tolerance:
  // beta must bound the residual of the computed z0 for any h, from a well to an extremely badly
  // conditioned H, and an answer reported solved must meet the tolerance either way. One solver
  // for all Hessians, so that beta follows SetHessian.
  std::mt19937 rng(27);
  const int n = 30;
  const int m = 5;
  DenseQpSolver solver(n, m);
  int shortcut = 0;
  int inaccurate = 0;
  for (int decade = 0; decade <= 13; ++decade) {
    for (int trial = 0; trial < 4; ++trial) {
      QpProblem p = Empty(n, m);
      p.H = testing::RandomSpd(n, 1.0, std::pow(10.0, decade), rng);
      p.A = testing::RandomMatrix(m, n, rng);
      p.u = Eigen::VectorXd::Constant(m, 1e30);  // rows present, never active
      p.h = std::pow(10.0, trial - 2) * testing::RandomMatrix(n, 1, rng);
      const QpResult& r = SolveProblem(solver, p);
      ASSERT_TRUE(r.status == QpStatus::kSolved || r.status == QpStatus::kInaccurate)
          << ToString(r.status) << " decade " << decade;
      ASSERT_TRUE(r.active_set.empty());
      const double beta = solver.unconstrained_residual_bound();
      ASSERT_TRUE(std::isfinite(beta)) << "decade " << decade;
      const double h_max = p.h.cwiseAbs().maxCoeff();
      const double residual = (p.H * r.z + p.h).cwiseAbs().maxCoeff();
      EXPECT_LE(residual, beta * h_max) << "decade " << decade << " trial " << trial;
      const double stationarity = UnconstrainedStationarity(p, r.z);
      // What is reported is the bound or the residual itself (to rounding), never less.
      EXPECT_GE(r.residuals.stationarity, stationarity * (1.0 - 1e-6))
          << "decade " << decade << " trial " << trial;
      if (r.status == QpStatus::kSolved) {
        EXPECT_LE(stationarity, solver.settings().stationarity_tolerance) << "decade " << decade;
        const double objective = 0.5 * r.z.dot(p.H * r.z) + p.h.dot(r.z);
        // 1/2 h'z where the shortcut was taken: off by 1/2 z'(Hz + h), within 1/2 |z|_1 beta |h|.
        const double allowed = 0.5 * r.z.lpNorm<1>() * beta * h_max;
        EXPECT_NEAR(r.objective, objective, allowed + 1e-13 * (1.0 + std::abs(objective)));
      } else {
        ++inaccurate;
        EXPECT_GT(r.residuals.stationarity, solver.settings().stationarity_tolerance);
      }
      // The shortcut is conclusive exactly when beta |h| / (1 + |h|) meets the tolerance.
      if (beta * h_max / (1.0 + h_max) <= solver.settings().stationarity_tolerance) ++shortcut;
    }
  }
  RecordProperty("shortcut", shortcut);
  RecordProperty("inaccurate", inaccurate);
  EXPECT_GE(shortcut, 20);   // well-conditioned Hessians take the O(n) path
  EXPECT_GE(inaccurate, 1);  // and the badly conditioned ones still meet the full check
}

TEST(DenseQpRobustness, UnconstrainedBoundIsOffInTheProximalMode) {
  QpSettings always;
  always.proximal = QpProximal::kOn;
  DenseQpSolver solver(3, 0, always);
  ASSERT_TRUE(solver.SetHessian(Eigen::Matrix3d::Identity()));
  EXPECT_TRUE(std::isinf(solver.unconstrained_residual_bound()));
  QpSettings plain;
  DenseQpSolver strict(3, 0, plain);
  ASSERT_TRUE(strict.SetHessian(Eigen::Matrix3d::Identity()));
  EXPECT_LT(strict.unconstrained_residual_bound(), 1e-14);
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

TEST(DenseQpRobustness, EquilibrationRemovesTheUnitsOfTheVariables) {
  // H = S H0 S with H0 well conditioned and S spanning 1e-4 .. 1e4: the diagonal spans 16 decades
  // and the unscaled pivot test calls H singular (the proximal mode), while D H D is H0 up to
  // powers of two. Both answers must pass the independent KKT check; the equilibrated one
  // without proximal iterations.
  std::mt19937 rng(33);
  const int n = 12;
  const int m = 6;
  QpSettings equilibrated;
  equilibrated.equilibrate = true;
  int false_singular = 0;
  for (int trial = 0; trial < 10; ++trial) {
    QpProblem p = Empty(n, m);
    Eigen::VectorXd s(n);
    for (int j = 0; j < n; ++j) s[j] = std::pow(10.0, -4.0 + 8.0 * j / (n - 1));
    p.H = s.asDiagonal() * testing::RandomSpd(n, 1.0, 10.0, rng) * s.asDiagonal();
    p.h = s.asDiagonal() * testing::RandomMatrix(n, 1, rng);
    p.A = testing::RandomMatrix(m, n, rng) * s.cwiseInverse().asDiagonal();
    const Eigen::VectorXd zf = s.cwiseInverse().asDiagonal() * testing::RandomMatrix(n, 1, rng);
    p.l = p.A * zf - Eigen::VectorXd::Constant(m, 0.1);
    p.u = p.A * zf + Eigen::VectorXd::Constant(m, 0.1);
    DenseQpSolver plain(n, m);
    DenseQpSolver scaled(n, m, equilibrated);
    const QpResult a = SolveProblem(plain, p);
    const QpResult& b = SolveProblem(scaled, p);
    false_singular += plain.proximal();
    EXPECT_FALSE(scaled.proximal()) << "trial " << trial;
    ASSERT_EQ(b.status, QpStatus::kSolved) << ToString(b.status) << " trial " << trial;
    EXPECT_EQ(b.proximal_iterations, 0);
    const testing::KktResiduals kkt = testing::ComputeKkt(p, b.z, b.lambda, b.mu);
    EXPECT_LE(kkt.Max(), 1e-9) << "trial " << trial;
    if (a.status == QpStatus::kSolved) {
      EXPECT_NEAR(a.objective, b.objective, 1e-6 * (1.0 + std::abs(b.objective)));
    }
  }
  EXPECT_GE(false_singular, 1);  // the case equilibration is for
}

TEST(DenseQpRobustness, EquilibrationLeavesMpcAnswersUnchanged) {
  // MPC Hessians in consistent units: the same active sets and solutions to rounding.
  std::mt19937 rng(34);
  QpSettings equilibrated;
  equilibrated.equilibrate = true;
  for (int trial = 0; trial < 20; ++trial) {
    const QpProblem p = testing::RandomMpcQp(4, 2, 10, rng);
    DenseQpSolver plain(p.n(), p.m());
    DenseQpSolver scaled(p.n(), p.m(), equilibrated);
    const QpResult a = SolveProblem(plain, p);
    const QpResult& b = SolveProblem(scaled, p);
    ASSERT_EQ(a.status, QpStatus::kSolved);
    ASSERT_EQ(b.status, QpStatus::kSolved);
    EXPECT_LE((a.z - b.z).cwiseAbs().maxCoeff(), 1e-9 * (1.0 + a.z.cwiseAbs().maxCoeff()));
    EXPECT_EQ(a.active_set.size(), b.active_set.size()) << "trial " << trial;
  }
}

TEST(DenseQpRobustness, UnconstrainedOptimumIsAccurateOnBothSidesOfTheInverseSwitch) {
  // z0 comes from the inverse H^-1 = J0 J0' formed once for a well-conditioned H and from two
  // triangular products above kappa_1(H) = 4e8: on either side the
  // unconstrained optimum is -H^-1 h to within the forward error of a backward-stable solve,
  // a few n eps cond(H) relative (Higham, Sect. 7.1).
  std::mt19937 rng(43);
  const int n = 20;
  DenseQpSolver solver(n, 0);
  for (int decade = 0; decade <= 12; ++decade) {
    for (int trial = 0; trial < 3; ++trial) {
      QpProblem p = Empty(n, 0);
      const double cond = std::pow(10.0, decade);
      p.H = testing::RandomSpd(n, 1.0, cond, rng);
      p.h = testing::RandomMatrix(n, 1, rng);
      const QpResult& r = SolveProblem(solver, p);
      ASSERT_TRUE(r.status == QpStatus::kSolved || r.status == QpStatus::kInaccurate)
          << ToString(r.status) << " decade " << decade;
      const Eigen::VectorXd reference = -p.H.llt().solve(p.h);
      const double error = (r.z - reference).cwiseAbs().maxCoeff();
      const double eps = std::numeric_limits<double>::epsilon();
      const double allowed = 10.0 * n * eps * cond * reference.cwiseAbs().maxCoeff();
      EXPECT_LE(error, allowed) << "decade " << decade << " trial " << trial;
    }
  }
}

}  // namespace
}  // namespace epc
