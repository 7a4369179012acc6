#pragma once
/// @file
/// The `trajectory:` block of a scenario: a flat-output trajectory (traj/shapes.hpp, spline.hpp)
/// and how its laps are counted (per revolution of a closed curve, per leg of a line, or per
/// period). Every plant reads its reference from the same flat outputs (the quadrotor's position
/// and yaw, the robot's planar position, the pendulum's angle in the x channel).
/// @code
/// trajectory: {type: ellipse | horizontal_circle | vertical_circle | line | steps | random |
///              waypoints | hover, ...shape settings...}
/// # waypoints: {points: [[x, y, z], ...], max_speed_mps, max_acceleration_mps2}: a minimum-snap
/// #            spline through the points, rest to rest, timed to respect both bounds
/// @endcode

#include <Eigen/Core>
#include <cstdint>
#include <memory>

#include "epc/io/config.hpp"
#include "epc/traj/trajectory.hpp"

namespace epc {

/// A scenario's trajectory and how laps are counted on it.
struct ScenarioTrajectory {
  std::shared_ptr<const Trajectory> trajectory;
  enum class LapMode { kAngle, kLegs, kPeriod } lap_mode = LapMode::kPeriod;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();           ///< kAngle: loop centre
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();          ///< kAngle: plane of the loop
  Eigen::Vector3d line_direction = Eigen::Vector3d::UnitY();  ///< kLegs
  double lap_period = 100.0;                                  ///< kPeriod, s
  /// Laps the trajectory has (ellipse laps, line legs, step cycles), or -1 when open-ended; the
  /// rest after the last lap belongs to the last lap (10 laps give 10, not 11).
  int lap_count = -1;
};

/// Builds the trajectory of a `trajectory:` block; `seed` drives the random shapes.
/// @throws ConfigError naming the key for an unknown type or bad settings.
ScenarioTrajectory BuildScenarioTrajectory(const ConfigNode& node, std::uint64_t seed);

/// Lap index of each sample, from the reference.
class LapCounter {
 public:
  explicit LapCounter(const ScenarioTrajectory& trajectory) : b_(trajectory) {}
  int Update(double t, const FlatState& reference);

 private:
  int Index(double t, const FlatState& reference);
  const ScenarioTrajectory& b_;
  bool started_ = false;
  double last_angle_ = 0.0, total_ = 0.0;
  int last_sign_ = 0, legs_ = 0;
};

}  // namespace epc
