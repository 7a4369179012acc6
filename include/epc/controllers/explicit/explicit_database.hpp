#pragma once
/// @file
/// The explicit controller database of Ch. 6 (Sect. 6.1.3): a fixed set of active sets
/// @f$ \mathcal{M} @f$ of the condensed QP (6.1), the transition counts @f$ \Phi @f$ between
/// consecutive controllers recorded while it was built, and the Markov-chain order derived from
/// them.
///
/// As for EPC (Ch. 4), an entry is only its active set: the law (6.3)-(6.4) and its KKT
/// certificate (6.5) are rebuilt from the current @f$ (A, B, \tilde c) @f$ (KktQuery), so the
/// same database serves an adapted model. @f$ \Phi_{ji} @f$ counts the steps at which controller
/// i was found with j the controller of the step before (self-loops included); the steps after
/// the root of the tree, which have no previous controller, are counted in `initial`.
///
/// Markov order. With @f$ \bar\Phi @f$ the row-normalized counts, @f$ \Omega_j @f$ lists the
/// successors of j (the i with @f$ \Phi_{ji} > 0 @f$) by decreasing probability, ties by index.
/// The two simplifications of Sect. 6.1.3:
///  - `SuccessorsCovering(j, rho)`: the shortest prefix of @f$ \Omega_j @f$ whose probabilities
///    sum to at least rho (thesis rho = 0.99);
///  - `KeepMostUsed(K)`: the K controllers with the largest column sums of @f$ \Phi @f$ (how
///    often each was entered), transitions among them kept.
/// `usage_order()` (all controllers by decreasing column sum plus initial count) is the order
/// used when there is no previous controller.
///
/// Merging (`Merge`): databases built for the same problem from other runs (seeds, machines)
/// combine into one whose active sets are the union and whose counts are the sums, which is what
/// a single build over the concatenated runs' transitions records.
///
/// Files (`Save`/`Load`): versioned JSON, written atomically, holding the problem signature
/// (model, sizes, horizon, constraint layout and a fingerprint of the weights, bounds, step and
/// nominal model), the active sets, @f$ \Phi @f$ as (from, to, count) triples, @f$ \Omega @f$,
/// the build statistics and growth curve, and an FNV-1a checksum of the content. A file for
/// another problem, truncated or corrupted, is refused with a message saying which.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "epc/controllers/epc/experience_database.hpp"
#include "epc/core/linearize.hpp"
#include "epc/mpc/mpc_problem.hpp"

namespace epc {

/// What a database was built for; two databases are interchangeable iff these are equal.
struct ExplicitProblemSignature {
  std::string model_name;
  int state_size = 0;
  int input_size = 0;
  int horizon = 0;
  ConstraintLayout layout;
  /// FNV-1a over the weights, bounds, bounded state indices, prediction step and the nominal
  /// (A, B): the laws a database reconstructs depend on all of them.
  std::uint64_t fingerprint = 0;

  /// The signature of `problem` on `model` at prediction step `dt`.
  static ExplicitProblemSignature Of(const std::string& model_name, const MpcProblem& problem,
                                     const AffineModel& model, double dt);
  /// Empty if equal; otherwise the first difference, in words.
  std::string Difference(const ExplicitProblemSignature& other) const;
};

/// How a database was built (Tables 6.1 and 6.3), summed over merged runs.
struct ExplicitBuildStats {
  long branches = 0;          ///< tree branches (samples simulated)
  long steps = 0;             ///< simulated control steps
  long qp_solves = 0;         ///< QPs solved on misses
  long infeasible_steps = 0;  ///< steps whose QP had no solution (soft MPC used)
  /// Branches ended early because their reference left the state constraints (Sect. 6.1.2);
  /// those that ended before their first step added no node.
  long truncated_branches = 0;
  double seconds = 0.0;  ///< wall time of generation
  int runs = 1;          ///< databases merged into this one
  /// Database size after each branch that added a controller: (branch index, size) (Fig. 6.1).
  std::vector<std::pair<long, int>> growth;
};

/// The database: active sets, transition counts and their Markov order.
class ExplicitDatabase {
 public:
  ExplicitDatabase() = default;
  explicit ExplicitDatabase(ExplicitProblemSignature signature);

  int size() const { return static_cast<int>(active_sets_.size()); }
  const ExplicitProblemSignature& signature() const { return signature_; }
  /// Sorted one-sided rows of entry i (the layout of experience_database.hpp).
  const std::vector<int>& active_set(int i) const { return active_sets_[i]; }
  /// Index of the entry with exactly these rows, or -1.
  int Find(std::span<const int> rows) const;
  /// Adds `rows` (or finds them). @returns the index.
  /// @throws std::invalid_argument if the rows are not a valid active set of the layout.
  int Add(std::span<const int> rows);

  /// Counts `count` transitions from entry `from` (-1: no previous controller) to `to`.
  void CountTransition(int from, int to, long count = 1);
  /// Phi_{from,to} (from = -1: the initial count of `to`).
  long transitions(int from, int to) const;
  /// Transitions out of `from` (its row sum).
  long outgoing(int from) const;
  /// How often entry i was entered (its column sum plus its initial count).
  long usage(int i) const { return usage_[i]; }
  long total_transitions() const { return total_; }

  /// Omega_j: successors of j by decreasing count (ties by index); j = -1 gives usage_order().
  std::vector<int> Successors(int from) const;
  /// The shortest prefix of Successors(from) covering at least `rho` of its transitions
  /// (rho in (0, 1]; 1 keeps every successor).
  std::vector<int> SuccessorsCovering(int from, double rho) const;
  /// Every entry by decreasing usage (ties by index).
  std::vector<int> usage_order() const;

  /// A database of the `count` most used entries (all when count >= size()), re-indexed by
  /// decreasing usage, with the transitions among them.
  ExplicitDatabase KeepMostUsed(int count) const;
  /// Adds the entries and counts of `other` (same signature) and sums the build statistics.
  /// @throws std::invalid_argument naming the difference if the signatures differ.
  void Merge(const ExplicitDatabase& other);

  ExplicitBuildStats& stats() { return stats_; }
  const ExplicitBuildStats& stats() const { return stats_; }

  /// Writes the file described above, atomically.
  /// @throws std::runtime_error if it cannot be written.
  void Save(const std::string& path) const;
  /// Reads a file written by Save.
  /// @throws std::runtime_error if it cannot be read; std::invalid_argument naming the problem
  ///   if it is not a database file, of another version, truncated or corrupted.
  static ExplicitDatabase Load(const std::string& path);

 private:
  ExplicitProblemSignature signature_;
  std::vector<std::vector<int>> active_sets_;
  std::map<std::vector<int>, int> index_;
  // Phi row by row: rows_[from + 1] maps `to` -> count (row 0 is the initial count).
  std::vector<std::map<int, long>> rows_{1};
  std::vector<long> usage_;
  long total_ = 0;
  ExplicitBuildStats stats_;
};

}  // namespace epc
