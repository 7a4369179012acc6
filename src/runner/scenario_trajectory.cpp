#include "epc/runner/scenario_trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "epc/runner/scenario_runner.hpp"
#include "epc/traj/shapes.hpp"
#include "epc/traj/spline.hpp"

namespace epc {
namespace {

// Ranges of the trajectory keys, checked where they are read so that an error names the key as
// written. No vehicle of the thesis moves near the speed of sound or accelerates past 100 g.
const NumberRange kSpeed{0.0, 340.0, false, true, "m/s"};
const NumberRange kAcceleration{0.0, 1000.0, false, true, "m/s^2"};
const NumberRange kPositiveTime{0.0, kMaxDurationS, false, true, "s"};
const NumberRange kTime{0.0, kMaxDurationS, true, true, "s"};
const NumberRange kHeight{-1e4, 1e4, true, true, "m"};
const NumberRange kLaps{0.0, 1e5, false, true, ""};  // a fraction of a lap is a lap

/// Holds a fixed position (for hover tests).
class HoverTrajectory final : public Trajectory {
 public:
  HoverTrajectory(const Eigen::Vector3d& p, double duration) : p_(p), duration_(duration) {}

 private:
  void DoEvaluate(double, FlatState* out) const override {
    *out = FlatState{};
    out->position = p_;
  }
  double DoDuration() const override { return duration_; }
  Eigen::Vector3d p_;
  double duration_;
};

Eigen::Vector3d Vec3(const ConfigNode& n, const std::string& key, const Eigen::Vector3d& fallback) {
  return n.Has(key) ? Eigen::Vector3d(n.GetVector(key, 3)) : fallback;
}

Eigen::Vector3d AnyPerpendicular(const Eigen::Vector3d& n) {
  const Eigen::Vector3d a =
      std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return (a - a.dot(n) * n).normalized();
}

}  // namespace

ScenarioTrajectory BuildScenarioTrajectory(const ConfigNode& t, std::uint64_t seed) {
  ScenarioTrajectory b;
  const std::string type = t.Get<std::string>("type");
  const auto ellipse_like = [&](EllipticalTrajectory::Settings s) {
    s.center = Vec3(t, "center", s.center);
    s.axis1 = Vec3(t, "axis1", s.axis1);
    s.axis2 = Vec3(t, "axis2", s.axis2);
    s.max_speed = t.GetNumberIn("speed_mps", s.max_speed, kSpeed);
    s.laps = t.GetNumberIn("laps", s.laps, kLaps);
    s.ramp_time = t.GetNumberIn("ramp_time_s", s.ramp_time, kPositiveTime);
    if (!(s.axis1.norm() > 0.0) || !(s.axis2.norm() > 0.0) ||
        !(s.axis1.cross(s.axis2).norm() > 1e-9 * s.axis1.norm() * s.axis2.norm())) {
      t.Fail("axis1 and axis2 must be nonzero and not parallel");
    }
    b.trajectory = std::make_shared<EllipticalTrajectory>(s);
    b.lap_mode = ScenarioTrajectory::LapMode::kAngle;
    b.lap_count = static_cast<int>(std::ceil(s.laps - 1e-9));
    b.center = s.center;
    b.normal = s.axis1.cross(s.axis2).normalized();
  };
  if (type == "ellipse") {
    ellipse_like(EllipticalTrajectory::Ellipse());
  } else if (type == "horizontal_circle") {
    ellipse_like(EllipticalTrajectory::HorizontalCircle());
  } else if (type == "vertical_circle") {
    ellipse_like(EllipticalTrajectory::VerticalCircle());
  } else if (type == "line") {
    LineBackAndForth::Settings s;
    s.start = Vec3(t, "start", s.start);
    s.end = Vec3(t, "end", s.end);
    if (t.Has("leg_speeds_mps")) {
      const Eigen::VectorXd v = t.GetVectorIn("leg_speeds_mps", kSpeed);
      if (v.size() == 0) t.Child("leg_speeds_mps").Fail("expected at least one leg speed");
      s.leg_speeds.assign(v.data(), v.data() + v.size());
    }
    s.dwell = t.GetNumberIn("dwell_s", s.dwell, kTime);
    b.trajectory = std::make_shared<LineBackAndForth>(s);
    b.lap_mode = ScenarioTrajectory::LapMode::kLegs;
    b.lap_count = static_cast<int>(s.leg_speeds.size());
    b.line_direction = (s.end - s.start).normalized();
  } else if (type == "steps") {
    StepSequence::Settings s;
    s.ground = Vec3(t, "ground", s.ground);
    s.step_height = t.GetNumberIn("step_height_m", s.step_height, kHeight);
    s.hold_time = t.GetNumberIn("hold_time_s", s.hold_time, kPositiveTime);
    s.cycles = t.Get<int>("cycles", s.cycles);
    s.transition_time = t.GetNumberIn("transition_time_s", s.transition_time, kTime);
    if (!(s.transition_time < s.hold_time)) {
      t.Child(t.Has("transition_time_s") ? "transition_time_s" : "hold_time_s")
          .Fail("transition_time_s must be shorter than hold_time_s");
    }
    b.trajectory = std::make_shared<StepSequence>(s);
    b.lap_period = 2.0 * s.hold_time + 2.0 * s.transition_time;
    b.lap_count = s.cycles;
  } else if (type == "random") {
    RandomTrajectorySettings s;
    s.duration = t.GetNumberIn("duration_s", s.duration, kPositiveTime);
    s.max_speed = t.GetNumberIn("max_speed_mps", s.max_speed, kSpeed);
    s.max_acceleration = t.GetNumberIn("max_acceleration_mps2", s.max_acceleration, kAcceleration);
    if (t.Has("box_min")) s.box.min() = t.GetVector("box_min", 3);
    if (t.Has("box_max")) s.box.max() = t.GetVector("box_max", 3);
    s.seed = seed;
    b.trajectory = std::make_shared<MinimumSnapSpline>(MakeRandomSmoothTrajectory(s));
    b.lap_period = t.Get<double>("lap_period_s", 100.0);
  } else if (type == "waypoints") {
    // A minimum-snap spline through the points, at rest at both ends, timed to the bounds.
    const ConfigNode pts = t.Child("points");
    if (!pts.IsSequence() || pts.size() < 2) pts.Fail("expected a list of at least two [x, y, z]");
    Eigen::Matrix3Xd w(3, static_cast<Eigen::Index>(pts.size()));
    for (std::size_t i = 0; i < pts.size(); ++i) {
      w.col(static_cast<Eigen::Index>(i)) = pts.Element(i).AsVector(3);
    }
    MinimumSnapSpline::BoundSettings bounds;
    bounds.max_speed = t.GetNumberIn("max_speed_mps", kSpeed);
    bounds.max_acceleration = t.GetNumberIn("max_acceleration_mps2", kAcceleration);
    b.trajectory = std::make_shared<MinimumSnapSpline>(
        MinimumSnapSpline::FitWithBounds(w, Eigen::VectorXd(), bounds));
    b.lap_period = t.Get<double>("lap_period_s", b.trajectory->duration() + 1.0);
  } else if (type == "hover") {
    b.trajectory = std::make_shared<HoverTrajectory>(Vec3(t, "position", Eigen::Vector3d(0, 0, 1)),
                                                     t.Get<double>("duration_s", 10.0));
    b.lap_period = t.Get<double>("lap_period_s", 10.0);
  } else {
    t.Child("type").Fail(
        "expected ellipse, horizontal_circle, vertical_circle, line, steps, random, waypoints or "
        "hover, got "
        "'" +
        type + "'");
  }
  return b;
}

int LapCounter::Update(double t, const FlatState& ref) {
  const int lap = Index(t, ref);
  return b_.lap_count > 0 ? std::min(lap, b_.lap_count - 1) : lap;
}

int LapCounter::Index(double t, const FlatState& ref) {
  switch (b_.lap_mode) {
    case ScenarioTrajectory::LapMode::kAngle: {
      const Eigen::Vector3d d = ref.position - b_.center;
      const Eigen::Vector3d e1 = AnyPerpendicular(b_.normal);
      const Eigen::Vector3d e2 = b_.normal.cross(e1);
      const double a = std::atan2(d.dot(e2), d.dot(e1));
      if (started_) {
        double da = a - last_angle_;
        while (da > std::numbers::pi) da -= 2 * std::numbers::pi;
        while (da < -std::numbers::pi) da += 2 * std::numbers::pi;
        total_ += da;
      }
      started_ = true;
      last_angle_ = a;
      return static_cast<int>(std::floor(std::abs(total_) / (2 * std::numbers::pi) + 1e-9));
    }
    case ScenarioTrajectory::LapMode::kLegs: {
      const double v = ref.velocity.dot(b_.line_direction);
      const int sign = v > 1e-3 ? 1 : (v < -1e-3 ? -1 : 0);
      if (sign != 0 && sign != last_sign_) {
        if (last_sign_ != 0) ++legs_;
        last_sign_ = sign;
      }
      return legs_;
    }
    case ScenarioTrajectory::LapMode::kPeriod:
      return static_cast<int>(std::floor(t / b_.lap_period + 1e-9));
  }
  return 0;
}

}  // namespace epc
