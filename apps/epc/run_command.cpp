// `epc run` and `epc list`: scenario files from scenarios/ (or a path).
#include <algorithm>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "commands.hpp"
#include "did_you_mean.hpp"
#include "epc/io/atomic_file.hpp"
#include "epc/planning/cl_rrt_stop.hpp"
#include "epc/runner/scenario_runner.hpp"

namespace epc::app {
namespace {

namespace fs = std::filesystem;

// Set by the first Ctrl-C of a run (the handler then resets itself, so a second one ends the
// process at once). Only a sig_atomic_t is safe to write from a signal handler.
volatile std::sig_atomic_t g_interrupted = 0;

extern "C" void OnInterrupt(int) { g_interrupted = 1; }

/// SIGINT stops the run at its next step while this object lives.
class InterruptGuard {
 public:
  InterruptGuard() {
    g_interrupted = 0;
    struct sigaction a {};
    a.sa_handler = OnInterrupt;
    a.sa_flags = SA_RESETHAND;
    sigemptyset(&a.sa_mask);
    sigaction(SIGINT, &a, &previous_);
  }
  ~InterruptGuard() { sigaction(SIGINT, &previous_, nullptr); }
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;

 private:
  struct sigaction previous_ {};
};

}  // namespace

std::string ResolveScenario(const std::string& name_or_path) {
  if (fs::is_regular_file(name_or_path)) return name_or_path;
  const fs::path candidate = fs::path(ScenarioDirectory()) / (name_or_path + ".yaml");
  if (fs::is_regular_file(candidate)) return candidate.string();
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(ScenarioDirectory(), ec)) {
    if (e.path().extension() == ".yaml") names.push_back(e.path().stem().string());
  }
  std::sort(names.begin(), names.end());
  throw std::runtime_error("no scenario '" + name_or_path + "'" + DidYouMean(name_or_path, names) +
                           " (not a file, and not in " + ScenarioDirectory() +
                           "; `epc list` shows the shipped ones)");
}

std::vector<ScenarioInfo> ListScenarios() {
  std::vector<ScenarioInfo> out;
  const std::string dir = ScenarioDirectory();
  if (!fs::is_directory(dir)) throw std::runtime_error("scenario directory " + dir + " not found");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  // One unreadable file is reported and skipped; the others are still listed.
  for (const auto& f : files) {
    try {
      out.push_back(ReadScenarioInfo(f.string()));
    } catch (const std::exception& e) {
      ScenarioInfo bad;
      bad.name = f.stem().string();
      bad.path = f.string();
      bad.error = e.what();
      out.push_back(bad);
    }
  }
  return out;
}

void PrintReport(const RunReport& r) {
  std::printf("%s%s (seed %lu, %.1f s simulated) -> %s\n", r.scenario.c_str(),
              r.variant.empty() ? "" : (" [" + r.variant + "]").c_str(), r.seed, r.duration_s,
              r.out_dir.c_str());
  std::vector<std::string> keys = {"position_rmse_m",       "position_max_error_m",
                                   "angle_rmse_rad",        "angle_max_error_rad",
                                   "cross_track_mean_m",    "cross_track_std_m",
                                   "input_violation_count", "controllers_learned",
                                   "intermediate_fraction", "aborted"};
  // Every bound checked (metrics.velocity_limit_mps, metrics.limits, the plant's own).
  for (const auto& [k, v] : r.metrics) {
    if (k.rfind("max_violation_", 0) == 0) keys.push_back(k);
  }
  for (const std::string& key : keys) {
    const auto it = r.metrics.find(key);
    if (it != r.metrics.end()) std::printf("  %-28s %.5g\n", key.c_str(), it->second);
  }
  for (const auto& [k, s] : r.timing_us) {
    std::printf("  %-28s median %.2f us  p99 %.2f us  max %.1f us  (%ld calls)\n",
                (k + " time").c_str(), s.median, s.p99, s.max, s.count);
  }
}

