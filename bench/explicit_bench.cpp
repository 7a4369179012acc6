// Explicit adaptive NMPC (Ch. 6): database generation throughput (Alg. 6.1) with one and two
// threads, and the closed-loop query (Alg. 6.2) per ordering on the shipped scenarios' databases.
// Query times are the explicit loop's per-step compute times over a 60 s closed-loop run
// (search, law and, on a miss, the safety controller), reported as median / p99 / max counters
// with the candidates evaluated per query and the coverage.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>
#include <string>

#include "epc/runner/explicit_build.hpp"
#include "epc/runner/scenario_runner.hpp"

namespace epc {
namespace {

namespace fs = std::filesystem;

std::string ScenarioPath(const std::string& name) {
  return std::string(EPC_SOURCE_DIR) + "/scenarios/" + name + ".yaml";
}

// args: threads.
void BM_ExplicitBuildPendulum(benchmark::State& state) {
  const std::string threads = std::to_string(state.range(0));
  double steps = 0.0, seconds = 0.0;
  int size = 0;
  for (auto _ : state) {
    const ExplicitBuildResult r =
        BuildScenarioExplicitDatabase(ScenarioPath("ch6_pendulum"), "markov",
                                      {"control.loop.settings.build.consecutive_covered=20000",
                                       "control.loop.settings.build.threads=" + threads},
                                      false);
    steps += static_cast<double>(r.database.stats().steps);
    seconds += r.database.stats().seconds;
    size = r.database.size();
  }
  state.counters["steps_per_s"] = steps / seconds;
  state.counters["controllers"] = size;
}
BENCHMARK(BM_ExplicitBuildPendulum)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Iterations(1)
    ->Unit(benchmark::kSecond);

struct Case {
  const char* scenario;
  const char* loop;     // settings path of the explicit loop
  const char* variant;  // the variant whose build the database comes from
};
const Case kCases[] = {{"ch6_attitude", "control.inner", "markov_simplified"},
                       {"ch6_crazyflie_line", "control.outer", ""},
                       {"ch6_pendulum", "control.loop", "markov"}};
const char* kOrderings[] = {"simple", "markov", "markov_simplified"};

// The scenario's database, built once per process.
const std::string& DatabaseFile(const Case& c) {
  static std::map<std::string, std::string> files;
  auto it = files.find(c.scenario);
  if (it != files.end()) return it->second;
  const fs::path dir = fs::temp_directory_path() / "epc_explicit_bench";
  fs::create_directories(dir);
  const std::string path = (dir / (std::string(c.scenario) + ".json")).string();
  BuildScenarioExplicitDatabase(ScenarioPath(c.scenario), c.variant, {}, false).database.Save(path);
  return files.emplace(c.scenario, path).first->second;
}

// args: case, ordering.
void BM_ExplicitClosedLoopQuery(benchmark::State& state) {
  const Case& c = kCases[state.range(0)];
  const std::string ordering = kOrderings[state.range(1)];
  RunOptions o;
  o.progress = false;
  o.variant = c.variant;
  o.db_in = DatabaseFile(c);
  o.out_dir = (fs::temp_directory_path() / "epc_explicit_bench" / "run").string();
  o.overrides = {"duration_s=60", std::string(c.loop) + ".settings.ordering=" + ordering};
  RunReport r;
  for (auto _ : state) r = RunScenario(ScenarioPath(c.scenario), o);
  const std::string loop = std::string(c.loop).substr(8);  // control.X -> X
  const SampleSummary& t = r.timing_us.at(loop + "_controller");
  state.counters["median_us"] = t.median;
  state.counters["p99_us"] = t.p99;
  state.counters["max_us"] = t.max;
  state.counters["candidates"] = r.metrics.at("explicit_candidates_mean");
  state.counters["coverage"] = r.metrics.at("explicit_coverage");
  state.counters["entries"] = r.metrics.at("controllers_learned");
  state.SetLabel(std::string(c.scenario) + " " + ordering);
}
BENCHMARK(BM_ExplicitClosedLoopQuery)
    ->ArgsProduct({{0, 1, 2}, {0, 1, 2}})
    ->ArgNames({"case", "ordering"})
    ->Iterations(1)
    ->Unit(benchmark::kSecond);

}  // namespace
}  // namespace epc
