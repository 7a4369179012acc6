// The receding-horizon shift of an active set (shifted_active_set.hpp) and its use by Epc on a
// miss: a double integrator chasing a reference faster than its velocity bound, where the run of
// steps on the bound moves one step earlier every control step.

#include <gtest/gtest.h>

#include <vector>

#include "epc/controllers/epc/epc.hpp"
#include "epc/controllers/epc/shifted_active_set.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/qp/dense_qp_solver.hpp"

namespace epc {
namespace {

constexpr int kHorizon = 12;
constexpr double kDt = 0.1;
constexpr double kSpeedLimit = 1.0;      // m/s, on the velocity
constexpr double kReferenceSpeed = 2.0;  // m/s: the bound must bind over a run of steps

// x = [p, v], u = a: x+ = A x + B u, |v| <= 1, |a| <= 4.
EpcSetup DoubleIntegrator() {
  Eigen::MatrixXd Q = Eigen::Vector2d(10.0, 0.1).asDiagonal();
  MpcProblem p = MpcProblem::Uniform(kHorizon, kDt, Q, Eigen::MatrixXd::Identity(1, 1) * 0.1, Q);
  p.SetStateBounds({1}, Eigen::VectorXd::Constant(1, -kSpeedLimit),
                   Eigen::VectorXd::Constant(1, kSpeedLimit));
  p.SetInputBounds(Eigen::VectorXd::Constant(1, -4.0), Eigen::VectorXd::Constant(1, 4.0));
  AffineModel model;
  model.A = (Eigen::Matrix2d() << 1.0, kDt, 0.0, 1.0).finished();
  model.B = Eigen::Vector2d(0.5 * kDt * kDt, kDt);
  model.c = Eigen::Vector2d::Zero();
  return EpcSetup{"double_integrator", p, model, Eigen::Vector2d::Zero(), Eigen::VectorXd::Zero(1)};
}

// The position reference of control step t, starting `delay` steps in the future (at rest
// before): the velocity bound is reached at a step of the horizon that moves with t.
Eigen::MatrixXd Reference(int t, int delay) {
  Eigen::MatrixXd r = Eigen::MatrixXd::Zero(2, kHorizon);
  for (int k = 0; k < kHorizon; ++k) {
    const int since = t + k + 1 - delay;
    if (since > 0) r(0, k) = kReferenceSpeed * kDt * since;
    if (since > 0) r(1, k) = kReferenceSpeed;
  }
  return r;
}

struct Optimum {
  Eigen::VectorXd u;  // the first input
  std::vector<int> rows;
};

Optimum Solve(const EpcSetup& s, const Eigen::VectorXd& x, const Eigen::MatrixXd& r) {
  AffineModel model = s.model;
  MpcStepData d;
  d.model = &model;
  d.x0 = x;
  d.x_nominal = s.x_nominal;
  d.u_nominal = s.u_nominal;
  d.reference = r;
  d.u_compensation = Eigen::VectorXd::Zero(1);
  CondensedQpBuilder builder(s.problem);
  CondensedQp qp;
  builder.Build(d, &qp);
  DenseQpSolver solver(s.problem.num_variables(), s.problem.num_state_rows());
  EXPECT_TRUE(solver.SetHessian(qp.H));
  const QpResult& q =
      solver.Solve(qp.h, qp.SB, qp.state_lower, qp.state_upper, qp.input_lower, qp.input_upper);
  EXPECT_EQ(q.status, QpStatus::kSolved);
  Optimum o;
  o.u = q.z.head(1);
  ToOneSidedRows(q.active_set, {s.problem.num_state_rows(), s.problem.num_variables()}, &o.rows);
  return o;
}

TEST(ShiftActiveSet, MovesRowsEarlierDropsTheFrontAndRepeatsTheLastStep) {
  // N = 4, one bounded state, one input: state pairs 0..3, input pairs 4..7.
  const ConstraintLayout layout{4, 4};
  const HorizonRows h{4, 1, 1};
  std::vector<int> out;
  out.reserve(16);
  // Upper state bound at steps 3, 4 (pairs 2, 3) -> steps 2, 3 and, repeated, 4.
  const std::vector<int> run = {2, 3};
  ASSERT_TRUE(ShiftActiveSet(run, layout, h, 1, &out));
  EXPECT_EQ(out, (std::vector<int>{1, 2, 3}));
  // Lower input bound at step 0 (row 2*4 + 4 + 0 = 12) leaves the front; lower state bound at
  // step 2 (row 4 + 1 = 5) moves to step 1 (row 4).
  const std::vector<int> mixed = {5, 12};
  ASSERT_TRUE(ShiftActiveSet(mixed, layout, h, 1, &out));
  EXPECT_EQ(out, (std::vector<int>{4}));
  // Two steps: upper input at the last step (row 8 + 3 = 11) moves to step 1 (row 9) and fills
  // the entering steps 2, 3 (rows 10, 11).
  const std::vector<int> last = {11};
  ASSERT_TRUE(ShiftActiveSet(last, layout, h, 2, &out));
  EXPECT_EQ(out, (std::vector<int>{9, 10, 11}));
  // Everything leaves: the unconstrained optimum (the empty set) is a valid candidate.
  const std::vector<int> front = {0};
  ASSERT_TRUE(ShiftActiveSet(front, layout, h, 1, &out));
  EXPECT_TRUE(out.empty());
  // The empty set shifts to itself: no candidate.
  EXPECT_FALSE(ShiftActiveSet(std::vector<int>{}, layout, h, 1, &out));
  // More rows than variables cannot be an independent active set: the last step's state and
  // input rows (3, 11) shifted by 3 give 8 rows for 4 variables.
  const std::vector<int> tail = {3, 11};
  EXPECT_FALSE(ShiftActiveSet(tail, layout, h, 3, &out));
  EXPECT_TRUE(out.empty());
}

// The situation this mechanism is for: the run of steps on the velocity bound moves one step
// earlier each control step, so the set the database holds is not optimal one step later. Without
// the shifted candidate the step misses (the intermediate controller runs); with it, it hits,
// with the online optimum's command, and the new set is stored.
TEST(EpcShiftedCandidate, HitsTheNextStepOfAMovingRunWithTheOnlineOptimum) {
  const EpcSetup setup = DoubleIntegrator();
  const int delay = 8;
  const ConstraintLayout layout{setup.problem.num_state_rows(), setup.problem.num_variables()};
  // Along the online optimum's closed loop (the plant is the model), the first step t whose
  // successor's optimum is the one-step shift of its own, with the run moved.
  Eigen::Vector2d x0 = Eigen::Vector2d::Zero(), x1;
  Optimum now, next;
  int t = 0;
  std::vector<int> shifted;
  for (;; ++t) {
    ASSERT_LT(t, 3 * kHorizon) << "no step whose next optimum is its shift";
    now = Solve(setup, x0, Reference(t, delay));
    x1 = setup.model.A * x0 + setup.model.B * now.u;
    next = Solve(setup, x1, Reference(t + 1, delay));
    if (!now.rows.empty() && now.rows != next.rows &&
        ShiftActiveSet(now.rows, layout, {kHorizon, 1, 1}, 1, &shifted) && shifted == next.rows) {
      break;
    }
    x0 = x1;
  }

  for (const bool shift : {false, true}) {
    SCOPED_TRACE(shift ? "shifted candidate on" : "shifted candidate off");
    EpcSettings settings;
    settings.learn = false;  // the database holds only what the test puts in it
    settings.worker.mode = WorkerMode::kDeterministic;
    settings.shifted_candidate = shift;
    Epc epc(setup, settings);
    epc.InsertActiveSet(now.rows, 0.0);
    ControllerInput in;
    in.x = x0;
    in.reference = Reference(t, delay);
    in.time = t * kDt;
    const ControllerOutput& o0 = epc.Compute(in);
    ASSERT_TRUE(epc.last_step().hit);
    EXPECT_NEAR(o0.u(0), now.u(0), 1e-8);
    in.x = x1;
    in.reference = Reference(t + 1, delay);
    in.time = (t + 1) * kDt;
    const ControllerOutput& o1 = epc.Compute(in);
    if (!shift) {
      EXPECT_FALSE(epc.last_step().hit);
      EXPECT_EQ(o1.status, ControllerStatus::kIntermediate);
      EXPECT_EQ(epc.database().size(), 1);
      continue;
    }
    EXPECT_TRUE(epc.last_step().hit);
    EXPECT_TRUE(epc.last_step().shifted);
    EXPECT_EQ(o1.status, ControllerStatus::kOk);
    EXPECT_NEAR(o1.u(0), next.u(0), 1e-8);
    ASSERT_EQ(epc.database().size(), 2);
    EXPECT_GE(epc.database().Find(next.rows), 0);
  }
}

// A shifted set that is not optimal is never applied: the KKT test decides, as for a stored law.
TEST(EpcShiftedCandidate, ANonOptimalShiftIsRejected) {
  const EpcSetup setup = DoubleIntegrator();
  const int delay = 8;
  const Optimum now = Solve(setup, Eigen::Vector2d::Zero(), Reference(0, delay));
  ASSERT_FALSE(now.rows.empty());
  EpcSettings settings;
  settings.learn = false;
  settings.shifted_candidate = true;
  settings.worker.mode = WorkerMode::kDeterministic;
  Epc epc(setup, settings);
  epc.InsertActiveSet(now.rows, 0.0);
  ControllerInput in;
  in.x = Eigen::Vector2d::Zero();
  in.reference = Reference(0, delay);
  in.time = 0.0;
  epc.Compute(in);
  ASSERT_TRUE(epc.last_step().hit);
  // Next step the reference stops (at rest at 0): no bound binds, the shift is not optimal.
  in.reference = Eigen::MatrixXd::Zero(2, kHorizon);
  in.time = kDt;
  const ControllerOutput& o = epc.Compute(in);
  EXPECT_FALSE(epc.last_step().hit);
  EXPECT_FALSE(epc.last_step().shifted);
  EXPECT_EQ(o.status, ControllerStatus::kIntermediate);
  EXPECT_EQ(epc.database().size(), 1);
}

}  // namespace
}  // namespace epc