void RegisterRunCommands(CLI::App& app) {
  auto opts = std::make_shared<RunOptions>();
  auto scenario = std::make_shared<std::string>();
  auto seed = std::make_shared<std::string>();
  auto quiet = std::make_shared<bool>(false);
  CLI::App* run = app.add_subcommand(
      "run", "Run a scenario and write summary.json and log.csv (plots: scripts/plot_run.py DIR)");
  run->add_option("scenario", *scenario, "scenario file or name (see `epc list`)")->required();
  run->add_option("--out", opts->out_dir, "output directory (default out/<scenario>)");
  run->add_option("--seed", *seed, "random seed, 0 .. 2^63-1 (default: the scenario's)");
  run->add_option("--variant", opts->variant,
                  "run one of the scenario's variants (`epc list` shows them)");
  // One value per --set, so `--set a=1 SCENARIO` keeps SCENARIO as the positional argument.
  run->add_option("--set", opts->overrides, "override a scenario key: key=value (repeatable)")
      ->expected(1)
      ->allow_extra_args(false)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  run->add_flag("--allow-large", opts->allow_large,
                "run even past the memory and integration-step limits");
  run->add_option("--db-in", opts->db_in, "load the database of the fastest EPC/NPE loop");
  run->add_option("--db-out", opts->db_out, "save the database of the fastest EPC/NPE loop");
  run->add_flag("--quiet", *quiet, "no progress bar");
  run->callback([opts, scenario, seed, quiet] {
    const std::string path = ResolveScenario(*scenario);
    RunOptions o = *opts;
    // The variant names a folder below --out: a path in it would write elsewhere.
    if (!o.variant.empty() && (o.variant == "." || o.variant == ".." ||
                               o.variant.find_first_of("/\\") != std::string::npos)) {
      throw CLI::ValidationError("--variant", "expected a variant name, got '" + o.variant + "'");
    }
    // Found before the run, not after it (the run's work would be lost).
    if (!o.db_out.empty()) CheckWritableTarget(o.db_out);
    if (o.out_dir.empty() || o.out_dir == "out/run") {
      o.out_dir = "out/" + fs::path(path).stem().string();
      if (!o.variant.empty()) o.out_dir += "/" + o.variant;
    }
    if (!seed->empty()) {
      // Strictly a whole number in range: no sign, no fraction, no silent clamping.
      std::size_t used = 0;
      unsigned long long v = 0;
      try {
        if ((*seed)[0] == '-' || (*seed)[0] == '+') throw std::invalid_argument("sign");
        v = std::stoull(*seed, &used, 10);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != seed->size() || v > 9223372036854775807ULL) {
        throw CLI::ValidationError("--seed",
                                   "expected a whole number in [0, 2^63-1], got '" + *seed + "'");
      }
      o.has_seed = true;
      o.seed = static_cast<unsigned long>(v);
    }
    o.progress = !*quiet;
    // Ctrl-C: the steps so far are scored and written, as for an aborted run.
    const InterruptGuard guard;
    o.keep_going = [](double) { return g_interrupted == 0; };
    o.write_partial_on_stop = true;
    // A database the run builds first (an explicit_nmpc loop, Alg. 6.1) stops too; nothing of it
    // is kept, and the run has no steps to write.
    const ScopedClRrtStopCheck stop_build([] { return g_interrupted == 0; });
    RunReport r;
    try {
      r = RunScenario(path, o);
    } catch (const ClRrtStopped&) {
      std::fprintf(stderr,
                   "epc: interrupted (Ctrl-C) while building the explicit database, before the "
                   "first step; nothing was written\n");
      throw RunInterrupted();
    }
    PrintReport(r);
    if (r.stopped) {
      std::fprintf(stderr,
                   "epc: run interrupted (Ctrl-C) at %s; the partial outputs are in %s "
                   "(summary.json: metrics aborted = 1, stopped = 1)\n",
                   r.abort_reason.c_str(), r.out_dir.c_str());
      throw RunInterrupted();
    }
    if (!r.abort_reason.empty()) {
      std::fprintf(stderr, "epc: run aborted at %s (outputs written to %s)\n",
                   r.abort_reason.c_str(), r.out_dir.c_str());
      throw RunAborted();
    }
  });
  opts->out_dir.clear();

  CLI::App* list = app.add_subcommand("list", "List the shipped scenarios");
  list->callback([] {
    bool bad = false;
    for (const ScenarioInfo& s : ListScenarios()) {
      if (!s.error.empty()) {
        std::fprintf(stderr, "%-28s [unreadable] %s\n", s.name.c_str(), s.error.c_str());
        bad = true;
        continue;
      }
      std::string variants;
      for (const std::string& v : s.variants) variants += (variants.empty() ? "" : ", ") + v;
      std::printf(
          "%-28s %s%s%s\n", s.name.c_str(),
          s.waiting_for.empty() ? "" : ("[waiting for " + s.waiting_for + "] ").c_str(),
          s.description.c_str(),
          variants.empty() ? "" : ("\n" + std::string(29, ' ') + "variants: " + variants).c_str());
    }
    if (bad) throw std::runtime_error("some scenario files cannot be read (listed above)");
  });
}

}  // namespace epc::app
