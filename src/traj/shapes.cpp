#include "epc/traj/shapes.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

#include "epc/core/check.hpp"
#include "epc/sim/random.hpp"

namespace epc {

void LineBackAndForth::Settings::Validate() const {
  EPC_CHECK(start.allFinite() && end.allFinite(), "LineBackAndForth.Settings: start/end finite");
  EPC_CHECK((end - start).norm() > 0.0, "LineBackAndForth.Settings: start and end must differ");
  EPC_CHECK(!leg_speeds.empty(), "LineBackAndForth.Settings.leg_speeds must not be empty");
  for (double v : leg_speeds) {
    EPC_CHECK(v > 0.0 && std::isfinite(v),
              "LineBackAndForth.Settings.leg_speeds must be > 0, got " << v);
  }
  EPC_CHECK(dwell >= 0.0, "LineBackAndForth.Settings.dwell must be >= 0, got " << dwell);
}

LineBackAndForth::LineBackAndForth(Settings settings) : settings_(std::move(settings)) {
  settings_.Validate();
  const double L = (settings_.end - settings_.start).norm();
  double t = settings_.dwell;
  for (double v : settings_.leg_speeds) {
    starts_.push_back(t);
    durations_.push_back(kPeakSpeedFactor * L / v);
    t += durations_.back() + settings_.dwell;
  }
  starts_.push_back(t - settings_.dwell);
}

void LineBackAndForth::DoEvaluate(double t, FlatState* out) const {
  out->yaw = settings_.yaw;
  const int legs = static_cast<int>(durations_.size());
  // The leg in progress or the last one finished (positions alternate start/end).
  int k =
      static_cast<int>(std::upper_bound(starts_.begin(), starts_.end() - 1, t) - starts_.begin()) -
      1;
  if (k < 0) {
    out->position = settings_.start;
    return;
  }
  k = std::min(k, legs - 1);
  const bool outward = k % 2 == 0;
  const Eigen::Vector3d& a = outward ? settings_.start : settings_.end;
  const Eigen::Vector3d& b = outward ? settings_.end : settings_.start;
  const double T = durations_[k];
  double s[6];
  SmoothStep9((t - starts_[k]) / T, s);
  const Eigen::Vector3d d = b - a;
  out->position = a + s[0] * d;
  out->velocity = (s[1] / T) * d;
  out->acceleration = (s[2] / (T * T)) * d;
  out->jerk = (s[3] / (T * T * T)) * d;
  out->snap = (s[4] / (T * T * T * T)) * d;
}

void EllipticalTrajectory::Settings::Validate() const {
  EPC_CHECK(center.allFinite() && axis1.allFinite() && axis2.allFinite(),
            "EllipticalTrajectory.Settings: center and axes must be finite");
  EPC_CHECK(std::max(axis1.norm(), axis2.norm()) > 0.0,
            "EllipticalTrajectory.Settings: an axis must be non-zero");
  EPC_CHECK(max_speed > 0.0, "EllipticalTrajectory.Settings.max_speed must be > 0");
  EPC_CHECK(laps > 0.0, "EllipticalTrajectory.Settings.laps must be > 0, got " << laps);
  EPC_CHECK(ramp_time > 0.0, "EllipticalTrajectory.Settings.ramp_time must be > 0");
}

EllipticalTrajectory::EllipticalTrajectory(Settings settings) : settings_(std::move(settings)) {
  settings_.Validate();
  omega_ = settings_.max_speed / std::max(settings_.axis1.norm(), settings_.axis2.norm());
  // Total phase omega (T_cruise + T_ramp) = 2 pi laps.
  const double cruise = 2.0 * std::numbers::pi * settings_.laps / omega_ - settings_.ramp_time;
  EPC_CHECK(cruise >= 0.0, "EllipticalTrajectory.Settings.ramp_time ("
                               << settings_.ramp_time << " s) is too long for " << settings_.laps
                               << " laps at this speed");
  duration_ = cruise + 2.0 * settings_.ramp_time;
}

EllipticalTrajectory::Settings EllipticalTrajectory::Ellipse(double semi_x, double semi_y,
                                                             double speed, double laps,
                                                             double height) {
  Settings s;
  s.center = Eigen::Vector3d(0.0, 0.0, height);
  s.axis1 = Eigen::Vector3d(semi_x, 0.0, 0.0);
  s.axis2 = Eigen::Vector3d(0.0, semi_y, 0.0);
  s.max_speed = speed;
  s.laps = laps;
  return s;
}

EllipticalTrajectory::Settings EllipticalTrajectory::HorizontalCircle(double radius, double speed,
                                                                      double laps, double height) {
  return Ellipse(radius, radius, speed, laps, height);
}

EllipticalTrajectory::Settings EllipticalTrajectory::VerticalCircle(double radius, double speed,
                                                                    double laps, double height) {
  Settings s;
  s.center = Eigen::Vector3d(0.0, 0.0, height);
  s.axis1 = Eigen::Vector3d(0.0, radius, 0.0);
  s.axis2 = Eigen::Vector3d(0.0, 0.0, radius);
  s.max_speed = speed;
  s.laps = laps;
  return s;
}

void EllipticalTrajectory::DoEvaluate(double t, FlatState* out) const {
  const double Tr = settings_.ramp_time, w = omega_;
  // Phase theta and its derivatives 1..4.
  double th[5];
  double s[6];
  if (t < Tr) {
    SmoothStep9(t / Tr, s);
    th[0] = w * Tr * s[5];
    th[1] = w * s[0];
    th[2] = w * s[1] / Tr;
    th[3] = w * s[2] / (Tr * Tr);
    th[4] = w * s[3] / (Tr * Tr * Tr);
  } else if (t <= duration_ - Tr) {
    th[0] = w * (0.5 * Tr + (t - Tr));
    th[1] = w;
    th[2] = th[3] = th[4] = 0.0;
  } else {
    SmoothStep9((duration_ - t) / Tr, s);
    th[0] = w * (duration_ - Tr) - w * Tr * s[5];
    th[1] = w * s[0];
    th[2] = -w * s[1] / Tr;
    th[3] = w * s[2] / (Tr * Tr);
    th[4] = -w * s[3] / (Tr * Tr * Tr);
  }
  // Derivatives of g(theta) = u1 cos(theta) + u2 sin(theta): g' = -u1 s + u2 c, g'' = -g, ...
  const double c = std::cos(th[0]), sn = std::sin(th[0]);
  const Eigen::Vector3d& u1 = settings_.axis1;
  const Eigen::Vector3d& u2 = settings_.axis2;
  const Eigen::Vector3d g0 = u1 * c + u2 * sn, g1 = -u1 * sn + u2 * c;
  const Eigen::Vector3d g2 = -g0, g3 = -g1, g4 = g0;
  // Faa di Bruno up to order 4.
  out->position = settings_.center + g0;
  out->velocity = g1 * th[1];
  out->acceleration = g2 * th[1] * th[1] + g1 * th[2];
  out->jerk = g3 * std::pow(th[1], 3) + 3.0 * g2 * th[1] * th[2] + g1 * th[3];
  out->snap = g4 * std::pow(th[1], 4) + 6.0 * g3 * th[1] * th[1] * th[2] +
              g2 * (3.0 * th[2] * th[2] + 4.0 * th[1] * th[3]) + g1 * th[4];
  out->yaw = settings_.yaw;
}

void StepSequence::Settings::Validate() const {
  EPC_CHECK(ground.allFinite(), "StepSequence.Settings.ground must be finite");
  EPC_CHECK(std::isfinite(step_height), "StepSequence.Settings.step_height must be finite");
  EPC_CHECK(hold_time > 0.0, "StepSequence.Settings.hold_time must be > 0, got " << hold_time);
  EPC_CHECK(cycles >= 1, "StepSequence.Settings.cycles must be >= 1, got " << cycles);
  EPC_CHECK(transition_time >= 0.0 && transition_time < hold_time,
            "StepSequence.Settings.transition_time must be in [0, hold_time)");
}

StepSequence::StepSequence(Settings settings) : settings_(std::move(settings)) {
  settings_.Validate();
}

double StepSequence::DoDuration() const { return (2 * settings_.cycles + 1) * settings_.hold_time; }

void StepSequence::DoEvaluate(double t, FlatState* out) const {
  // Levels: ground for [0, h), up for [h, 2h), ground for [2h, 3h), ...; each change starts a
  // transition of length transition_time (0: an instantaneous step).
  const double h = settings_.hold_time, Tt = settings_.transition_time;
  const int k = std::min(static_cast<int>(std::floor(t / h)), 2 * settings_.cycles);
  const bool up = k % 2 == 1;
  const double since = t - k * h;
  out->position = settings_.ground;
  out->yaw = settings_.yaw;
  const double H = settings_.step_height;
  if (k == 0 || Tt == 0.0 || since >= Tt) {
    out->position.z() += up ? H : 0.0;
    return;
  }
  double s[6];
  SmoothStep9(since / Tt, s);
  const double sign = up ? 1.0 : -1.0, from = up ? 0.0 : H;
  out->position.z() += from + sign * H * s[0];
  out->velocity.z() = sign * H * s[1] / Tt;
  out->acceleration.z() = sign * H * s[2] / (Tt * Tt);
  out->jerk.z() = sign * H * s[3] / (Tt * Tt * Tt);
  out->snap.z() = sign * H * s[4] / (Tt * Tt * Tt * Tt);
}

void RandomTrajectorySettings::Validate() const {
  EPC_CHECK(!box.isEmpty() && box.min().allFinite() && box.max().allFinite(),
            "RandomTrajectorySettings.box must be a finite, non-empty box");
  EPC_CHECK(std::isfinite(duration) && duration > 0.0,
            "RandomTrajectorySettings.duration must be finite and > 0, got " << duration);
  EPC_CHECK(std::isfinite(max_speed) && max_speed > 0.0,
            "RandomTrajectorySettings.max_speed must be finite and > 0, got " << max_speed);
  EPC_CHECK(
      std::isfinite(max_acceleration) && max_acceleration > 0.0,
      "RandomTrajectorySettings.max_acceleration must be finite and > 0, got " << max_acceleration);
  EPC_CHECK(min_spacing > 0.0 && max_spacing >= min_spacing && std::isfinite(max_spacing),
            "RandomTrajectorySettings: need 0 < min_spacing <= max_spacing (finite)");
  EPC_CHECK(std::isfinite(max_yaw) && max_yaw >= 0.0,
            "RandomTrajectorySettings.max_yaw must be finite and >= 0");
}

MinimumSnapSpline MakeRandomSmoothTrajectory(const RandomTrajectorySettings& settings) {
  settings.Validate();
  NormalSampler rng(settings.seed);
  const Eigen::Vector3d lo = settings.box.min(), hi = settings.box.max();
  const auto uniform_in_box = [&] {
    Eigen::Vector3d p;
    for (int i = 0; i < 3; ++i) p(i) = lo(i) + (hi(i) - lo(i)) * rng.Uniform();
    return p;
  };
  std::vector<Eigen::Vector3d> points{uniform_in_box()};
  std::vector<double> yaws{0.0};
  // Counts are estimated in double and checked before they become ints (or allocations).
  const auto add_waypoints = [&](double count) {
    EPC_CHECK(static_cast<double>(points.size()) + count <= kMaxRandomWaypoints,
              "RandomTrajectorySettings: a duration of "
                  << settings.duration << " s needs about "
                  << static_cast<double>(points.size()) + count << " waypoints at max_speed "
                  << settings.max_speed << " m/s, more than " << kMaxRandomWaypoints);
    for (int n = 0; n < static_cast<int>(count); ++n) {
      // A random direction and spacing, retried until the point lies in the box.
      Eigen::Vector3d next = points.back();
      for (int attempt = 0; attempt < 100; ++attempt) {
        Eigen::Vector3d dir(rng(), rng(), rng());
        if (hi(2) - lo(2) <= 0.0) dir(2) = 0.0;
        if (dir.norm() < 1e-9) continue;
        const double spacing =
            settings.min_spacing + (settings.max_spacing - settings.min_spacing) * rng.Uniform();
        next = points.back() + spacing * dir.normalized();
        if (settings.box.contains(next)) break;
        next = next.cwiseMax(lo).cwiseMin(hi);
      }
      points.push_back(next);
      yaws.push_back(settings.max_yaw * (2.0 * rng.Uniform() - 1.0));
    }
  };
  MinimumSnapSpline::BoundSettings bounds;
  bounds.max_speed = settings.max_speed;
  bounds.max_acceleration = settings.max_acceleration;
  // Rough count from the average spacing at 60% of the speed bound, extended until long enough.
  const double mean_spacing = 0.5 * (settings.min_spacing + settings.max_spacing);
  add_waypoints(
      std::max(2.0, std::ceil(settings.duration * 0.6 * settings.max_speed / mean_spacing)));
  for (;;) {
    Eigen::Matrix3Xd W(3, points.size());
    Eigen::VectorXd Y(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) {
      W.col(i) = points[i];
      Y(i) = yaws[i];
    }
    MinimumSnapSpline spline = MinimumSnapSpline::FitWithBounds(W, Y, bounds);
    if (spline.duration() >= settings.duration) return spline;
    const double per_segment = spline.duration() / spline.segment_count();
    add_waypoints(1.0 + std::ceil((settings.duration - spline.duration()) / per_segment));
  }
}

}  // namespace epc
