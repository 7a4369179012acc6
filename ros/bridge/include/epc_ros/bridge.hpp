#pragma once
/// @file
/// The ROS nodes' only view of epc: plain C++17 types (std::vector<double>, std::string, a status
/// enum), because Debian's ROS 1 message headers do not compile as C++20 and the library is
/// C++20. The implementation (ros/bridge/src, C++20) reuses the scenario runner's code paths
/// (runner/plant_registry.hpp, runner/loop_structure.hpp, runner/scenario_setup.hpp), so a node
/// configured with a scenario file, variant, seed and overrides runs the controllers, plant and
/// estimator `epc run` runs for the same arguments (thesis App. A.1, Fig. A.1: controllers,
/// trajectory generator and simulator behind the same topics).
///
/// Time is the trajectory's time in seconds (0 at its start). States, inputs and covariances are
/// in the plant's own order and units (ControllerBridge::state_names(), input_names()); a
/// covariance is n x n, row-major, or empty.

#include <memory>
#include <string>
#include <vector>

namespace epc_ros {

/// Which scenario to run, as `epc run <scenario> --variant V --seed K --set key=value` takes it.
struct ScenarioSelection {
  std::string scenario_path;           ///< a scenarios/*.yaml file
  std::string variant;                 ///< one of its `variants` (empty: as written)
  std::vector<std::string> overrides;  ///< `key=value`, applied after the variant
  bool has_seed = false;
  unsigned long seed = 0;  ///< replaces the file's seed when has_seed
};

/// Flat outputs and their derivatives at one trajectory time (traj/trajectory.hpp's FlatState).
struct FlatSample {
  double t = 0.0;  ///< trajectory time, s
  double position[3] = {0, 0, 0};
  double velocity[3] = {0, 0, 0};
  double acceleration[3] = {0, 0, 0};
  double jerk[3] = {0, 0, 0};
  double snap[3] = {0, 0, 0};
  double yaw = 0.0, yaw_rate = 0.0, yaw_acceleration = 0.0;
};

/// Values of one FlatSample when packed into a flat array (FlatSample::t excluded), in the field
/// order above: position (3), velocity, acceleration, jerk, snap, yaw, yaw_rate, yaw_acceleration.
inline constexpr int kFlatSampleValues = 18;

/// What a controller step produced.
enum class CommandStatus {
  kOk,            ///< the controller's primary law
  kIntermediate,  ///< the algorithm's own fallback law (e.g. EPC's intermediate QP)
  kFallback,      ///< the controller's safe command: its algorithm failed this step
  kBadEstimate,   ///< the estimate (or covariance) had NaN/Inf: the safe command, no controller
  kNoReference,   ///< no reference samples: the safe command
  kBadCommand,    ///< the controller's command was not finite: replaced by the safe command
  kError,         ///< the controller threw (message in ControllerCommand::message)
};

/// "ok", "intermediate", "fallback", "bad_estimate", "no_reference", "bad_command", "error".
const char* ToString(CommandStatus status);

/// One controller step's result. `u` is always finite (the safe command when status is not kOk,
/// kIntermediate or kFallback).
struct ControllerCommand {
  std::vector<double> u;
  CommandStatus status = CommandStatus::kOk;
  int controller_index = -1;  ///< the reported loop's database index (-1: none)
  double compute_us = 0.0;    ///< the reported loop's compute time this step (0 if it did not run)
  std::string message;        ///< why, for kError
};

/// The scenario's loop structure (`control:`) with its controllers, stepped at the fastest
/// loop's rate on an estimate and a reference window received from outside. The reference window
/// replaces the scenario's trajectory: the loops evaluate the trajectory by Hermite interpolation
/// of the samples (exact at the samples), holding the first/last sample outside them.
class ControllerBridge {
 public:
  /// `report_loop`: the loop whose status, index and time ControllerCommand reports (empty: the
  /// fastest). The whole structure runs either way. `controller`: a controller registry name
  /// that replaces the report loop's `controller:` (empty: the scenario's own); the loop's
  /// `settings:` must suit it.
  /// @throws std::invalid_argument naming the file, line and key for bad configuration (an
  ///   unknown controller lists the known ones), or an unknown loop name listing the loops.
  ControllerBridge(const ScenarioSelection& selection, const std::string& report_loop = "",
                   const std::string& controller = "");
  ~ControllerBridge();
  ControllerBridge(const ControllerBridge&) = delete;
  ControllerBridge& operator=(const ControllerBridge&) = delete;

