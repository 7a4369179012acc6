#include "epc/qp/soft_qp_solver.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "qp/qp_test_problems.hpp"

namespace epc {
namespace {

using testing::kInf;
using testing::QpProblem;

#define EXPECT_THROW_WITH(statement, text)                                        \
  do {                                                                            \
    try {                                                                         \
      statement;                                                                  \
      ADD_FAILURE() << "no exception from " #statement;                           \
    } catch (const std::invalid_argument& e) {                                    \
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what(); \
    }                                                                             \
  } while (false)

const SoftQpResult& SolveSoft(SoftQpSolver& solver, const QpProblem& p,
                              std::span<const ActiveConstraint> warm = {}) {
  return solver.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub, warm);
}

// The augmented problem written out independently, for comparison.
QpProblem Augment(const QpProblem& p, const std::vector<int>& rows, double s, double rho) {
  const int n = p.n(), m = p.m(), ns = static_cast<int>(rows.size());
  QpProblem a;
  a.H = Eigen::MatrixXd::Zero(n + ns, n + ns);
  a.H.topLeftCorner(n, n) = p.H;
  a.H.bottomRightCorner(ns, ns) = s * Eigen::MatrixXd::Identity(ns, ns);
  a.h.resize(n + ns);
  a.h << p.h, Eigen::VectorXd::Constant(ns, rho);
  a.A = Eigen::MatrixXd::Zero(m + 2 * ns, n + ns);
  a.l.resize(m + 2 * ns);
  a.u.resize(m + 2 * ns);
  a.A.topLeftCorner(m, n) = p.A;
  a.l.head(m) = p.l;
  a.u.head(m) = p.u;
  for (int k = 0; k < ns; ++k) {
    const int row = rows[k];
    a.l[row] = -kInf;
    a.u[row] = kInf;  // replaced by the two rows below
    a.A.row(m + 2 * k).head(n) = p.A.row(row);
    a.A(m + 2 * k, n + k) = 1.0;
    a.l[m + 2 * k] = p.l[row];
    a.u[m + 2 * k] = kInf;
    a.A.row(m + 2 * k + 1).head(n) = p.A.row(row);
    a.A(m + 2 * k + 1, n + k) = -1.0;
    a.l[m + 2 * k + 1] = -kInf;
    a.u[m + 2 * k + 1] = p.u[row];
  }
  a.lb.resize(n + ns);
  a.ub.resize(n + ns);
  a.lb << (p.lb.size() > 0 ? p.lb : Eigen::VectorXd::Constant(n, -kInf)), Eigen::VectorXd::Zero(ns);
  a.ub << (p.ub.size() > 0 ? p.ub : Eigen::VectorXd::Constant(n, kInf)),
      Eigen::VectorXd::Constant(ns, kInf);
  return a;
}

TEST(SoftConstraintSettings, ValidateNamesTheField) {
  SoftConstraintSettings s;
  EXPECT_NO_THROW(s.Validate());
  s.rows = {0, -1};
  EXPECT_THROW_WITH(s.Validate(), "rows[1]");
  s.rows = {2, 2};
  EXPECT_THROW_WITH(s.Validate(), "distinct");
  s = SoftConstraintSettings{};
  s.quadratic_weight = 0.0;
  EXPECT_THROW_WITH(s.Validate(), "quadratic_weight");
  s = SoftConstraintSettings{};
  s.linear_weight = -1.0;
  EXPECT_THROW_WITH(s.Validate(), "linear_weight");
  s = SoftConstraintSettings{};
  s.rows = {0};
  s.quadratic_weights = Eigen::VectorXd::Ones(2);
  EXPECT_THROW_WITH(s.Validate(), "quadratic_weights must have size 1");
  s.quadratic_weights = Eigen::VectorXd::Zero(1);
  EXPECT_THROW_WITH(s.Validate(), "quadratic_weights must be finite and > 0");
  s.quadratic_weights.resize(0);
  s.linear_weights = -Eigen::VectorXd::Ones(1);
  EXPECT_THROW_WITH(s.Validate(), "linear_weights");
  s = SoftConstraintSettings{};
  s.rows = {3};
  EXPECT_THROW_WITH(SoftQpSolver(2, 3, s), "soft row 3 must be < m = 3");
}

TEST(SoftQpSolver, SizeMismatchThrowsNamingTheArgument) {
  SoftConstraintSettings soft;
  soft.rows = {0};
  SoftQpSolver solver(2, 1, soft);
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::VectorXd h = Eigen::VectorXd::Zero(2), l = Eigen::VectorXd::Zero(1),
                        u = Eigen::VectorXd::Ones(1), none;
  const Eigen::MatrixXd A = Eigen::MatrixXd::Ones(1, 2);
  EXPECT_THROW_WITH(solver.Solve(h, A, l, u, none, none), "SetHessian");
  EXPECT_THROW_WITH(solver.SetHessian(Eigen::MatrixXd::Identity(3, 3)), "H must be 2x2");
  EXPECT_THROW_WITH(solver.Solve(H, Eigen::VectorXd::Zero(3), A, l, u, none, none), "h must");
  EXPECT_THROW_WITH(solver.Solve(H, h, Eigen::MatrixXd::Ones(2, 2), l, u, none, none), "A must");
  EXPECT_THROW_WITH(solver.Solve(H, h, A, Eigen::VectorXd::Zero(2), u, none, none), "l must");
  EXPECT_THROW_WITH(solver.Solve(H, h, A, l, Eigen::VectorXd::Zero(2), none, none), "u must");
  EXPECT_THROW_WITH(solver.Solve(H, h, A, l, u, Eigen::VectorXd::Zero(1), none), "lb must");
  EXPECT_THROW_WITH(solver.Solve(H, h, A, l, u, none, Eigen::VectorXd::Zero(1)), "ub must");
}

TEST(SoftQpSolver, ClosedFormOneDimensional) {
  // min 1/2 z^2 s.t. z >= 1 softened: eps = (1 - rho) / (1 + s) when rho < 1, else 0.
  QpProblem p;
  p.H = Eigen::MatrixXd::Identity(1, 1);
  p.h = Eigen::VectorXd::Zero(1);
  p.A = Eigen::MatrixXd::Ones(1, 1);
  p.l = Eigen::VectorXd::Constant(1, 1.0);
  p.u = Eigen::VectorXd::Constant(1, kInf);
  for (double s : {0.5, 10.0, 1e4}) {
    for (double rho : {0.0, 0.3, 1.0, 5.0}) {
      SoftConstraintSettings soft;
      soft.rows = {0};
      soft.quadratic_weight = s;
      soft.linear_weight = rho;
      SoftQpSolver solver(1, 1, soft);
      const SoftQpResult& res = SolveSoft(solver, p);
      ASSERT_EQ(res.status, QpStatus::kSolved);
      const double eps = rho < 1.0 ? (1.0 - rho) / (1.0 + s) : 0.0;
      EXPECT_NEAR(res.slack[0], eps, 1e-12) << "s=" << s << " rho=" << rho;
      EXPECT_NEAR(res.z[0], 1.0 - eps, 1e-12);
      EXPECT_NEAR(res.objective, 0.5 * (1 - eps) * (1 - eps) + 0.5 * s * eps * eps + rho * eps,
                  1e-12);
      // z + eps >= 1 active: lambda = -(z) (stationarity z + lambda = 0).
      EXPECT_NEAR(res.lambda[0], -res.z[0], 1e-12);
    }
  }
}

TEST(SoftQpSolver, ExactPenaltyRecoversTheHardSolution) {
  std::mt19937 rng(21);
  for (int trial = 0; trial < 30; ++trial) {
    const QpProblem p = testing::RandomMpcQp(3, 2, 10, rng);
    DenseQpSolver hard(p.n(), p.m());
    const QpResult& hard_res = hard.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub);
    ASSERT_EQ(hard_res.status, QpStatus::kSolved);
    SoftConstraintSettings soft;
    for (int i = 0; i < p.m(); i += 2) soft.rows.push_back(i);
    soft.quadratic_weight = 1.0;
    soft.linear_weight = 10.0 * (1.0 + hard_res.lambda.cwiseAbs().maxCoeff());
    SoftQpSolver solver(p.n(), p.m(), soft);
    const SoftQpResult& res = SolveSoft(solver, p);
    ASSERT_EQ(res.status, QpStatus::kSolved);
    EXPECT_LE(res.slack.maxCoeff(), 1e-9);
    EXPECT_LE((res.z - hard_res.z).cwiseAbs().maxCoeff(),
              1e-8 * (1.0 + hard_res.z.cwiseAbs().maxCoeff()));
    EXPECT_LE((res.lambda - hard_res.lambda).cwiseAbs().maxCoeff(),
              1e-7 * (1.0 + hard_res.lambda.cwiseAbs().maxCoeff()));
  }
}

