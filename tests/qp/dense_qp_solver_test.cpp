#include "epc/qp/dense_qp_solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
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
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Expects `statement` to throw std::invalid_argument whose message contains `text`.
#define EXPECT_THROW_WITH(statement, text)                                        \
  do {                                                                            \
    try {                                                                         \
      statement;                                                                  \
      ADD_FAILURE() << "no exception from " #statement;                           \
    } catch (const std::invalid_argument& e) {                                    \
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what(); \
    }                                                                             \
  } while (false)

const QpResult& SolveProblem(DenseQpSolver& solver, const QpProblem& p,
                             std::span<const ActiveConstraint> warm = {}) {
  return solver.Solve(p.H, p.h, p.A, p.l, p.u, p.lb, p.ub, warm);
}

// min 1/2 |z - c|^2 in 2-D: H = I, h = -c.
QpProblem Projection(double c0, double c1) {
  QpProblem p;
  p.H = Eigen::MatrixXd::Identity(2, 2);
  p.h = Eigen::Vector2d(-c0, -c1);
  p.A.resize(0, 2);
  return p;
}

void SetRows(QpProblem& p, const Eigen::MatrixXd& A, const Eigen::VectorXd& l,
             const Eigen::VectorXd& u) {
  p.A = A;
  p.l = l;
  p.u = u;
}

TEST(QpSettings, ValidateNamesTheField) {
  QpSettings s;
  EXPECT_NO_THROW(s.Validate());
  s.max_iterations = 0;
  EXPECT_THROW_WITH(s.Validate(), "max_iterations");
  s = QpSettings{};
  s.time_limit_s = kNaN;
  EXPECT_THROW_WITH(s.Validate(), "time_limit_s");
  s = QpSettings{};
  s.time_check_interval = 0;
  EXPECT_THROW_WITH(s.Validate(), "time_check_interval");
  s = QpSettings{};
  s.primal_tolerance = 0.0;
  EXPECT_THROW_WITH(s.Validate(), "primal_tolerance");
  s = QpSettings{};
  s.dual_tolerance = -1.0;
  EXPECT_THROW_WITH(s.Validate(), "dual_tolerance");
  s = QpSettings{};
  s.dependency_tolerance = 1.0;
  EXPECT_THROW_WITH(s.Validate(), "dependency_tolerance");
  EXPECT_THROW_WITH(DenseQpSolver(2, 0, s), "dependency_tolerance");
  s = QpSettings{};
  s.stationarity_tolerance = 0.0;
  EXPECT_THROW_WITH(s.Validate(), "stationarity_tolerance");
  s = QpSettings{};
  s.max_refactorizations = -1;
  EXPECT_THROW_WITH(s.Validate(), "max_refactorizations");
  s = QpSettings{};
  s.proximal_rho = 0.0;
  EXPECT_THROW_WITH(s.Validate(), "proximal_rho");
  s = QpSettings{};
  s.dependency_tolerance = 1.0;
  DenseQpSolver solver(2, 0);
  EXPECT_THROW_WITH(solver.set_settings(s), "dependency_tolerance");
}

TEST(QpStatus, ToStringNamesEveryStatus) {
  EXPECT_STREQ(ToString(QpStatus::kSolved), "solved");
  EXPECT_STREQ(ToString(QpStatus::kInfeasible), "infeasible");
  EXPECT_STREQ(ToString(QpStatus::kIterationLimit), "iteration limit");
  EXPECT_STREQ(ToString(QpStatus::kTimeLimit), "time limit");
  EXPECT_STREQ(ToString(QpStatus::kBadInput), "bad input");
  EXPECT_STREQ(ToString(QpStatus::kInaccurate), "inaccurate");
}

