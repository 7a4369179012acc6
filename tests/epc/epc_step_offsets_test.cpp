// Per-step offsets of EPC (Epc::SetStepOffsets): the prediction model x_{j+1} = A x_j + B u_j +
// c~_j and the input cost (u_j - u_p,j)' R_j (u_j - u_p,j), j = 0..N-1, in place of the single c~
// and u_p of (4.1)-(4.2).
//  - with every column equal it is SetOffset, bit for bit, in closed loop (hits, misses, the
//    optimum map and the condensed offsets);
//  - the condensed QP with step offsets is the QP (4.3) built by hand from the stacked dynamics;
//  - a command with differing step offsets is the first input of that QP (DenseQpSolver), on a
//    hit and on the intermediate controller, and a stored law learned under one set of step
//    offsets still hits, and matches the QP, under another (the parameterization (4.5)-(4.7) is
//    unchanged);
//  - bad sizes and non-finite entries throw naming the argument;
//  - hit steps with changing step offsets do not allocate.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "epc/controllers/epc/epc.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/qp/dense_qp_solver.hpp"
#include "testing/allocation_counter.hpp"
#include "testing/matchers.hpp"

namespace epc {
namespace {

EpcSetup SetupOf(const StandardMpc& s) {
  return EpcSetup{s.name, s.problem, s.model, s.x_nominal, s.u_nominal};
}

EpcSettings Deterministic() {
  EpcSettings s;
  s.worker.mode = WorkerMode::kDeterministic;
  s.worker.latency_s = 0.0;
  return s;
}

ControllerInput Input(const Eigen::VectorXd& x, const Eigen::MatrixXd& r, double t) {
  ControllerInput in;
  in.x = x;
  in.reference = r;
  in.time = t;
  return in;
}

// Step offsets that differ per step (a perturbation varying along the predicted trajectory):
// c~_j = c + scale * (j - N/2) * w with w fixed, and u_p,j likewise.
Eigen::MatrixXd Ramp(const Eigen::VectorXd& base, const Eigen::VectorXd& w, int N, double scale) {
  Eigen::MatrixXd C(base.size(), N);
  for (int j = 0; j < N; ++j) C.col(j) = base + scale * (j - 0.5 * N) * w;
  return C;
}

// The condensed QP (4.3) of (4.2) with per-step offsets, built by hand from the stacked dynamics
// x = Bcal u + c (no use of CondensedQpBuilder): Bcal_{k,j} = A^{k-j} B, c_0 = A x0bar + C_0,
// c_k = A c_{k-1} + C_k; H = Bcal' Q Bcal + R, h = Bcal' Q (c - rbar) - R u_p; state bounds
// minus S (x* + c), input bounds minus u*.
CondensedQp HandQp(const EpcSetup& s, const Eigen::VectorXd& x0, const Eigen::MatrixXd& r,
                   const Eigen::MatrixXd& C, const Eigen::MatrixXd& Up) {
  const MpcProblem& p = s.problem;
  const int n = p.state_size, m = p.input_size, N = p.horizon, nb = p.num_bounded_states();
  const Eigen::MatrixXd& A = s.model.A;
  const Eigen::MatrixXd& B = s.model.B;
  CondensedQp qp;
  qp.Bcal = Eigen::MatrixXd::Zero(n * N, m * N);
  Eigen::MatrixXd AkB = B;
  for (int d = 0; d < N; ++d) {
    for (int j = 0; j + d < N; ++j) qp.Bcal.block((j + d) * n, j * m, n, m) = AkB;
    AkB = A * AkB;
  }
  qp.c.resize(n * N);
  Eigen::VectorXd prev = x0 - s.x_nominal;
  for (int k = 0; k < N; ++k) {
    prev = A * prev + C.col(k);
    qp.c.segment(k * n, n) = prev;
  }
  Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(n * N, n * N);
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(m * N, m * N);
  Eigen::VectorXd rbar(n * N), up(m * N);
  for (int k = 0; k < N; ++k) {
    Q.block(k * n, k * n, n, n) = p.Q[k];
    R.block(k * m, k * m, m, m) = p.R[k];
    rbar.segment(k * n, n) = r.col(k) - s.x_nominal;
    up.segment(k * m, m) = Up.col(k);
  }
  qp.H = qp.Bcal.transpose() * Q * qp.Bcal + R;
  qp.H = 0.5 * (qp.H + qp.H.transpose()).eval();
  qp.h = qp.Bcal.transpose() * Q * (qp.c - rbar) - R * up;
  qp.SB.resize(nb * N, m * N);
  qp.state_lower.resize(nb * N);
  qp.state_upper.resize(nb * N);
  for (int k = 0; k < N; ++k) {
    for (int b = 0; b < nb; ++b) {
      const int i = p.bounded_states[b];
      qp.SB.row(k * nb + b) = qp.Bcal.row(k * n + i);
      qp.state_lower(k * nb + b) = p.state_lower(b, k) - s.x_nominal(i) - qp.c(k * n + i);
      qp.state_upper(k * nb + b) = p.state_upper(b, k) - s.x_nominal(i) - qp.c(k * n + i);
    }
  }
  qp.input_lower.resize(m * N);
  qp.input_upper.resize(m * N);
  for (int k = 0; k < N; ++k) {
    qp.input_lower.segment(k * m, m) = p.input_lower.col(k) - s.u_nominal;
    qp.input_upper.segment(k * m, m) = p.input_upper.col(k) - s.u_nominal;
  }
  return qp;
}

struct Reference {
  QpResult result;
  std::vector<int> rows;  // one-sided active rows, as stored in the database
};

Reference SolveHand(const EpcSetup& s, const CondensedQp& qp) {
  DenseQpSolver solver(s.problem.num_variables(), s.problem.num_state_rows());
  Reference ref;
  ref.result = solver.Solve(qp.H, qp.h, qp.SB, qp.state_lower, qp.state_upper, qp.input_lower,
                            qp.input_upper);
  ToOneSidedRows(ref.result.active_set, {s.problem.num_state_rows(), s.problem.num_variables()},
                 &ref.rows);
  return ref;
}

// A state near the roll bound with a large roll rate towards it: the QP saturates inputs over
// much of the horizon (about 40 active rows).
Eigen::VectorXd ConstrainedState() {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(6);
  x << 0.25, -0.1, 0.0, 1.5, -1.0, 0.5;
  return x;
}

TEST(EpcStepOffsets, BuilderMatchesTheHandBuiltQp) {
  const StandardMpc s = MakeStandardMpc("attitude", 15, true);
  const EpcSetup setup = SetupOf(s);
  const int n = 6, m = 3, N = 15;
  CondensedQpBuilder builder(s.problem);
  AffineModel model = s.model;
  MpcStepData data;
  data.model = &model;
  data.x0 = ConstrainedState();
  data.x_nominal = s.x_nominal;
  data.u_nominal = s.u_nominal;
  data.reference = s.target_state.replicate(1, N);
  data.reference(0, 3) += 0.1;
  data.u_compensation = Eigen::VectorXd::Constant(m, 7.0);  // not read: step_compensation wins
  model.c = Eigen::VectorXd::Constant(n, 7.0);              // not read: step_offsets win
  data.step_offsets =
      Ramp(Eigen::VectorXd::Constant(n, 1e-3), Eigen::VectorXd::LinSpaced(n, 1, 2), N, 2e-3);
  data.step_compensation =
      Ramp(Eigen::VectorXd::Constant(m, 0.01), Eigen::VectorXd::LinSpaced(m, -1, 1), N, 0.02);
  CondensedQp qp;
  builder.Build(data, &qp);
  const CondensedQp hand =
      HandQp(setup, data.x0, data.reference, data.step_offsets, data.step_compensation);
  EXPECT_TRUE(testing::MatrixNear(qp.c, hand.c, 1e-12, 1e-12));
  EXPECT_TRUE(testing::MatrixNear(qp.H, hand.H, 1e-9, 1e-12));
  EXPECT_TRUE(testing::MatrixNear(qp.h, hand.h, 1e-9, 1e-12));
  EXPECT_TRUE(testing::MatrixNear(qp.SB, hand.SB, 1e-12, 1e-12));
  EXPECT_TRUE(testing::MatrixNear(qp.state_lower, hand.state_lower, 1e-12, 1e-12));
  EXPECT_TRUE(testing::MatrixNear(qp.state_upper, hand.state_upper, 1e-12, 1e-12));
  EXPECT_TRUE(testing::MatrixNear(qp.input_lower, hand.input_lower, 0.0));
  EXPECT_TRUE(testing::MatrixNear(qp.input_upper, hand.input_upper, 0.0));

  // Equal columns are the single offset, bit for bit.
  CondensedQp one, per_step;
  model.c = Eigen::VectorXd::LinSpaced(n, -1e-3, 2e-3);
  data.u_compensation = Eigen::VectorXd::LinSpaced(m, 0.1, -0.05);
  data.step_offsets.resize(0, 0);
  data.step_compensation.resize(0, 0);
  builder.Build(data, &one);
  data.step_offsets = model.c.replicate(1, N);
  data.step_compensation = data.u_compensation.replicate(1, N);
  model.c.setConstant(7.0);
  data.u_compensation.setConstant(7.0);
  builder.Build(data, &per_step);
  EXPECT_EQ(one.c, per_step.c);
  EXPECT_EQ(one.h, per_step.h);
  EXPECT_EQ(one.state_lower, per_step.state_lower);
  EXPECT_EQ(one.state_upper, per_step.state_upper);
}

// (a) Every column equal == SetOffset: the same command (bit for bit), controller and status in
// closed loop, with the map on and off, over set-point and moving-reference steps.
TEST(EpcStepOffsets, EqualColumnsAreSetOffset) {
  for (const char* name : {"attitude", "crazyflie-hover"}) {
    for (const bool map : {true, false}) {
      const StandardMpc s = MakeStandardMpc(name, 15, true);
      const int n = s.problem.state_size, m = s.problem.input_size, N = 15;
      EpcSettings settings = Deterministic();
      settings.optimum_map = map;
      Epc one(SetupOf(s), settings), per_step(SetupOf(s), settings);
      Eigen::VectorXd x = s.initial_state;
      int hits = 0, map_steps = 0;
      for (int k = 0; k < 400; ++k) {
        Eigen::MatrixXd r = s.target_state.replicate(1, N);
        if (k >= 150 && k < 200) {
          for (int j = 0; j < N; ++j) r(0, j) += 0.005 * (k + j - 150);  // moving reference
        }
        const Eigen::VectorXd c = Eigen::VectorXd::Constant(n, 1e-4 * (k % 5));
        const Eigen::VectorXd u_p = Eigen::VectorXd::Constant(m, 1e-3 * (k % 3));
        if (k % 4 == 0) {
          one.SetOffset(c, Eigen::VectorXd());
          per_step.SetStepOffsets(c.replicate(1, N), Eigen::MatrixXd());
        } else {
          one.SetOffset(c, u_p);
          per_step.SetStepOffsets(c.replicate(1, N), u_p.replicate(1, N));
        }
        const ControllerOutput a = one.Compute(Input(x, r, 0.01 * k));
        const ControllerOutput b = per_step.Compute(Input(x, r, 0.01 * k));
        ASSERT_EQ(a.status, b.status) << name << " step " << k;
        ASSERT_EQ(a.controller_index, b.controller_index) << name << " step " << k;
        ASSERT_EQ(a.u, b.u) << name << " step " << k;
        ASSERT_EQ(one.last_step().optimum_map, per_step.last_step().optimum_map);
        hits += a.status == ControllerStatus::kOk;
        map_steps += per_step.last_step().optimum_map;
        one.WaitForWorker();
        per_step.WaitForWorker();
        x = s.x_nominal + s.model.A * (x - s.x_nominal) + s.model.B * (a.u - s.u_nominal) + c;
      }
      EXPECT_GT(hits, 150) << name;
      if (map) {
        EXPECT_GT(map_steps, 150) << name << ": equal columns keep the optimum map";
      }
      EXPECT_EQ(one.database().size(), per_step.database().size());
    }
  }
}

// (b) Differing step offsets: the hit's command and full input sequence are the hand-built QP's
// solution; so is the background solve's learned active set; the intermediate controller (a
// miss) sees the same offsets (its first N~ columns).
TEST(EpcStepOffsets, DifferingColumnsGiveTheQpWithThoseOffsets) {
  const StandardMpc s = MakeStandardMpc("attitude", 15, true);
  const EpcSetup setup = SetupOf(s);
  const int n = 6, m = 3, N = 15;
  const Eigen::VectorXd x = ConstrainedState();
  const Eigen::MatrixXd r = s.target_state.replicate(1, N);
  const Eigen::MatrixXd C =
      Ramp(Eigen::VectorXd::Zero(n), (Eigen::VectorXd(n) << 0, 0, 0, 2e-3, -1e-3, 5e-4).finished(),
           N, 1.0);
  const Eigen::MatrixXd Up =
      Ramp(Eigen::VectorXd::Zero(m), Eigen::VectorXd::LinSpaced(m, 0.01, -0.02), N, 1.0);
  const Reference ref = SolveHand(setup, HandQp(setup, x, r, C, Up));
  ASSERT_EQ(ref.result.status, QpStatus::kSolved);
  ASSERT_FALSE(ref.rows.empty()) << "the test wants active constraints";
  // The single offset c~_0 gives another solution: the columns matter.
  const Reference ref0 =
      SolveHand(setup, HandQp(setup, x, r, C.col(0).replicate(1, N), Up.col(0).replicate(1, N)));
  ASSERT_FALSE(testing::MatrixNear(ref0.result.z, ref.result.z, 1e-6));

  for (const bool map : {true, false}) {
    EpcSettings settings = Deterministic();
    settings.optimum_map = map;
    Epc epc(setup, settings);
    epc.SetStepOffsets(C, Up);
    EXPECT_EQ(epc.step_offsets(), C);
    EXPECT_EQ(epc.step_compensation(), Up);
    EXPECT_EQ(epc.model().c, C.col(0));
    // Miss: the intermediate command, and the full QP handed to the worker.
    const ControllerOutput miss = epc.Compute(Input(x, r, 0.0));
    ASSERT_EQ(miss.status, ControllerStatus::kIntermediate);
    ASSERT_TRUE(epc.last_step().submitted);
    EXPECT_FALSE(epc.last_step().optimum_map);
    epc.WaitForWorker();
    // The next step absorbs the learned element and hits it.
    const ControllerOutput hit = epc.Compute(Input(x, r, 0.01));
    ASSERT_TRUE(epc.last_step().absorbed);
    ASSERT_EQ(hit.status, ControllerStatus::kOk) << "map " << map;
    EXPECT_FALSE(epc.last_step().optimum_map) << "differing columns take the condensed offsets";
    ASSERT_EQ(epc.database().size(), 1);
    EXPECT_EQ(epc.database().element(epc.database().order()[0]).rows, ref.rows);
    EXPECT_TRUE(testing::MatrixNear(epc.last_solution(), ref.result.z, 1e-8));
    const Eigen::VectorXd u_ref = (s.u_nominal + ref.result.z.head(m))
                                      .cwiseMax(s.problem.input_lower.col(0))
                                      .cwiseMin(s.problem.input_upper.col(0));
    EXPECT_TRUE(testing::MatrixNear(hit.u, u_ref, 1e-8));
  }

  // The intermediate controller (N~ = 5) reads the first N~ step offsets: changing the later
  // columns leaves its command unchanged, changing c~_1 (not c~_0) changes it. A milder state,
  // whose first command is not saturated, so that c~_1 shows in it.
  EpcSettings frozen = Deterministic();
  frozen.learn = false;
  const Eigen::VectorXd x_mild = (Eigen::VectorXd(n) << 0.05, 0.02, 0, 0.2, -0.1, 0).finished();
  const auto intermediate = [&](const Eigen::MatrixXd& c, const Eigen::MatrixXd& u) {
    Epc epc(setup, frozen);
    epc.SetStepOffsets(c, u);
    const ControllerOutput out = epc.Compute(Input(x_mild, r, 0.0));
    EXPECT_EQ(out.status, ControllerStatus::kIntermediate);
    return out.u;
  };
  const int Ns = frozen.intermediate_horizon;
  Eigen::MatrixXd C_late = C, U_late = Up, C_early = C;
  C_late.rightCols(N - Ns).setConstant(0.05);
  U_late.rightCols(N - Ns).setConstant(-0.05);
  C_early.col(1).tail(3) += Eigen::Vector3d(2e-3, -2e-3, 1e-3);
  const Eigen::VectorXd u_short = intermediate(C, Up);
  EXPECT_EQ(intermediate(C_late, U_late), u_short);
  EXPECT_FALSE(testing::MatrixNear(intermediate(C_early, Up), u_short, 1e-6));
  EXPECT_TRUE(((u_short.array() > s.problem.input_lower.col(0).array()) &&
               (u_short.array() < s.problem.input_upper.col(0).array()))
                  .any())
      << "saturated: " << u_short.transpose();
  // With N~ = N and slack unused the soft QP's optimum is the hard one.
  frozen.intermediate_horizon = N;
  const Reference mild = SolveHand(setup, HandQp(setup, x_mild, r, C, Up));
  ASSERT_EQ(mild.result.status, QpStatus::kSolved);
  EXPECT_TRUE(testing::MatrixNear(intermediate(C, Up),
                                  (s.u_nominal + mild.result.z.head(m))
                                      .cwiseMax(s.problem.input_lower.col(0))
                                      .cwiseMin(s.problem.input_upper.col(0)),
                                  1e-6));
}

// (c) A law stored under one set of step offsets still hits under another (a small change that
// keeps the optimal active set) and its command is that QP's solution.
TEST(EpcStepOffsets, StoredLawStaysValidUnderOtherStepOffsets) {
  const StandardMpc s = MakeStandardMpc("attitude", 15, true);
  const EpcSetup setup = SetupOf(s);
  const int n = 6, m = 3, N = 15;
  const Eigen::VectorXd x = ConstrainedState();
  const Eigen::MatrixXd r = s.target_state.replicate(1, N);
  const Eigen::VectorXd w = (Eigen::VectorXd(n) << 0, 0, 0, 2e-3, -1e-3, 5e-4).finished();
  const Eigen::MatrixXd C1 = Ramp(Eigen::VectorXd::Zero(n), w, N, 1.0);
  const Eigen::MatrixXd U1 = Eigen::MatrixXd::Zero(m, N);
  Epc epc(setup, Deterministic());
  epc.SetStepOffsets(C1, U1);
  epc.Compute(Input(x, r, 0.0));
  epc.WaitForWorker();
  ASSERT_EQ(epc.Compute(Input(x, r, 0.01)).status, ControllerStatus::kOk);
  ASSERT_EQ(epc.database().size(), 1);
  const int slot = epc.database().order()[0];
  const std::vector<int> stored = epc.database().element(slot).rows;

  // Other step offsets: a different per-step profile (reversed and scaled) and compensation.
  int checked = 0;
  for (int trial = 0; trial < 6; ++trial) {
    Eigen::MatrixXd C2(n, N), U2(m, N);
    for (int j = 0; j < N; ++j) {
      C2.col(j) = (0.4 + 0.1 * trial) * C1.col(N - 1 - j);
      C2(5, j) += 1e-3 * std::sin(0.7 * j + trial);
      U2.col(j) = Eigen::VectorXd::Constant(m, 2e-3 * std::cos(0.5 * j + trial));
    }
    const Reference ref = SolveHand(setup, HandQp(setup, x, r, C2, U2));
    ASSERT_EQ(ref.result.status, QpStatus::kSolved);
    if (ref.rows != stored) continue;  // another active set is optimal: not this test's case
    ++checked;
    ASSERT_FALSE(testing::MatrixNear(C2, C1, 1e-6));
    epc.SetStepOffsets(C2, U2);
    const ControllerOutput out = epc.Compute(Input(x, r, 0.02 + 0.01 * trial));
    ASSERT_EQ(out.status, ControllerStatus::kOk) << "trial " << trial;
    EXPECT_EQ(out.controller_index, slot);
    EXPECT_EQ(epc.last_step().query.precomputed, epc.last_step().query.candidates)
        << "the stored law is evaluated on the precomputed path";
    EXPECT_TRUE(testing::MatrixNear(epc.last_solution(), ref.result.z, 1e-8)) << "trial " << trial;
    const Eigen::VectorXd u_ref = (s.u_nominal + ref.result.z.head(m))
                                      .cwiseMax(s.problem.input_lower.col(0))
                                      .cwiseMin(s.problem.input_upper.col(0));
    EXPECT_TRUE(testing::MatrixNear(out.u, u_ref, 1e-8));
  }
  EXPECT_GE(checked, 3) << "too few trials kept the stored active set";
  EXPECT_EQ(epc.database().size(), 1);
}

// (d) Sizes and finiteness, naming the argument; a refused call leaves the offsets unchanged.
TEST(EpcStepOffsets, BadArgumentsThrowNamingTheArgument) {
  const StandardMpc s = MakeStandardMpc("attitude", 15, true);
  Epc epc(SetupOf(s), Deterministic());
  const int n = 6, m = 3, N = 15;
  const Eigen::MatrixXd C = Eigen::MatrixXd::Constant(n, N, 1e-3);
  const Eigen::MatrixXd U = Eigen::MatrixXd::Constant(m, N, 1e-2);
  epc.SetStepOffsets(C, U);
  const auto expect_throw = [&](const Eigen::MatrixXd& c, const Eigen::MatrixXd& u,
                                const std::string& needle) {
    try {
      epc.SetStepOffsets(c, u);
      ADD_FAILURE() << "no throw, expected one naming " << needle;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("SetStepOffsets"), std::string::npos) << e.what();
    }
    EXPECT_EQ(epc.step_offsets(), C);
    EXPECT_EQ(epc.step_compensation(), U);
  };
  expect_throw(Eigen::MatrixXd::Zero(n, N - 1), U, "c_tilde");
  expect_throw(Eigen::MatrixXd::Zero(n + 1, N), U, "c_tilde");
  expect_throw(Eigen::MatrixXd::Zero(N, n), U, "c_tilde");
  expect_throw(Eigen::MatrixXd(), U, "c_tilde");
  expect_throw(C, Eigen::MatrixXd::Zero(m, N + 1), "u_p");
  expect_throw(C, Eigen::MatrixXd::Zero(m - 1, N), "u_p");
  expect_throw(C, Eigen::MatrixXd::Zero(m, 1), "u_p");
  Eigen::MatrixXd bad = C;
  bad(2, 7) = std::numeric_limits<double>::quiet_NaN();
  expect_throw(bad, U, "c_tilde");
  bad(2, 7) = std::numeric_limits<double>::infinity();
  expect_throw(bad, U, "c_tilde");
  Eigen::MatrixXd bad_u = U;
  bad_u(1, 14) = std::numeric_limits<double>::quiet_NaN();
  expect_throw(C, bad_u, "u_p");
  // Empty u_p means zero.
  epc.SetStepOffsets(C, Eigen::MatrixXd());
  EXPECT_TRUE(epc.step_compensation().isZero(0.0));
  EXPECT_EQ(epc.step_compensation().rows(), m);
  EXPECT_EQ(epc.step_compensation().cols(), N);
}

// (e) Hit steps with step offsets changing every step (differing columns: the condensed-offset
// path) allocate nothing, SetStepOffsets included.
TEST(EpcStepOffsets, HitStepsDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  for (const char* name : {"attitude", "crazyflie-hover"}) {
    const StandardMpc s = MakeStandardMpc(name, 15, true);
    const int n = s.problem.state_size, m = s.problem.input_size, N = 15;
    Epc epc(SetupOf(s), Deterministic());
    Eigen::MatrixXd C = Eigen::MatrixXd::Zero(n, N);
    Eigen::MatrixXd U = Eigen::MatrixXd::Zero(m, N);
    const auto offsets = [&](int k) {
      for (int j = 0; j < N; ++j) {
        C(n - 1, j) = 1e-5 * ((k + j) % 7);
        U(0, j) = 1e-4 * ((k + 2 * j) % 5);
      }
    };
    ControllerInput in;
    in.reference = s.target_state.replicate(1, N);
    Eigen::VectorXd x_bar(n), next(n);
    int hits = 0;
    for (int pass = 0; pass < 4; ++pass) {
      in.x = s.initial_state;
      for (int k = 0; k < 300; ++k) {
        in.time = (pass * 300 + k) * s.problem.dt;
        offsets(k);
        const bool replay = pass == 3;
        long count = 0;
        bool hit = false;
        {
          testing::AllocationCounter counter;
          epc.SetStepOffsets(C, U);
          const ControllerOutput& out = epc.Compute(in);
          count = counter.Stop();
          hit = out.status == ControllerStatus::kOk && !epc.last_step().absorbed;
          x_bar = in.x - s.x_nominal;
          next.noalias() = s.model.A * x_bar;
          next.noalias() += s.model.B * (out.u - s.u_nominal);
          next += C.col(0);
          in.x = s.x_nominal + next;
        }
        if (!replay) {
          epc.WaitForWorker();
          continue;
        }
        if (hit) {
          ++hits;
          EXPECT_EQ(count, 0) << name << " step " << k;
          EXPECT_FALSE(epc.last_step().optimum_map);
        }
      }
    }
    EXPECT_GT(hits, 200) << name;
  }
}

}  // namespace
}  // namespace epc
