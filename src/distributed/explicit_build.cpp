#include "epc/distributed/explicit_build.hpp"

#include "epc/runner/scenario_runner.hpp"

namespace epc::distributed {
namespace {

void Mix(std::uint64_t* h, std::int64_t v) {
  for (int i = 0; i < 8; ++i) {
    *h = (*h ^ static_cast<std::uint64_t>((v >> (8 * i)) & 0xff)) * 0x100000001b3ull;
  }
}

}  // namespace

std::uint64_t DatabaseDigest(const ExplicitDatabase& db) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  Mix(&h, db.size());
  for (int i = 0; i < db.size(); ++i) {
    for (const int r : db.active_set(i)) Mix(&h, r);
    Mix(&h, -1);
  }
  for (int from = -1; from < db.size(); ++from) {
    for (const int to : db.Successors(from)) {
      Mix(&h, to);
      Mix(&h, db.transitions(from, to));
    }
    Mix(&h, -2);
  }
  const ExplicitBuildStats& s = db.stats();
  for (const long v :
       {s.branches, s.steps, s.qp_solves, s.infeasible_steps, s.truncated_branches}) {
    Mix(&h, v);
  }
  for (const auto& [branch, size] : s.growth) {
    Mix(&h, branch);
    Mix(&h, size);
  }
  return h;
}

DistributedBuildResult BuildScenarioExplicitDatabaseOnRanks(Session& session,
                                                            const std::string& path,
                                                            const DistributedBuildOptions& o) {
  RoundJournalSettings journal;
  journal.checkpoint = session.root() ? o.checkpoint : std::string();
  journal.checkpoint_rounds = o.checkpoint_rounds;
  journal.resume = o.resume;
  journal.threads_per_rank = o.threads_per_rank;
  // The resolved scenario (variant and overrides applied, round size and seed included).
  journal.identity = LoadScenarioConfig(path, o.variant, o.overrides).Dump();
  MpiRoundExecutor executor(session, journal);
  DistributedBuildResult out;
  {
    const ScopedClRrtRoundExecutor use(&executor);
    out.build =
        BuildScenarioExplicitDatabase(path, o.variant, o.overrides, o.progress && session.root());
  }
  out.rounds = executor.stats();
  const std::uint64_t digest = DatabaseDigest(out.build.database);
  ByteWriter w;
  w.Put<std::uint64_t>(digest);
  for (const std::string& other : session.AllGather(w.bytes())) {
    ByteReader r(other);
    if (r.Get<std::uint64_t>() != digest) {
      throw JobError(
          "the ranks ended with different databases (a rank of another binary or "
          "architecture?)");
    }
  }
  return out;
}

}  // namespace epc::distributed