TEST(DenseQpSolver, UnconstrainedOptimum) {
  QpProblem p = Projection(1.0, -2.0);
  DenseQpSolver solver(2, 0);
  const QpResult& res = SolveProblem(solver, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_NEAR(res.z[0], 1.0, 1e-14);
  EXPECT_NEAR(res.z[1], -2.0, 1e-14);
  EXPECT_TRUE(res.active_set.empty());
  EXPECT_NEAR(res.objective, -2.5, 1e-14);
}

TEST(DenseQpSolver, ProjectionOntoBoxAndHalfPlane) {
  // Project (2, 2) onto {z <= 1 componentwise, z0 + z1 >= -5}: (1, 1), both upper bounds active.
  QpProblem p = Projection(2.0, 2.0);
  SetRows(p, Eigen::RowVector2d(1.0, 1.0), Eigen::VectorXd::Constant(1, -5.0),
          Eigen::VectorXd::Constant(1, kInf));
  p.lb = Eigen::Vector2d(-kInf, -kInf);
  p.ub = Eigen::Vector2d(1.0, 1.0);
  DenseQpSolver solver(2, 1);
  const QpResult& res = SolveProblem(solver, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_NEAR(res.z[0], 1.0, 1e-14);
  EXPECT_NEAR(res.z[1], 1.0, 1e-14);
  // Upper bounds active: mu > 0 with H z + h + mu = 0 -> mu = (1, 1).
  EXPECT_NEAR(res.mu[0], 1.0, 1e-14);
  EXPECT_NEAR(res.mu[1], 1.0, 1e-14);
  EXPECT_EQ(res.lambda[0], 0.0);
  ASSERT_EQ(res.active_set.size(), 2u);
  for (const ActiveConstraint& c : res.active_set) {
    EXPECT_TRUE(c.upper);
    EXPECT_TRUE(c.index == 1 || c.index == 2);
  }
}

TEST(DenseQpSolver, LowerSideHasNegativeMultiplier) {
  // Project (0, 0) onto z0 + z1 >= 2: (1, 1), lambda = -1 (lower side active).
  QpProblem p = Projection(0.0, 0.0);
  SetRows(p, Eigen::RowVector2d(1.0, 1.0), Eigen::VectorXd::Constant(1, 2.0),
          Eigen::VectorXd::Constant(1, 3.0));
  DenseQpSolver solver(2, 1);
  const QpResult& res = SolveProblem(solver, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_NEAR(res.z[0], 1.0, 1e-14);
  EXPECT_NEAR(res.z[1], 1.0, 1e-14);
  EXPECT_NEAR(res.lambda[0], -1.0, 1e-14);
  ASSERT_EQ(res.active_set.size(), 1u);
  EXPECT_EQ(res.active_set[0], (ActiveConstraint{0, false}));
}

TEST(DenseQpSolver, SizeMismatchThrowsNamingTheArgument) {
  DenseQpSolver solver(3, 2);
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(3, 3);
  const Eigen::VectorXd h = Eigen::VectorXd::Zero(3);
  const Eigen::MatrixXd A = Eigen::MatrixXd::Ones(2, 3);
  const Eigen::VectorXd l = Eigen::VectorXd::Zero(2), u = Eigen::VectorXd::Ones(2);
  const Eigen::VectorXd none;
  EXPECT_THROW_WITH(solver.Solve(h, A, l, u, none, none), "SetHessian");
  EXPECT_THROW_WITH(solver.SetHessian(Eigen::MatrixXd::Identity(2, 2)), "H must be 3x3");
  EXPECT_THROW_WITH(solver.Solve(H, Eigen::VectorXd::Zero(2), A, l, u, none, none),
                    "h must have size 3");
  EXPECT_THROW_WITH(solver.Solve(H, h, Eigen::MatrixXd::Ones(2, 2), l, u, none, none),
                    "A must be 2x3");
  EXPECT_THROW_WITH(solver.Solve(H, h, A, Eigen::VectorXd::Zero(3), u, none, none),
                    "l must have size 2");
  EXPECT_THROW_WITH(solver.Solve(H, h, A, l, Eigen::VectorXd::Zero(1), none, none),
                    "u must have size 2");
  EXPECT_THROW_WITH(solver.Solve(H, h, A, l, u, Eigen::VectorXd::Zero(2), none),
                    "lb must have size 3");
  EXPECT_THROW_WITH(solver.Solve(H, h, A, l, u, none, Eigen::VectorXd::Zero(4)),
                    "ub must have size 3");
  EXPECT_THROW_WITH(DenseQpSolver(0, 1), "n (number of variables)");
  EXPECT_THROW_WITH(DenseQpSolver(1, -1), "m (number of rows");
  DenseQpSolver unset;
  EXPECT_THROW_WITH(unset.Solve(H, h, A, l, u, none, none), "Setup");
}

TEST(DenseQpSolver, NonFiniteDataIsBadInput) {
  std::mt19937 rng(3);
  const QpProblem base = testing::RandomSmallQp(4, 3, true, false, rng);
  DenseQpSolver solver(4, 3);
  ASSERT_EQ(SolveProblem(solver, base).status, QpStatus::kSolved);
  for (double bad : {kNaN, kInf, -kInf}) {
    QpProblem p = base;
    p.H(1, 2) = p.H(2, 1) = bad;
    EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kBadInput);
    EXPECT_TRUE(solver.result().z.hasNaN());
    p = base;
    p.h[0] = bad;
    EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kBadInput);
    p = base;
    p.A(2, 1) = bad;
    EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kBadInput);
  }
  for (Eigen::VectorXd QpProblem::*field :
       {&QpProblem::l, &QpProblem::u, &QpProblem::lb, &QpProblem::ub}) {
    QpProblem p = base;
    (p.*field)[1] = kNaN;
    EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kBadInput);
  }
  // A valid problem afterwards is solved again.
  EXPECT_EQ(SolveProblem(solver, base).status, QpStatus::kSolved);
}

