#pragma once
/// @file
/// Simulated planar laser scanner of the skid-steer robot (App. A.3.2: 270 deg field of view,
/// 1081 beams, 30 m maximum range; 40 Hz, the rate of the thesis's hardware class of scanner).
///
/// Beam i of B has the bearing (in the sensor frame, x forward)
/// @f[ \phi_i = -\tfrac{F}{2} + i\,\frac{F}{B - 1}, \qquad i = 0, \dots, B - 1, @f]
/// and, from the true pose @f$ (x, y, \theta) @f$ with the sensor at the robot's origin, returns
/// @f[ r_i = s_i + \nu_i, \qquad \nu_i \sim \mathcal N(0, \sigma_r^2), @f]
/// where @f$ s_i @f$ is the exact range to the nearest wall along the world direction
/// @f$ \theta + \phi_i @f$ (WallMap::CastRay). Beams with no wall within the maximum range, or
/// whose noisy range falls outside [min_range, max_range], return nothing (no point). The scan is
/// instantaneous: the motion of the robot during the 25 ms sweep is not modelled.
///
/// `Scan` writes into a preallocated LaserScan and allocates nothing.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "epc/localization/wall_map.hpp"
#include "epc/sim/random.hpp"

namespace epc {

struct LaserScannerSettings {
  double field_of_view_deg = 270.0;  ///< F, in (0, 360]
  int beams = 1081;                  ///< B >= 2
  double max_range_m = 30.0;         ///< returns beyond are dropped
  double min_range_m = 0.05;         ///< returns closer are dropped
  double range_noise_std_m = 0.01;   ///< sigma_r >= 0
  double scan_rate_hz = 40.0;        ///< scans per second (the estimator's update rate)
  std::uint64_t seed = 0;
  /// @throws std::invalid_argument naming the field.
  void Validate() const;
};

/// One scan: the returns of the beams that hit, in beam order.
struct LaserScan {
  std::vector<int> beam;               ///< beam index of each return
  std::vector<double> range;           ///< measured range, m
  std::vector<Eigen::Vector2d> point;  ///< the return in the sensor frame, m
  /// The returns as a `size()` x 2 list is `point`; `size()` <= beams.
  std::size_t size() const { return range.size(); }
  void Clear() {
    beam.clear();
    range.clear();
    point.clear();
  }
  void Reserve(std::size_t n) {
    beam.reserve(n);
    range.reserve(n);
    point.reserve(n);
  }
};

class LaserScanner {
 public:
  /// @throws std::invalid_argument for invalid settings.
  explicit LaserScanner(LaserScannerSettings settings = {});

  /// Simulates a scan of `map` from pose (x, y, theta) into `scan` (cleared first; no allocation
  /// once `scan` has been reserved for `settings().beams` returns, which MakeScan does).
  void Scan(const WallMap& map, const Eigen::Vector3d& pose, LaserScan* scan);
  /// An empty scan with room for every beam.
  LaserScan MakeScan() const;

  /// Bearing of beam i in the sensor frame, rad.
  double bearing(int i) const { return bearing_[static_cast<std::size_t>(i)]; }
  const LaserScannerSettings& settings() const { return settings_; }
  double period() const { return 1.0 / settings_.scan_rate_hz; }
  /// Restarts the noise stream.
  void Reset(std::uint64_t seed) { normal_.Seed(seed); }

 private:
  LaserScannerSettings settings_;
  std::vector<double> bearing_;
  std::vector<Eigen::Vector2d> unit_;  // sensor-frame unit direction of each beam
  NormalSampler normal_;
};

}  // namespace epc
