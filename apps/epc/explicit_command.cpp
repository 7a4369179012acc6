// `epc explicit-build SCENARIO --out FILE` (Alg. 6.1 for the scenario's explicit_nmpc loop) and
// `epc explicit-merge A.json B.json ... --out FILE` (databases of several runs into one).
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "epc/runner/explicit_build.hpp"

namespace epc::app {
namespace {

void PrintDatabase(const ExplicitDatabase& db, const std::string& out) {
  const ExplicitBuildStats& s = db.stats();
  std::printf(
      "%s: %d controllers from %ld branches (%ld ended at the state constraints; %ld simulated "
      "steps, %ld QPs solved, %ld infeasible steps, %d run%s, %.1f s)\n",
      out.c_str(), db.size(), s.branches, s.truncated_branches, s.steps, s.qp_solves,
      s.infeasible_steps, s.runs, s.runs == 1 ? "" : "s", s.seconds);
}

}  // namespace

void RegisterExplicitCommands(CLI::App& app) {
  struct BuildOptions {
    std::string scenario, out, variant;
    std::vector<std::string> overrides;
    bool quiet = false;
  };
  auto opts = std::make_shared<BuildOptions>();
  CLI::App* build = app.add_subcommand(
      "explicit-build",
      "Build the explicit NMPC database of a scenario's explicit_nmpc loop (Alg. 6.1)");
  build->add_option("scenario", opts->scenario, "scenario file or name")->required();
  build->add_option("--out", opts->out, "database file to write")->required();
  build->add_option("--variant", opts->variant, "one of the scenario's variants");
  build->add_option("--set", opts->overrides, "override a scenario key: key=value (repeatable)")
      ->expected(1)
      ->allow_extra_args(false)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  build->add_flag("--quiet", opts->quiet, "no progress line");
  build->callback([opts] {
    const std::string path = ResolveScenario(opts->scenario);
    const ExplicitBuildResult r =
        BuildScenarioExplicitDatabase(path, opts->variant, opts->overrides, !opts->quiet);
    r.database.Save(opts->out);
    PrintDatabase(r.database, opts->out);
    const ExplicitFootprint& f = r.footprint;
    std::printf(
        "  run-time storage: %ld bytes (active sets %ld, successor lists %ld; %.1f successors "
        "per entry), %ld bytes with the cached laws\n",
        f.bytes(), f.active_set_bytes, f.successor_bytes, f.successors_mean, f.bytes_with_cache());
  });

  auto merge_in = std::make_shared<std::vector<std::string>>();
  auto merge_out = std::make_shared<std::string>();
  CLI::App* merge = app.add_subcommand(
      "explicit-merge", "Merge explicit databases built for the same problem (sums the counts)");
  merge->add_option("inputs", *merge_in, "database files")->required()->expected(1, -1);
  merge->add_option("--out", *merge_out, "merged database file")->required();
  merge->callback([merge_in, merge_out] {
    ExplicitDatabase db = ExplicitDatabase::Load(merge_in->front());
    for (std::size_t i = 1; i < merge_in->size(); ++i) {
      const ExplicitDatabase other = ExplicitDatabase::Load((*merge_in)[i]);
      try {
        db.Merge(other);
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error((*merge_in)[i] + ": " + e.what());
      }
    }
    db.Save(*merge_out);
    PrintDatabase(db, *merge_out);
  });
}

}  // namespace epc::app
