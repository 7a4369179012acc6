#pragma once
/// @file
/// `epc explicit-build` on the ranks of an MPI job (collective): the scenario's database built by
/// Alg. 6.1 with its rounds on the ranks (round_executor.hpp), checkpointed every few rounds and
/// resumable. Every rank ends holding the database; the ranks' databases are compared (a digest
/// of entries, transitions and counts) and a difference is an error. With one rank (run without
/// mpirun) it is the single-process build, with the journal and checkpoints.

#include <string>
#include <vector>

#include "epc/distributed/round_executor.hpp"
#include "epc/distributed/session.hpp"
#include "epc/runner/explicit_build.hpp"

namespace epc::distributed {

/// What to build and how.
struct DistributedBuildOptions {
  std::string variant;
  std::vector<std::string> overrides;  ///< `key=value`, as `epc explicit-build --set`
  bool progress = false;               ///< the progress line on rank 0 (stderr)
  std::string checkpoint;              ///< file rank 0 rewrites every checkpoint_rounds rounds
  int checkpoint_rounds = 50;
  std::string resume;  ///< checkpoint to continue from
  int threads_per_rank = 1;
};

/// The database and what the ranks did.
struct DistributedBuildResult {
  ExplicitBuildResult build;
  RoundExecutorStats rounds;
};

/// A 64-bit digest of a database's entries, transitions and build counts (not its wall time).
std::uint64_t DatabaseDigest(const ExplicitDatabase& db);

/// Builds the database of the scenario at `path` over the ranks of `session` (collective).
/// @throws JobError on every rank for a rank's failure or ranks that disagree; ConfigError for
///   bad settings (on every rank, as every rank reads the same files).
DistributedBuildResult BuildScenarioExplicitDatabaseOnRanks(Session& session,
                                                            const std::string& path,
                                                            const DistributedBuildOptions& options);

}  // namespace epc::distributed
