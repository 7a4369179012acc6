// Every documented `epc run` flag works on every shipped runnable scenario (through the binary, as
// a user types it): --out, --seed, --set, --variant, --quiet, and --db-out / --db-in where a loop
// keeps a database (elsewhere both are refused with a message).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "epc/runner/scenario_runner.hpp"

namespace epc {
namespace {

namespace fs = std::filesystem;

struct Result {
  int exit_code = -1;
  std::string output;
};

Result Epc(const std::string& args, const std::string& cwd = EPC_SOURCE_DIR,
           const std::string& env = "") {
  // One capture file per test: ctest runs these tests in parallel processes.
  const fs::path out = fs::path(EPC_BINARY_DIR) / "runner_tests" /
                       (std::string("cli_output_") +
                        ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".txt");
  fs::create_directories(out.parent_path());
  const std::string cmd = "cd '" + cwd + "' && " + env + " '" + EPC_BINARY_DIR + "/bin/epc' " +
                          args + " > '" + out.string() + "' 2>&1";
  Result r;
  const int status = std::system(cmd.c_str());
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(out);
  r.output.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return r;
}

nlohmann::json Summary(const fs::path& dir) {
  std::ifstream in(dir / "summary.json");
  return nlohmann::json::parse(in);
}

TEST(CliFlags, EveryDocumentedFlagWorksOnEveryShippedScenario) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(fs::path(EPC_SOURCE_DIR) / "scenarios")) {
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  int runnable = 0;
  for (const fs::path& f : files) {
    const ScenarioInfo info = ReadScenarioInfo(f.string());
    if (!info.waiting_for.empty()) continue;
    ++runnable;
    SCOPED_TRACE(info.name);
    const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "cli" / info.name;
    fs::remove_all(dir);
    const std::string common = " --quiet --set duration_s=0.3";
    Result r = Epc("run " + info.name + " --out '" + dir.string() + "' --seed 3" + common);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_EQ(Summary(dir).at("seed"), 3);
    if (!info.variants.empty()) {
      const fs::path vdir = dir / "variant";
      r = Epc("run " + info.name + " --variant " + info.variants.back() + " --out '" +
              vdir.string() + "'" + common);
      ASSERT_EQ(r.exit_code, 0) << r.output;
      EXPECT_EQ(Summary(vdir).at("variant"), info.variants.back());
    }
    const fs::path db = dir / "db.json";
    r = Epc("run " + info.name + " --out '" + dir.string() + "' --db-out '" + db.string() + "'" +
            common);
    if (r.exit_code == 0) {
      ASSERT_TRUE(fs::exists(db)) << "--db-out must write the database";
      r = Epc("run " + info.name + " --out '" + dir.string() + "' --db-in '" + db.string() + "'" +
              common);
      EXPECT_EQ(r.exit_code, 0) << r.output;
    } else {
      EXPECT_NE(r.output.find("needs an epc or npe controller"), std::string::npos) << r.output;
      EXPECT_FALSE(fs::exists(db));
    }
  }
  EXPECT_GE(runnable, 8);
}

TEST(CliFlags, SetTakesOneValueAndKeepsTheScenarioArgument) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "cli_set_order";
  const Result r = Epc("run --set duration_s=0.2 --set seed=4 --quiet --out '" + dir.string() +
                       "' pendulum_swing");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(Summary(dir).at("seed"), 4);
  EXPECT_NEAR(Summary(dir).at("duration_s").get<double>(), 0.2, 1e-9);
}

TEST(CliFlags, SeedsOutOfRangeAreRefusedNotClamped) {
  for (const char* seed : {"18446744073709551616", "9223372036854775808", "-1", "1.5", "7x"}) {
    SCOPED_TRACE(seed);
    const Result r = Epc(std::string("run pendulum_swing --quiet --set duration_s=0.1 --seed ") +
                         seed + " --out '" + EPC_BINARY_DIR + "/runner_tests/cli_seed'");
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("2^63-1"), std::string::npos) << r.output;
  }
  const Result ok = Epc("run pendulum_swing --quiet --set duration_s=0.1 --seed "
                        "9223372036854775807 --out '" EPC_BINARY_DIR "/runner_tests/cli_seed'");
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
}

TEST(CliFlags, AnAbortedRunExitsWithItsOwnCodeAfterWritingItsOutputs) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "cli_aborted";
  fs::remove_all(dir);
  const Result r = Epc("run pendulum_swing --quiet --set metrics.abort_error_m=1e-9 --out '" +
                       dir.string() + "'");
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("aborted"), std::string::npos) << r.output;
  EXPECT_EQ(Summary(dir).at("metrics").at("aborted"), 1.0);
}

TEST(CliFlags, ADirectoryNamedLikeTheScenarioIsNotTakenForIt) {
  const fs::path cwd = fs::path(EPC_BINARY_DIR) / "runner_tests" / "cli_cwd";
  fs::create_directories(cwd / "pendulum_swing");
  const Result r = Epc("run pendulum_swing --quiet --set duration_s=0.1 --out '" +
                           (cwd / "out").string() + "'",
                       cwd.string(), "EPC_SCENARIO_DIR='" EPC_SOURCE_DIR "/scenarios'");
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

TEST(CliFlags, ListShowsTheGoodScenariosBesideABadOne) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "cli_list";
  fs::remove_all(dir);
  fs::create_directories(dir);
  fs::copy_file(fs::path(EPC_SOURCE_DIR) / "scenarios" / "pendulum_swing.yaml",
                dir / "pendulum_swing.yaml");
  std::ofstream(dir / "broken.yaml") << "name: broken\ndescription: [unclosed\n";
  const Result r = Epc("list", EPC_SOURCE_DIR, "EPC_SCENARIO_DIR='" + dir.string() + "'");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("pendulum_swing"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("broken"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace epc
