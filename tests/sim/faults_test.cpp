// Plant-side fault models (issue 13, item 12): a timed wind gust, single-motor failures and the
// ground.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "epc/sim/disturbances.hpp"
#include "epc/sim/quadrotor_plant.hpp"
#include "testing/matchers.hpp"

namespace epc {
namespace {

using testing::MatrixNear;

// Succeeds when `f` throws std::invalid_argument whose message contains `field`.
::testing::AssertionResult ThrowsNaming(const std::function<void()>& f, const std::string& field) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    if (std::string(e.what()).find(field) != std::string::npos) {
      return ::testing::AssertionSuccess();
    }
    return ::testing::AssertionFailure()
           << "message \"" << e.what() << "\" does not name \"" << field << "\"";
  }
  return ::testing::AssertionFailure()
         << "no std::invalid_argument thrown (expected \"" << field << "\")";
}

WindGust::Settings GustSettings() {
  WindGust::Settings s;
  s.velocity = Eigen::Vector3d(3.0, -1.0, 0.5);
  s.t_begin = 1.0;
  s.duration = 2.0;
  s.ramp = 0.5;
  return s;
}

TEST(WindGust, IsZeroOutsideItsWindowAndTheFullGustInTheMiddle) {
  const WindGust gust(GustSettings());
  const Eigen::Vector3d w = GustSettings().velocity;
  for (const double t : {-1e9, 0.0, 0.999999, 3.0, 3.5, 1e9}) {
    EXPECT_EQ(gust.Velocity(t), Eigen::Vector3d::Zero()) << "t = " << t;
  }
  EXPECT_EQ(gust.Velocity(1.0), Eigen::Vector3d::Zero());  // the ramp starts at zero
  for (const double t : {1.5, 2.0, 2.5}) EXPECT_EQ(gust.Velocity(t), w) << "t = " << t;
  EXPECT_TRUE(MatrixNear(gust.Velocity(1.25), 0.5 * w, 1e-15));  // half-way up the ramp
  EXPECT_TRUE(MatrixNear(gust.Velocity(2.75), 0.5 * w, 1e-15));  // half-way down

  // As a disturbance: adds to the wind, nothing else.
  DisturbanceEffect effect;
  effect.wind_velocity = Eigen::Vector3d(1.0, 0.0, 0.0);
  gust.Accumulate(RigidBodySample{}, 2.0, &effect);
  EXPECT_EQ(effect.wind_velocity, w + Eigen::Vector3d(1.0, 0.0, 0.0));
  EXPECT_EQ(effect.force, Eigen::Vector3d::Zero());
  EXPECT_EQ(effect.torque, Eigen::Vector3d::Zero());
}

TEST(WindGust, IsContinuousWithARampAndAStepWithout) {
  const WindGust smooth(GustSettings());
  const double h = 1e-5, r = GustSettings().ramp;
  // |ds/dt| <= pi / (2 t_r): no jump anywhere, including the window's ends.
  double worst_jump = 0.0;
  for (double t = 0.9; t < 3.1; t += h) {
    worst_jump = std::max(worst_jump, std::abs(smooth.Envelope(t + h) - smooth.Envelope(t)));
  }
  EXPECT_LE(worst_jump, std::numbers::pi / (2.0 * r) * h * (1.0 + 1e-6));
  EXPECT_LT(smooth.Envelope(1.0 + 1e-6), 1e-10);
  EXPECT_LT(smooth.Envelope(3.0 - 1e-6), 1e-10);

  WindGust::Settings s = GustSettings();
  s.ramp = 0.0;
  const WindGust step(s);
  EXPECT_EQ(step.Envelope(1.0), 1.0);
  EXPECT_EQ(step.Envelope(std::nextafter(1.0, 0.0)), 0.0);
  EXPECT_EQ(step.Envelope(std::nextafter(3.0, 0.0)), 1.0);
  EXPECT_EQ(step.Envelope(3.0), 0.0);

  s.ramp = 1.0;  // 2 ramp = duration: a raised-cosine pulse, full only at its centre
  const WindGust pulse(s);
  EXPECT_EQ(pulse.Envelope(2.0), 1.0);
  EXPECT_NEAR(pulse.Envelope(1.5), 0.5, 1e-15);
}

