#pragma once
/// @file
/// Alg. 6.1's rounds on the ranks of an MPI job (planning/cl_rrt_round.hpp). Every rank holds the
/// whole tree and database and draws the same targets; branch b of a round is simulated by rank
/// b mod K, the results are all-gathered (each rank sends its branches to every other) and every
/// rank merges all of them in sample order, exactly as the threads of one process do. The merge
/// is deterministic integer bookkeeping on bit-identical inputs, so the ranks hold the same
/// database after every round and no database is broadcast: the traffic of a round is its
/// branches' results (new active sets with their laws, one event per step, the end node).
///
/// Guarantee: for a given problem, seed and round size (`build.threads`), the database is the
/// same whatever the number of ranks K, and the same as one process with that many threads
/// (every rank runs the same binary on the same architecture; doubles travel bit for bit). Only
/// the recorded wall time (`stats.seconds`) differs.
///
/// Checkpoints: rank 0 keeps the journal of every round's results and writes it atomically
/// every `checkpoint_rounds` rounds; a build resumed from it replays the journal's rounds (their
/// merge only, no simulation) and goes on, so it ends with the database of an uninterrupted
/// build, whatever K before and after.

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "epc/distributed/bytes.hpp"
#include "epc/distributed/session.hpp"
#include "epc/planning/cl_rrt_round.hpp"

namespace epc::distributed {

/// A branch in bytes (bytes.hpp), and back. @throws std::runtime_error for malformed bytes.
void EncodeBranch(const ClRrtBranch& branch, ByteWriter* out);
ClRrtBranch DecodeBranch(ByteReader* in);

/// Journal and checkpoint settings of a distributed build.
struct RoundJournalSettings {
  std::string checkpoint;      ///< file rank 0 writes (empty: none)
  int checkpoint_rounds = 50;  ///< rounds between checkpoints
  std::string resume;          ///< checkpoint to replay first (empty: start afresh)
  /// What the journal belongs to (the resolved scenario); a resume from another build's
  /// checkpoint is refused.
  std::string identity;
  /// Threads each rank simulates its branches on (its share of a round, at most).
  int threads_per_rank = 1;
};

/// What the ranks did, for the README's measurements.
struct RoundExecutorStats {
  long rounds = 0;
  long replayed_rounds = 0;
  std::int64_t bytes_gathered = 0;  ///< sum over rounds of every rank's results
  double simulate_s = 0.0;          ///< this rank's branch simulation
  double exchange_s = 0.0;          ///< the all-gather (waiting for the slowest rank included)
  double merge_s = 0.0;             ///< between rounds: merge, tree update, next targets
  /// The same three phases in this process's CPU time (every thread, MPI's own included): a
  /// phase whose CPU time exceeds its wall time ran threads; an exchange whose CPU time is a
  /// small part of its wall time waited without spinning.
  double simulate_cpu_s = 0.0;
  double exchange_cpu_s = 0.0;
  double merge_cpu_s = 0.0;
  /// Per round: its branches, the bytes gathered, the exchange and the merge after it.
  struct Round {
    int branches = 0;
    std::int64_t bytes = 0;
    double exchange_s = 0.0;
    double merge_s = 0.0;
    double simulate_s = 0.0;        ///< this rank's share, wall time
    std::vector<int> branch_steps;  ///< simulated steps of each branch, in sample order
  };
  std::vector<Round> per_round;
};

/// The executor of a distributed build.
class MpiRoundExecutor final : public ClRrtRoundExecutor {
 public:
  /// Reads (on rank 0) and shares the journal to resume from. @throws std::runtime_error for
  ///   an unreadable checkpoint or one of another build.
  MpiRoundExecutor(Session& session, RoundJournalSettings journal);

  /// A rank simulates its share of a round (branches b = rank mod K) on up to
  /// `threads_per_rank` threads.
  int Workers(int round_size) const override;
  /// @throws JobError on every rank when a rank's branch threw (naming the rank, the round and
  ///   the branch).
  std::vector<ClRrtBranch> RunRound(long round, int count, const ClRrtBranchRun& run) override;

  /// Writes the checkpoint now (rank 0; nothing without a checkpoint file).
  void WriteCheckpoint() const;
  const RoundExecutorStats& stats() const { return stats_; }

 private:
  std::vector<ClRrtBranch> Replay(long round, int count);
  Session& session_;
  RoundJournalSettings settings_;
  std::vector<std::string> replay_;   // the resumed journal's rounds
  std::vector<std::string> journal_;  // rank 0: every round's results, encoded
  RoundExecutorStats stats_;
  std::chrono::steady_clock::time_point last_end_;
  double last_end_cpu_ = 0.0;
  bool started_ = false;
};

}  // namespace epc::distributed
