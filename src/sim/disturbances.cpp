#include "epc/sim/disturbances.hpp"

#include <cmath>
#include <numbers>
#include <utility>

#include "epc/core/check.hpp"

namespace epc {

void RegionTorque::Settings::Validate() const {
  EPC_CHECK(!region.isEmpty(), "RegionTorque.Settings.region must not be empty");
  EPC_CHECK(torque.allFinite(), "RegionTorque.Settings.torque must be finite");
  EPC_CHECK(t_begin < t_end, "RegionTorque.Settings.t_begin must be < t_end");
}

RegionTorque::RegionTorque(Settings settings) : settings_(std::move(settings)) {
  settings_.Validate();
}

Eigen::Vector3d RegionTorque::TorqueFromLimitFraction(double fraction,
                                                      const Eigen::Vector3d& torque_limit) {
  EPC_CHECK(std::isfinite(fraction), "RegionTorque: fraction must be finite");
  return Eigen::Vector3d(fraction * torque_limit(0), fraction * torque_limit(1), 0.0);
}

void RegionTorque::Accumulate(const RigidBodySample& body, double t,
                              DisturbanceEffect* effect) const {
  if (t >= settings_.t_begin && t < settings_.t_end && settings_.region.contains(body.position)) {
    effect->torque += settings_.torque;
  }
}

void Fan::Validate() const {
  EPC_CHECK(position.allFinite(), "Fan.position must be finite");
  EPC_CHECK(direction.allFinite() && direction.norm() > 0.0, "Fan.direction must be non-zero");
  EPC_CHECK(exit_speed >= 0.0, "Fan.exit_speed must be >= 0, got " << exit_speed);
  EPC_CHECK(exit_radius > 0.0, "Fan.exit_radius must be > 0, got " << exit_radius);
  EPC_CHECK(core_length > 0.0, "Fan.core_length must be > 0, got " << core_length);
  EPC_CHECK(spreading_rate >= 0.0, "Fan.spreading_rate must be >= 0, got " << spreading_rate);
}

Eigen::Vector3d Fan::Velocity(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d d = direction.normalized();
  const Eigen::Vector3d rel = p - position;
  const double axial = rel.dot(d);
  if (axial < 0.0) return Eigen::Vector3d::Zero();
  const double radial_sq = (rel - axial * d).squaredNorm();
  const double centreline = axial <= core_length ? exit_speed : exit_speed * core_length / axial;
  const double width = exit_radius + spreading_rate * axial;
  return (centreline * std::exp(-radial_sq / (width * width))) * d;
}

FanWindField::FanWindField(std::vector<Fan> fans) : fans_(std::move(fans)) {
  for (auto& fan : fans_) {
    fan.Validate();
    fan.direction.normalize();
  }
}

Eigen::Vector3d FanWindField::Velocity(const Eigen::Vector3d& p) const {
  // Momentum superposition: adding velocities would let converging jets reach several times the
  // exit speed, which merging jets do not.
  Eigen::Vector3d momentum = Eigen::Vector3d::Zero();
  double speed_sq = 0.0;
  for (const auto& fan : fans_) {
    const Eigen::Vector3d w = fan.Velocity(p);
    const double s_sq = w.squaredNorm();
    momentum += std::sqrt(s_sq) * w;
    speed_sq += s_sq;
  }
  return speed_sq > 0.0 ? Eigen::Vector3d(momentum / std::sqrt(speed_sq)) : Eigen::Vector3d::Zero();
}

void FanWindField::Accumulate(const RigidBodySample& body, double,
                              DisturbanceEffect* effect) const {
  effect->wind_velocity += Velocity(body.position);
}

std::vector<Fan> FanWindField::Chapter4LineLayout() {
  std::vector<Fan> fans(2);
  for (int i = 0; i < 2; ++i) {
    fans[i].position = Eigen::Vector3d(2.5, i == 0 ? -0.9 : 0.9, 1.0);
    fans[i].direction = -Eigen::Vector3d::UnitX();
  }
  return fans;
}

std::vector<Fan> FanWindField::Chapter5CircleLayout() {
  constexpr double kRadius = 3.5, kHeight = 1.0, kDeg = std::numbers::pi / 180.0;
  std::vector<Fan> fans(8);
  for (int i = 0; i < 8; ++i) {
    const double a = (-105.0 + 30.0 * i) * kDeg;
    fans[i].position = Eigen::Vector3d(kRadius * std::cos(a), kRadius * std::sin(a), kHeight);
    fans[i].direction = -fans[i].position.normalized();
    fans[i].direction.z() = 0.0;
  }
  return fans;
}

void WindGust::Settings::Validate() const {
  EPC_CHECK(velocity.allFinite(), "WindGust.Settings.velocity must be finite");
  EPC_CHECK(std::isfinite(t_begin), "WindGust.Settings.t_begin must be finite, got " << t_begin);
  EPC_CHECK(std::isfinite(duration) && duration > 0.0,
            "WindGust.Settings.duration must be > 0 and finite, got " << duration);
  EPC_CHECK(std::isfinite(ramp) && ramp >= 0.0,
            "WindGust.Settings.ramp must be >= 0 and finite, got " << ramp);
  EPC_CHECK(2.0 * ramp <= duration, "WindGust.Settings.ramp must be <= duration / 2 = "
                                        << 0.5 * duration << ", got " << ramp);
}

WindGust::WindGust(Settings settings) : settings_(std::move(settings)) { settings_.Validate(); }

double WindGust::Envelope(double t) const {
  const double tau = t - settings_.t_begin;
  const double T = settings_.duration, r = settings_.ramp;
  if (!(tau >= 0.0 && tau < T)) return 0.0;
  if (tau < r) return 0.5 * (1.0 - std::cos(std::numbers::pi * tau / r));
  if (tau > T - r) return 0.5 * (1.0 - std::cos(std::numbers::pi * (T - tau) / r));
  return 1.0;
}

void WindGust::Accumulate(const RigidBodySample&, double t, DisturbanceEffect* effect) const {
  const double s = Envelope(t);
  if (s > 0.0) effect->wind_velocity += s * settings_.velocity;
}

void Turbulence::Settings::Validate() const {
  EPC_CHECK((sigma.array() >= 0.0).all() && sigma.allFinite(),
            "Turbulence.Settings.sigma must be >= 0 and finite");
  EPC_CHECK(intensity >= 0.0, "Turbulence.Settings.intensity must be >= 0, got " << intensity);
  EPC_CHECK(correlation_time > 0.0,
            "Turbulence.Settings.correlation_time must be > 0, got " << correlation_time);
}

Turbulence::Turbulence(Settings settings) : settings_(std::move(settings)) {
  settings_.Validate();
  Reset(0);
}

void Turbulence::Reset(std::uint64_t seed) {
  normal_.Seed(seed);
  // Start in the stationary distribution so statistics do not depend on the run length.
  for (int i = 0; i < 3; ++i) eta_(i) = normal_();
}

void Turbulence::Advance(double, double h) {
  // Exact discretization of the OU process over h: its law at the sample times does not depend on
  // the plant's fine step.
  const double a = std::exp(-h / settings_.correlation_time);
  const double b = std::sqrt(1.0 - a * a);
  for (int i = 0; i < 3; ++i) eta_(i) = a * eta_(i) + b * normal_();
}

void Turbulence::Accumulate(const RigidBodySample&, double, DisturbanceEffect* effect) const {
  const double mean_speed = effect->wind_velocity.norm();
  effect->wind_velocity +=
      (settings_.sigma.array() + settings_.intensity * mean_speed).matrix().cwiseProduct(eta_);
}

}  // namespace epc
