// The fault scenarios (gust, motor failure, sensor dropout, the ground): the controllers' commands
// stay finite and inside the actuator box, and each outcome is what the fault implies.
#include <gtest/gtest.h>

#include <cmath>

#include "epc/models/quadrotor_parameters.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "runner/testing_scenarios.hpp"

namespace epc {
namespace {

RunReport RunFault(const std::string& scenario, const std::string& variant,
                   std::vector<std::string> overrides = {}) {
  RunOptions o;
  o.progress = false;
  o.variant = variant;
  o.overrides = std::move(overrides);
  o.out_dir = std::string(EPC_BINARY_DIR) + "/runner_tests/fault_" + scenario + "_" + variant;
  return RunScenario(std::string(EPC_SOURCE_DIR) + "/scenarios/" + scenario + ".yaml", o);
}

void ExpectCommandsFiniteAndInTheBox(const RunReport& r) {
  const auto log = testing::ReadLog(r.out_dir + "/log.csv");
  const QuadrotorParameters p = QuadrotorParameters::Thesis790g();
  const char* torques[3] = {"tau_x", "tau_y", "tau_z"};
  ASSERT_FALSE(log.at("thrust").empty());
  for (double f : log.at("thrust")) {
    ASSERT_TRUE(std::isfinite(f));
    ASSERT_GE(f, p.thrust_min - 1e-12);
    ASSERT_LE(f, p.thrust_max + 1e-12);
  }
  for (int a = 0; a < 3; ++a) {
    for (double t : log.at(torques[a])) {
      ASSERT_TRUE(std::isfinite(t));
      ASSERT_LE(std::abs(t), p.torque_max(a) + 1e-12) << torques[a];
    }
  }
}

TEST(FaultScenarios, AGustPushesTheVehicleAwayAndItRecovers) {
  const RunReport r = RunFault("fault_gust", "");
  ExpectCommandsFiniteAndInTheBox(r);
  EXPECT_EQ(r.metrics.at("aborted"), 0.0);
  EXPECT_GT(r.metrics.at("position_max_error_m"), 0.05) << "the gust must show";
  EXPECT_LT(r.metrics.at("position_max_error_m"), 1.0);
}

TEST(FaultScenarios, APartialRotorLossIsSurvivedAndAFullOneCrashes) {
  const RunReport partial = RunFault("fault_motor_failure", "partial_loss");
  ExpectCommandsFiniteAndInTheBox(partial);
  EXPECT_EQ(partial.metrics.at("aborted"), 0.0);
  const RunReport lost = RunFault("fault_motor_failure", "rotor_lost");
  ExpectCommandsFiniteAndInTheBox(lost);
  EXPECT_EQ(lost.metrics.at("aborted"), 1.0);
  EXPECT_NE(lost.abort_reason.find("crashed"), std::string::npos) << lost.abort_reason;
  EXPECT_LT(lost.duration_s, 10.0);
}

TEST(FaultScenarios, TheEstimatorPredictsThroughASensorDropout) {
  const RunReport gap = RunFault("fault_sensor_dropout", "");
  ExpectCommandsFiniteAndInTheBox(gap);
  EXPECT_EQ(gap.metrics.at("aborted"), 0.0);
  const RunReport none = RunFault("fault_sensor_dropout", "", {"estimator.dropouts=[]"});
  EXPECT_GT(gap.metrics.at("estimation_position_rmse_m"),
            1.5 * none.metrics.at("estimation_position_rmse_m"))
      << "a second without measurements must show in the estimate";
}

}  // namespace
}  // namespace epc
