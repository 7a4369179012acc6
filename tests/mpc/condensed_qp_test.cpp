// The structured condensed-QP builder against a naive dense construction, and the condensed
// problem against the uncondensed one (states as decision variables).
#include "epc/mpc/condensed_qp.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <limits>
#include <random>

#include "testing/matchers.hpp"

namespace epc {
namespace {

Eigen::MatrixXd RandomMatrix(int r, int c, std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<double> d(0.0, scale);
  Eigen::MatrixXd M(r, c);
  for (Eigen::Index i = 0; i < M.size(); ++i) M.data()[i] = d(rng);
  return M;
}

Eigen::MatrixXd RandomSpd(int n, std::mt19937_64& rng, double shift) {
  const Eigen::MatrixXd L = RandomMatrix(n, n, rng);
  return L * L.transpose() / n + shift * Eigen::MatrixXd::Identity(n, n);
}

// A random problem with per-step weights and bounds, a random (A, B, c~), nominal point,
// reference and compensation input.
struct Instance {
  MpcProblem problem;
  AffineModel model;
  MpcStepData data;
};

Instance MakeInstance(std::mt19937_64& rng, int n, int m, int N) {
  Instance inst;
  MpcProblem& p = inst.problem;
  p.state_size = n;
  p.input_size = m;
  p.horizon = N;
  p.dt = 0.01;
  for (int k = 0; k < N; ++k) {
    p.Q.push_back(RandomSpd(n, rng, 0.1));
    p.R.push_back(RandomSpd(m, rng, 0.5));
  }
  p.bounded_states = {0, n - 1};
  p.state_lower = -1.0 - RandomMatrix(2, N, rng).cwiseAbs().array();
  p.state_upper = 1.0 + RandomMatrix(2, N, rng).cwiseAbs().array();
  p.state_upper(0, 0) = std::numeric_limits<double>::infinity();
  p.input_lower = -0.5 - RandomMatrix(m, N, rng).cwiseAbs().array();
  p.input_upper = 0.5 + RandomMatrix(m, N, rng).cwiseAbs().array();
  inst.model.A = Eigen::MatrixXd::Identity(n, n) + RandomMatrix(n, n, rng, 0.1);
  inst.model.B = RandomMatrix(n, m, rng, 0.3);
  inst.model.c = RandomMatrix(n, 1, rng, 0.05);
  inst.data.model = &inst.model;
  inst.data.x0 = RandomMatrix(n, 1, rng, 0.5);
  inst.data.x_nominal = RandomMatrix(n, 1, rng, 0.5);
  inst.data.u_nominal = RandomMatrix(m, 1, rng, 0.2);
  inst.data.reference = RandomMatrix(n, N, rng, 0.5);
  inst.data.u_compensation = RandomMatrix(m, 1, rng, 0.1);
  return inst;
}

// Dense, obviously-correct construction of (4.3), written from the definitions.
struct NaiveQp {
  Eigen::MatrixXd Bcal, H, Gamma;
  Eigen::VectorXd c, h, gamma;
};

NaiveQp BuildNaive(const Instance& inst) {
  const MpcProblem& p = inst.problem;
  const int n = p.state_size, m = p.input_size, N = p.horizon, nb = p.num_bounded_states();
  const Eigen::MatrixXd& A = inst.model.A;
  NaiveQp q;
  q.Bcal = Eigen::MatrixXd::Zero(n * N, m * N);
  q.c.resize(n * N);
  Eigen::VectorXd x = inst.data.x0 - inst.data.x_nominal;
  for (int k = 0; k < N; ++k) {
    x = A * x + inst.model.c;
    q.c.segment(k * n, n) = x;
    for (int j = 0; j <= k; ++j) {
      Eigen::MatrixXd P = Eigen::MatrixXd::Identity(n, n);
      for (int i = 0; i < k - j; ++i) P = P * A;
      q.Bcal.block(k * n, j * m, n, m) = P * inst.model.B;
    }
  }
  Eigen::MatrixXd Qc = Eigen::MatrixXd::Zero(n * N, n * N);
  Eigen::MatrixXd Rc = Eigen::MatrixXd::Zero(m * N, m * N);
  Eigen::VectorXd r(n * N), up(m * N);
  for (int k = 0; k < N; ++k) {
    Qc.block(k * n, k * n, n, n) = p.Q[k];
    Rc.block(k * m, k * m, m, m) = p.R[k];
    r.segment(k * n, n) = inst.data.reference.col(k) - inst.data.x_nominal;
    up.segment(k * m, m) = inst.data.u_compensation;
    if (inst.data.input_reference.size() != 0) {
      up.segment(k * m, m) += inst.data.input_reference.col(k) - inst.data.u_nominal;
    }
  }
  q.H = q.Bcal.transpose() * Qc * q.Bcal + Rc;
  q.h = q.Bcal.transpose() * Qc * (q.c - r) - Rc * up;
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(nb * N, n * N);
  Eigen::VectorXd gx_hi(nb * N), gx_lo(nb * N), gu_hi(m * N), gu_lo(m * N);
  for (int k = 0; k < N; ++k) {
    for (int s = 0; s < nb; ++s) {
      const int i = p.bounded_states[s];
      S(k * nb + s, k * n + i) = 1.0;
      gx_hi(k * nb + s) = p.state_upper(s, k) - inst.data.x_nominal(i);
      gx_lo(k * nb + s) = p.state_lower(s, k) - inst.data.x_nominal(i);
    }
    gu_hi.segment(k * m, m) = p.input_upper.col(k) - inst.data.u_nominal;
    gu_lo.segment(k * m, m) = p.input_lower.col(k) - inst.data.u_nominal;
  }
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(m * N, m * N);
  q.Gamma.resize(2 * (nb * N + m * N), m * N);
  q.Gamma << S * q.Bcal, -S * q.Bcal, I, -I;
  q.gamma.resize(q.Gamma.rows());
  q.gamma << gx_hi - S * q.c, -gx_lo + S * q.c, gu_hi, -gu_lo;
  return q;
}

TEST(CondensedQpBuilder, MatchesNaiveDenseConstruction) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 2 + trial % 5, m = 1 + trial % 3, N = 1 + trial % 12;
    Instance inst = MakeInstance(rng, n, m, N);
    inst.data.model = &inst.model;
    CondensedQpBuilder builder(inst.problem);
    CondensedQp qp;
    builder.Build(inst.data, &qp);
    const NaiveQp ref = BuildNaive(inst);
    EXPECT_TRUE(testing::MatrixNear(qp.Bcal, ref.Bcal, 1e-12, 1e-10)) << "trial " << trial;
    EXPECT_TRUE(testing::MatrixNear(qp.c, ref.c, 1e-12, 1e-10)) << "trial " << trial;
    EXPECT_TRUE(testing::MatrixNear(qp.H, ref.H, 1e-10, 1e-10)) << "trial " << trial;
    EXPECT_TRUE(testing::MatrixNear(qp.h, ref.h, 1e-10, 1e-10)) << "trial " << trial;
    EXPECT_TRUE(testing::MatrixNear(qp.Gamma(), ref.Gamma, 1e-12, 1e-10)) << "trial " << trial;
    // Infinite bounds stay infinite; compare finite entries and infinities separately.
    const Eigen::VectorXd g = qp.gamma();
    ASSERT_EQ(g.size(), ref.gamma.size());
    for (Eigen::Index i = 0; i < g.size(); ++i) {
      if (std::isinf(ref.gamma(i))) {
        EXPECT_EQ(g(i), ref.gamma(i)) << "row " << i;
      } else {
        EXPECT_NEAR(g(i), ref.gamma(i), 1e-10 * (1 + std::abs(ref.gamma(i)))) << "row " << i;
      }
    }
    EXPECT_TRUE(testing::MatrixNear(qp.H, qp.H.transpose(), 0.0));
  }
}

