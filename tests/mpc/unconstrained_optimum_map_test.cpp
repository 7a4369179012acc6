// UnconstrainedOptimumMap against an independent dense computation of the unconstrained optimum
// of (4.3) and the predicted states under it, on random problems and random set-point data; and
// the differences the KKT test reads against those of the condensed offsets.
#include "epc/mpc/unconstrained_optimum_map.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>

#include "epc/mpc/standard_problems.hpp"

namespace epc {
namespace {

Eigen::MatrixXd Random(int r, int c, std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<double> d(0.0, scale);
  Eigen::MatrixXd M(r, c);
  for (Eigen::Index i = 0; i < M.size(); ++i) M.data()[i] = d(rng);
  return M;
}

// min sum_k |x_k - r|_Q_k^2 + |u_k - ubar|_R_k^2 over the stacked inputs, written densely from
// the definitions (deviation coordinates), and the predicted states under the minimiser.
struct Dense {
  Eigen::VectorXd u0;  // mN
  Eigen::MatrixXd x;   // n x N, x_1..x_N
};

Dense Solve(const MpcProblem& p, const AffineModel& model, const Eigen::VectorXd& x_bar0,
            const Eigen::VectorXd& r_bar, const Eigen::VectorXd& u_bar) {
  const int n = p.state_size, m = p.input_size, N = p.horizon;
  // x_k = F_k x0 + sum_j G_kj u_j + d_k.
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(n * N, m * N);
  Eigen::VectorXd free(n * N);
  Eigen::VectorXd x = x_bar0;
  for (int k = 0; k < N; ++k) {
    x = model.A * x + model.c;
    free.segment(k * n, n) = x;
    for (int j = 0; j <= k; ++j) {
      Eigen::MatrixXd P = model.B;
      for (int i = j; i < k; ++i) P = model.A * P;
      G.block(k * n, j * m, n, m) = P;
    }
  }
  Eigen::MatrixXd Qc = Eigen::MatrixXd::Zero(n * N, n * N),
                  Rc = Eigen::MatrixXd::Zero(m * N, m * N);
  Eigen::VectorXd rs(n * N), us(m * N);
  for (int k = 0; k < N; ++k) {
    Qc.block(k * n, k * n, n, n) = p.Q[k];
    Rc.block(k * m, k * m, m, m) = p.R[k];
    rs.segment(k * n, n) = r_bar;
    us.segment(k * m, m) = u_bar;
  }
  const Eigen::MatrixXd H = G.transpose() * Qc * G + Rc;
  const Eigen::VectorXd g = G.transpose() * Qc * (free - rs) - Rc * us;
  Dense d;
  d.u0 = -H.ldlt().solve(g);
  const Eigen::VectorXd xs = G * d.u0 + free;
  d.x = Eigen::Map<const Eigen::MatrixXd>(xs.data(), n, N);
  return d;
}

MpcProblem RandomProblem(std::mt19937_64& rng, int n, int m, int N) {
  MpcProblem p;
  p.state_size = n;
  p.input_size = m;
  p.horizon = N;
  p.dt = 0.01;
  for (int k = 0; k < N; ++k) {
    const Eigen::MatrixXd L = Random(n, n, rng);
    p.Q.push_back(L * L.transpose() / n + 0.1 * Eigen::MatrixXd::Identity(n, n));
    const Eigen::MatrixXd M = Random(m, m, rng);
    p.R.push_back(M * M.transpose() / m + 0.5 * Eigen::MatrixXd::Identity(m, m));
  }
  p.bounded_states = {0, n - 1};
  p.state_lower = -1.0 - Random(2, N, rng).cwiseAbs().array();
  p.state_upper = 1.0 + Random(2, N, rng).cwiseAbs().array();
  p.state_upper(1, 0) = std::numeric_limits<double>::infinity();
  p.input_lower = -0.5 - Random(m, N, rng).cwiseAbs().array();
  p.input_upper = 0.5 + Random(m, N, rng).cwiseAbs().array();
  return p;
}

TEST(UnconstrainedOptimumMap, EqualsTheDenseOptimumAndItsPredictedStates) {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 2 + trial % 4, m = 1 + trial % 3, N = 3 + trial % 5;
    const MpcProblem p = RandomProblem(rng, n, m, N);
    AffineModel model;
    model.A = Eigen::MatrixXd::Identity(n, n) + Random(n, n, rng, 0.1);
    model.B = Random(n, m, rng, 0.3);
    model.c = Eigen::VectorXd::Zero(n);
    MpcStepData data;
    data.model = &model;
    data.x_nominal = Random(n, 1, rng, 0.5);
    data.u_nominal = Random(m, 1, rng, 0.2);
    data.x0 = data.x_nominal;
    data.reference = data.x_nominal.replicate(1, N);
    CondensedQpBuilder builder(p);
    CondensedQp qp;
    builder.Build(data, &qp);
    const Eigen::LLT<Eigen::MatrixXd> llt(qp.H);
    UnconstrainedOptimumMap map(p);
    map.Build(&builder, qp, llt, data);
    ASSERT_TRUE(map.built());
    for (int draw = 0; draw < 10; ++draw) {
      model.c = Random(n, 1, rng, 0.05);
      data.x0 = data.x_nominal + Random(n, 1, rng, 0.5);
      const Eigen::VectorXd r = data.x_nominal + Random(n, 1, rng, 0.5);
      data.reference = r.replicate(1, N);
      data.u_compensation = Random(m, 1, rng, 0.1);
      Eigen::VectorXd u_bar = data.u_compensation;
      if (draw % 2 == 1) {
        const Eigen::VectorXd ur = data.u_nominal + Random(m, 1, rng, 0.1);
        data.input_reference = ur.replicate(1, N);
        u_bar += ur - data.u_nominal;
      } else {
        data.input_reference.resize(0, 0);
      }
      ASSERT_TRUE(map.Applies(data));
      const Eigen::VectorXd y = map.Evaluate(data);
      const Dense d = Solve(p, model, data.x0 - data.x_nominal, r - data.x_nominal, u_bar);
      const int nb = p.num_bounded_states();
      const double scale = 1.0 + d.u0.cwiseAbs().maxCoeff() + d.x.cwiseAbs().maxCoeff();
      for (int k = 0; k < N; ++k) {
        for (int s = 0; s < nb; ++s) {
          EXPECT_NEAR(y(k * nb + s), d.x(p.bounded_states[s], k), 1e-9 * scale)
              << "trial " << trial << " state row " << k * nb + s;
        }
      }
      EXPECT_LT((y.tail(m * N) - d.u0).cwiseAbs().maxCoeff(), 1e-9 * scale) << "trial " << trial;

      // The slacks the KKT test reads equal those of the condensed offsets: y - lower there is
      // (S B u0) - state_lower (both shifted by S c), and likewise for the upper bounds.
      builder.UpdateOffsets(data, &qp);
      Eigen::VectorXd lower, upper;
      UnconstrainedOptimumMap::Bounds(p, data.x_nominal, data.u_nominal, &lower, &upper);
      const Eigen::VectorXd sbu = qp.SB * d.u0;
      for (int i = 0; i < nb * N; ++i) {
        if (std::isfinite(qp.state_lower(i))) {
          EXPECT_NEAR(y(i) - lower(i), sbu(i) - qp.state_lower(i), 1e-9 * scale);
        }
        if (std::isfinite(qp.state_upper(i))) {
          EXPECT_NEAR(upper(i) - y(i), qp.state_upper(i) - sbu(i), 1e-9 * scale);
        }
      }
      EXPECT_LT((lower.tail(m * N) - qp.input_lower).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_LT((upper.tail(m * N) - qp.input_upper).cwiseAbs().maxCoeff(), 1e-12);
    }
  }
}

TEST(UnconstrainedOptimumMap, AppliesOnlyToSetPointWindows) {
  const StandardMpc s = MakeStandardMpc("attitude", 10, true);
  MpcStepData data;
  data.model = &s.model;
  data.x_nominal = s.x_nominal;
  data.u_nominal = s.u_nominal;
  data.x0 = s.initial_state;
  data.reference = s.target_state.replicate(1, 10);
  CondensedQpBuilder builder(s.problem);
  CondensedQp qp;
  builder.Build(data, &qp);
  UnconstrainedOptimumMap map(s.problem);
  EXPECT_FALSE(map.Applies(data)) << "not built yet";
  map.Build(&builder, qp, Eigen::LLT<Eigen::MatrixXd>(qp.H), data);
  EXPECT_TRUE(map.Applies(data));
  data.reference(0, 9) += 1e-12;
  EXPECT_FALSE(map.Applies(data)) << "the window changes in its last column";
  data.reference = s.target_state.replicate(1, 10);
  data.input_reference = Eigen::MatrixXd::Zero(3, 10);
  EXPECT_TRUE(map.Applies(data));
  data.input_reference(1, 3) = 0.01;
  EXPECT_FALSE(map.Applies(data)) << "the input reference changes";
  map.Invalidate();
  data.input_reference.resize(0, 0);
  EXPECT_FALSE(map.Applies(data));
}

TEST(UnconstrainedOptimumMap, ASetPointHasEveryColumnEqualToTheFirst) {
  const StandardMpc s = MakeStandardMpc("attitude", 10, true);
  MpcStepData data;
  data.reference = s.target_state.replicate(1, 10);
  EXPECT_TRUE(UnconstrainedOptimumMap::IsSetPoint(data));
  // Each entry after the first column in turn, by the smallest change it can take, and by values
  // whose difference overflows or is not a number.
  const double inf = std::numeric_limits<double>::infinity();
  for (Eigen::Index j = data.reference.rows(); j < data.reference.size(); ++j) {
    double& entry = data.reference.data()[j];
    const double kept = entry;
    for (const double changed : {std::nextafter(kept, inf), std::nextafter(kept, -inf), inf,
                                 std::numeric_limits<double>::quiet_NaN()}) {
      entry = changed;
      EXPECT_FALSE(UnconstrainedOptimumMap::IsSetPoint(data)) << "entry " << j << " = " << changed;
    }
    entry = kept;
  }
  EXPECT_TRUE(UnconstrainedOptimumMap::IsSetPoint(data));
  data.reference(0, 3) += 1.0;
  data.reference(1, 3) -= 1.0;
  EXPECT_FALSE(UnconstrainedOptimumMap::IsSetPoint(data)) << "changes of opposite sign";
  data.reference.setConstant(1e308);
  data.reference(2, 4) = -1e308;
  EXPECT_FALSE(UnconstrainedOptimumMap::IsSetPoint(data)) << "a difference beyond the doubles";
  data.reference.setConstant(-0.0);
  data.reference(1, 7) = 0.0;
  EXPECT_TRUE(UnconstrainedOptimumMap::IsSetPoint(data)) << "-0 equals 0";
  data.reference.resize(6, 1);
  EXPECT_TRUE(UnconstrainedOptimumMap::IsSetPoint(data)) << "a one-column window";
}

TEST(UnconstrainedOptimumMap, AStepwiseBuildEqualsTheWholeBuild) {
  const StandardMpc s = MakeStandardMpc("crazyflie-hover", 8, true);
  MpcStepData data;
  data.model = &s.model;
  data.x_nominal = s.x_nominal;
  data.u_nominal = s.u_nominal;
  data.x0 = s.initial_state;
  data.reference = s.target_state.replicate(1, 8);
  CondensedQpBuilder builder(s.problem);
  CondensedQp qp;
  builder.Build(data, &qp);
  const Eigen::LLT<Eigen::MatrixXd> llt(qp.H);
  UnconstrainedOptimumMap whole(s.problem), stepwise(s.problem);
  whole.Build(&builder, qp, llt, data);
  stepwise.Start(data);
  int calls = 1;
  while (!stepwise.Continue(&builder, qp, llt, 3)) {
    ++calls;
    EXPECT_FALSE(stepwise.built());
  }
  EXPECT_EQ(calls, (3 * 12 + 4 + 2) / 3) << "3 columns per call, 40 columns";
  EXPECT_TRUE(stepwise.state_map() == whole.state_map());
  EXPECT_TRUE(stepwise.parameter_map() == whole.parameter_map());
}

}  // namespace
}  // namespace epc
