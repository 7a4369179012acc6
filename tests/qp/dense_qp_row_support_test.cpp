// Rows of A with trailing zeros (a condensed MPC's state rows depend only on the inputs up to
// their time step): DenseQpSolver multiplies each row over its support only. The same problem
// with the variables in reverse order has leading zeros instead, so every row is multiplied in
// full; both must give the same answer, and it must satisfy the KKT conditions.
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "epc/qp/dense_qp_solver.hpp"
#include "qp/qp_test_problems.hpp"

namespace epc {
namespace {

using testing::kInf;
using testing::QpProblem;

// Rows with random supports (from empty to full), built around a point z_f so that the problem
// is feasible; one-sided, two-sided and equality rows, simple bounds on part of z.
QpProblem RandomProblemWithRowSupports(int n, int m, std::mt19937& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::uniform_int_distribution<int> length(0, n);
  QpProblem p;
  p.H = testing::RandomSpd(n, 0.1, 10.0, rng);
  p.h = 3.0 * testing::RandomMatrix(n, 1, rng);
  p.A = testing::RandomMatrix(m, n, rng);
  for (int k = 0; k < m; ++k) {
    const int len = length(rng);
    p.A.row(k).tail(n - len).setZero();
  }
  const Eigen::VectorXd zf = testing::RandomMatrix(n, 1, rng);
  const Eigen::VectorXd Azf = p.A * zf;
  p.l.resize(m);
  p.u.resize(m);
  for (int k = 0; k < m; ++k) {
    const double draw = uni(rng);
    p.l[k] = Azf[k] - 0.5 * uni(rng);
    p.u[k] = Azf[k] + 0.5 * uni(rng);
    if (draw < 0.1) {
      p.l[k] = p.u[k] = Azf[k];
    } else if (draw < 0.4) {
      p.l[k] = -kInf;
    } else if (draw < 0.7) {
      p.u[k] = kInf;
    }
  }
  p.lb = Eigen::VectorXd::Constant(n, -kInf);
  p.ub = Eigen::VectorXd::Constant(n, kInf);
  for (int j = 0; j < n; ++j) {
    if (uni(rng) < 0.5) p.lb[j] = zf[j] - uni(rng);
    if (uni(rng) < 0.5) p.ub[j] = zf[j] + uni(rng);
  }
  return p;
}

// The problem in the variables y = reverse(z).
QpProblem Reversed(const QpProblem& p) {
  QpProblem r = p;
  r.H = p.H.reverse();
  r.h = p.h.reverse();
  r.A = p.A.rowwise().reverse();
  r.lb = p.lb.reverse();
  r.ub = p.ub.reverse();
  return r;
}

TEST(DenseQpRowSupport, RowsWithTrailingZerosMatchTheFullProductsAndKkt) {
  std::mt19937 rng(20260731);
  std::uniform_int_distribution<int> size_n(2, 24);
  std::uniform_int_distribution<int> size_m(1, 30);
  std::normal_distribution<double> gauss(0.0, 1.0);
  int solved = 0;
  int with_row_active = 0;
  for (int sequence = 0; sequence < 150; ++sequence) {
    const int n = size_n(rng);
    const int m = size_m(rng);
    const QpProblem base = RandomProblemWithRowSupports(n, m, rng);
    const QpProblem base_reversed = Reversed(base);
    DenseQpSolver trailing(n, m);
    DenseQpSolver full(n, m);
    ASSERT_TRUE(trailing.SetHessian(base.H));
    ASSERT_TRUE(trailing.SetConstraints(base.A));
    ASSERT_TRUE(full.SetHessian(base_reversed.H));
    ASSERT_TRUE(full.SetConstraints(base_reversed.A));
    std::vector<ActiveConstraint> previous;
    std::vector<ActiveConstraint> previous_reversed;
    // A closed loop's shape: h drifts, each solve warm-started from the previous active set.
    for (int step = 0; step < 20; ++step) {
      QpProblem p = base;
      p.h += 2.0 * gauss(rng) * testing::RandomMatrix(n, 1, rng);
      const QpProblem r = Reversed(p);
      const QpResult& a = trailing.Solve(p.h, p.l, p.u, p.lb, p.ub, previous);
      ASSERT_EQ(a.status, QpStatus::kSolved) << "n " << n << " m " << m << " step " << step;
      const Eigen::VectorXd z = a.z;
      const Eigen::VectorXd lambda = a.lambda;
      const Eigen::VectorXd mu = a.mu;
      previous = a.active_set;
      const QpResult& b = full.Solve(r.h, r.l, r.u, r.lb, r.ub, previous_reversed);
      ASSERT_EQ(b.status, QpStatus::kSolved) << "n " << n << " m " << m << " step " << step;
      previous_reversed = b.active_set;
      const double scale = 1.0 + z.cwiseAbs().maxCoeff();
      EXPECT_LE((b.z.reverse() - z).cwiseAbs().maxCoeff(), 1e-8 * scale)
          << "n " << n << " m " << m << " step " << step;
      EXPECT_LE(testing::ComputeKkt(p, z, lambda, mu).Max(), 1e-8)
          << "n " << n << " m " << m << " step " << step;
      ++solved;
      for (const ActiveConstraint& c : previous) with_row_active += c.index < m;
    }
  }
  EXPECT_EQ(solved, 3000);
  EXPECT_GT(with_row_active, 1000);  // the rows, not only the bounds, decide the answers
}

}  // namespace
}  // namespace epc
