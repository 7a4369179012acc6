#pragma once
/// @file
/// The plant-generic metrics of a finished run, computed from its log by column name
/// (runner/metrics.hpp holds the pure functions). Names carry the tracked quantity and its unit,
/// e.g. `position_rmse_m` for the quadrotor and the robot, `angle_rmse_rad` for the pendulum:
///  - tracking: `<q>_rmse_<u>`, `<q>_max_error_<u>`, `<q>_final_error_<u>` (at the last step:
///    whether the path was finished), per lap `<q>_error_mean_<u>_lapK` and
///    `<q>_error_peak_<u>_lapK`, `<q>_error_peak_mean_second_half_<u>` (after experience,
///    Fig. 4.7);
///  - cross-track (2-3 tracked positions, Table 4.1): `cross_track_{mean,std}_m` overall, per lap
///    and over the second half;
///  - `velocity_limit_mps` on the tracked rates (`velocity_axes` index them):
///    `velocity_violation_count`, `max_violation_velocity_mps`, `velocity_violation_fraction`;
///  - `region: {min, max}` (a box of tracked positions, e.g. where a disturbance acts): per lap
///    `region_<q>_error_peak_<u>_lapK` and `outside_region_...`, their means over the laps
///    `region_<q>_error_peak_mean_<u>` and over the second half
///    `region_<q>_error_peak_mean_second_half_<u>` (Fig. 4.5, 4.7);
///  - any state or input bound (`limits:`): `violation_count_<column>`, `max_violation_<column>`,
///    `violation_fraction_<column>`; for an input a loop commands, the same bound on the loop's
///    command before its controller's saturation (the `<loop>_raw_<input>` column):
///    `preclamp_violation_count_<column>`, `preclamp_max_violation_<column>`,
///    `preclamp_violation_fraction_<column>`, and `clamp_fraction_<column>`, the share of steps
///    where the saturation changed the command. The applied command cannot leave a box the
///    controller clamps to, so a claim that the limits hold is checked on the pre-clamp figures;
///  - per loop: `intermediate_fraction` and `fallback_fraction` of the loop that runs every step,
///    `<loop>_intermediate_fraction` and `<loop>_fallback_fraction` of the others;
///  - `laps`.
/// @code
/// metrics: {velocity_limit_mps: 1.0, velocity_axes: [1], cross_track_axis: [1, 0, 0],
///           abort_error_m: 5.0, limits: [{column: omega, lower: -2.0, upper: 2.0}, ...],
///           region: {min: [-1.4, -0.6, 0.0], max: [-0.6, 0.6, 3.0]}}
/// @endcode

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "epc/io/config.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc/runner/run_log.hpp"

namespace epc {

/// A bound on one log column checked over the run.
struct ColumnLimit {
  std::string column;
  double lower = -1e300;
  double upper = 1e300;
};

/// What the generic metrics need to know beyond the log.
struct RunMetricsSpec {
  std::vector<std::string> tracked;     ///< state columns of the tracked output
  std::vector<std::string> references;  ///< their reference columns
  std::vector<std::string> rates;       ///< state columns of the tracked output's rates
  std::vector<std::string> rate_references;
  std::string quantity = "position", unit = "m";
  double velocity_limit = -1.0;  ///< <= 0: none
  std::vector<int> velocity_axes;
  bool signed_cross_track = false;
  Eigen::Vector3d cross_track_axis = Eigen::Vector3d::UnitX();
  std::vector<ColumnLimit> limits;
  /// Box of tracked positions (empty: none) inside which per-lap peaks are measured apart.
  Eigen::VectorXd region_min, region_max;
  std::string primary_loop;              ///< the loop that runs every step
  std::vector<std::string> other_loops;  ///< the slower ones
};

/// Reads the `metrics:` keys above (except `abort_error_m`, read by the runner) for `plant`.
/// @throws ConfigError naming the key for a bad value (an axis or column that does not exist).
RunMetricsSpec ParseRunMetricsSpec(const ConfigNode& metrics, const PlantSetup& plant,
                                   const RunLog& log);

/// The log column of the command before the saturation for plant input `input`: the primary
/// loop's `<loop>_raw_<input>` or else the first other loop's that has one; empty for none.
std::string RawCommandColumn(const RunLog& log, const RunMetricsSpec& spec,
                             const std::string& input);

/// Adds the generic metrics of `log` to `metrics`.
void ComputeRunMetrics(const RunLog& log, const RunMetricsSpec& spec,
                       std::map<std::string, double>* metrics);

}  // namespace epc