TEST(DenseQpSolver, HessianThatIsNotPositiveDefiniteIsBadInput) {
  QpProblem p = Projection(1.0, 1.0);
  // Singular Hessians are bad input only with the proximal-point mode off (the default solves
  // them, dense_qp_robustness_test.cpp); indefinite and non-symmetric ones always.
  QpSettings off;
  off.proximal = QpProximal::kOff;
  DenseQpSolver solver(2, 0, off);
  DenseQpSolver automatic(2, 0);
  p.H << 1.0, 0.0, 0.0, -1.0;  // indefinite
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kBadInput);
  EXPECT_EQ(SolveProblem(automatic, p).status, QpStatus::kBadInput);
  p.H << 1.0, 2.0, 2.0, 1.0;  // indefinite with a positive diagonal
  EXPECT_EQ(SolveProblem(automatic, p).status, QpStatus::kBadInput);
  p.H << 1.0, 1.0, 1.0, 1.0;  // singular
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kBadInput);
  p.H << 1.0, 0.5, 0.0, 1.0;  // not symmetric
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kBadInput);
  EXPECT_EQ(SolveProblem(automatic, p).status, QpStatus::kBadInput);
  p.H.setZero();
  EXPECT_FALSE(solver.SetHessian(p.H));
  EXPECT_EQ(solver.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub).status, QpStatus::kBadInput);
  p.H.setIdentity();
  EXPECT_TRUE(solver.SetHessian(p.H));
  EXPECT_EQ(solver.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub).status, QpStatus::kSolved);
}

TEST(DenseQpSolver, InfiniteBoundsAndFreeRowsAreIgnored) {
  QpProblem p = Projection(3.0, -1.0);
  Eigen::MatrixXd A(3, 2);
  A << 1.0, 0.0, 0.0, 1.0, 0.0, 0.0;  // the last row is zero
  SetRows(p, A, Eigen::Vector3d(-kInf, -kInf, -1.0), Eigen::Vector3d(kInf, kInf, 2.0));
  p.lb = Eigen::Vector2d(-kInf, -kInf);
  p.ub = Eigen::Vector2d(kInf, kInf);
  DenseQpSolver solver(2, 3);
  const QpResult& res = SolveProblem(solver, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_NEAR(res.z[0], 3.0, 1e-14);
  EXPECT_NEAR(res.z[1], -1.0, 1e-14);
  // A zero row with 0 outside [l, u] cannot be satisfied.
  p.l[2] = 0.5;
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kInfeasible);
}

