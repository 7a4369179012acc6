// The controller plug-ins through pluginlib's own ClassLoader, as epc_controller_node loads them:
// the plug-in description exports every registry controller, a plug-in loaded by name runs the
// scenario's loop structure exactly as ControllerBridge does, and bad names fail naming them.
#include "epc_ros/controller_plugin.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <pluginlib/class_loader.hpp>
#include <string>
#include <vector>

#include "epc_ros/bridge.hpp"

namespace epc_ros {
namespace {

using Loader = pluginlib::ClassLoader<ControllerPlugin>;
using ::testing::HasSubstr;

const std::string kScenarios = std::string(EPC_SOURCE_DIR) + "/scenarios/";

class ControllerPluginTest : public ::testing::Test {
 protected:
  // pluginlib finds the package (and its plug-in description) on ROS_PACKAGE_PATH.
  static void SetUpTestSuite() {
    setenv("ROS_PACKAGE_PATH", EPC_ROS_PACKAGE_PATH, 1);
    setenv("ROS_HOME", EPC_ROS_TEST_HOME, 1);
  }
  Loader loader_{"epc_ros", kControllerPluginBase};
};

ScenarioSelection Quadrotor() {
  ScenarioSelection s;
  s.scenario_path = kScenarios + "ch4_ellipse_torque_region.yaml";
  s.overrides = {"duration_s=2"};
  s.has_seed = true;
  s.seed = 3;
  return s;
}

ScenarioSelection LineSpeedRamp() {
  ScenarioSelection s;
  s.scenario_path = kScenarios + "ch3_line_speed_ramp.yaml";
  s.overrides = {"duration_s=1"};
  return s;
}

TEST_F(ControllerPluginTest, TheDescriptionExportsEveryRegistryController) {
  std::vector<std::string> declared = loader_.getDeclaredClasses();
  std::sort(declared.begin(), declared.end());
  std::vector<std::string> expected;
  for (const std::string& name : RegisteredControllers()) expected.push_back("epc_ros/" + name);
  EXPECT_EQ(declared, expected);
}

// The plug-in named "epc_ros/epc" on ch4's inner loop (already EPC) is ControllerBridge itself:
// the same commands, statuses and database, step for step, from the same estimates.
TEST_F(ControllerPluginTest, APluginLoadedByNameRunsTheScenarioAsTheBridgeDoes) {
  pluginlib::UniquePtr<ControllerPlugin> plugin = loader_.createUniqueInstance("epc_ros/epc");
  ASSERT_TRUE(plugin);
  EXPECT_EQ(plugin->controller_name(), "epc");
  plugin->Initialize(Quadrotor(), "");
  EXPECT_EQ(plugin->loop(), "inner");
  EXPECT_EQ(plugin->plant_type(), "quadrotor");
  ControllerBridge direct(Quadrotor());
  PlantBridge plant(Quadrotor());
  TrajectoryBridge trajectory(Quadrotor());
  const double dt = plugin->period_s();
  ASSERT_DOUBLE_EQ(dt, direct.period_s());
  const int count = static_cast<int>(std::ceil(plugin->reference_horizon_s() / dt)) + 2;
  for (long k = 0; k < 200; ++k) {
    const double t = static_cast<double>(k) * dt;
    const PlantSample& s = plant.sample();
    const std::vector<FlatSample> window = trajectory.Window(t, dt, count);
    const ControllerCommand a = plugin->Step(t, s.estimate, s.covariance, window);
    const ControllerCommand b = direct.Step(t, s.estimate, s.covariance, window);
    ASSERT_EQ(a.u, b.u) << "step " << k;
    ASSERT_EQ(a.status, b.status) << "step " << k;
    ASSERT_EQ(a.controller_index, b.controller_index) << "step " << k;
    plant.Step(a.u, dt);
  }
  EXPECT_EQ(plugin->steps(), 200);
  EXPECT_GT(plugin->database_size(), 0);
  EXPECT_EQ(plugin->database_size(), direct.database_size());
}

// ch3_line_speed_ramp's loop runs linear MPC; the EPC plug-in replaces it on the same settings
// (horizon, step, weights, state bounds: the QP (4.3) is the same), and EPC's database fills.
TEST_F(ControllerPluginTest, APluginReplacesTheLoopsController) {
  pluginlib::UniquePtr<ControllerPlugin> plugin = loader_.createUniqueInstance("epc_ros/epc");
  plugin->Initialize(LineSpeedRamp(), "");
  EXPECT_EQ(plugin->loop(), "loop");
  EXPECT_EQ(plugin->database_size(), 0);
  PlantBridge plant(LineSpeedRamp());
  TrajectoryBridge trajectory(LineSpeedRamp());
  const double dt = plugin->period_s();
  const int count = static_cast<int>(std::ceil(plugin->reference_horizon_s() / dt)) + 2;
  for (long k = 0; k < 100; ++k) {
    const double t = static_cast<double>(k) * dt;
    const PlantSample& s = plant.sample();
    const ControllerCommand c =
        plugin->Step(t, s.estimate, s.covariance, trajectory.Window(t, dt, count));
    ASSERT_NE(c.status, CommandStatus::kError) << c.message;
    plant.Step(c.u, dt);
  }
  EXPECT_GT(plugin->database_size(), 0);
  // EPC does not take Robust EPC's settings (ch5_ground_robot's row): the error names the key.
  ScenarioSelection robust;
  robust.scenario_path = kScenarios + "ch5_ground_robot.yaml";
  pluginlib::UniquePtr<ControllerPlugin> mismatched = loader_.createUniqueInstance("epc_ros/epc");
  try {
    mismatched->Initialize(robust, "");
    FAIL() << "EPC accepted Robust EPC's settings";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("alpha"));
  }
}

TEST_F(ControllerPluginTest, AnUnknownPluginNamesItAndTheDeclaredOnes) {
  try {
    loader_.createUniqueInstance("epc_ros/no_such_controller");
    FAIL() << "loaded an undeclared plug-in";
  } catch (const pluginlib::PluginlibException& e) {
    EXPECT_THAT(e.what(), HasSubstr("epc_ros/no_such_controller"));
    EXPECT_THAT(e.what(), HasSubstr("epc_ros/robust_epc"));
  }
}

TEST_F(ControllerPluginTest, AnUnknownLoopNamesTheLoops) {
  pluginlib::UniquePtr<ControllerPlugin> plugin = loader_.createUniqueInstance("epc_ros/epc");
  try {
    plugin->Initialize(Quadrotor(), "middle");
    FAIL() << "accepted an unknown loop";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("middle"));
    EXPECT_THAT(e.what(), HasSubstr("outer, inner"));
  }
}

