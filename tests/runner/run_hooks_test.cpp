// RunOptions::keep_going stops a run (RunCancelled, nothing written) and RunOptions::log_out
// receives the log that log.csv holds, at full precision: the hooks of embedders such as the
// Python module (Ctrl-C, the log in memory).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "epc/runner/run_log.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "runner/testing_scenarios.hpp"

namespace epc {
namespace {

const char* kPendulum =
    "seed: 2\nduration_s: 4\nplant: {type: pendulum}\n"
    "trajectory: {type: random, duration_s: 4, max_speed_mps: 1.0, max_acceleration_mps2: 2.0, "
    "box_min: [-0.5, 0, 0], box_max: [0.5, 0, 0]}\n"
    "control: {loop: {controller: linear_mpc, rate_hz: 100, settings: {horizon: 10, Q: [10, 1], "
    "R: [1]}}}\n";

RunOptions Quiet(const std::string& name) {
  RunOptions o;
  o.progress = false;
  o.out_dir = std::string(EPC_BINARY_DIR) + "/runner_tests/out_" + name;
  std::filesystem::remove_all(o.out_dir);
  return o;
}

TEST(RunHooks, KeepGoingFalseStopsTheRunBeforeAnythingIsWritten) {
  const std::string path = testing::WriteScenario("run_hooks_stop", kPendulum);
  RunOptions o = Quiet("run_hooks_stop");
  int calls = 0;
  double last = 0.0;
  o.keep_going = [&](double fraction) {
    last = fraction;
    return ++calls < 50;
  };
  EXPECT_THROW(RunScenario(path, o), RunCancelled);
  EXPECT_EQ(calls, 50);
  EXPECT_NEAR(last, 50.0 / 400.0, 1e-12);  // 4 s at 100 Hz
  EXPECT_FALSE(std::filesystem::exists(o.out_dir + "/summary.json"));
}

TEST(RunHooks, LogOutHoldsTheRowsOfLogCsv) {
  const std::string path = testing::WriteScenario("run_hooks_log", kPendulum);
  RunOptions o = Quiet("run_hooks_log");
  RunLog log;
  o.log_out = &log;
  int calls = 0;
  o.keep_going = [&](double) { return ++calls > 0; };
  RunScenario(path, o);
  EXPECT_EQ(calls, 400);
  ASSERT_EQ(log.rows(), 400u);
  std::ostringstream written;
  log.Write(written);
  std::ifstream file(o.out_dir + "/log.csv");
  std::stringstream on_disk;
  on_disk << file.rdbuf();
  EXPECT_EQ(written.str(), on_disk.str());
  EXPECT_DOUBLE_EQ(log.At(1, log.Index("t")), 0.01);
}

}  // namespace
}  // namespace epc
