// Bad scenario values are refused before anything runs, each with a message naming the key and
// the valid range (issue: hardening); lap counting and output checks.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "epc/io/config.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "runner/testing_scenarios.hpp"

namespace epc {
namespace {

const char* kPendulum =
    "seed: 2\nplant: {type: pendulum}\n"
    "trajectory: {type: random, duration_s: 4, max_speed_mps: 1.0, max_acceleration_mps2: 2.0, "
    "box_min: [-0.5, 0, 0], box_max: [0.5, 0, 0]}\n"
    "control: {loop: {controller: linear_mpc, rate_hz: 100, settings: {horizon: 10, Q: [10, 1], "
    "R: [1]}}}\n";

const char* kQuadrotor =
    "seed: 2\nplant: {type: quadrotor}\n"
    "trajectory: {type: ellipse, axis1: [0.3, 0, 0], axis2: [0, 0.3, 0], speed_mps: 0.5, "
    "laps: 2}\n"
    "control:\n"
    "  outer: {controller: lqr, rate_hz: 100, settings: {horizon: 20, Q: [30, 30, 30, 4, 4, 4], "
    "R: [0.5, 0.5, 0.5]}}\n"
    "  inner: {controller: lqr, rate_hz: 200, settings: {horizon: 15, Q: [400, 400, 100, 4, 4, "
    "1], R: [10, 10, 100]}}\n";

RunOptions Quiet(const std::string& name, std::vector<std::string> overrides) {
  RunOptions o;
  o.progress = false;
  o.out_dir = std::string(EPC_BINARY_DIR) + "/runner_tests/out_" + name;
  o.overrides = std::move(overrides);
  return o;
}

/// Runs `yaml` with `overrides` and returns the ConfigError's message ("" if none was thrown).
/// The scenario file and output folder are named after the running test: ctest runs the tests
/// of this file in parallel processes, which must not share a file.
std::string ErrorOf(const std::string& yaml, std::vector<std::string> overrides) {
  const std::string name =
      std::string("input_check_") + ::testing::UnitTest::GetInstance()->current_test_info()->name();
  const std::string path = testing::WriteScenario(name, yaml);
  try {
    RunScenario(path, Quiet(name, std::move(overrides)));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

void ExpectRefused(const std::string& yaml, const std::string& assignment,
                   const std::string& must_mention) {
  SCOPED_TRACE(assignment);
  const std::string what = ErrorOf(yaml, {"duration_s=0.5", assignment});
  EXPECT_NE(what, "") << "must be refused";
  EXPECT_NE(what.find(must_mention), std::string::npos) << what;
}

TEST(InputChecks, VelocityAxesMustExist) {
  // Used to index a 3-entry array unchecked (a segfault for 7, an out-of-bounds read for -1).
  ExpectRefused(kQuadrotor, "metrics={velocity_limit_mps: 1.0, velocity_axes: [7]}",
                "velocity_axes");
  ExpectRefused(kQuadrotor, "metrics={velocity_limit_mps: 1.0, velocity_axes: [-1]}",
                "velocity_axes");
  ExpectRefused(kQuadrotor, "metrics={velocity_limit_mps: 1.0, velocity_axes: [0.5]}",
                "velocity_axes");
  ExpectRefused(kPendulum, "metrics={velocity_limit_mps: 1.0}", "limits");
}

TEST(InputChecks, SeededKeysTakeTheRunsSeed) {
  // The key receives the run's seed (--seed 10000 here), which the horizon's range refuses.
  const std::string yaml =
      std::string(kPendulum) + "seeded_keys: [control.loop.settings.horizon]\n";
  const std::string name = "input_check_seeded_keys";
  RunOptions o = Quiet(name, {"duration_s=0.5"});
  o.has_seed = true;
  o.seed = 10000;
  std::string what;
  try {
    RunScenario(testing::WriteScenario(name, yaml), o);
  } catch (const ConfigError& e) {
    what = e.what();
  }
  EXPECT_NE(what.find("[1, 200]"), std::string::npos) << what;
  o.seed = 12;  // a valid horizon: the run goes through
  EXPECT_NO_THROW(RunScenario(testing::WriteScenario(name, yaml), o));
  ExpectRefused(kPendulum, "seeded_keys=control.loop.settings.horizon", "seeded_keys");
  ExpectRefused(kPendulum, "seeded_keys=[\"a=b\"]", "seeded_keys");
}

TEST(InputChecks, HorizonsAreBounded) {
  ExpectRefused(kPendulum, "control.loop.settings.horizon=10000", "[1, 200]");
  ExpectRefused(kPendulum, "control.loop.settings.horizon=0", "[1, 200]");
}

TEST(InputChecks, DurationsMustBePositiveAndFinite) {
  for (const char* d : {"-1", "0", ".inf", "1e300", ".nan"}) {
    SCOPED_TRACE(d);
    const std::string what = ErrorOf(kPendulum, {std::string("duration_s=") + d});
    EXPECT_NE(what.find("duration_s"), std::string::npos) << what;
  }
}

TEST(InputChecks, NonPhysicalPlantAndDisturbanceValuesAreRefused) {
  ExpectRefused(kQuadrotor, "plant.motor_time_constant_s=.inf", "motor_time_constant_s");
  ExpectRefused(kQuadrotor, "plant.rotor_drag=[.inf, 0, 0]", "rotor_drag");
  ExpectRefused(kQuadrotor, "plant.quadratic_drag=-1", "quadratic_drag");
  ExpectRefused(kQuadrotor, "disturbances=[{type: uniform_wind, velocity_mps: [.inf, 0, 0]}]",
                "velocity_mps");
  ExpectRefused(kQuadrotor, "trajectory.axis1=[0, 0, 0]", "axis");
  ExpectRefused(kQuadrotor, "metrics={torque_limit_nm: [-1, 1, 1]}", "torque_limit_nm");
  ExpectRefused(kQuadrotor, "metrics={abort_error_m: -1}", "abort_error_m");
  ExpectRefused(kPendulum, "plant.integrator_step_s=1e-9", "integrator_step_s");
  ExpectRefused(kPendulum, "plant.true_mass_scale=0", "true_mass_scale");
}

TEST(InputChecks, InputBoundsMayNotExceedTheActuators) {
  // The pendulum's actuator box is +-3 N m by default.
  ExpectRefused(kPendulum, "control.loop.settings.input_bounds={lower: [-5], upper: [5]}",
                "wider than the actuators");
}

TEST(InputChecks, RunsPastTheResourceLimitsAreRefusedUnlessAllowed) {
  const std::string path = testing::WriteScenario("input_check_large", kPendulum);
  RunOptions o = Quiet("input_check_large", {"duration_s=900000", "control.loop.rate_hz=10000"});
  try {
    RunScenario(path, o);
    FAIL() << "9e9 steps must be refused";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("--allow-large"), std::string::npos) << e.what();
  }
}

TEST(InputChecks, AnUnwritableOutputIsRefusedBeforeTheRun) {
  const std::filesystem::path file =
      std::filesystem::path(EPC_BINARY_DIR) / "runner_tests" / "not_a_directory";
  std::filesystem::create_directories(file.parent_path());
  std::ofstream(file) << "x";
  const std::string path = testing::WriteScenario("input_check_out", kPendulum);
  RunOptions o = Quiet("input_check_out", {"duration_s=0.5"});
  o.out_dir = (file / "out").string();
  EXPECT_THROW(RunScenario(path, o), std::runtime_error);
}

TEST(ScenarioRunner, TenLapsAreTenLaps) {
  // The rest after the last lap used to count as one more lap.
  const std::string path = testing::WriteScenario("two_laps", kQuadrotor);
  const RunReport r = RunScenario(path, Quiet("two_laps", {}));
  EXPECT_EQ(r.metrics.at("aborted"), 0.0);
  EXPECT_EQ(r.metrics.at("laps"), 2.0);
  EXPECT_EQ(r.metrics.count("position_error_peak_m_lap3"), 0u);
}

TEST(ScenarioRunner, AnAbortedRunSaysWhy) {
  const std::string path = testing::WriteScenario("aborted", kPendulum);
  const RunReport r = RunScenario(
      path,
      Quiet("aborted", {"control.loop={controller: pd, rate_hz: 100, settings: {K: [[0, 0]]}}",
                        "metrics={abort_error_m: 0.01}"}));
  EXPECT_EQ(r.metrics.at("aborted"), 1.0);
  EXPECT_NE(r.abort_reason.find("abort_error_m"), std::string::npos) << r.abort_reason;
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

TEST(InputChecks, ARunShorterThanOneControlStepIsAnError) {
  // Used to run zero steps and report an RMSE of 0 (exit 0).
  EXPECT_NE(ErrorOf(kPendulum, {"duration_s=0.001"}).find("shorter than one control step"),
            std::string::npos);
  const std::string slow = ErrorOf(kPendulum, {"control.loop.rate_hz=20", "duration_s=0.02"});
  EXPECT_NE(slow.find("shorter than one control step"), std::string::npos) << slow;
  EXPECT_NE(slow.find("rate_hz"), std::string::npos) << slow;
  EXPECT_EQ(ErrorOf(kPendulum, {"duration_s=0.01"}), "") << "one step at 100 Hz runs";
}

const char* kLine =
    "seed: 2\nplant: {type: quadrotor}\n"
    "trajectory: {type: line, start: [0, 0, 1], end: [1, 0, 1], leg_speeds_mps: [0.5, 1.0]}\n"
    "control:\n"
    "  outer: {controller: lqr, rate_hz: 100, settings: {horizon: 20, Q: [30, 30, 30, 4, 4, 4], "
    "R: [0.5, 0.5, 0.5]}}\n"
    "  inner: {controller: lqr, rate_hz: 200, settings: {horizon: 15, Q: [400, 400, 100, 4, 4, "
    "1], R: [10, 10, 100]}}\n";

TEST(InputChecks, AbsurdTrajectoryValuesAreRefusedNamingTheKeyAsWritten) {
  ExpectRefused(kLine, "trajectory.leg_speeds_mps=[0.5, 1e300]",
                "--set 'trajectory.leg_speeds_mps=[0.5, 1e300]': trajectory.leg_speeds_mps[1]");
  ExpectRefused(kLine, "trajectory.leg_speeds_mps=[]", "trajectory.leg_speeds_mps");
  ExpectRefused(kLine, "trajectory.dwell_s=-1", "trajectory.dwell_s");
  ExpectRefused(kQuadrotor, "trajectory.speed_mps=.nan", "trajectory.speed_mps");
  ExpectRefused(kQuadrotor, "trajectory.ramp_time_s=0", "trajectory.ramp_time_s");
  ExpectRefused(kPendulum, "trajectory.max_speed_mps=1e300", "trajectory.max_speed_mps");
  ExpectRefused(kPendulum, "trajectory.max_acceleration_mps2=-2",
                "trajectory.max_acceleration_mps2");
  const char* steps =
      "seed: 2\nplant: {type: quadrotor}\n"
      "trajectory: {type: steps, step_height_m: 1.0, hold_time_s: 2.0, cycles: 2}\n"
      "control:\n"
      "  outer: {controller: lqr, rate_hz: 100, settings: {horizon: 20, Q: [30, 30, 30, 4, 4, "
      "4], R: [0.5, 0.5, 0.5]}}\n"
      "  inner: {controller: lqr, rate_hz: 200, settings: {horizon: 15, Q: [400, 400, 100, 4, "
      "4, 1], R: [10, 10, 100]}}\n";
  ExpectRefused(steps, "trajectory.step_height_m=.inf", "trajectory.step_height_m");
  ExpectRefused(steps, "trajectory.hold_time_s=0", "trajectory.hold_time_s");
  ExpectRefused(steps, "trajectory.transition_time_s=3", "trajectory.transition_time_s");
  EXPECT_EQ(ErrorOf(kLine, {"duration_s=0.1"}), "");
  EXPECT_EQ(ErrorOf(steps, {"duration_s=0.1"}), "");
}

}  // namespace
}  // namespace epc
