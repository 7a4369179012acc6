#pragma once
/// @file
/// Runs a scenario file (scenarios/*.yaml) for any plant: builds the plant (runner/
/// plant_registry.hpp), the trajectory (runner/scenario_trajectory.hpp), the estimator
/// (runner/state_estimator.hpp) and the loop structure with its controllers
/// (runner/loop_structure.hpp), closes the loop at the fastest loop's rate, and writes
/// `summary.json` and `log.csv` (one row per step: time, lap, every state and its reference,
/// every input, the disturbance truth, and per loop its status, database index, compute time and
/// disturbance estimate) into the output directory. Metrics: runner/run_metrics.hpp and the
/// plant's own. The runner writes data; scripts/plot_run.py draws it (STYLE.md rule 12).
///
/// Scenario schema (every key is checked; an unknown key is an error with file and line):
/// @code
/// name: ch4_ellipse_torque_region        # must match the file name
/// description: "..."
/// thesis: {...}                          # free-form: what the thesis reports (for REPORT.md)
/// waiting_for: "EPC with LWPR"           # present: not runnable yet (listed, not run)
/// duration_s: 60                         # default: the trajectory's duration
/// seed: 1                                # replaced by --seed
/// plant: {type: quadrotor | skid_steer | pendulum, ...}   # see plant_registry.hpp
/// disturbances: [...]                    # the plant's kinds (e.g. region_torque, fans)
/// estimator: {type: ekf | ukf, measurement: NAME, process_noise_std: [...]}  # default:
///                                        # controllers see the true state
/// trajectory: {type: ellipse | horizontal_circle | vertical_circle | line | steps | random |
///              waypoints | hover, ...shape settings...}
/// control:
///   structure: cascade                  # or single (default: the plant's own)
///   outer: {controller: lqr, rate_hz: 100, settings: {...}}   # cascade: translational loop
///   inner: {controller: epc, rate_hz: 200, settings: {...}}   # cascade: attitude loop
///   loop: {controller: epc, rate_hz: 200, relinearize: false, settings: {...}}   # single
/// metrics: {velocity_limit_mps: 1.0, velocity_axes: [1], cross_track_axis: [1, 0, 0],
///           abort_error_m: 5.0, limits: [{column: omega, lower: -2, upper: 2}]}
/// variants:                              # the rows of the thesis's comparisons
///   epc_lwpr: {}                         # the file as written
///   l1_adaptive:                         # dotted key -> value replaced before parsing
///     control.inner.controller: l1_adaptive
///     control.inner.settings: {...}
/// @endcode
/// A variant's assignments are applied before `--set` overrides, so the command line wins.

#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "epc/core/statistics.hpp"
#include "epc/io/config.hpp"
#include "epc/runner/run_log.hpp"

namespace epc {

/// How to run a scenario.
struct RunOptions {
  std::string out_dir = "out/run";
  bool has_seed = false;
  unsigned long seed = 0;              ///< replaces the scenario's seed when has_seed
  std::vector<std::string> overrides;  ///< `key=value`, applied before parsing
  bool progress = true;                ///< progress bar on a terminal (never when not a TTY)
  std::string db_in;    ///< database to load into the fastest loop with an EPC or NPE
  std::string db_out;   ///< that loop's database, saved at the end
  std::string variant;  ///< one of the scenario's `variants` (empty: as written)
  /// Run even past the resource limits below (kMaxRunBytes, kMaxPlantSubsteps).
  bool allow_large = false;
  /// Called after every step with the fraction done; returning false stops the run, which then
  /// throws RunCancelled (nothing is written). Empty: never stops. Embedders use it for Ctrl-C.
  std::function<bool(double fraction)> keep_going;
  /// With it, a stop asked by keep_going ends the run as an abort does instead of throwing: the
  /// outputs of the steps so far are written (summary.json, log.csv, --db-out), the report has
  /// `stopped` set, `abort_reason` saying when, and the metrics `aborted` and `stopped` = 1
  /// (`epc run` on Ctrl-C).
  bool write_partial_on_stop = false;
  /// When set, receives a copy of the run's log (the rows of log.csv, at full precision).
  RunLog* log_out = nullptr;
};

/// Thrown by RunScenario when RunOptions::keep_going asked the run to stop.
class RunCancelled : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Longest simulated run, s (about 11.5 days).
inline constexpr double kMaxDurationS = 1e6;
/// Largest memory the log and timing series of one run may take, bytes (8 GiB), unless
/// RunOptions::allow_large.
inline constexpr double kMaxRunBytes = 8.0 * 1024 * 1024 * 1024;
/// Most plant integration substeps of one run (steps x substeps per step), unless allow_large.
inline constexpr double kMaxPlantSubsteps = 2e9;

/// What a run produced (also written to summary.json).
struct RunReport {
  std::string scenario;
  std::string variant;  ///< empty when run as written
  unsigned long seed = 0;
  double duration_s = 0.0;
  std::map<std::string, double> metrics;
  std::map<std::string, SampleSummary> timing_us;
  std::string out_dir;
  /// Why the run stopped early (metrics `aborted` = 1), empty when it ran to the end.
  std::string abort_reason;
  /// The run was stopped by RunOptions::keep_going (write_partial_on_stop): partial results.
  bool stopped = false;
};

/// Facts about a scenario file without running it.
/// How long a quick run lasts, s (`epc reproduce --quick`, `epc.run(quick=True)`): runs are
/// shortened to this and the scenario's `quick:` overrides applied after it (QuickOverrides).
inline constexpr double kQuickDurationS = 20.0;

struct ScenarioInfo {
  std::string name;
  std::string description;
  std::string waiting_for;            ///< empty when runnable
  std::vector<std::string> variants;  ///< names under `variants`, in file order
  /// `quick:` overrides (key=value) that shorten what `duration_s` does not (e.g. an offline
  /// database build), for quick checks: `epc reproduce --quick` and the smoke tests.
  std::vector<std::string> quick_overrides;
  std::string path;
  std::string error;  ///< set (by listings) when the file cannot be read; the rest is then empty

  /// What a quick run overrides: the duration (kQuickDurationS), then `quick_overrides`.
  std::vector<std::string> QuickOverrides() const {
    std::vector<std::string> out{"duration_s=" + std::to_string(kQuickDurationS)};
    out.insert(out.end(), quick_overrides.begin(), quick_overrides.end());
    return out;
  }
};

/// Reads the header of a scenario file. @throws ConfigError.
ScenarioInfo ReadScenarioInfo(const std::string& path);

/// The scenario as a run sees it: the file, then the variant's assignments, then `overrides`
/// (`key=value`). No key is marked used. @throws ConfigError (unknown variant, bad override).
ConfigNode LoadScenarioConfig(const std::string& path, const std::string& variant,
                              const std::vector<std::string>& overrides);

/// Runs `path`. @throws ConfigError for a bad file (naming file, line, key) or a run past the
///   limits above; std::runtime_error if the scenario waits for a controller that does not exist
///   yet or the output directory cannot be written (checked before the run starts).
RunReport RunScenario(const std::string& path, const RunOptions& options);

}  // namespace epc
