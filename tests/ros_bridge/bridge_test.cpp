// The ROS bridge without ROS: its controller and plant, stepped in a loop, are `epc run`.
#include "epc_ros/bridge.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "epc/runner/run_log.hpp"
#include "epc/runner/scenario_runner.hpp"

namespace epc_ros {
namespace {

const std::string kScenario =
    std::string(EPC_SOURCE_DIR) + "/scenarios/ch4_ellipse_torque_region.yaml";

ScenarioSelection Selection(std::vector<std::string> overrides = {"duration_s=2"}) {
  ScenarioSelection s;
  s.scenario_path = kScenario;
  s.overrides = std::move(overrides);
  s.has_seed = true;
  s.seed = 3;
  return s;
}

// What the bridges' closed loop produced: the true state per step and the position RMSE.
struct BridgeRun {
  std::vector<std::vector<double>> truth;
  double position_rmse = 0.0;
  long steps = 0;
};

BridgeRun FlyBridges(const ScenarioSelection& selection) {
  ControllerBridge controller(selection);
  PlantBridge plant(selection);
  TrajectoryBridge trajectory(selection);
  const double dt = controller.period_s();
  // Samples at the fastest loop's period: every loop's query time is a sample.
  const int count = static_cast<int>(std::ceil(controller.reference_horizon_s() / dt)) + 2;
  const long steps = std::lround(trajectory.duration_s() / dt);
  BridgeRun run;
  double sq = 0.0;
  for (long k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    const PlantSample& s = plant.sample();
    run.truth.push_back(s.truth);
    const FlatSample ref = trajectory.Sample(t);
    for (int i = 0; i < 3; ++i)
      sq += std::pow(s.truth[static_cast<std::size_t>(i)] - ref.position[i], 2);
    const ControllerCommand c =
        controller.Step(t, s.estimate, s.covariance, trajectory.Window(t, dt, count));
    EXPECT_TRUE(c.status == CommandStatus::kOk || c.status == CommandStatus::kIntermediate)
        << "step " << k << ": " << ToString(c.status) << " " << c.message;
    plant.Step(c.u, dt);
  }
  run.steps = steps;
  run.position_rmse = std::sqrt(sq / static_cast<double>(steps));
  return run;
}

TEST(RosBridgeTest, ControllerAndPlantInALoopReproduceEpcRun) {
  const ScenarioSelection selection = Selection();
  epc::RunOptions o;
  o.progress = false;
  o.has_seed = true;
  o.seed = selection.seed;
  o.overrides = selection.overrides;
  o.out_dir = std::string(EPC_BINARY_DIR) + "/ros_bridge_tests/epc_run";
  epc::RunLog log;
  o.log_out = &log;
  const epc::RunReport report = epc::RunScenario(kScenario, o);
  ASSERT_EQ(report.metrics.at("aborted"), 0.0);

  const BridgeRun run = FlyBridges(selection);
  ASSERT_EQ(static_cast<std::size_t>(run.steps), log.rows());
  // The same code on the same numbers: the only difference is the reference window, whose
  // Hermite interpolant is evaluated at its own samples (t0 + i dt against t + (j + 1) h, equal up
  // to rounding). 1e-9 m leaves room for that rounding carried through 400 steps.
  const std::vector<std::string> names = {"px", "py", "pz", "roll", "pitch", "yaw"};
  const std::vector<int> index = {0, 1, 2, 6, 7, 8};
  double worst = 0.0;
  for (std::size_t r = 0; r < log.rows(); ++r) {
    for (std::size_t i = 0; i < names.size(); ++i) {
      const double d = std::abs(run.truth[r][static_cast<std::size_t>(index[i])] -
                                log.At(r, log.Index(names[i])));
      worst = std::max(worst, d);
    }
  }
  EXPECT_LE(worst, 1e-9);
  EXPECT_NEAR(run.position_rmse, report.metrics.at("position_rmse_m"), 1e-9);
  EXPECT_GT(run.position_rmse, 0.0);
}

TEST(RosBridgeTest, ANonFiniteEstimateGivesTheSafeCommandAndSaysSo) {
  const ScenarioSelection selection = Selection();
  ControllerBridge controller(selection);
  PlantBridge plant(selection);
  TrajectoryBridge trajectory(selection);
  std::vector<double> x = plant.sample().estimate;
  x[7] = std::numeric_limits<double>::quiet_NaN();
  const ControllerCommand c = controller.Step(0.0, x, {}, trajectory.Window(0.0, 0.005, 60));
  EXPECT_EQ(c.status, CommandStatus::kBadEstimate);
  EXPECT_EQ(c.u, controller.safe_command());
  EXPECT_EQ(controller.steps(), 0);  // the controller did not run

  const ControllerCommand wrong_size =
      controller.Step(0.0, {1.0, 2.0}, {}, trajectory.Window(0.0, 0.005, 60));
  EXPECT_EQ(wrong_size.status, CommandStatus::kBadEstimate);
}

TEST(RosBridgeTest, NoReferenceGivesTheSafeCommand) {
  ControllerBridge controller(Selection());
  PlantBridge plant(Selection());
  const ControllerCommand c = controller.Step(0.0, plant.sample().estimate, {}, {});
  EXPECT_EQ(c.status, CommandStatus::kNoReference);
  EXPECT_EQ(c.u, controller.safe_command());
}

TEST(RosBridgeTest, TheSafeCommandIsTheHoverInput) {
  ControllerBridge controller(Selection());
  ASSERT_EQ(controller.safe_command().size(), 4u);
  EXPECT_GT(controller.safe_command()[0], 0.0);  // thrust
  EXPECT_EQ(controller.loop_names(), (std::vector<std::string>{"outer", "inner"}));
  EXPECT_DOUBLE_EQ(controller.period_s(), 0.005);
}

TEST(RosBridgeTest, AnUnknownLoopNamesTheLoops) {
  try {
    ControllerBridge controller(Selection(), "middle");
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("'middle'"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("outer, inner"));
  }
}

TEST(RosBridgeTest, AnUnknownControllerNamesItAndTheKnownOnes) {
  try {
    ControllerBridge controller(Selection({"control.inner.controller=no_such_law"}));
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("no_such_law"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("epc"));
  }
}

TEST(RosBridgeTest, AMalformedOverrideNamesTheKey) {
  EXPECT_THAT([] { PlantBridge plant(Selection({"plant.motor_time_constant_s=fast"})); },
              ::testing::ThrowsMessage<std::invalid_argument>(
                  ::testing::HasSubstr("motor_time_constant_s")));
}

}  // namespace
}  // namespace epc_ros