TEST(DenseQpSolver, InconsistentBoundsAreInfeasible) {
  QpProblem p = Projection(0.0, 0.0);
  SetRows(p, Eigen::RowVector2d(1.0, 0.0), Eigen::VectorXd::Constant(1, 1.0),
          Eigen::VectorXd::Constant(1, 0.0));  // l > u
  DenseQpSolver solver(2, 1);
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kInfeasible);
  p.l[0] = p.u[0] = kInf;  // equality "at infinity"
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kInfeasible);
  p.l[0] = -kInf;
  p.u[0] = kInf;
  p.lb = Eigen::Vector2d(0.0, 2.0);
  p.ub = Eigen::Vector2d(1.0, 1.0);  // lb > ub
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kInfeasible);
}

TEST(DenseQpSolver, ContradictoryRowsAreInfeasible) {
  QpProblem p = Projection(0.0, 0.0);
  Eigen::MatrixXd A(3, 2);
  A << 1.0, 0.0, 0.0, 1.0, 1.0, 1.0;
  // z0 >= 1, z1 >= 1, z0 + z1 <= 1.5.
  SetRows(p, A, Eigen::Vector3d(1.0, 1.0, -kInf), Eigen::Vector3d(kInf, kInf, 1.5));
  DenseQpSolver solver(2, 3);
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kInfeasible);
  p.u[2] = 2.0;  // touching: the single feasible point (1, 1)
  const QpResult& res = SolveProblem(solver, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_NEAR(res.z[0], 1.0, 1e-12);
  EXPECT_NEAR(res.z[1], 1.0, 1e-12);
  // Same contradiction, expressed with bounds and a row.
  p.A = Eigen::RowVector2d(1.0, 1.0);
  p.l = Eigen::VectorXd::Constant(1, -kInf);
  p.u = Eigen::VectorXd::Constant(1, 1.5);
  p.lb = Eigen::Vector2d(1.0, 1.0);
  p.ub = Eigen::Vector2d(kInf, kInf);
  DenseQpSolver solver1(2, 1);
  EXPECT_EQ(SolveProblem(solver1, p).status, QpStatus::kInfeasible);
}

