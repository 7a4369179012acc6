// `epc explicit-build SCENARIO --out FILE` (Alg. 6.1 for the scenario's explicit_nmpc loop) and
// `epc explicit-merge A.json B.json ... --out FILE` (databases of several runs into one). Under
// `mpirun -np K` (or with --checkpoint/--resume) the build's rounds run on the ranks
// (distributed/explicit_build.hpp) and rank 0 writes the file.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "epc/distributed/explicit_build.hpp"
#include "epc/io/atomic_file.hpp"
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

void PrintFootprint(const ExplicitFootprint& f) {
  std::printf(
      "  run-time storage: %ld bytes (active sets %ld, successor lists %ld; %.1f successors "
      "per entry), %ld bytes with the cached laws\n",
      f.bytes(), f.active_set_bytes, f.successor_bytes, f.successors_mean, f.bytes_with_cache());
}

// Per round: branches, bytes all-gathered, exchange and merge seconds, the database size after
// the round (from the build's growth record) and the steps of each branch (space-separated).
void WriteRoundLog(const std::string& path, const distributed::RoundExecutorStats& st,
                   const ExplicitDatabase& db) {
  WriteFileAtomically(path, [&](std::ostream& o) {
    o << "round,branches,bytes,simulate_s,exchange_s,merge_s,database_size,branch_steps\n";
    long branches = 0;
    std::size_t g = 0;
    int size = 0;
    const auto& growth = db.stats().growth;
    for (std::size_t r = 0; r < st.per_round.size(); ++r) {
      const auto& round = st.per_round[r];
      branches += round.branches;
      while (g < growth.size() && growth[g].first <= branches) size = growth[g++].second;
      o << r + 1 + st.replayed_rounds << "," << round.branches << "," << round.bytes << ","
        << round.simulate_s << "," << round.exchange_s << "," << round.merge_s << "," << size
        << ",";
      for (std::size_t b = 0; b < round.branch_steps.size(); ++b) {
        o << (b == 0 ? "" : " ") << round.branch_steps[b];
      }
      o << "\n";
    }
  });
}

// Every rank's time per phase, wall and CPU, gathered on rank 0 (one line per rank there): where
// a job's CPU time beyond the single process's goes.
std::vector<std::string> GatherPhaseTimes(distributed::Session& session,
                                          const distributed::RoundExecutorStats& st) {
  char line[256];
  std::snprintf(line, sizeof line,
                "  rank %d: simulation %.2f s (CPU %.2f s), exchange %.2f s (CPU %.2f s), merge "
                "%.2f s (CPU %.2f s)",
                session.rank(), st.simulate_s, st.simulate_cpu_s, st.exchange_s, st.exchange_cpu_s,
                st.merge_s, st.merge_cpu_s);
  return session.AllGather(line);
}

}  // namespace

void RegisterExplicitCommands(CLI::App& app) {
  struct BuildOptions {
    std::string scenario, out, variant;
    std::vector<std::string> overrides;
    bool quiet = false;
    std::string checkpoint, resume, round_log;
    int checkpoint_rounds = 50;
    int threads_per_rank = 1;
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
  build->add_option("--checkpoint", opts->checkpoint,
                    "rewrite this checkpoint (the rounds so far) every --checkpoint-rounds rounds");
  build->add_option("--checkpoint-rounds", opts->checkpoint_rounds, "rounds between checkpoints")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  build->add_option("--resume", opts->resume,
                    "continue the build a checkpoint recorded (same scenario and settings; any "
                    "number of ranks)");
  build
      ->add_option("--threads-per-rank", opts->threads_per_rank,
                   "threads each MPI rank simulates its branches of a round on")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  build->add_option("--round-log", opts->round_log,
                    "CSV of every round: branches, bytes exchanged, exchange and merge seconds");
  build->footer(
      "Under `mpirun -np K epc explicit-build ...` the branches of each round (build.threads of "
      "them, the round size) are simulated on the K ranks and every rank merges them in sample "
      "order: for a seed and round size the database is the same whatever K. Rank 0 prints the "
      "progress and writes --out (and the checkpoints).");
  build->callback([opts] {
    const std::string path = ResolveScenario(opts->scenario);
    const bool on_ranks = distributed::LaunchedByMpiLauncher() || !opts->checkpoint.empty() ||
                          !opts->resume.empty() || !opts->round_log.empty();
    if (!on_ranks) {
      const ExplicitBuildResult r =
          BuildScenarioExplicitDatabase(path, opts->variant, opts->overrides, !opts->quiet);
      r.database.Save(opts->out);
      PrintDatabase(r.database, opts->out);
      PrintFootprint(r.footprint);
      return;
    }
    distributed::Session session;
    try {
      if (session.root()) CheckWritableTarget(opts->out);
      distributed::DistributedBuildOptions o;
      o.variant = opts->variant;
      o.overrides = opts->overrides;
      o.progress = !opts->quiet;
      o.checkpoint = opts->checkpoint;
      o.checkpoint_rounds = opts->checkpoint_rounds;
      o.resume = opts->resume;
      // One process on its own simulates a round on as many threads as it has branches.
      o.threads_per_rank = session.distributed() ? opts->threads_per_rank : 256;
      const distributed::DistributedBuildResult r =
          distributed::BuildScenarioExplicitDatabaseOnRanks(session, path, o);
      const std::vector<std::string> phases = GatherPhaseTimes(session, r.rounds);
      if (!session.root()) return;
      r.build.database.Save(opts->out);
      PrintDatabase(r.build.database, opts->out);
      PrintFootprint(r.build.footprint);
      const distributed::RoundExecutorStats& st = r.rounds;
      std::printf(
          "  %d rank%s: %ld rounds (%ld replayed from --resume), %.3g MB exchanged, simulation "
          "%.2f s, exchange %.2f s, merge %.2f s (rank 0)\n",
          session.size(), session.size() == 1 ? "" : "s", st.rounds, st.replayed_rounds,
          static_cast<double>(st.bytes_gathered) / 1e6, st.simulate_s, st.exchange_s, st.merge_s);
      for (const std::string& line : phases) std::printf("%s\n", line.c_str());
      if (!opts->round_log.empty()) WriteRoundLog(opts->round_log, st, r.build.database);
    } catch (const distributed::JobError&) {
      throw;  // every rank knows it and ends with it
    } catch (const std::exception& e) {
      if (session.distributed()) session.Abort(e.what());
      throw;
    }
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