// The database survives a save and a load into a fresh plug-in (the node's services).
TEST_F(ControllerPluginTest, TheDatabaseSavesAndLoadsThroughThePlugin) {
  pluginlib::UniquePtr<ControllerPlugin> first = loader_.createUniqueInstance("epc_ros/epc");
  first->Initialize(Quadrotor(), "inner");
  PlantBridge plant(Quadrotor());
  TrajectoryBridge trajectory(Quadrotor());
  const double dt = first->period_s();
  const int count = static_cast<int>(std::ceil(first->reference_horizon_s() / dt)) + 2;
  for (long k = 0; k < 200; ++k) {
    const double t = static_cast<double>(k) * dt;
    const PlantSample& s = plant.sample();
    plant.Step(first->Step(t, s.estimate, s.covariance, trajectory.Window(t, dt, count)).u, dt);
  }
  ASSERT_GT(first->database_size(), 0);
  const std::string path = std::string(EPC_ROS_TEST_HOME) + "/plugin_database.json";
  std::remove(path.c_str());
  first->SaveDatabase(path);
  pluginlib::UniquePtr<ControllerPlugin> second = loader_.createUniqueInstance("epc_ros/epc");
  second->Initialize(Quadrotor(), "inner");
  EXPECT_EQ(second->database_size(), 0);
  second->LoadDatabase(path);
  EXPECT_EQ(second->database_size(), first->database_size());
  // The outer loop's database has another model: refused, naming the problem.
  pluginlib::UniquePtr<ControllerPlugin> outer = loader_.createUniqueInstance("epc_ros/epc");
  outer->Initialize(Quadrotor(), "outer");
  EXPECT_THROW(outer->LoadDatabase(path), std::invalid_argument);
  EXPECT_EQ(outer->database_size(), 0);
}

// Linear MPC (ch3_line_speed_ramp's own row) keeps no database: size -1, and saving says so.
TEST_F(ControllerPluginTest, AControllerWithoutADatabaseSaysSo) {
  pluginlib::UniquePtr<ControllerPlugin> plugin =
      loader_.createUniqueInstance("epc_ros/linear_mpc");
  plugin->Initialize(LineSpeedRamp(), "");
  EXPECT_EQ(plugin->database_size(), -1);
  try {
    plugin->SaveDatabase(std::string(EPC_ROS_TEST_HOME) + "/none.json");
    FAIL() << "saved a database that does not exist";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("'linear_mpc' keeps no experience database"));
  }
}

}  // namespace
}  // namespace epc_ros
