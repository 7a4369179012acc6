#pragma once
/// @file
/// An explicit database as C source for the microcontroller runtime (embedded/, Sect. 6.3), for
/// any ExplicitNmpc: a shipped scenario's loop or a user's own problem (models/model_loop.hpp,
/// or (A, B) in Python), and the recorded host run its QEMU replay checks.
///
/// Export. The runtime needs the problem's matrices and the database's active sets and
/// successor lists. Entries are re-indexed by decreasing usage, so that the runtime's "every
/// other entry by usage" is "by index" and needs no table; `export.json` maps the new indices
/// back. Floats are written as hexadecimal literals (exact). The written database is checked by
/// the runtime's own epc_init on the host before the export returns.
///
/// Replay. Each recorded query holds its inputs (x0, reference window, nominal inputs, c~, u_p),
/// written in single precision for the firmware, and the host's double-precision command and
/// controller index for `epc explicit-replay-check`.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "epc/controllers/explicit/explicit_nmpc.hpp"
#include "epc/controllers/registry.hpp"

namespace epc {

/// What the export writes besides the tables.
struct ExplicitCExportSettings {
  bool cached = false;  ///< also store H's factor, W and S Bcal (faster queries, more flash)
  double primal_tolerance = 1e-5;      ///< the runtime's KKT test, primal
  double dual_tolerance = 1e-5;        ///< and dual
  double dependency_tolerance = 1e-3;  ///< (0, 1): pivots below it mark a dependent active set
  /// @throws std::invalid_argument naming the first bad field.
  void Validate() const;
};

/// Bytes of each part of the exported database on a 32-bit target.
struct ExplicitCFootprint {
  long active_sets = 0, successors = 0, problem = 0, caches = 0;
  long database() const { return active_sets + successors; }
  long with_problem() const { return database() + problem; }
  long with_caches() const { return with_problem() + caches; }
};

/// One query of the explicit loop recorded on the host.
struct ReplayQuery {
  Eigen::VectorXd x;                ///< x0, n
  Eigen::MatrixXd reference;        ///< n x N
  Eigen::MatrixXd reference_input;  ///< m x N nominal inputs as the runtime reads them
  Eigen::VectorXd c_tilde;          ///< the affine term in use, n
  Eigen::VectorXd u_p;              ///< the compensation, m
  int hit = -1;                     ///< database entry (original index), -1: none
  int candidates = 0;
  Eigen::VectorXd u;  ///< the host's command
};

/// The C tables of one ExplicitNmpc's database.
class ExplicitCExport {
 public:
  /// @throws std::runtime_error if the controller's ordering or sizes are beyond the runtime
  ///   (Markov orderings only; at most 65535 entries, 256 one-sided rows; diagonal weights).
  ExplicitCExport(const ExplicitNmpc& nmpc, const ExplicitCExportSettings& settings);
  ~ExplicitCExport();
  ExplicitCExport(ExplicitCExport&&) noexcept;
  ExplicitCExport& operator=(ExplicitCExport&&) noexcept;

  /// Writes epc_database_config.h, epc_database.h and epc_database.c into `dir` (created),
  /// each through the atomic writer. `source` names the database in the header comment.
  void WriteSources(const std::string& dir, const std::string& source) const;

  /// Runs the runtime's epc_init on the host on the tables (when the host build's sizes hold
  /// them). @throws std::runtime_error naming the runtime's status.
  void SelfCheck() const;

  ExplicitCFootprint footprint() const;
  /// New (usage) index -> index in the database file.
  const std::vector<int>& original_index() const;
  int entries() const;
  int max_active() const;
  int max_candidates() const;
  bool run_encoding() const;  ///< active sets stored as runs (else as rows)
  bool cached() const;

  /// Writes replay_in.bin and replay_host.bin of `queries` into `dir` for the firmware and
  /// `epc explicit-replay-check`. @throws std::invalid_argument for a query of the wrong size.
  void WriteReplay(const std::vector<ReplayQuery>& queries, const std::string& dir) const;

  /// Writes export.json: sizes, tolerances, bytes, the index map, and `provenance` (e.g.
  /// {"database", path}, {"scenario", name}) plus `replay_queries` when >= 0.
  void WriteSummary(const std::string& dir,
                    const std::vector<std::pair<std::string, std::string>>& provenance,
                    long replay_queries) const;

  /// The whole export into `dir`: SelfCheck, WriteSources, WriteReplay of `replay` (when not
  /// null) and WriteSummary; nothing is written when the runtime refuses the tables.
  void Write(const std::string& dir, const std::string& source,
             const std::vector<ReplayQuery>* replay,
             const std::vector<std::pair<std::string, std::string>>& provenance) const;

  /// The footprint printed by `epc explicit-export`, two or three lines.
  std::string Describe(const std::string& dir) const;

  struct Tables;  ///< the runtime's tables (defined in the source, opaque here)

 private:
  std::unique_ptr<Tables> t_;
  const ExplicitNmpc* nmpc_;
  ExplicitCExportSettings settings_;
  ExplicitCFootprint cached_footprint_;  // of the same export with --cached, for the report
};

/// What the runtime reads for one query of `nmpc` on `input` (the current c~ and u_p of an
/// adaptive wrapper, else the model's c and zero) with the host's `command`.
ReplayQuery CaptureQuery(const ExplicitNmpc& nmpc, const ControllerInput& input,
                         const Eigen::VectorXd& c_tilde, const Eigen::VectorXd& u_p,
                         const Eigen::VectorXd& command);

/// `nmpc`'s database and settings with the runtime's safety controller (the unconstrained
/// optimum of the same QP, FiniteHorizonLqr), which a replay needs to match the firmware on
/// misses.
std::unique_ptr<ExplicitNmpc> WithRuntimeSafety(const ExplicitNmpc& nmpc);

/// A recorded closed loop for a problem without a scenario (a user's own model): from x*, the
/// loop's `simulate` (or its affine model) follows setpoints drawn uniformly in
/// [lower, upper] (n entries) and held for `hold_s` each, for `seconds`, at the loop's period,
/// with every query captured, on WithRuntimeSafety(nmpc) (`nmpc` itself is not queried).
/// @throws std::invalid_argument for bad sizes or durations, std::runtime_error if the
///   simulated state becomes non-finite.
std::vector<ReplayQuery> RecordSetpointReplay(const ExplicitNmpc& nmpc, const ControlLoopSpec& spec,
                                              const Eigen::VectorXd& lower,
                                              const Eigen::VectorXd& upper, double seconds,
                                              double hold_s, std::uint64_t seed);

}  // namespace epc