TEST(CondensedQpBuilder, UpdateOffsetsEqualsFullBuild) {
  std::mt19937_64 rng(5);
  Instance inst = MakeInstance(rng, 6, 3, 15);
  inst.data.model = &inst.model;
  CondensedQpBuilder builder(inst.problem);
  CondensedQp qp;
  builder.Build(inst.data, &qp);
  // New offset, state, reference and compensation with the same A, B.
  inst.model.c = RandomMatrix(6, 1, rng, 0.1);
  inst.data.x0 = RandomMatrix(6, 1, rng);
  inst.data.reference = RandomMatrix(6, 15, rng);
  inst.data.u_compensation = RandomMatrix(3, 1, rng);
  builder.UpdateOffsets(inst.data, &qp);
  CondensedQp full;
  builder.Build(inst.data, &full);
  EXPECT_TRUE(testing::MatrixNear(qp.h, full.h, 0.0));
  EXPECT_TRUE(testing::MatrixNear(qp.c, full.c, 0.0));
  EXPECT_TRUE(testing::MatrixNear(qp.state_upper, full.state_upper, 0.0));
}

// Solves min 1/2 z'Pz + q'z s.t. E z = f by its KKT system (full-pivot LU).
Eigen::VectorXd SolveEqualityQp(const Eigen::MatrixXd& P, const Eigen::VectorXd& q,
                                const Eigen::MatrixXd& E, const Eigen::VectorXd& f) {
  const Eigen::Index nz = P.rows(), ne = E.rows();
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(nz + ne, nz + ne);
  K.topLeftCorner(nz, nz) = P;
  K.topRightCorner(nz, ne) = E.transpose();
  K.bottomLeftCorner(ne, nz) = E;
  Eigen::VectorXd rhs(nz + ne);
  rhs << -q, f;
  return K.fullPivLu().solve(rhs).head(nz);
}