TEST(DenseQpSolver, EqualityConstraintsFromRowsAndBounds) {
  // min 1/2|z|^2 - z'(1,2,3) s.t. z0 + z1 + z2 = 1, z2 = 0 (lb == ub).
  QpProblem p;
  p.H = Eigen::MatrixXd::Identity(3, 3);
  p.h = -Eigen::Vector3d(1.0, 2.0, 3.0);
  SetRows(p, Eigen::RowVector3d(1.0, 1.0, 1.0), Eigen::VectorXd::Constant(1, 1.0),
          Eigen::VectorXd::Constant(1, 1.0));
  p.lb = Eigen::Vector3d(-kInf, -kInf, 0.0);
  p.ub = Eigen::Vector3d(kInf, kInf, 0.0);
  DenseQpSolver solver(3, 1);
  const QpResult& res = SolveProblem(solver, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  // On z2 = 0: minimise over z0 + z1 = 1 -> (0, 1, 0).
  EXPECT_NEAR(res.z[0], 0.0, 1e-14);
  EXPECT_NEAR(res.z[1], 1.0, 1e-14);
  EXPECT_NEAR(res.z[2], 0.0, 1e-14);
  const testing::KktResiduals kkt = testing::ComputeKkt(p, res.z, res.lambda, res.mu);
  EXPECT_LE(kkt.Max(), 1e-14);
  // Stationarity: z - (1,2,3) + lambda (1,1,1) + mu e2 = 0 -> lambda = 1, mu_2 = 2.
  EXPECT_NEAR(res.lambda[0], 1.0, 1e-14);
  EXPECT_NEAR(res.mu[2], 2.0, 1e-14);
}

TEST(DenseQpSolver, DependentEqualities) {
  QpProblem p;
  p.H = Eigen::MatrixXd::Identity(3, 3);
  p.h = -Eigen::Vector3d(1.0, 2.0, 3.0);
  Eigen::MatrixXd A(3, 3);
  A << 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0;  // row 2 = row 0 + row 1
  SetRows(p, A, Eigen::Vector3d(1.0, 2.0, 3.0), Eigen::Vector3d(1.0, 2.0, 3.0));
  DenseQpSolver solver(3, 3);
  const QpResult& res = SolveProblem(solver, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_LE(testing::ComputeKkt(p, res.z, res.lambda, res.mu).Max(), 1e-13);
  p.l[2] = p.u[2] = 3.5;  // now contradicts rows 0 and 1
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kInfeasible);
  // An equality row duplicated.
  A.row(2) = A.row(0);
  SetRows(p, A, Eigen::Vector3d(1.0, 2.0, 1.0), Eigen::Vector3d(1.0, 2.0, 1.0));
  const QpResult& dup = SolveProblem(solver, p);
  ASSERT_EQ(dup.status, QpStatus::kSolved);
  EXPECT_LE(testing::ComputeKkt(p, dup.z, dup.lambda, dup.mu).Max(), 1e-13);
}

TEST(DenseQpSolver, LinearlyDependentActiveConstraints) {
  // Project (2, 2) onto z0 <= 1, z1 <= 1, z0 + z1 <= 2, 2 z0 + z1 <= 3: all four pass through
  // the optimum (1, 1); only two normals are independent.
  QpProblem p = Projection(2.0, 2.0);
  Eigen::MatrixXd A(4, 2);
  A << 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0;
  SetRows(p, A, Eigen::Vector4d::Constant(-kInf), Eigen::Vector4d(1.0, 1.0, 2.0, 3.0));
  DenseQpSolver solver(2, 4);
  const QpResult& res = SolveProblem(solver, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_NEAR(res.z[0], 1.0, 1e-13);
  EXPECT_NEAR(res.z[1], 1.0, 1e-13);
  EXPECT_LE(res.active_set.size(), 2u);
  EXPECT_LE(testing::ComputeKkt(p, res.z, res.lambda, res.mu).Max(), 1e-13);
  // Every order of warm start gives the same point.
  std::vector<ActiveConstraint> warm = {{3, true}, {2, true}, {1, true}, {0, true}};
  const QpResult& warm_res = SolveProblem(solver, p, warm);
  ASSERT_EQ(warm_res.status, QpStatus::kSolved);
  EXPECT_NEAR(warm_res.z[0], 1.0, 1e-13);
  EXPECT_NEAR(warm_res.z[1], 1.0, 1e-13);
}

TEST(DenseQpSolver, DuplicatedRows) {
  QpProblem p = Projection(2.0, 0.0);
  Eigen::MatrixXd A(3, 2);
  A << 1.0, 0.0, 1.0, 0.0, -3.0, 0.0;  // z0 <= 1 three times, the last one scaled
  SetRows(p, A, Eigen::Vector3d(-kInf, -kInf, -3.0), Eigen::Vector3d(1.0, 1.0, kInf));
  DenseQpSolver solver(2, 3);
  const QpResult& res = SolveProblem(solver, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_NEAR(res.z[0], 1.0, 1e-14);
  EXPECT_NEAR(res.z[1], 0.0, 1e-14);
  EXPECT_EQ(res.active_set.size(), 1u);
  EXPECT_LE(testing::ComputeKkt(p, res.z, res.lambda, res.mu).Max(), 1e-14);
}

TEST(DenseQpSolver, WeaklyActiveConstraint) {
  // The unconstrained optimum (1, 0) lies on z0 <= 1: active with a zero multiplier.
  QpProblem p = Projection(1.0, 0.0);
  SetRows(p, Eigen::RowVector2d(1.0, 0.0), Eigen::VectorXd::Constant(1, -kInf),
          Eigen::VectorXd::Constant(1, 1.0));
  p.lb = Eigen::Vector2d(-kInf, 0.0);  // and z1 >= 0, also weakly active
  p.ub = Eigen::Vector2d(kInf, kInf);
  DenseQpSolver solver(2, 1);
  const QpResult& res = SolveProblem(solver, p);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_NEAR(res.z[0], 1.0, 1e-15);
  EXPECT_NEAR(res.z[1], 0.0, 1e-15);
  EXPECT_NEAR(res.lambda[0], 0.0, 1e-15);
  // Warm-starting with both weakly active constraints gives the same answer.
  std::vector<ActiveConstraint> warm = {{0, true}, {2, false}};
  const QpResult& warm_res = SolveProblem(solver, p, warm);
  ASSERT_EQ(warm_res.status, QpStatus::kSolved);
  EXPECT_NEAR(warm_res.z[0], 1.0, 1e-15);
  EXPECT_NEAR(warm_res.z[1], 0.0, 1e-15);
}

TEST(DenseQpSolver, IterationLimit) {
  std::mt19937 rng(11);
  const QpProblem p = testing::RandomMpcQp(4, 2, 10, rng);
  DenseQpSolver solver(p.n(), p.m());
  const QpResult& full = SolveProblem(solver, p);
  ASSERT_EQ(full.status, QpStatus::kSolved);
  ASSERT_GT(full.iterations, 3);
  QpSettings settings;
  settings.max_iterations = 3;
  DenseQpSolver limited(p.n(), p.m(), settings);
  const QpResult& res = SolveProblem(limited, p);
  EXPECT_EQ(res.status, QpStatus::kIterationLimit);
  EXPECT_EQ(res.iterations, 3);
  EXPECT_TRUE(res.z.allFinite());
}

TEST(DenseQpSolver, TimeLimit) {
  std::mt19937 rng(12);
  const QpProblem p = testing::RandomMpcQp(4, 2, 10, rng);
  QpSettings settings;
  settings.time_limit_s = 1e-12;
  settings.time_check_interval = 1;
  DenseQpSolver solver(p.n(), p.m(), settings);
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kTimeLimit);
  settings.time_limit_s = 10.0;
  solver.set_settings(settings);
  EXPECT_EQ(SolveProblem(solver, p).status, QpStatus::kSolved);
}

TEST(DenseQpSolver, PrecomputedHessianMatchesFullSolve) {
  std::mt19937 rng(13);
  const QpProblem p = testing::RandomMpcQp(3, 2, 12, rng);
  DenseQpSolver a(p.n(), p.m());
  DenseQpSolver b(p.n(), p.m());
  ASSERT_TRUE(b.SetHessian(p.H));
  for (int step = 0; step < 5; ++step) {
    const Eigen::VectorXd h = p.h + 0.3 * step * testing::RandomMatrix(p.n(), 1, rng);
    const QpResult& ra = a.Solve(p.H, h, p.A, p.l, p.u, p.lb, p.ub);
    const QpResult& rb = b.Solve(h, p.A, p.l, p.u, p.lb, p.ub);
    ASSERT_EQ(ra.status, QpStatus::kSolved);
    ASSERT_EQ(rb.status, QpStatus::kSolved);
    EXPECT_LE((ra.z - rb.z).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(DenseQpSolver, WarmStartMatchesColdWithNoMoreIterations) {
  std::mt19937 rng(14);
  int cold_total = 0;
  int warm_total = 0;
  for (int sequence = 0; sequence < 20; ++sequence) {
    const QpProblem base = testing::RandomMpcQp(4, 2, 12, rng, sequence % 2 == 0);
    DenseQpSolver cold(base.n(), base.m());
    DenseQpSolver warm(base.n(), base.m());
    ASSERT_TRUE(warm.SetHessian(base.H));
    std::vector<ActiveConstraint> previous;
    for (int step = 0; step < 15; ++step) {
      QpProblem p = base;
      p.h += 0.05 * step * testing::RandomMatrix(p.n(), 1, rng);
      if (p.m() > 0) {
        p.l.array() += 0.01 * step;
        p.u.array() += 0.01 * step;
      }
      const QpResult& rc = SolveProblem(cold, p);
      const QpResult& rw = warm.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub, previous);
      ASSERT_EQ(rc.status, QpStatus::kSolved);
      ASSERT_EQ(rw.status, QpStatus::kSolved);
      EXPECT_LE((rc.z - rw.z).cwiseAbs().maxCoeff() / (1.0 + rc.z.cwiseAbs().maxCoeff()), 1e-9)
          << "sequence " << sequence << " step " << step;
      EXPECT_NEAR(rc.objective, rw.objective, 1e-9 * (1.0 + std::abs(rc.objective)));
      EXPECT_LE(rw.iterations, rc.iterations) << "sequence " << sequence << " step " << step;
      cold_total += rc.iterations;
      warm_total += rw.iterations;
      previous = rw.active_set;
    }
  }
  EXPECT_LT(warm_total, cold_total / 2);
}

TEST(DenseQpSolver, WarmStartAfterRowsOrBoundsChangeMatchesCold) {
  // The warm solver keeps its factorisation between solves when the active rows are unchanged;
  // changing A, the sides, or making rows free or equal must not leak a stale factor.
  std::mt19937 rng(16);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const QpProblem base = testing::RandomMpcQp(3, 2, 10, rng);
  DenseQpSolver cold(base.n(), base.m());
  DenseQpSolver warm(base.n(), base.m());
  ASSERT_TRUE(warm.SetHessian(base.H));
  std::vector<ActiveConstraint> previous;
  for (int step = 0; step < 60; ++step) {
    QpProblem p = base;
    p.h += 0.2 * testing::RandomMatrix(p.n(), 1, rng);
    const double change = uni(rng);
    if (change < 0.3) {
      p.A += 0.01 * testing::RandomMatrix(p.m(), p.n(), rng);  // every row changes
    } else if (change < 0.5 && !previous.empty()) {
      const int k = previous[0].index;  // a previously active constraint becomes free
      if (k < p.m()) {
        p.l[k] = -kInf;
        p.u[k] = kInf;
      } else {
        p.lb[k - p.m()] = -kInf;
        p.ub[k - p.m()] = kInf;
      }
    } else if (change < 0.6) {
      p.lb[1] = p.ub[1] = 0.0;  // an equality appears
    }
    const QpResult& rc = SolveProblem(cold, p);
    const QpResult& rw = warm.Solve(p.h, p.A, p.l, p.u, p.lb, p.ub, previous);
    ASSERT_EQ(rc.status, rw.status) << "step " << step;
    if (rc.status != QpStatus::kSolved) continue;
    EXPECT_LE((rc.z - rw.z).cwiseAbs().maxCoeff() / (1.0 + rc.z.cwiseAbs().maxCoeff()), 1e-9)
        << "step " << step;
    EXPECT_LE(testing::ComputeKkt(p, rw.z, rw.lambda, rw.mu).Max(), 1e-9) << "step " << step;
    previous = rw.active_set;
  }
}

TEST(DenseQpSolver, WarmStartToleratesWrongEntries) {
  std::mt19937 rng(15);
  const QpProblem p = testing::RandomMpcQp(3, 2, 10, rng);
  DenseQpSolver solver(p.n(), p.m());
  const QpResult& cold = SolveProblem(solver, p);
  ASSERT_EQ(cold.status, QpStatus::kSolved);
  const Eigen::VectorXd z = cold.z;
  std::vector<ActiveConstraint> junk = {{-1, false}, {p.m() + p.n(), true}, {p.m() + 1000, false}};
  for (int k = 0; k < p.m() + p.n(); ++k) {
    junk.push_back({k, k % 3 == 0});  // many wrong sides, far more than n entries
    junk.push_back({k, k % 3 == 0});  // duplicates
  }
  const QpResult& res = SolveProblem(solver, p, junk);
  ASSERT_EQ(res.status, QpStatus::kSolved);
  EXPECT_LE((res.z - z).cwiseAbs().maxCoeff(), 1e-9 * (1.0 + z.cwiseAbs().maxCoeff()));
  // A warm start on an infeasible problem still reports infeasibility.
  QpProblem bad = p;
  bad.lb[0] = 1.0;
  bad.ub[0] = kInf;
  bad.A.row(0).setZero();
  bad.A(0, 0) = 1.0;
  bad.l[0] = -kInf;
  bad.u[0] = 0.5;
  EXPECT_EQ(SolveProblem(solver, bad, junk).status, QpStatus::kInfeasible);
}

}  // namespace
}  // namespace epc
