// Every shipped scenario parses; every runnable one runs for a few simulated seconds and writes a
// summary.json that follows the contract of DESIGN.md.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "epc/io/config.hpp"
#include "epc/runner/scenario_runner.hpp"

namespace epc {
namespace {

namespace fs = std::filesystem;

std::vector<fs::path> ScenarioFiles() {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(fs::path(EPC_SOURCE_DIR) / "scenarios")) {
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

void ExpectSummaryFollowsTheContract(const fs::path& path, const std::string& name) {
  std::ifstream in(path);
  ASSERT_TRUE(in) << path;
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(j.at("scenario"), name);
  EXPECT_TRUE(j.at("seed").is_number_integer());
  EXPECT_TRUE(j.at("git").is_string());
  EXPECT_TRUE(j.at("duration_s").is_number());
  ASSERT_TRUE(j.at("metrics").is_object());
  EXPECT_GT(j.at("metrics").size(), 5u);
  for (const auto& [k, v] : j.at("metrics").items()) {
    EXPECT_TRUE(v.is_number() || v.is_null()) << k;
    EXPECT_EQ(k.find(' '), std::string::npos) << "metric keys are flat identifiers: " << k;
  }
  ASSERT_TRUE(j.at("timing_us").is_object());
  EXPECT_FALSE(j.at("timing_us").empty());
  for (const auto& [k, v] : j.at("timing_us").items()) {
    for (const char* field : {"median", "p99", "max", "count"}) {
      EXPECT_TRUE(v.at(field).is_number()) << k << "." << field;
    }
    EXPECT_LE(v.at("median").get<double>(), v.at("max").get<double>()) << k;
  }
}

TEST(ScenarioSmoke, EveryScenarioParsesAndEveryRunnableOneRuns) {
  const auto files = ScenarioFiles();
  ASSERT_GE(files.size(), 13u) << "one scenario per thesis experiment";
  int runnable = 0;
  for (const fs::path& f : files) {
    SCOPED_TRACE(f.string());
    const ScenarioInfo info = ReadScenarioInfo(f.string());
    EXPECT_FALSE(info.description.empty());
    if (!info.waiting_for.empty()) {
      RunOptions o;
      o.out_dir = std::string(EPC_BINARY_DIR) + "/smoke/" + info.name;
      EXPECT_THROW(RunScenario(f.string(), o), std::runtime_error);
      continue;
    }
    ++runnable;
    RunOptions o;
    o.out_dir = std::string(EPC_BINARY_DIR) + "/smoke/" + info.name;
    o.overrides = {"duration_s=3"};
    o.overrides.insert(o.overrides.end(), info.quick_overrides.begin(), info.quick_overrides.end());
    o.progress = false;
    const RunReport r = RunScenario(f.string(), o);
    // Fault scenarios may end in a crash by design (tests/runner/fault_scenarios_test.cpp).
    const bool may_abort = info.name.rfind("fault_", 0) == 0;
    if (!may_abort) {
      EXPECT_NEAR(r.duration_s, 3.0, 0.011);
      EXPECT_EQ(r.metrics.at("aborted"), 0.0);
    }
    ExpectSummaryFollowsTheContract(fs::path(o.out_dir) / "summary.json", info.name);
    std::ifstream log(fs::path(o.out_dir) / "log.csv");
    std::string header;
    std::getline(log, header);
    EXPECT_EQ(header.rfind("t,", 0), 0u);
    // Every variant (a row of the thesis's comparison) builds and runs.
    for (const std::string& v : info.variants) {
      SCOPED_TRACE("variant " + v);
      RunOptions ov = o;
      ov.variant = v;
      ov.out_dir = o.out_dir + "/" + v;
      ov.overrides = {"duration_s=1"};
      ov.overrides.insert(ov.overrides.end(), info.quick_overrides.begin(),
                          info.quick_overrides.end());
      const RunReport rv = RunScenario(f.string(), ov);
      EXPECT_EQ(rv.variant, v);
      if (!may_abort) {
        EXPECT_EQ(rv.metrics.at("aborted"), 0.0);
      }
      std::ifstream in(fs::path(ov.out_dir) / "summary.json");
      EXPECT_EQ(nlohmann::json::parse(in).at("variant"), v);
    }
  }
  EXPECT_GE(runnable, 3);
}

TEST(ScenarioSmoke, AnEkfOnNoisyMeasurementsFeedsTheControllers) {
  const std::string path = std::string(EPC_SOURCE_DIR) + "/scenarios/ch4_line_fans.yaml";
  RunOptions o;
  o.progress = false;
  o.variant = "l1_adaptive";
  o.overrides = {"duration_s=6", "estimator={type: ekf, measurement: mocap}"};
  o.out_dir = std::string(EPC_BINARY_DIR) + "/smoke/ekf_mocap";
  const RunReport mocap = RunScenario(path, o);
  // After about 4 s the line enters |y| < 0.5 m, where Ch. 5.2.2 adds 0.03 m of position noise.
  o.overrides = {"duration_s=6", "estimator={type: ekf, measurement: ch5_line_noise}"};
  o.out_dir = std::string(EPC_BINARY_DIR) + "/smoke/ekf_noisy";
  const RunReport noisy = RunScenario(path, o);
  EXPECT_EQ(mocap.metrics.at("aborted"), 0.0);
  EXPECT_EQ(noisy.metrics.at("aborted"), 0.0);
  const double e_mocap = mocap.metrics.at("estimation_position_rmse_m");
  const double e_noisy = noisy.metrics.at("estimation_position_rmse_m");
  EXPECT_GT(e_mocap, 0.0);
  EXPECT_LT(e_mocap, 0.01) << "1 mm motion capture";
  EXPECT_GT(e_noisy, 2.0 * e_mocap) << "the noise zone must show in the estimate";
  o.overrides = {"duration_s=1", "estimator={type: kalman}"};
  EXPECT_THROW(RunScenario(path, o), ConfigError);
}

TEST(ScenarioSmoke, AnUnknownVariantIsAnErrorListingTheKnownOnes) {
  RunOptions o;
  o.out_dir = std::string(EPC_BINARY_DIR) + "/smoke/no_variant";
  o.variant = "epc_telepathy";
  o.progress = false;
  try {
    RunScenario(std::string(EPC_SOURCE_DIR) + "/scenarios/ch4_line_fans.yaml", o);
    FAIL() << "an unknown variant must be an error";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("epc_telepathy"), std::string::npos) << what;
    EXPECT_NE(what.find("epc_lwpr"), std::string::npos) << what;
  }
}

TEST(ScenarioSmoke, SameSeedGivesIdenticalSummaries) {
  const std::string path = std::string(EPC_SOURCE_DIR) + "/scenarios/ch4_line_fans.yaml";
  RunOptions o;
  o.overrides = {"duration_s=2"};
  o.progress = false;
  o.out_dir = std::string(EPC_BINARY_DIR) + "/smoke/seed_a";
  const RunReport a = RunScenario(path, o);
  o.out_dir = std::string(EPC_BINARY_DIR) + "/smoke/seed_b";
  const RunReport b = RunScenario(path, o);
  EXPECT_EQ(a.metrics, b.metrics);
}

TEST(ScenarioSmoke, UnknownKeysAndBadValuesNameFileAndLine) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "smoke" / "bad";
  fs::create_directories(dir);
  const std::string good = std::string(EPC_SOURCE_DIR) + "/scenarios/ch4_line_fans.yaml";
  std::ifstream in(good);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const fs::path bad = dir / "ch4_line_fans.yaml";
  std::ofstream(bad) << text << "colour: blue\n";
  RunOptions o;
  o.out_dir = (dir / "out").string();
  o.overrides = {"duration_s=1"};
  try {
    RunScenario(bad.string(), o);
    FAIL() << "an unknown key must be an error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown key 'colour'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("ch4_line_fans.yaml:"), std::string::npos) << e.what();
  }
  o.overrides = {"duration_s=1", "control.outer.rate_hz=fast"};
  std::ofstream(bad) << text;
  try {
    RunScenario(bad.string(), o);
    FAIL() << "a bad value must be an error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("control.outer.rate_hz"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("expected a number"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace epc
