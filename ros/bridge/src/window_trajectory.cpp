#include "window_trajectory.hpp"

#include <algorithm>

#include "epc/runner/scenario_runner.hpp"

namespace epc_ros::internal {
namespace {

// Cubic Hermite on [0, h] at s = tau / h: values p0, p1, derivatives d0, d1.
double Hermite(double p0, double d0, double p1, double d1, double s, double h) {
  const double s2 = s * s, s3 = s2 * s;
  return (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * d0 + (-2 * s3 + 3 * s2) * p1 +
         (s3 - s2) * h * d1;
}

void Copy(const FlatSample& f, epc::FlatState* out) {
  for (int i = 0; i < 3; ++i) {
    out->position(i) = f.position[i];
    out->velocity(i) = f.velocity[i];
    out->acceleration(i) = f.acceleration[i];
    out->jerk(i) = f.jerk[i];
    out->snap(i) = f.snap[i];
  }
  out->yaw = f.yaw;
  out->yaw_rate = f.yaw_rate;
  out->yaw_acceleration = f.yaw_acceleration;
}

}  // namespace

void WindowTrajectory::Assign(const std::vector<FlatSample>& samples) {
  samples_.assign(samples.begin(), samples.end());
}

double WindowTrajectory::DoDuration() const { return epc::kMaxDurationS; }

void WindowTrajectory::DoEvaluate(double t, epc::FlatState* out) const {
  if (samples_.empty()) return;
  if (t <= samples_.front().t) return Copy(samples_.front(), out);
  if (t >= samples_.back().t) return Copy(samples_.back(), out);
  const auto next = std::upper_bound(samples_.begin(), samples_.end(), t,
                                     [](double v, const FlatSample& f) { return v < f.t; });
  const FlatSample& b = *next;
  const FlatSample& a = *(next - 1);
  const double h = b.t - a.t;
  if (!(h > 0.0)) return Copy(b, out);
  const double s = (t - a.t) / h;
  for (int i = 0; i < 3; ++i) {
    out->position(i) = Hermite(a.position[i], a.velocity[i], b.position[i], b.velocity[i], s, h);
    out->velocity(i) =
        Hermite(a.velocity[i], a.acceleration[i], b.velocity[i], b.acceleration[i], s, h);
    out->acceleration(i) =
        Hermite(a.acceleration[i], a.jerk[i], b.acceleration[i], b.jerk[i], s, h);
    out->jerk(i) = Hermite(a.jerk[i], a.snap[i], b.jerk[i], b.snap[i], s, h);
    out->snap(i) = a.snap[i] + s * (b.snap[i] - a.snap[i]);
  }
  out->yaw = Hermite(a.yaw, a.yaw_rate, b.yaw, b.yaw_rate, s, h);
  out->yaw_rate = Hermite(a.yaw_rate, a.yaw_acceleration, b.yaw_rate, b.yaw_acceleration, s, h);
  out->yaw_acceleration = a.yaw_acceleration + s * (b.yaw_acceleration - a.yaw_acceleration);
}

}  // namespace epc_ros::internal