TEST(SoftQpSolver, InfeasibleStateRowsAreSoftenedInputBoundsStayHard) {
  std::mt19937 rng(22);
  for (int trial = 0; trial < 30; ++trial) {
    QpProblem p = testing::RandomMpcQp(3, 2, 10, rng);
    // Contradict two state rows: row 0 >= 5 + its upper bound... a narrow impossible window.
    p.l[0] = 100.0;
    p.u[0] = kInf;
    p.l[5] = p.u[5] = -50.0;  // an unreachable equality, also softened
    DenseQpSolver hard(p.n(), p.m());
    EXPECT_EQ(hard.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub).status, QpStatus::kInfeasible);
    SoftConstraintSettings soft;
    for (int i = 0; i < p.m(); ++i) soft.rows.push_back(i);
    soft.quadratic_weight = 100.0;
    soft.linear_weight = trial % 2 == 0 ? 0.0 : 1.0;
    SoftQpSolver solver(p.n(), p.m(), soft);
    const SoftQpResult& res = SolveSoft(solver, p);
    ASSERT_EQ(res.status, QpStatus::kSolved) << "trial " << trial;
    EXPECT_GT(res.slack[0], 1.0);
    EXPECT_GE(res.slack.minCoeff(), 0.0);
    EXPECT_LE((res.z - p.ub).maxCoeff(), 1e-12);  // hard bounds hold exactly
    EXPECT_LE((p.lb - res.z).maxCoeff(), 1e-12);
    const Eigen::VectorXd Az = p.A * res.z;
    for (int i = 0; i < p.m(); ++i) {
      EXPECT_GE(Az[i], p.l[i] - res.slack[i] - 1e-9);
      EXPECT_LE(Az[i], p.u[i] + res.slack[i] + 1e-9);
    }
    // Same answer as the augmented problem written out by hand.
    const QpProblem a = Augment(p, soft.rows, soft.quadratic_weight, soft.linear_weight);
    DenseQpSolver reference(a.n(), a.m());
    const QpResult& ref = reference.Solve(a.H, a.h, a.A, a.l, a.u, a.lb, a.ub);
    ASSERT_EQ(ref.status, QpStatus::kSolved);
    EXPECT_LE((ref.z.head(p.n()) - res.z).cwiseAbs().maxCoeff(), 1e-8);
    EXPECT_LE((ref.z.tail(p.m()) - res.slack).cwiseAbs().maxCoeff(), 1e-8);
    EXPECT_NEAR(ref.objective, res.objective, 1e-8 * (1.0 + std::abs(ref.objective)));
    EXPECT_LE(testing::ComputeKkt(a, ref.z, ref.lambda, ref.mu).Max(), 1e-9);
    // Warm start from the soft active set: same answer, no work.
    const std::vector<ActiveConstraint> active = res.active_set;
    const Eigen::VectorXd z = res.z;
    const SoftQpResult& warm = solver.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub, active);
    ASSERT_EQ(warm.status, QpStatus::kSolved);
    EXPECT_EQ(warm.iterations, 0);
    EXPECT_LE((warm.z - z).cwiseAbs().maxCoeff(), 1e-9 * (1.0 + z.cwiseAbs().maxCoeff()));
  }
}