// For any set of constraints held at equality, the condensed problem and the uncondensed one
// (states x_1..x_N as decision variables, dynamics as equality rows) have the same optimum, and
// their objectives differ by the constant dropped in condensing. An active-set QP solution is the
// optimum of exactly such an equality problem, so this covers the constrained optimum too.
TEST(CondensedQpBuilder, CondensedOptimumEqualsUncondensedOptimum) {
  std::mt19937_64 rng(9);
  int tested = 0;
  for (int trial = 0; trial < 50; ++trial) {
    const int n = 2 + trial % 4, m = 1 + trial % 2, N = 3 + trial % 8;
    Instance inst = MakeInstance(rng, n, m, N);
    inst.data.model = &inst.model;
    CondensedQpBuilder builder(inst.problem);
    CondensedQp qp;
    builder.Build(inst.data, &qp);
    const MpcProblem& p = inst.problem;
    const int nb = p.num_bounded_states();

    // A random active set: a few state rows at their upper bound, a few inputs at their lower.
    std::vector<int> state_rows, input_rows;
    std::uniform_int_distribution<int> pick_state(0, nb * N - 1), pick_input(0, m * N - 1);
    for (int i = 0; i < 2; ++i) state_rows.push_back(pick_state(rng));
    input_rows.push_back(pick_input(rng));
    std::sort(state_rows.begin(), state_rows.end());
    state_rows.erase(std::unique(state_rows.begin(), state_rows.end()), state_rows.end());
    // Replace infinite bounds by finite targets so the rows are meaningful.
    const auto finite = [](double v) { return std::isfinite(v) ? v : 2.0; };

    // Condensed: min 1/2 u'Hu + h'u s.t. SB_a u = upper_a, u_a = lower_a.
    const int na = static_cast<int>(state_rows.size() + input_rows.size());
    Eigen::MatrixXd Ec(na, m * N);
    Eigen::VectorXd fc(na);
    int row = 0;
    for (int s : state_rows) {
      Ec.row(row) = qp.SB.row(s);
      fc(row++) = finite(qp.state_upper(s));
    }
    for (int j : input_rows) {
      Ec.row(row) = Eigen::RowVectorXd::Unit(m * N, j);
      fc(row++) = qp.input_lower(j);
    }
    // Linearly dependent active rows (e.g. a state row of step 1 and an input row on the same
    // single input) define no unique multipliers; such draws are not an active set of a QP.
    if (Ec.fullPivLu().rank() < na) continue;
    ++tested;
    const Eigen::VectorXd u_cond = SolveEqualityQp(qp.H, qp.h, Ec, fc);

    // Uncondensed: z = [xbar_1..xbar_N, ubar_0..ubar_{N-1}].
    const int nx = n * N, nu = m * N;
    Eigen::MatrixXd P = Eigen::MatrixXd::Zero(nx + nu, nx + nu);
    Eigen::VectorXd q = Eigen::VectorXd::Zero(nx + nu);
    for (int k = 0; k < N; ++k) {
      P.block(k * n, k * n, n, n) = p.Q[k];
      const Eigen::VectorXd rbar = inst.data.reference.col(k) - inst.data.x_nominal;
      q.segment(k * n, n) = -p.Q[k] * rbar;
      P.block(nx + k * m, nx + k * m, m, m) = p.R[k];
      q.segment(nx + k * m, m) = -p.R[k] * inst.data.u_compensation;
    }
    Eigen::MatrixXd E = Eigen::MatrixXd::Zero(nx + na, nx + nu);
    Eigen::VectorXd f = Eigen::VectorXd::Zero(nx + na);
    const Eigen::VectorXd xbar0 = inst.data.x0 - inst.data.x_nominal;
    for (int k = 0; k < N; ++k) {  // xbar_{k+1} - A xbar_k - B ubar_k = c~
      E.block(k * n, k * n, n, n).setIdentity();
      if (k > 0) E.block(k * n, (k - 1) * n, n, n) = -inst.model.A;
      E.block(k * n, nx + k * m, n, m) = -inst.model.B;
      f.segment(k * n, n) = inst.model.c + (k == 0 ? Eigen::VectorXd(inst.model.A * xbar0)
                                                   : Eigen::VectorXd::Zero(n));
    }
    row = nx;
    for (int s : state_rows) {  // S xbar_k = x_hi - x*
      const int k = s / nb, i = p.bounded_states[s % nb];
      E(row, k * n + i) = 1.0;
      f(row++) = finite(qp.state_upper(s)) + qp.c(k * n + i);
    }
    for (int j : input_rows) {
      E(row, nx + j) = 1.0;
      f(row++) = qp.input_lower(j);
    }
    const Eigen::VectorXd z = SolveEqualityQp(P, q, E, f);
    EXPECT_TRUE(testing::MatrixNear(u_cond, z.tail(nu), 1e-8, 1e-8)) << "trial " << trial;
    // States of the uncondensed optimum follow the condensed prediction.
    EXPECT_TRUE(testing::MatrixNear(z.head(nx), qp.Bcal * u_cond + qp.c, 1e-8, 1e-8));
    // Objective values differ by the dropped constant 1/2 (c-r)'Q(c-r) + 1/2 up'R up.
    double constant = 0.0;
    for (int k = 0; k < N; ++k) {
      const Eigen::VectorXd e =
          qp.c.segment(k * n, n) - (inst.data.reference.col(k) - inst.data.x_nominal);
      constant += 0.5 * e.dot(p.Q[k] * e) +
                  0.5 * inst.data.u_compensation.dot(p.R[k] * inst.data.u_compensation);
    }
    const double full_objective = 0.5 * z.dot(P * z) + q.dot(z) + [&] {
      double c0 = 0.0;
      for (int k = 0; k < N; ++k) {
        const Eigen::VectorXd rb = inst.data.reference.col(k) - inst.data.x_nominal;
        c0 += 0.5 * rb.dot(p.Q[k] * rb) +
              0.5 * inst.data.u_compensation.dot(p.R[k] * inst.data.u_compensation);
      }
      return c0;
    }();
    EXPECT_NEAR(qp.Objective(u_cond) + constant, full_objective,
                1e-8 * (1.0 + std::abs(full_objective)));
  }
  EXPECT_GE(tested, 40);
}

