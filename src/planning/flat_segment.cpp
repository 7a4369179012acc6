#include "epc/planning/flat_segment.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "epc/core/check.hpp"

namespace epc {

void FlatSegment::Bounds::Validate() const {
  EPC_CHECK(std::isfinite(max_speed) && max_speed > 0.0,
            "FlatSegment: max_speed must be finite and > 0, got " << max_speed);
  EPC_CHECK(std::isfinite(max_acceleration) && max_acceleration > 0.0,
            "FlatSegment: max_acceleration must be finite and > 0, got " << max_acceleration);
  EPC_CHECK(std::isfinite(min_duration) && min_duration > 0.0,
            "FlatSegment: min_duration must be finite and > 0, got " << min_duration);
}

FlatSegment::FlatSegment(const FlatState& start, const FlatState& target, const Bounds& bounds)
    : start_(start), target_(target) {
  bounds.Validate();
  EPC_CHECK(start.position.allFinite() && start.velocity.allFinite() &&
                start.acceleration.allFinite() && start.jerk.allFinite() &&
                target.position.allFinite() && target.velocity.allFinite(),
            "FlatSegment: the start and target must be finite");
  const double d = (target.position - start.position).norm();
  double T = std::max({bounds.min_duration, 1.5 * d / bounds.max_speed,
                       2.0 * std::sqrt(d / bounds.max_acceleration)});
  Fit(T);
  // Stretch until the sampled peaks respect the bounds (a moving start may need several passes:
  // its own velocity does not scale with T).
  for (int pass = 0; pass < 40; ++pass) {
    const Eigen::Vector2d pk = Peaks();
    const double r = std::max(pk(0) / bounds.max_speed, std::sqrt(pk(1) / bounds.max_acceleration));
    if (r <= 1.0 || T > 600.0) break;  // a start faster than the bound cannot be slowed
    T *= std::min(2.0, std::max(1.05, r));
    Fit(T);
  }
}

void FlatSegment::Fit(double T) {
  duration_ = T;
  // End conditions on a4..a7: value and derivatives 1..3 at tau = 1.
  Eigen::Matrix4d M;
  for (int k = 4; k <= 7; ++k) {
    M(0, k - 4) = 1.0;
    M(1, k - 4) = k;
    M(2, k - 4) = k * (k - 1);
    M(3, k - 4) = k * (k - 1) * (k - 2);
  }
  const Eigen::PartialPivLU<Eigen::Matrix4d> lu(M);
  for (int c = 0; c < 3; ++c) {
    const double a0 = start_.position(c), a1 = start_.velocity(c) * T;
    const double a2 = 0.5 * start_.acceleration(c) * T * T;
    const double a3 = start_.jerk(c) * T * T * T / 6.0;
    const double b1 = target_.velocity(c) * T;
    Eigen::Vector4d rhs(target_.position(c) - (a0 + a1 + a2 + a3), b1 - (a1 + 2 * a2 + 3 * a3),
                        -(2 * a2 + 6 * a3), -6 * a3);
    const Eigen::Vector4d high = lu.solve(rhs);
    a_.col(c) << a0, a1, a2, a3, high;
  }
}

void FlatSegment::EvaluateInto(double t, FlatState* out) const {
  const double T = duration_;
  const double tau = std::clamp(t / T, 0.0, 1.0);
  double pw[8];
  pw[0] = 1.0;
  for (int k = 1; k < 8; ++k) pw[k] = pw[k - 1] * tau;
  Eigen::Vector3d* d[5] = {&out->position, &out->velocity, &out->acceleration, &out->jerk,
                           &out->snap};
  double scale = 1.0;
  for (int r = 0; r <= 4; ++r) {
    for (int c = 0; c < 3; ++c) {
      double v = 0.0;
      for (int k = r; k < 8; ++k) {
        double f = 1.0;
        for (int i = 0; i < r; ++i) f *= k - i;
        v += f * a_(k, c) * pw[k - r];
      }
      (*d[r])(c) = v * scale;
    }
    scale /= T;
  }
  out->yaw = start_.yaw;
  out->yaw_rate = out->yaw_acceleration = 0.0;
}

FlatState FlatSegment::Evaluate(double t) const {
  FlatState f;
  EvaluateInto(t, &f);
  if (t > duration_) {
    f.velocity.setZero();
    f.acceleration.setZero();
    f.jerk.setZero();
    f.snap.setZero();
  }
  return f;
}

Eigen::Vector2d FlatSegment::Peaks(int samples) const {
  Eigen::Vector2d pk = Eigen::Vector2d::Zero();
  FlatState f;
  for (int i = 0; i <= samples; ++i) {
    EvaluateInto(duration_ * i / samples, &f);
    pk(0) = std::max(pk(0), f.velocity.norm());
    pk(1) = std::max(pk(1), f.acceleration.norm());
  }
  return pk;
}

}  // namespace epc