TEST(SoftQpSolver, HardInfeasibilityIsStillReported) {
  QpProblem p;
  p.H = Eigen::MatrixXd::Identity(2, 2);
  p.h = Eigen::VectorXd::Zero(2);
  p.A = Eigen::MatrixXd::Identity(2, 2);
  p.l = Eigen::Vector2d(1.0, 0.0);
  p.u = Eigen::Vector2d(kInf, 1.0);
  p.lb = Eigen::Vector2d(-kInf, -kInf);
  p.ub = Eigen::Vector2d(0.5, kInf);  // contradicts the hard row 0
  SoftConstraintSettings soft;
  soft.rows = {1};
  SoftQpSolver solver(2, 2, soft);
  EXPECT_EQ(SolveSoft(solver, p).status, QpStatus::kInfeasible);
  soft.rows = {0};
  SoftQpSolver softened(2, 2, soft);
  const SoftQpResult& res = SolveSoft(softened, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_NEAR(res.z[0] + res.slack[0], 1.0, 1e-12);
}

TEST(SoftQpSolver, FixedRowsSolveAsPassingA) {
  // SetConstraints once, then solves without A, along a closed-loop-like sequence (h and the
  // bounds change, A does not): the same status and solution as passing A at every solve.
  std::mt19937 rng(31);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    QpProblem p = testing::RandomMpcQp(3, 2, 8, rng);
    SoftConstraintSettings soft;
    for (int i = 0; i < p.m(); i += 1 + trial % 3) soft.rows.push_back(i);
    soft.linear_weight = trial % 2 == 0 ? 0.0 : 1.0;
    SoftQpSolver with_a(p.n(), p.m(), soft), fixed(p.n(), p.m(), soft);
    ASSERT_TRUE(with_a.SetHessian(p.H));
    ASSERT_TRUE(fixed.SetHessian(p.H));
    ASSERT_TRUE(fixed.SetConstraints(p.A));
    std::vector<ActiveConstraint> warm_a, warm_fixed;
    for (int step = 0; step < 15; ++step) {
      const Eigen::VectorXd h =
          p.h + 0.5 * Eigen::VectorXd::NullaryExpr(p.n(), [&] { return normal(rng); });
      Eigen::VectorXd l = p.l, u = p.u;
      if (step % 4 == 3) l[0] = u[0] + 1.0;  // a violated soft or hard row now and then
      const SoftQpResult& a = with_a.Solve(h, p.A, l, u, p.lb, p.ub, warm_a);
      const SoftQpResult& f = fixed.Solve(h, l, u, p.lb, p.ub, warm_fixed);
      ASSERT_EQ(a.status, f.status) << "trial " << trial << " step " << step;
      if (a.status != QpStatus::kSolved) {
        warm_a.clear();
        warm_fixed.clear();
        continue;
      }
      const double scale = 1.0 + a.z.cwiseAbs().maxCoeff();
      EXPECT_LE((a.z - f.z).cwiseAbs().maxCoeff(), 1e-9 * scale);
      EXPECT_LE((a.slack - f.slack).cwiseAbs().maxCoeff(), 1e-9 * scale);
      EXPECT_NEAR(a.objective, f.objective, 1e-9 * (1.0 + std::abs(a.objective)));
      warm_a = a.active_set;
      warm_fixed = f.active_set;
    }
  }
}