TEST(WindGust, HoveringPlantDriftsDownwindOnlyDuringTheGust) {
  QuadrotorParameters params;
  QuadrotorPlantSettings settings = QuadrotorPlantSettings::Ideal(params);
  settings.rotor_drag = Eigen::Vector3d(0.2, 0.2, 0.05);  // wind needs drag to push
  QuadrotorPlant plant(settings);
  WindGust::Settings gust;
  gust.velocity = Eigen::Vector3d(2.0, 0.0, 0.0);
  gust.t_begin = 0.5;
  gust.duration = 1.0;
  gust.ramp = 0.2;
  plant.AddDisturbance(std::make_unique<WindGust>(gust));
  plant.Reset(Quadrotor::State::Zero());
  const Quadrotor::Input hover(params.HoverThrust(), 0.0, 0.0, 0.0);
  double previous_vx = 0.0;
  for (int k = 0; k < 250; ++k) {
    ASSERT_EQ(plant.Step(hover, 0.01), PlantStatus::kOk);
    const double t = plant.time();
    const Quadrotor::State& x = plant.state();
    const double vx = x(QuadrotorIndex::kVelocity);
    if (t <= 0.5 + 1e-9) {  // before the gust: at rest
      EXPECT_NEAR(x(0), 0.0, 1e-12) << "t = " << t;
      EXPECT_NEAR(vx, 0.0, 1e-12) << "t = " << t;
    } else if (t <= 1.3 + 1e-9) {  // rising and full gust: accelerating downwind
      EXPECT_GT(vx, previous_vx) << "t = " << t;
    } else if (t <= 1.5 + 1e-9) {  // falling gust: pushed while the air is faster
      const double wind = plant.CurrentDisturbance().wind_velocity(0);
      if (wind > vx + 1e-3) {
        EXPECT_GT(vx, previous_vx) << "t = " << t;
      }
      EXPECT_GT(vx, 0.0);
    } else {  // after: drag slows the drift
      EXPECT_LT(vx, previous_vx) << "t = " << t;
      EXPECT_GT(vx, 0.0) << "t = " << t;
    }
    if (std::abs(t - 1.0) < 1e-9) {
      EXPECT_TRUE(MatrixNear(plant.CurrentDisturbance().wind_velocity, gust.velocity, 1e-12));
    }
    // Only along the wind: no sideways drift, the attitude stays level.
    EXPECT_NEAR(x(1), 0.0, 1e-12);
    EXPECT_TRUE(
        MatrixNear(x.segment<3>(QuadrotorIndex::kAttitude), Eigen::Vector3d::Zero(), 1e-12));
    previous_vx = vx;
  }
  EXPECT_GT(plant.state()(0), 0.05);
  EXPECT_EQ(plant.CurrentDisturbance().wind_velocity, Eigen::Vector3d::Zero());
}

// Runs `settings` over a manoeuvre with varying torques (and a wind) and returns the states.
std::vector<Quadrotor::State> Fly(const QuadrotorPlantSettings& settings, int steps) {
  QuadrotorPlant plant(settings);
  plant.AddDisturbance(std::make_unique<UniformWind>(Eigen::Vector3d(1.0, 0.5, 0.0)));
  plant.Reset(Quadrotor::State::Zero());
  std::vector<Quadrotor::State> states;
  for (int k = 0; k < steps; ++k) {
    const double t = 0.01 * k;
    const Quadrotor::Input u(settings.parameters.HoverThrust() + 0.5 * std::sin(3.0 * t),
                             0.02 * std::sin(5.0 * t), -0.01 * std::cos(4.0 * t), 0.005);
    EXPECT_EQ(plant.Step(u, 0.01), PlantStatus::kOk);
    states.push_back(plant.state());
  }
  return states;
}

TEST(QuadrotorMotorFailure, FullRemainingThrustChangesNothing) {
  const QuadrotorPlantSettings healthy = QuadrotorPlantSettings::Thesis790g();
  QuadrotorPlantSettings failing = healthy;
  failing.motor_failures = {{0.3, 2, 1.0}, {0.6, 0, 1.0}};
  const auto a = Fly(healthy, 100), b = Fly(failing, 100);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_TRUE(a[k] == b[k]) << "step " << k << ": not bit-identical";  // exactly
  }
}