TEST(CondensedQpBuilder, MatchesNaiveDenseConstructionWithAnInputReference) {
  std::mt19937_64 rng(11);
  Instance inst = MakeInstance(rng, 4, 2, 6);
  inst.data.input_reference = RandomMatrix(2, 6, rng, 0.3);
  CondensedQpBuilder builder(inst.problem);
  CondensedQp qp;
  builder.Build(inst.data, &qp);
  const NaiveQp naive = BuildNaive(inst);
  EXPECT_TRUE(qp.h.isApprox(naive.h, 1e-12)) << (qp.h - naive.h).norm();
  // The reference only moves h: the same as with no reference and u_p shifted step by step.
  inst.data.input_reference.resize(0, 0);
  CondensedQp plain;
  builder.Build(inst.data, &plain);
  EXPECT_FALSE(plain.h.isApprox(qp.h, 1e-6));
  EXPECT_TRUE(plain.H.isApprox(qp.H, 0.0));
}

// A reference the model can follow exactly, with the inputs that generate it: tracking the input
// reference makes those inputs the optimum; the hover-centred cost pulls them towards u*.
TEST(CondensedQpBuilder, AConsistentInputReferenceIsTheUnconstrainedOptimum) {
  std::mt19937_64 rng(5);
  Instance inst = MakeInstance(rng, 4, 2, 8);
  const int m = 2, N = 8;
  const Eigen::MatrixXd u_r = RandomMatrix(m, N, rng, 0.4).colwise() + inst.data.u_nominal;
  Eigen::VectorXd x = inst.data.x0 - inst.data.x_nominal;
  for (int k = 0; k < N; ++k) {
    x = inst.model.A * x + inst.model.B * (u_r.col(k) - inst.data.u_nominal) + inst.model.c;
    inst.data.reference.col(k) = x + inst.data.x_nominal;
  }
  inst.data.u_compensation.setZero();
  inst.data.input_reference = u_r;
  CondensedQpBuilder builder(inst.problem);
  CondensedQp qp;
  builder.Build(inst.data, &qp);
  const Eigen::VectorXd z = qp.H.llt().solve(-qp.h);
  Eigen::VectorXd expected(m * N);
  for (int k = 0; k < N; ++k) expected.segment(k * m, m) = u_r.col(k) - inst.data.u_nominal;
  EXPECT_LT((z - expected).cwiseAbs().maxCoeff(), 1e-10);
  inst.data.input_reference.resize(0, 0);
  builder.Build(inst.data, &qp);
  const Eigen::VectorXd z_hover = qp.H.llt().solve(-qp.h);
  EXPECT_GT((z_hover - expected).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(CondensedQpBuilder, RejectsBadInput) {
  std::mt19937_64 rng(1);
  Instance inst = MakeInstance(rng, 3, 2, 5);
  inst.data.model = &inst.model;
  MpcProblem bad = inst.problem;
  bad.R[2] = -Eigen::MatrixXd::Identity(2, 2);
  EXPECT_THROW(CondensedQpBuilder{bad}, std::invalid_argument);
  bad = inst.problem;
  bad.bounded_states = {7, 0};
  EXPECT_THROW(CondensedQpBuilder{bad}, std::invalid_argument);
  bad = inst.problem;
  bad.input_lower(0, 0) = 10.0;
  EXPECT_THROW(CondensedQpBuilder{bad}, std::invalid_argument);
  CondensedQpBuilder builder(inst.problem);
  CondensedQp qp;
  inst.data.reference = Eigen::MatrixXd::Zero(3, 4);
  try {
    builder.Build(inst.data, &qp);
    FAIL() << "expected a size error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("reference"), std::string::npos) << e.what();
  }
  inst.data.reference = Eigen::MatrixXd::Zero(3, 5);
  inst.data.input_reference = Eigen::MatrixXd::Zero(2, 4);
  try {
    builder.Build(inst.data, &qp);
    FAIL() << "expected a size error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("input_reference"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace epc
