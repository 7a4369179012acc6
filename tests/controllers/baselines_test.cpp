// Baseline controllers in closed loop with plants that differ from the controllers' models.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "epc/controllers/baselines/l1_adaptive.hpp"
#include "epc/controllers/baselines/linear_mpc.hpp"
#include "epc/controllers/baselines/pd.hpp"
#include "epc/models/shipped_models.hpp"
#include "epc/mpc/standard_problems.hpp"

namespace epc {
namespace {

LinearMpcSetup SetupFrom(const StandardMpc& mpc) {
  return LinearMpcSetup{mpc.problem, mpc.model, mpc.x_nominal, mpc.u_nominal};
}

ControllerInput HoldReference(const Eigen::VectorXd& x, const Eigen::VectorXd& target, int N) {
  ControllerInput in;
  in.x = x;
  in.reference = target.replicate(1, N);
  return in;
}

TEST(FiniteHorizonLqr, StabilizesTheUprightPendulumWithAHeavierPlant) {
  const StandardMpc mpc = MakeStandardMpc("pendulum", 10, false);
  FiniteHorizonLqr lqr(SetupFrom(mpc));
  const Pendulum plant(PendulumParameters{0.55, 0.5, 0.1, 9.81});
  Eigen::VectorXd x = Eigen::Vector2d(std::numbers::pi - 0.3, 0.0);
  for (int k = 0; k < 100; ++k) {
    const ControllerOutput& out = lqr.Compute(HoldReference(x, mpc.target_state, 10));
    ASSERT_EQ(out.status, ControllerStatus::kOk);
    EXPECT_LE(std::abs(out.u(0)), 1.5 + 1e-12);  // saturated to the input box
    x = DiscreteStep<Pendulum, double>(plant, Pendulum::State(x), Pendulum::Input(out.u),
                                       mpc.problem.dt, 20);
  }
  EXPECT_LT(std::abs(x(0) - std::numbers::pi), 1e-3);
  EXPECT_LT(std::abs(x(1)), 1e-2);
}

TEST(LinearMpc, NeverExceedsItsInputBoundsOnTheAttitudePlant) {
  const StandardMpc mpc = MakeStandardMpc("attitude", 15, true);
  LinearMpc controller(SetupFrom(mpc));
  QuadrotorParameters plant_params = QuadrotorParameters::Thesis790g();
  plant_params.inertia *= 1.2;  // the plant is 20% harder to turn than the model says
  const QuadrotorAttitude plant(plant_params);
  Eigen::VectorXd x = mpc.initial_state;
  const Eigen::VectorXd lo = mpc.problem.input_lower.col(0), hi = mpc.problem.input_upper.col(0);
  int saturated_steps = 0;
  for (int k = 0; k < 400; ++k) {  // 2 s at 200 Hz
    const ControllerOutput& out = controller.Compute(HoldReference(x, mpc.target_state, 15));
    ASSERT_EQ(out.status, ControllerStatus::kOk) << "step " << k;
    ASSERT_TRUE(out.u.allFinite());
    EXPECT_TRUE((out.u.array() >= lo.array() - 1e-9).all()) << "step " << k;
    EXPECT_TRUE((out.u.array() <= hi.array() + 1e-9).all()) << "step " << k;
    saturated_steps +=
        ((out.u - hi).cwiseAbs().minCoeff() < 1e-9 || (out.u - lo).cwiseAbs().minCoeff() < 1e-9);
    x = DiscreteStep<QuadrotorAttitude, double>(plant, QuadrotorAttitude::State(x),
                                                QuadrotorAttitude::Input(out.u), mpc.problem.dt, 5);
  }
  EXPECT_GT(saturated_steps, 5) << "the scenario should push the input bounds";
  EXPECT_LT(x.head<3>().cwiseAbs().maxCoeff(), 0.01);
}

// (4.2) with c~ = B d and u_p = -d: holding the nominal state with u = u* - d costs nothing, so
// that is the optimum; without u_p the input penalty leaves part of d uncountered.
TEST(LinearMpc, TheCompensatingInputCentresTheInputCost) {
  const StandardMpc mpc = MakeStandardMpc("attitude", 15, true);
  const Eigen::Vector3d d(0.01, -0.012, 0.004);  // a torque disturbance inside the input bounds
  AffineModel model = mpc.model;
  model.c = mpc.model.B * d;
  for (const bool compensate : {false, true}) {
    LinearMpc controller(SetupFrom(mpc));
    ASSERT_TRUE(controller.SetAffineModel(model));
    ASSERT_TRUE(
        controller.SetInputCompensation(compensate ? Eigen::VectorXd(-d) : Eigen::VectorXd()));
    const ControllerOutput& out =
        controller.Compute(HoldReference(mpc.x_nominal, mpc.x_nominal, 15));
    ASSERT_EQ(out.status, ControllerStatus::kOk);
    const Eigen::VectorXd applied = out.u - mpc.u_nominal;
    if (compensate) {
      EXPECT_LT((applied + d).cwiseAbs().maxCoeff(), 1e-9) << applied.transpose();
    } else {
      EXPECT_GT((applied + d).cwiseAbs().maxCoeff(), 1e-4) << applied.transpose();
    }
  }
  LinearMpc controller(SetupFrom(mpc));
  EXPECT_THROW(controller.SetInputCompensation(Eigen::VectorXd::Zero(2)), std::invalid_argument);
  EXPECT_THROW(controller.SetInputCompensation(Eigen::Vector3d(NAN, 0, 0)), std::invalid_argument);
}

TEST(LinearMpc, SoftStateConstraintsKeepTheQpFeasibleOutsideTheBounds) {
  const StandardMpc mpc = MakeStandardMpc("attitude", 15, true);
  LinearMpc controller(SetupFrom(mpc));
  Eigen::VectorXd x = mpc.initial_state;
  x(0) = 0.6;   // roll beyond its 0.35 rad bound
  x(3) = 10.0;  // and spinning away from it
  const ControllerOutput& out = controller.Compute(HoldReference(x, mpc.target_state, 15));
  EXPECT_EQ(out.status, ControllerStatus::kOk);
  EXPECT_GT(controller.last_slack().maxCoeff(), 0.0);
  EXPECT_LE(out.u(0), mpc.problem.input_upper(0, 0) + 1e-9);
}

// PD and LQR on the translational quadrotor with rotor drag the controllers do not model:
// hover, then follow a 0.6 m/s line without diverging.
template <class MakeController>
double LineTrackingMaxError(MakeController make) {
  QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const QuadrotorTranslation model(params);
  const double dt = 0.01;
  const int N = 20;
  auto controller = make(model, dt, N);
  const double drag = 0.3;  // N s/m
  Eigen::VectorXd x = Eigen::VectorXd::Zero(6);
  x(2) = 1.0;
  double max_error = 0.0;
  const auto reference_at = [](double t) {
    Eigen::VectorXd r = Eigen::VectorXd::Zero(6);
    r(2) = 1.0;
    const double s = std::max(0.0, t - 2.0);  // hover 2 s, then the line
    r(0) = 0.6 * s;
    r(3) = t > 2.0 ? 0.6 : 0.0;
    return r;
  };
  for (int k = 0; k < 800; ++k) {
    const double t = k * dt;
    ControllerInput in;
    in.x = x;
    const int window = controller->horizon();
    in.reference.resize(6, window);
    for (int j = 0; j < window; ++j) in.reference.col(j) = reference_at(t + (j + 1) * dt);
    in.time = t;
    const ControllerOutput& out = controller->Compute(in);
    EXPECT_TRUE(out.u.allFinite());
    // Plant: the model plus linear drag, integrated finely.
    for (int s = 0; s < 10; ++s) {
      Eigen::Matrix<double, 6, 1> dx = model.Derivative<double>(QuadrotorTranslation::State(x),
                                                                QuadrotorTranslation::Input(out.u));
      dx.tail<3>() -= drag / params.mass * x.tail<3>();
      x += dt / 10 * dx;
    }
    const Eigen::VectorXd r_next = reference_at(t + dt);
    max_error = std::max(max_error, (x.head(3) - r_next.head(3)).norm());
  }
  return max_error;
}

TEST(Baselines, PdHoversAndTracksTheLine) {
  const double err = LineTrackingMaxError([](const QuadrotorTranslation& model, double, int) {
    PdSettings s;
    const double kp = 8.0, kd = 5.0, m = model.parameters().mass;
    s.K = Eigen::MatrixXd::Zero(3, 6);
    s.K.leftCols(3) = kp * m * Eigen::Matrix3d::Identity();
    s.K.rightCols(3) = kd * m * Eigen::Matrix3d::Identity();
    s.u_nominal = model.HoverInput();
    s.input_lower = Eigen::Vector3d(-5, -5, 0);
    s.input_upper = Eigen::Vector3d(5, 5, 15);
    return std::make_unique<PdController>(s);
  });
  EXPECT_LT(err, 0.15);
}

TEST(Baselines, LqrHoversAndTracksTheLine) {
  const double err = LineTrackingMaxError([](const QuadrotorTranslation& model, double dt, int N) {
    const Eigen::VectorXd x_nom = (Eigen::VectorXd(6) << 0, 0, 1, 0, 0, 0).finished();
    LinearMpcSetup setup;
    setup.model =
        LinearizeDiscrete(model, QuadrotorTranslation::State(x_nom), model.HoverInput(), dt);
    Eigen::VectorXd q(6);
    q << 20, 20, 20, 2, 2, 2;
    setup.problem =
        MpcProblem::Uniform(N, dt, q.asDiagonal(), 0.05 * Eigen::MatrixXd::Identity(3, 3),
                            10 * Eigen::MatrixXd(q.asDiagonal()));
    setup.problem.SetInputBounds(Eigen::Vector3d(-5, -5, 0), Eigen::Vector3d(5, 5, 15));
    setup.x_nominal = x_nom;
    setup.u_nominal = model.HoverInput();
    return std::make_unique<FiniteHorizonLqr>(setup);
  });
  EXPECT_LT(err, 0.15);
}

// The command is clamped to the box; the law's own command, outside it, is kept beside it.
TEST(Controller, AClampedCommandKeepsTheCommandBeforeTheClamp) {
  PdSettings s;
  s.K = 100.0 * Eigen::MatrixXd::Identity(2, 2);
  s.u_nominal = Eigen::Vector2d(0.0, 0.5);
  s.input_lower = Eigen::Vector2d(-1.0, -1.0);
  s.input_upper = Eigen::Vector2d(1.0, 1.0);
  PdController pd(s);
  ControllerInput in = HoldReference(Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(0.1, -0.05), 1);
  const ControllerOutput& out = pd.Compute(in);
  ASSERT_EQ(out.status, ControllerStatus::kOk);
  EXPECT_NEAR(out.u_unclamped(0), 10.0, 1e-12);  // K (r - x) = 10: above the box
  EXPECT_NEAR(out.u_unclamped(1), -4.5, 1e-12);  // 0.5 + 100 * (-0.05): below it
  EXPECT_EQ(out.u(0), 1.0);
  EXPECT_EQ(out.u(1), -1.0);
  // Inside the box no clamp acts: the two agree.
  in.reference.col(0) = Eigen::Vector2d(0.004, 0.001);
  const ControllerOutput& inside = pd.Compute(in);
  EXPECT_EQ(inside.u, inside.u_unclamped);
  EXPECT_NEAR(inside.u(0), 0.4, 1e-12);
  // The safe command (here for a bad estimate) has nothing clamped either.
  in.x(0) = std::numeric_limits<double>::quiet_NaN();
  const ControllerOutput& bad = pd.Compute(in);
  EXPECT_EQ(bad.status, ControllerStatus::kBadEstimate);
  EXPECT_EQ(bad.u_unclamped, pd.safe_command());
}

// A controller that never clamps (the QP keeps the box) reports its command as the pre-clamp one.
TEST(Controller, AnUnclampedLawHasTheCommandAsItsPreClampCommand) {
  const StandardMpc mpc = MakeStandardMpc("attitude", 15, true);
  LinearMpc controller(SetupFrom(mpc));
  for (int k = 0; k < 3; ++k) {
    const ControllerOutput& out =
        controller.Compute(HoldReference(mpc.initial_state, mpc.target_state, 15));
    ASSERT_EQ(out.status, ControllerStatus::kOk);
    ASSERT_EQ(out.u_unclamped.size(), out.u.size());
    EXPECT_EQ(out.u_unclamped, out.u);
  }
}

// The finite-horizon LQR saturates its unconstrained optimum: far from the target the optimum
// leaves the box, and u_unclamped shows by how much.
TEST(FiniteHorizonLqr, ReportsItsUnsaturatedOptimum) {
  const StandardMpc mpc = MakeStandardMpc("pendulum", 10, false);
  FiniteHorizonLqr lqr(SetupFrom(mpc));
  const Eigen::VectorXd lo = mpc.problem.input_lower.col(0), hi = mpc.problem.input_upper.col(0);
  const ControllerOutput& out = lqr.Compute(
      HoldReference(Eigen::Vector2d(std::numbers::pi - 1.0, 0.0), mpc.target_state, 10));
  ASSERT_EQ(out.status, ControllerStatus::kOk);
  EXPECT_TRUE((out.u_unclamped.array() > hi.array()).any() ||
              (out.u_unclamped.array() < lo.array()).any())
      << out.u_unclamped.transpose();
  EXPECT_EQ(out.u, out.u_unclamped.cwiseMax(lo).cwiseMin(hi));
}

TEST(Controller, NonFiniteEstimateGivesTheSafeCommand) {
  const StandardMpc mpc = MakeStandardMpc("attitude", 15, true);
  LinearMpc controller(SetupFrom(mpc));
  Eigen::VectorXd x = mpc.initial_state;
  x(2) = std::numeric_limits<double>::quiet_NaN();
  const ControllerOutput& out = controller.Compute(HoldReference(x, mpc.target_state, 15));
  EXPECT_EQ(out.status, ControllerStatus::kBadEstimate);
  EXPECT_TRUE(out.u.allFinite());
  EXPECT_EQ(out.u, controller.safe_command());
  EXPECT_EQ(controller.status_counts()[static_cast<int>(ControllerStatus::kBadEstimate)], 1);
}

// Every entry of the estimate, the reference window and the input reference is checked: one that
// is NaN or infinite gives the safe command, the largest finite values do not.
TEST(Controller, EveryNonFiniteInputEntryGivesTheSafeCommand) {
  const StandardMpc mpc = MakeStandardMpc("attitude", 15, true);
  LinearMpc controller(SetupFrom(mpc));
  ControllerInput in = HoldReference(mpc.initial_state, mpc.target_state, 15);
  in.reference_input = mpc.u_nominal.replicate(1, 15);
  const double inf = std::numeric_limits<double>::infinity();
  long bad_inputs = 0;
  for (Eigen::MatrixXd* part :
       {static_cast<Eigen::MatrixXd*>(nullptr), &in.reference, &in.reference_input}) {
    double* entries = part ? part->data() : in.x.data();
    const Eigen::Index size = part ? part->size() : in.x.size();
    for (Eigen::Index j = 0; j < size; ++j) {
      const double kept = entries[j];
      for (const double bad : {std::numeric_limits<double>::quiet_NaN(), inf, -inf}) {
        entries[j] = bad;
        EXPECT_EQ(controller.Compute(in).status, ControllerStatus::kBadEstimate)
            << "entry " << j << " = " << bad;
        ++bad_inputs;
      }
      entries[j] = kept;
    }
  }
  EXPECT_EQ(controller.status_counts()[static_cast<int>(ControllerStatus::kBadEstimate)],
            bad_inputs);
  in.reference.col(14).setConstant(std::numeric_limits<double>::max());
  in.reference(0, 13) = -std::numeric_limits<double>::max();
  const ControllerOutput& out = controller.Compute(in);
  EXPECT_NE(out.status, ControllerStatus::kBadEstimate) << "finite, however large";
  EXPECT_TRUE(out.u.allFinite());
}

TEST(Controller, WrongSizesAreRejectedWithTheirName) {
  const StandardMpc mpc = MakeStandardMpc("pendulum", 10, true);
  LinearMpc controller(SetupFrom(mpc));
  try {
    controller.Compute(HoldReference(Eigen::Vector2d(0, 0), mpc.target_state, 9));
    FAIL() << "expected an exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("reference"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

// The attitude plant with a constant matched torque disturbance; LQR alone leaves a steady-state
// attitude error, L1 must remove at least 90% of it and estimate the disturbance.
struct DisturbedAttitudeRun {
  double final_error = 0.0;
  Eigen::VectorXd estimate;
};

DisturbedAttitudeRun RunDisturbedAttitude(bool with_l1, const Eigen::Vector3d& disturbance,
                                          double observer_gain = 0.0) {
  const StandardMpc mpc = MakeStandardMpc("attitude", 15, false);
  LinearMpcSetup setup = SetupFrom(mpc);
  setup.problem.SetInputBounds(Eigen::Vector3d::Constant(-1.0), Eigen::Vector3d::Constant(1.0));
  auto lqr = std::make_unique<FiniteHorizonLqr>(setup);
  std::unique_ptr<Controller> controller;
  L1AdaptiveAugmentation* l1 = nullptr;
  if (with_l1) {
    L1AdaptiveSettings s;
    s.model = mpc.model;
    s.x_nominal = mpc.x_nominal;
    s.u_nominal = mpc.u_nominal;
    s.dt = mpc.problem.dt;
    s.cutoff_hz = 8.0;
    s.observer_gain = observer_gain;
    s.input_lower = Eigen::Vector3d::Constant(-1.0);
    s.input_upper = Eigen::Vector3d::Constant(1.0);
    auto aug = std::make_unique<L1AdaptiveAugmentation>(std::move(lqr), s);
    l1 = aug.get();
    controller = std::move(aug);
  } else {
    controller = std::move(lqr);
  }
  QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  params.inertia *= 1.1;
  const QuadrotorAttitude plant(params);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(6);
  for (int k = 0; k < 1000; ++k) {  // 5 s
    const ControllerOutput& out = controller->Compute(HoldReference(x, mpc.target_state, 15));
    const QuadrotorAttitude::Input u = out.u + disturbance;
    x = DiscreteStep<QuadrotorAttitude, double>(plant, QuadrotorAttitude::State(x), u,
                                                mpc.problem.dt, 5);
  }
  DisturbedAttitudeRun r;
  r.final_error = x.head<3>().norm();
  if (l1 != nullptr) r.estimate = l1->input_disturbance_estimate();
  return r;
}

TEST(L1Adaptive, RemovesMostOfTheSteadyStateErrorOfAConstantMatchedDisturbance) {
  const Eigen::Vector3d d(0.02, -0.015, 0.004);  // N m
  const DisturbedAttitudeRun nominal = RunDisturbedAttitude(false, d);
  const DisturbedAttitudeRun adaptive = RunDisturbedAttitude(true, d);
  ASSERT_GT(nominal.final_error, 1e-3) << "the nominal controller should leave an error";
  RecordProperty("nominal_error", std::to_string(nominal.final_error));
  RecordProperty("adaptive_error", std::to_string(adaptive.final_error));
  EXPECT_LE(adaptive.final_error, 0.1 * nominal.final_error);
  // The estimate converges to the true disturbance (the plant's 10% inertia error adds little at
  // rest, where the estimate is measured).
  EXPECT_LT((adaptive.estimate - d).norm(), 0.05 * d.norm());
}

// With the Luenberger law (the observer EPC-Luenberger uses, Sect. 4.2.2) the estimate converges
// more slowly but to the same disturbance.
TEST(L1Adaptive, TheLuenbergerObserverLawAlsoCancelsAConstantDisturbance) {
  const Eigen::Vector3d d(0.02, -0.015, 0.004);
  const DisturbedAttitudeRun nominal = RunDisturbedAttitude(false, d);
  const DisturbedAttitudeRun adaptive = RunDisturbedAttitude(true, d, 0.2);
  EXPECT_LE(adaptive.final_error, 0.1 * nominal.final_error);
  EXPECT_LT((adaptive.estimate - d).norm(), 0.05 * d.norm());
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

// The PD row of Sect. 3.2.1 uses the finite-horizon LQR's first-step gain as a static law: it
// must equal the unconstrained MPC's response to a state offset about the nominal point.
TEST(FirstStepLqrGain, IsTheUnconstrainedMpcsFeedbackOnTheState) {
  const StandardMpc mpc = MakeStandardMpc("attitude", 15, false);
  LinearMpcSetup setup = SetupFrom(mpc);
  const Eigen::Vector3d wide = Eigen::Vector3d::Constant(1e3);
  setup.problem.SetInputBounds(-wide, wide);
  const Eigen::MatrixXd K = FirstStepLqrGain(setup.problem, setup.model);
  ASSERT_EQ(K.rows(), 3);
  ASSERT_EQ(K.cols(), 6);
  FiniteHorizonLqr lqr(setup);
  Eigen::VectorXd delta(6);
  delta << 0.1, -0.05, 0.02, 0.3, -0.2, 0.1;
  const Eigen::VectorXd x = mpc.x_nominal + delta;
  const ControllerOutput& out = lqr.Compute(HoldReference(x, mpc.x_nominal, 15));
  const Eigen::VectorXd expected = mpc.u_nominal - K * delta;
  EXPECT_LT((out.u - expected).cwiseAbs().maxCoeff(), 1e-9 * (1.0 + expected.norm()))
      << out.u.transpose() << " vs " << expected.transpose();
}

}  // namespace
}  // namespace epc