TEST(QuadrotorMotorFailure, MixerAndAllocationAreInverse) {
  const QuadrotorRotorGeometry g;
  EXPECT_TRUE(MatrixNear(g.Mixer() * g.Allocation(), Eigen::Matrix4d::Identity(), 1e-12));
  // Equal rotor thrusts: pure collective thrust.
  EXPECT_TRUE(MatrixNear(g.Mixer() * Eigen::Vector4d::Constant(2.0),
                         Eigen::Vector4d(8.0, 0.0, 0.0, 0.0), 1e-15));
}

TEST(QuadrotorMotorFailure, HoverCommandLosesThrustAndGainsTheMixersTorques) {
  const QuadrotorParameters params;
  const double hover = params.HoverThrust(), remaining = 0.4, lost = (1.0 - remaining) * hover / 4;
  const QuadrotorRotorGeometry g;
  const double d = g.arm_length / std::sqrt(2.0), k = g.yaw_torque_coefficient;
  // Sign of [tau_x, tau_y, tau_z] when rotor i weakens: minus its mixer column. E.g. rotor 0
  // (front-left, clockwise) weakens: the left side and the nose drop (tau_x < 0, tau_y > 0) and
  // its clockwise drag torque is missing (tau_z < 0).
  const int sign[4][3] = {{-1, 1, -1}, {-1, -1, 1}, {1, -1, -1}, {1, 1, 1}};
  for (int rotor = 0; rotor < 4; ++rotor) {
    SCOPED_TRACE("rotor " + std::to_string(rotor));
    QuadrotorPlantSettings settings = QuadrotorPlantSettings::Ideal(params);
    settings.motor_failures = {{0.0, rotor, remaining}};
    QuadrotorPlant plant(settings);
    ASSERT_EQ(plant.Step(Quadrotor::Input(hover, 0.0, 0.0, 0.0), 0.001), PlantStatus::kOk);
    const Quadrotor::Input produced = plant.ProducedWrench();
    const Eigen::Vector4d expected(hover - lost, sign[rotor][0] * d * lost,
                                   sign[rotor][1] * d * lost, sign[rotor][2] * k * lost);
    EXPECT_TRUE(MatrixNear(produced, expected, 1e-12));
    EXPECT_EQ(plant.rotor_thrust_scale()(rotor), remaining);
    EXPECT_EQ(plant.rotor_thrust_scale().sum(), 3.0 + remaining);
    // The rigid body feels it: angular and vertical accelerations of those signs.
    const Quadrotor::State dx = plant.CurrentDerivative();
    for (int axis = 0; axis < 3; ++axis) {
      EXPECT_GT(sign[rotor][axis] * dx(QuadrotorIndex::kBodyRate + axis), 0.0) << "axis " << axis;
    }
    EXPECT_LT(dx(QuadrotorIndex::kVelocity + 2), -1.0);
  }
}

TEST(QuadrotorMotorFailure, TakesEffectAtItsTimeNotBefore) {
  const QuadrotorParameters params;
  const Quadrotor::Input hover(params.HoverThrust(), 0.0, 0.0, 0.0);
  const QuadrotorPlantSettings healthy_settings = QuadrotorPlantSettings::Ideal(params);
  QuadrotorPlantSettings settings = healthy_settings;
  settings.motor_failures = {{0.5, 1, 0.8}};
  QuadrotorPlant healthy(healthy_settings), failing(settings);
  for (int k = 0; k < 80; ++k) {
    ASSERT_EQ(healthy.Step(hover, 0.01), PlantStatus::kOk);
    ASSERT_EQ(failing.Step(hover, 0.01), PlantStatus::kOk);
    if (failing.time() <= 0.5 + 1e-9) {  // the step ending at 0.5 s is still healthy
      ASSERT_TRUE(failing.state() == healthy.state()) << "t = " << failing.time();
      ASSERT_EQ(failing.ProducedWrench(), hover) << "t = " << failing.time();
    } else {
      ASSERT_EQ(failing.rotor_thrust_scale()(1), 0.8) << "t = " << failing.time();
      ASSERT_FALSE(failing.state() == healthy.state()) << "t = " << failing.time();
    }
  }
  // Rotor 1 (rear-left) is weak: the vehicle rolls left-side down and sinks.
  EXPECT_LT(failing.state()(QuadrotorIndex::kAttitude), 0.0);
  EXPECT_LT(failing.state()(2), 0.0);
}

