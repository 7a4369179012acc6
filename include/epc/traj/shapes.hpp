#pragma once
/// @file
/// The reference shapes of the thesis's experiments, all in flat outputs (traj/trajectory.hpp):
///  - `LineBackAndForth`: legs between two points, each leg a rest-to-rest 9th-order smoothstep
///    @f$ p = A + s(t/T_k)(B - A) @f$ whose peak speed @f$ \tfrac{630}{256} L / T_k @f$ is the
///    leg's requested speed (Ch. 3.2.1: speeds rising per lap from 0.6 to 3.0 m/s; Ch. 4.2.2,
///    Ch. 5.2.2: 3.6 m apart, up to 2.7 and 3.6 m/s). One entry of `leg_speeds` is one leg
///    (one way); C4 overall.
///  - `EllipticalTrajectory`: @f$ p = c + u_1\cos\theta(t) + u_2\sin\theta(t) @f$ with the phase
///    rate ramped up and down by the smoothstep (C4 start and stop at rest) and `laps` full turns:
///    ellipse (Ch. 3.2.2, 4.2.1), horizontal circle (Ch. 5.2.2, high wind), vertical circle
///    (Ch. 5.2.2, belief propagation).
///  - `StepSequence`: take-off and landing by 1.5 m altitude steps (Ch. 3.2.1), as true steps or
///    smoothstep transitions.
///  - `MakeRandomSmoothTrajectory`: seeded random waypoints in a box joined by a minimum-snap
///    spline whose speed and acceleration are bounded (Ch. 4.2.1: 1.7 m/s and 5.1 m/s^2;
///    Ch. 6.2: random smooth trajectories).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "epc/traj/spline.hpp"
#include "epc/traj/trajectory.hpp"

namespace epc {

class LineBackAndForth final : public Trajectory {
 public:
  struct Settings {
    Eigen::Vector3d start{0.0, -1.8, 1.0};
    Eigen::Vector3d end{0.0, 1.8, 1.0};
    std::vector<double> leg_speeds{0.6, 1.2, 1.8, 2.4, 3.0};  ///< peak speed per leg, m/s
    double dwell = 1.0;  ///< s at rest at the start and after every leg
    double yaw = 0.0;
    void Validate() const;
  };
  explicit LineBackAndForth(Settings settings);
  const Settings& settings() const { return settings_; }
  /// Peak speed of the smoothstep per unit (length / duration): 630 / 256.
  static constexpr double kPeakSpeedFactor = 630.0 / 256.0;

 private:
  void DoEvaluate(double t, FlatState* out) const override;
  double DoDuration() const override { return starts_.back() + settings_.dwell; }

  Settings settings_;
  std::vector<double> starts_;     // start time of each leg (and the end of the last)
  std::vector<double> durations_;  // leg durations
};

class EllipticalTrajectory final : public Trajectory {
 public:
  struct Settings {
    Eigen::Vector3d center{0.0, 0.0, 1.0};
    Eigen::Vector3d axis1{1.0, 0.0, 0.0};  ///< u_1 (the start point is center + u_1)
    Eigen::Vector3d axis2{0.0, 0.5, 0.0};  ///< u_2
    double max_speed = 0.7;                ///< cruise speed omega * max(|u_1|, |u_2|), m/s
    double laps = 10.0;
    double ramp_time = 2.0;  ///< s to reach (and leave) the cruise phase rate
    double yaw = 0.0;
    void Validate() const;
  };
  explicit EllipticalTrajectory(Settings settings);

  /// Ch. 4.2.1: ten laps at 0.7 m/s around a 2 m x 1 m ellipse (semi-axes 1 m and 0.5 m).
  static Settings Ellipse(double semi_x = 1.0, double semi_y = 0.5, double speed = 0.7,
                          double laps = 10.0, double height = 1.0);
  /// Ch. 5.2.2: three laps at 2.0 m/s around a horizontal circle (radius 1.5 m).
  static Settings HorizontalCircle(double radius = 1.5, double speed = 2.0, double laps = 3.0,
                                   double height = 1.0);
  /// Ch. 5.2.2: a vertical circle in the y-z plane centred at 1 m height (the lower half below
  /// 1 m, where the noise is injected).
  static Settings VerticalCircle(double radius = 0.6, double speed = 1.0, double laps = 3.0,
                                 double height = 1.0);

  double phase_rate() const { return omega_; }

 private:
  void DoEvaluate(double t, FlatState* out) const override;
  double DoDuration() const override { return duration_; }

  Settings settings_;
  double omega_ = 0.0;
  double duration_ = 0.0;
};

class StepSequence final : public Trajectory {
 public:
  struct Settings {
    Eigen::Vector3d ground{0.0, 0.0, 0.0};  ///< position on the ground
    double step_height = 1.5;               ///< m (Ch. 3.2.1)
    double hold_time = 4.0;                 ///< s at each level
    int cycles = 4;                         ///< take-off + landing pairs
    double transition_time = 0.0;           ///< 0: true steps; > 0: smoothstep transitions
    double yaw = 0.0;
    void Validate() const;
  };
  explicit StepSequence(Settings settings);

 private:
  void DoEvaluate(double t, FlatState* out) const override;
  double DoDuration() const override;

  Settings settings_;
};

struct RandomTrajectorySettings {
  Eigen::AlignedBox3d box{Eigen::Vector3d(-1.5, -1.5, 0.7), Eigen::Vector3d(1.5, 1.5, 1.8)};
  double duration = 100.0;        ///< s, minimum length of the trajectory
  double max_speed = 1.7;         ///< m/s (Ch. 4.2.1)
  double max_acceleration = 5.1;  ///< m/s^2 (Ch. 4.2.1)
  double min_spacing = 0.8;       ///< m between successive waypoints
  double max_spacing = 2.5;       ///< m
  double max_yaw = 0.0;           ///< |yaw| of the random waypoint yaws, rad
  std::uint64_t seed = 0;
  void Validate() const;
};

/// Most waypoints MakeRandomSmoothTrajectory places (a duration of about 5000 s at the thesis's
/// speed and spacing; ch4_random_1000s needs about 620), so that a huge duration or a tiny
/// spacing is refused before the work rather than fitting a spline for hours.
inline constexpr int kMaxRandomWaypoints = 3000;

/// Random smooth trajectory (see file comment); it starts at a random point in the box, at rest.
/// @throws std::invalid_argument if the settings are invalid or need more than
///   kMaxRandomWaypoints waypoints.
MinimumSnapSpline MakeRandomSmoothTrajectory(const RandomTrajectorySettings& settings);

}  // namespace epc