  const std::string& scenario_name() const;
  const std::string& plant_type() const;
  const std::vector<std::string>& state_names() const;
  const std::vector<std::string>& input_names() const;
  /// The loop structure's step, s (the fastest loop's period).
  double period_s() const;
  /// The prediction horizon the reference window must cover, s (longest over the loops).
  double reference_horizon_s() const;
  /// Names of the loops, slowest first.
  std::vector<std::string> loop_names() const;
  /// The safe command (the plant's operating-point input, e.g. hover thrust, zero torques).
  const std::vector<double>& safe_command() const;

  /// One step at trajectory time `t` on the estimate `x` (n) with `covariance` (n x n row-major
  /// or empty) and the reference samples (increasing t, covering [t, t + reference_horizon_s()]).
  /// Never throws; the real-time path never returns a non-finite command.
  ControllerCommand Step(double t, const std::vector<double>& x,
                         const std::vector<double>& covariance,
                         const std::vector<FlatSample>& reference);
  /// Steps taken so far.
  long steps() const;

  /// The report loop's name and its controller's registry name (`control.<loop>.controller`).
  const std::string& report_loop() const;
  const std::string& controller_name() const;
  /// The report loop's experience database (EPC and its adaptive and robust forms; Alg. 4.1):
  /// its element count, or -1 when the loop's controller keeps none.
  int database_size() const;
  /// Writes the database atomically to `path` (the versioned JSON of controllers/epc/epc.hpp).
  /// @throws std::runtime_error when the loop keeps no database or the file cannot be written.
  void SaveDatabase(const std::string& path) const;
  /// Replaces the database by `path`'s. @throws std::runtime_error / std::invalid_argument
  ///   naming the problem (no database, unreadable, another model or layout); the database is
  ///   unchanged then.
  void LoadDatabase(const std::string& path);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The scenario's trajectory (`trajectory:`), sampled for the reference window.
class TrajectoryBridge {
 public:
  /// @throws std::invalid_argument for bad configuration.
  explicit TrajectoryBridge(const ScenarioSelection& selection);
  ~TrajectoryBridge();
  TrajectoryBridge(const TrajectoryBridge&) = delete;
  TrajectoryBridge& operator=(const TrajectoryBridge&) = delete;
  /// The run's length: `duration_s`, else the trajectory's own, s.
  double duration_s() const;
  /// The flat outputs at t.
  FlatSample Sample(double t) const;
  /// `count` samples at t0, t0 + spacing, ...
  std::vector<FlatSample> Window(double t0, double spacing, int count) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// What the simulated plant reports after a step.
struct PlantSample {
  double t = 0.0;                  ///< trajectory time, s
  std::vector<double> truth;       ///< the true state (n)
  std::vector<double> estimate;    ///< the estimator's mean (n): what a real sensor stack gives
  std::vector<double> covariance;  ///< its covariance, n x n row-major
  bool ok = true;                  ///< false once the plant reports a failure (crash, NaN)
  std::string status;              ///< the plant's status ("ok", ...)
};

/// The scenario's plant (`plant:`, `disturbances:`) from the plant registry, with the scenario's
/// estimator on its sensors (`estimator:`; without one the estimate is the truth), started at the
/// trajectory's first sample at rest, exactly as `epc run` starts it.
class PlantBridge {
 public:
  /// @throws std::invalid_argument for bad configuration.
  explicit PlantBridge(const ScenarioSelection& selection);
  ~PlantBridge();
  PlantBridge(const PlantBridge&) = delete;
  PlantBridge& operator=(const PlantBridge&) = delete;

  const std::vector<std::string>& state_names() const;
  const std::vector<std::string>& input_names() const;
  /// The plant's input box (m each).
  const std::vector<double>& input_lower() const;
  const std::vector<double>& input_upper() const;
  /// The safe command (operating-point input), applied until a command arrives.
  const std::vector<double>& safe_command() const;
  /// The state at t = 0 (after the first measurement).
  const PlantSample& sample() const;
  /// Integrates the plant `dt` seconds under `u` (m; a non-finite or missing entry is replaced by
  /// the safe command's), then measures: the estimator predicts with `u` and corrects with the
  /// sensor's noisy measurement of the new true state.
  const PlantSample& Step(const std::vector<double>& u, double dt);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace epc_ros
