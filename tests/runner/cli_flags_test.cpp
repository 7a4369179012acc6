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
    std::string common = " --quiet --set duration_s=0.3";
    for (const std::string& q : info.quick_overrides) common += " --set '" + q + "'";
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
      EXPECT_NE(r.output.find("needs an epc, npe or explicit_nmpc controller"), std::string::npos)
          << r.output;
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
  const Result ok =
      Epc("run pendulum_swing --quiet --set duration_s=0.1 --seed "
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
  const Result r =
      Epc("run pendulum_swing --quiet --set duration_s=0.1 --out '" + (cwd / "out").string() + "'",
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

namespace epc {
namespace {

// `epc reproduce` runs every row over the seeds, reports mean ± std, and gives each thesis
// finding its verdict; a finding naming a row that does not exist is refused before any run.
TEST(CliFlags, ReproduceGivesEachFindingAVerdictOverSeeds) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "cli_reproduce";
  fs::remove_all(dir);
  fs::create_directories(dir / "scenarios");
  std::ifstream in(fs::path(EPC_SOURCE_DIR) / "scenarios" / "pendulum_swing.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string findings = R"(  findings:
    - {claim: "never aborts", metric: aborted, row: epc, at_most: 0}
    - {claim: "an impossible bound", metric: angle_rmse_rad, row: epc, at_most: -1}
    - {claim: "epc against linear mpc", metric: angle_rmse_rad, lower: epc, than: linear_mpc}
)";
  const std::string anchor = "thesis:\n  chapter: 6\n";
  ASSERT_NE(text.find(anchor), std::string::npos);
  // Concatenation rather than insert/replace (GCC 12 warns falsely on those at -O2).
  auto replace = [&](const std::string& from, const std::string& to) {
    const std::size_t at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text = text.substr(0, at) + to + text.substr(at + from.size());
  };
  replace(anchor, anchor + findings);
  replace("duration_s: 30", "duration_s: 1");
  std::ofstream(dir / "scenarios" / "pendulum_swing.yaml") << text;
  const std::string env = "EPC_SCENARIO_DIR='" + (dir / "scenarios").string() + "'";
  const Result r =
      Epc("reproduce --scenario pendulum_swing --seeds 2 --out '" + (dir / "out").string() + "'",
          EPC_SOURCE_DIR, env);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("[4/4]"), std::string::npos) << r.output;  // 2 rows x 2 seeds
  std::ifstream report(dir / "out" / "REPORT.md");
  const std::string md((std::istreambuf_iterator<char>(report)), std::istreambuf_iterator<char>());
  EXPECT_NE(md.find("| pendulum_swing | never aborts |"), std::string::npos) << md;
  // The random trajectory differs per seed: two distinct runs, though `aborted` is 0 in both.
  EXPECT_NE(md.find("held in 2 of 2 seeds, 2 distinct) | **reproduced** |"), std::string::npos)
      << md;
  EXPECT_NE(md.find("held in 0 of 2 seeds, 2 distinct) | **not reproduced** |"), std::string::npos)
      << md;
  EXPECT_NE(md.find(" single run, 0 not run.\n"), std::string::npos) << md;
  EXPECT_NE(md.find("| epc against linear mpc |"), std::string::npos) << md;
  EXPECT_NE(md.find(" ± "), std::string::npos) << md;
  EXPECT_TRUE(fs::exists(dir / "out" / "pendulum_swing" / "epc" / "seed_2" / "summary.json"));
  // A finding that names no row of the scenario.
  replace("than: linear_mpc", "than: lqr_typo");
  std::ofstream(dir / "scenarios" / "pendulum_swing.yaml") << text;
  const Result bad = Epc(
      "reproduce --scenario pendulum_swing --seeds 2 --out '" + (dir / "out_bad").string() + "'",
      EPC_SOURCE_DIR, env);
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("lqr_typo"), std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(dir / "out_bad" / "pendulum_swing"));
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

TEST(CliFlags, SetRightBeforeTheScenarioKeepsTheScenario) {
  // `--set k=v SCENARIO` used to take SCENARIO as a second override ("scenario is required").
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "cli_set_then_scenario";
  const Result r =
      Epc("run --quiet --out '" + dir.string() + "' --set duration_s=0.2 pendulum_swing");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NEAR(Summary(dir).at("duration_s").get<double>(), 0.2, 1e-9);
}

TEST(CliFlags, ParseErrorsExitOneWithAMessageAndSuggestTheClosestName) {
  struct Case {
    const char* args;
    const char* must_mention;
  };
  for (const Case& c : {
           Case{"run", "scenario is required"},
           Case{"runn pendulum_swing", "did you mean 'run'?"},
           Case{"run pendulum_swing --quite", "did you mean '--quiet'?"},
           Case{"run pendulum_swng --quiet", "did you mean 'pendulum_swing'?"},
           Case{"run pendulum_swing --seed", "--seed"},
           Case{"explicit-replay-check /nonexistent --tolerance nan", "--tolerance"},
           Case{"explicit-replay-check /nonexistent --max-instructions nan", "--max-instructions"},
           Case{"explicit-export db --scenario s --out o --replay-s inf", "--replay-s"},
           Case{"explicit-export db --scenario s --out o --primal-tolerance -1",
                "--primal-tolerance"},
       }) {
    SCOPED_TRACE(c.args);
    const Result r = Epc(c.args);
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("epc: error: "), std::string::npos) << r.output;
    EXPECT_NE(r.output.find(c.must_mention), std::string::npos) << r.output;
  }
  EXPECT_EQ(Epc("run --help").exit_code, 0);
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

TEST(CliFlags, OutputsAreCheckedBeforeTheRun) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "cli_outputs_checked";
  fs::remove_all(dir);
  const std::string run =
      "run pendulum_swing --quiet --set duration_s=0.1 --out '" + dir.string() + "'";
  // A variant name is a folder below --out, never a path out of it.
  const Result escape = Epc(run + " --variant ../x");
  EXPECT_EQ(escape.exit_code, 1) << escape.output;
  EXPECT_NE(escape.output.find("--variant"), std::string::npos) << escape.output;
  // A device node is refused, not replaced by a regular file.
  const Result device = Epc(run + " --db-out /dev/null");
  EXPECT_EQ(device.exit_code, 1) << device.output;
  EXPECT_NE(device.output.find("not a regular file"), std::string::npos) << device.output;
  EXPECT_FALSE(fs::is_regular_file("/dev/null"));
  // An unwritable --db-out is found before the run: nothing was run or written.
  fs::create_directories(dir);
  std::ofstream(dir / "file") << "x";
  const Result blocked = Epc(run + " --db-out '" + (dir / "file" / "db.json").string() + "'");
  EXPECT_EQ(blocked.exit_code, 1) << blocked.output;
  EXPECT_NE(blocked.output.find("not a folder"), std::string::npos) << blocked.output;
  EXPECT_FALSE(fs::exists(dir / "summary.json")) << "the run went ahead";
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

TEST(CliFlags, CtrlCWritesThePartialRunAndExits130) {
  // A 3000 s pendulum run (several seconds of computing), interrupted after one second.
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "cli" / "interrupted";
  fs::remove_all(dir);
  fs::create_directories(dir.parent_path());
  const fs::path out = dir.parent_path() / "interrupted_output.txt";
  const std::string cmd = "'" + std::string(EPC_BINARY_DIR) +
                          "/bin/epc' run pendulum_swing --quiet --set duration_s=3000 --out '" +
                          dir.string() + "' > '" + out.string() +
                          "' 2>&1 & pid=$!; sleep 1; kill -INT $pid; wait $pid";
  const int status = std::system(cmd.c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(out);
  r.output.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  ASSERT_EQ(r.exit_code, 130) << r.output;
  EXPECT_NE(r.output.find("interrupted (Ctrl-C)"), std::string::npos) << r.output;
  const nlohmann::json s = Summary(dir);
  EXPECT_EQ(s["metrics"]["stopped"].get<double>(), 1.0);
  EXPECT_EQ(s["metrics"]["aborted"].get<double>(), 1.0);
  const double simulated = s["duration_s"].get<double>();
  EXPECT_GT(simulated, 0.0);
  EXPECT_LT(simulated, 3000.0);
  // The log holds the steps that ran: one row per step of the 200 Hz loop.
  std::ifstream log(dir / "log.csv");
  long rows = -1;  // the header
  for (std::string line; std::getline(log, line);) ++rows;
  EXPECT_NEAR(static_cast<double>(rows), simulated * 200.0, 1.0);
}

TEST(CliFlags, CtrlCDuringTheExplicitBuildStopsItAndWritesNothing) {
  // ch6_pendulum builds its database (Alg. 6.1, about 10 s) before the first step.
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "cli" / "interrupted_build";
  fs::remove_all(dir);
  fs::create_directories(dir.parent_path());
  const fs::path out = dir.parent_path() / "interrupted_build_output.txt";
  const std::string cmd = "'" + std::string(EPC_BINARY_DIR) +
                          "/bin/epc' run ch6_pendulum --quiet --out '" + dir.string() + "' > '" +
                          out.string() + "' 2>&1 & pid=$!; sleep 1; kill -INT $pid; wait $pid";
  const int status = std::system(cmd.c_str());
  const int exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(out);
  const std::string output{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  ASSERT_EQ(exit_code, 130) << output;
  EXPECT_NE(output.find("while building the explicit database"), std::string::npos) << output;
  EXPECT_FALSE(fs::exists(dir / "summary.json"));
  EXPECT_FALSE(fs::exists(dir / "log.csv"));
}

}  // namespace
}  // namespace epc
