#pragma once
/// @file
/// The metrics the thesis reports, computed from the time series of a run (pure functions, so
/// they are tested on their own and reused by every scenario):
/// tracking error (RMSE, maximum), cross-track error (mean and standard deviation, overall and
/// per lap, Table 4.1), constraint violations (count, maximum, fraction of time), disturbance-
/// estimate rise time (Sect. 4.2.1), and controller usage per lap (Fig. 3.4, 4.3).

#include <Eigen/Core>
#include <map>
#include <vector>

namespace epc {

/// Root-mean-square and maximum of the Euclidean norms of the columns of `errors` (d x T).
struct ErrorStats {
  double rmse = 0.0;
  double max = 0.0;
};
ErrorStats TrackingError(const Eigen::MatrixXd& errors);

/// Mean and (population) standard deviation of a series.
struct MeanStd {
  double mean = 0.0;
  double std = 0.0;
  long count = 0;
};
MeanStd ComputeMeanStd(const std::vector<double>& values);

/// Signed cross-track error of each sample: the position error projected on `axis` (e.g. the
/// x axis for the line along y of Ch. 4, where the wind acts along -x).
std::vector<double> CrossTrackAlong(const Eigen::MatrixXd& position_errors,
                                    const Eigen::Vector3d& axis);

/// Unsigned cross-track error: the part of each position error perpendicular to the reference
/// velocity (the along-track part is timing, not path, error). Where the reference is at rest
/// the whole error counts.
std::vector<double> CrossTrackPerpendicular(const Eigen::MatrixXd& position_errors,
                                            const Eigen::MatrixXd& reference_velocities);

/// Mean/std of `values` grouped by `lap` (same length); laps < 0 are ignored.
std::map<int, MeanStd> PerLap(const std::vector<double>& values, const std::vector<int>& lap);

/// Violations of `lower <= value <= upper` over equally spaced samples.
struct ViolationStats {
  long count = 0;         ///< samples outside the bounds by more than the tolerance
  double max = 0.0;       ///< largest excess beyond a bound (0 if none)
  double fraction = 0.0;  ///< count / samples
};
ViolationStats Violations(const std::vector<double>& values, double lower, double upper,
                          double tolerance = 1e-9);

/// Steps where a saturation acted on a command: 1 where the command before the clamp `raw[i]`
/// and the command applied `applied[i]` (same length) differ by more than `tolerance`, else 0.
std::vector<char> ClampedSteps(const std::vector<double>& raw, const std::vector<double>& applied,
                               double tolerance = 1e-9);

/// The share of steps flagged in `clamped` (ClampedSteps); 0 for none.
double ClampFraction(const std::vector<char>& clamped);

/// Rise times of an estimate after each onset of a true signal: an onset is a jump of the true
/// signal's magnitude from below 10% to above 90% of `level` (|level| > 0) within one sample; its
/// rise time is the delay until the estimate first reaches 90% of the true value (the onset is
/// skipped if the true signal ends first). Returns one rise time per onset, in seconds.
std::vector<double> RiseTimes(const std::vector<double>& t, const std::vector<double>& truth,
                              const std::vector<double>& estimate, double level);

/// Time spent with each controller index, per lap: usage[lap][index] in seconds.
/// Index 0 is the intermediate controller by convention; -1 (none) is counted as index 0.
std::map<int, std::map<int, double>> ControllerUsage(const std::vector<int>& controller_index,
                                                     const std::vector<int>& lap, double dt);

}  // namespace epc