TEST(QuadrotorMotorFailure, ResetRestoresTheHealthyMotors) {
  const QuadrotorParameters params;
  const Quadrotor::Input hover(params.HoverThrust(), 0.0, 0.0, 0.0);
  QuadrotorPlantSettings settings = QuadrotorPlantSettings::Ideal(params);
  settings.motor_failures = {{0.2, 3, 0.5}};
  QuadrotorPlant plant(settings), healthy(QuadrotorPlantSettings::Ideal(params));
  for (int k = 0; k < 30; ++k) ASSERT_EQ(plant.Step(hover, 0.01), PlantStatus::kOk);
  ASSERT_EQ(plant.rotor_thrust_scale()(3), 0.5);

  plant.Reset(Quadrotor::State::Zero());
  EXPECT_EQ(plant.rotor_thrust_scale(), Eigen::Vector4d::Ones());
  EXPECT_EQ(plant.ProducedWrench(), hover);
  for (int k = 0; k < 30; ++k) {
    ASSERT_EQ(plant.Step(hover, 0.01), PlantStatus::kOk);
    ASSERT_EQ(healthy.Step(hover, 0.01), PlantStatus::kOk);
    if (plant.time() <= 0.2 + 1e-9) {
      ASSERT_TRUE(plant.state() == healthy.state()) << "t = " << plant.time();
    }
  }
  EXPECT_EQ(plant.rotor_thrust_scale()(3), 0.5);  // and it fails again on schedule
}

TEST(QuadrotorMotorFailure, ALaterFailureOfTheSameRotorReplacesTheEarlier) {
  const QuadrotorParameters params;
  const Quadrotor::Input hover(params.HoverThrust(), 0.0, 0.0, 0.0);
  QuadrotorPlantSettings settings = QuadrotorPlantSettings::Ideal(params);
  settings.motor_failures = {{0.05, 2, 0.3}, {0.05, 0, 0.7}, {0.1, 2, 1.0}};
  QuadrotorPlant plant(settings);
  for (int k = 0; k < 8; ++k) ASSERT_EQ(plant.Step(hover, 0.01), PlantStatus::kOk);
  EXPECT_EQ(plant.rotor_thrust_scale(), Eigen::Vector4d(0.7, 1.0, 0.3, 1.0));
  for (int k = 0; k < 4; ++k) ASSERT_EQ(plant.Step(hover, 0.01), PlantStatus::kOk);
  EXPECT_EQ(plant.rotor_thrust_scale(), Eigen::Vector4d(0.7, 1.0, 1.0, 1.0));
}

Quadrotor::State OneMetreUp() {
  Quadrotor::State x = Quadrotor::State::Zero();
  x(2) = 1.0;
  return x;
}

TEST(QuadrotorGround, ADropWithZeroThrustCrashesOnceBelowTheGround) {
  QuadrotorPlantSettings settings = QuadrotorPlantSettings::Ideal(QuadrotorParameters{});
  settings.ground_height = 0.0;
  QuadrotorPlant plant(settings);
  plant.Reset(OneMetreUp());
  PlantStatus status = PlantStatus::kOk;
  int steps = 0;
  while (status == PlantStatus::kOk && steps < 100) {
    const double z_before = plant.state()(2);
    status = plant.Step(Quadrotor::Input::Zero(), 0.01);
    ++steps;
    if (status == PlantStatus::kOk) {
      EXPECT_GE(plant.state()(2), 0.0) << "kOk below the ground at t = " << plant.time();
    } else {
      EXPECT_GE(z_before, 0.0);
    }
  }
  ASSERT_EQ(status, PlantStatus::kCrashed);
  EXPECT_STREQ(ToString(status), "crashed");
  // Free fall from 1 m reaches the ground after sqrt(2 / g) = 0.4516 s: the step ending at 0.46 s.
  EXPECT_EQ(steps, 46);
  EXPECT_LT(plant.state()(2), 0.0);  // the crashed state is published
  EXPECT_EQ(plant.status(), PlantStatus::kCrashed);

  // Stuck until Reset: the state and time stay where the crash left them.
  const Quadrotor::State crashed = plant.state();
  const double t_crash = plant.time();
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(plant.Step(Quadrotor::Input(10.0, 0, 0, 0), 0.01), PlantStatus::kCrashed);
  }
  EXPECT_TRUE(plant.state() == crashed);
  EXPECT_EQ(plant.time(), t_crash);

  plant.Reset(OneMetreUp());
  EXPECT_EQ(plant.status(), PlantStatus::kOk);
  EXPECT_EQ(plant.Step(Quadrotor::Input::Zero(), 0.01), PlantStatus::kOk);
}

