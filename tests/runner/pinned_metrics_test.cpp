// The plant-generic runner reproduces the quadrotor runs of the runner it replaced: every metric of
// tests/runner/golden/pinned_metrics.json (written by scripts/pin_runner_metrics.py) to 1e-9, on
// frozen copies of the scenarios (tests/runner/golden/scenarios/): the shipped scenarios evolve
// with the experiments, while these runs check that the runner's defaults do not.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "epc/runner/scenario_runner.hpp"

namespace epc {
namespace {

TEST(PinnedMetrics, QuadrotorRunsGiveTheRecordedMetrics) {
  std::ifstream in(std::string(EPC_SOURCE_DIR) + "/tests/runner/golden/pinned_metrics.json");
  ASSERT_TRUE(in);
  const nlohmann::json golden = nlohmann::json::parse(in);
  ASSERT_GE(golden.at("cases").size(), 3u);
  int case_index = 0;
  for (const auto& c : golden.at("cases")) {
    const std::string scenario = c.at("scenario");
    SCOPED_TRACE(scenario + " / " + c.at("variant").get<std::string>());
    RunOptions o;
    o.progress = false;
    o.variant = c.at("variant");
    for (const auto& s : c.at("set")) o.overrides.push_back(s);
    o.out_dir = std::string(EPC_BINARY_DIR) + "/runner_tests/pinned" + std::to_string(case_index++);
    const RunReport r = RunScenario(
        std::string(EPC_SOURCE_DIR) + "/tests/runner/golden/scenarios/" + scenario + ".yaml", o);
    int compared = 0;
    for (const auto& [key, value] : c.at("metrics").items()) {
      const auto it = r.metrics.find(key);
      ASSERT_NE(it, r.metrics.end()) << "metric " << key << " is no longer reported";
      if (value.is_null()) {
        EXPECT_FALSE(std::isfinite(it->second)) << key;
        continue;
      }
      const double expected = value.get<double>();
      EXPECT_NEAR(it->second, expected, 1e-9 * (1.0 + std::abs(expected))) << key;
      ++compared;
    }
    EXPECT_GT(compared, 20);
  }
}

}  // namespace
}  // namespace epc