TEST(SoftQpSolver, SolveWithoutRowsNeedsSetConstraints) {
  SoftConstraintSettings soft;
  soft.rows = {0};
  SoftQpSolver solver(2, 1, soft);
  ASSERT_TRUE(solver.SetHessian(Eigen::MatrixXd::Identity(2, 2)));
  const Eigen::VectorXd h = Eigen::VectorXd::Zero(2), b = Eigen::VectorXd::Zero(1), none;
  EXPECT_THROW_WITH(solver.Solve(h, b, b, none, none), "call SetConstraints(A) or pass A");
  EXPECT_THROW_WITH(solver.SetConstraints(Eigen::MatrixXd::Zero(2, 2)), "A must be 1x2, got 2x2");
  Eigen::MatrixXd A(1, 2);
  A << 1.0, std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(solver.SetConstraints(A));
  EXPECT_EQ(solver.Solve(h, b, b, none, none).status, QpStatus::kBadInput);
  A(0, 1) = 1.0;
  ASSERT_TRUE(solver.SetConstraints(A));
  const SoftQpResult& res = solver.Solve(h, Eigen::VectorXd::Constant(1, 1.0),
                                         Eigen::VectorXd::Constant(1, kInf), none, none);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_NEAR(res.z.sum() + res.slack[0], 1.0, 1e-9);
}

}  // namespace
}  // namespace epc