TEST(QuadrotorGround, WithoutGroundTheVehicleJustFalls) {
  QuadrotorPlantSettings settings = QuadrotorPlantSettings::Ideal(QuadrotorParameters{});
  EXPECT_EQ(settings.ground_height, -std::numeric_limits<double>::infinity());
  QuadrotorPlant plant(settings);
  plant.Reset(OneMetreUp());
  for (int k = 0; k < 100; ++k) {
    ASSERT_EQ(plant.Step(Quadrotor::Input::Zero(), 0.01), PlantStatus::kOk);
  }
  EXPECT_NEAR(plant.state()(2), 1.0 - 0.5 * 9.81 * 1.0, 1e-9);
  EXPECT_EQ(plant.status(), PlantStatus::kOk);
}

TEST(FaultSettings, ValidationErrorsNameTheField) {
  const auto gust = [](auto edit) {
    return [edit] {
      WindGust::Settings s = GustSettings();
      edit(s);
      WindGust{s};
    };
  };
  EXPECT_NO_THROW(gust([](WindGust::Settings&) {})());
  EXPECT_TRUE(
      ThrowsNaming(gust([](auto& s) { s.velocity(1) = NAN; }), "WindGust.Settings.velocity"));
  EXPECT_TRUE(
      ThrowsNaming(gust([](auto& s) { s.t_begin = INFINITY; }), "WindGust.Settings.t_begin"));
  EXPECT_TRUE(ThrowsNaming(gust([](auto& s) { s.duration = 0.0; }), "WindGust.Settings.duration"));
  EXPECT_TRUE(
      ThrowsNaming(gust([](auto& s) { s.duration = INFINITY; }), "WindGust.Settings.duration"));
  EXPECT_TRUE(ThrowsNaming(gust([](auto& s) { s.ramp = -0.1; }), "WindGust.Settings.ramp"));
  EXPECT_TRUE(ThrowsNaming(gust([](auto& s) { s.ramp = 1.01; }), "WindGust.Settings.ramp"));

  const auto plant = [](auto edit) {
    return [edit] {
      QuadrotorPlantSettings s;
      edit(s);
      QuadrotorPlant{s};
    };
  };
  using S = QuadrotorPlantSettings;
  EXPECT_NO_THROW(plant([](S& s) { s.motor_failures = {{1.0, 3, 0.0}, {1.0, 0, 1.0}}; })());
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) {
                             s.motor_failures = {{1.0, 4, 0.0}};
                           }),
                           "motor_failures[0].rotor"));
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) {
                             s.motor_failures = {{1.0, -1, 0.0}};
                           }),
                           "motor_failures[0].rotor"));
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) {
                             s.motor_failures = {{0.0, 0, 0.0}, {1.0, 0, 1.5}};
                           }),
                           "motor_failures[1].remaining"));
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) {
                             s.motor_failures = {{1.0, 0, -0.1}};
                           }),
                           "motor_failures[0].remaining"));
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) {
                             s.motor_failures = {{1.0, 0, NAN}};
                           }),
                           "motor_failures[0].remaining"));
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) {
                             s.motor_failures = {{NAN, 0, 0.0}};
                           }),
                           "motor_failures[0].time"));
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) {
                             s.motor_failures = {{2.0, 0, 0.0}, {1.0, 1, 0.0}};
                           }),
                           "motor_failures must be sorted"));
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) { s.rotor_geometry.arm_length = 0.0; }),
                           "QuadrotorRotorGeometry.arm_length"));
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) { s.rotor_geometry.yaw_torque_coefficient = NAN; }),
                           "QuadrotorRotorGeometry.yaw_torque_coefficient"));
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) { s.ground_height = NAN; }), "ground_height"));
  EXPECT_TRUE(ThrowsNaming(plant([](S& s) { s.ground_height = INFINITY; }), "ground_height"));
  EXPECT_NO_THROW(plant([](S& s) { s.ground_height = -2.0; })());
}

}  // namespace
}  // namespace epc
