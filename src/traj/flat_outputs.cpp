#include "epc/traj/flat_outputs.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "epc/core/check.hpp"

namespace epc {
namespace {

using V3 = Eigen::Vector3d;

// Unit vector u = w / |w| and its first two derivatives from those of w.
void NormalizeWithDerivatives(const V3& w, const V3& w1, const V3& w2, V3* u, V3* u1, V3* u2) {
  const double n = w.norm();
  *u = w / n;
  const double n1 = u->dot(w1);
  *u1 = (w1 - n1 * *u) / n;
  const double n2 = u1->dot(w1) + u->dot(w2);
  *u2 = (w2 - n2 * *u - 2.0 * n1 * *u1) / n;
}

}  // namespace

QuadrotorReference FlatToQuadrotor(const FlatState& flat, const QuadrotorParameters& p) {
  QuadrotorReference ref;
  const V3 f = p.mass * (flat.acceleration + V3(0.0, 0.0, p.gravity));
  const V3 f1 = p.mass * flat.jerk, f2 = p.mass * flat.snap;
  const double F = f.norm();
  EPC_CHECK(F > 1e-9 * p.mass * p.gravity,
            "FlatToQuadrotor: the reference asks for zero thrust (free fall); no attitude exists");
  V3 z, z1, z2;
  NormalizeWithDerivatives(f, f1, f2, &z, &z1, &z2);
  const double c = std::cos(flat.yaw), s = std::sin(flat.yaw);
  const V3 yc(-s, c, 0.0), yc_perp(c, s, 0.0);
  const V3 yc1 = -flat.yaw_rate * yc_perp;
  const V3 yc2 = -flat.yaw_acceleration * yc_perp - flat.yaw_rate * flat.yaw_rate * yc;
  const V3 w = yc.cross(z), w1 = yc1.cross(z) + yc.cross(z1);
  const V3 w2 = yc2.cross(z) + 2.0 * yc1.cross(z1) + yc.cross(z2);
  EPC_CHECK(w.norm() > 1e-9, "FlatToQuadrotor: body z is horizontal along the yaw direction");
  V3 x, x1, x2;
  NormalizeWithDerivatives(w, w1, w2, &x, &x1, &x2);
  const V3 y = z.cross(x), y1 = z1.cross(x) + z.cross(x1);
  const V3 y2 = z2.cross(x) + 2.0 * z1.cross(x1) + z.cross(x2);
  Eigen::Matrix3d R, R1, R2;
  R << x, y, z;
  R1 << x1, y1, z1;
  R2 << x2, y2, z2;
  const Eigen::Matrix3d W = R.transpose() * R1;   // skew(omega)
  const Eigen::Matrix3d W2 = R.transpose() * R2;  // skew(omega_dot) + skew(omega)^2
  const V3 omega(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1)));
  const V3 omega_dot(0.5 * (W2(2, 1) - W2(1, 2)), 0.5 * (W2(0, 2) - W2(2, 0)),
                     0.5 * (W2(1, 0) - W2(0, 1)));
  const V3 Jw = p.inertia.cwiseProduct(omega);
  const V3 tau = p.inertia.cwiseProduct(omega_dot) + omega.cross(Jw);
  ref.state.segment<3>(QuadrotorIndex::kPosition) = flat.position;
  ref.state.segment<3>(QuadrotorIndex::kVelocity) = flat.velocity;
  ref.state(QuadrotorIndex::kAttitude) = std::atan2(R(2, 1), R(2, 2));
  ref.state(QuadrotorIndex::kAttitude + 1) = -std::asin(std::clamp(R(2, 0), -1.0, 1.0));
  ref.state(QuadrotorIndex::kAttitude + 2) = flat.yaw;
  ref.state.segment<3>(QuadrotorIndex::kBodyRate) = omega;
  ref.input << F, tau;
  ref.force_world = f;
  ref.body_acceleration = omega_dot;
  return ref;
}

AttitudeReference FlatToAttitude(const FlatState& f, const QuadrotorParameters& p) {
  const Eigen::Vector3d& xi = f.position;
  const Eigen::Vector3d& d = f.velocity;
  const Eigen::Vector3d& dd = f.acceleration;
  const double sf = std::sin(xi(0)), cf = std::cos(xi(0));
  const double st = std::sin(xi(1)), ct = std::cos(xi(1));
  // omega = W(xi) xi' (p = phi' - sin(theta) psi', ...) and its time derivative.
  const Eigen::Vector3d w(d(0) - st * d(2), cf * d(1) + sf * ct * d(2),
                          -sf * d(1) + cf * ct * d(2));
  const Eigen::Vector3d wd(dd(0) - ct * d(1) * d(2) - st * dd(2),
                           -sf * d(0) * d(1) + cf * dd(1) + cf * d(0) * ct * d(2) -
                               sf * st * d(1) * d(2) + sf * ct * dd(2),
                           -cf * d(0) * d(1) - sf * dd(1) - sf * d(0) * ct * d(2) -
                               cf * st * d(1) * d(2) + cf * ct * dd(2));
  AttitudeReference r;
  r.state << xi, w;
  r.input = p.inertia.cwiseProduct(wd) + w.cross(p.inertia.cwiseProduct(w));
  return r;
}

SkidSteerReference FlatToSkidSteer(const FlatState& flat, const SkidSteerParameters& p) {
  SkidSteerReference ref;
  const double xd = flat.velocity.x(), yd = flat.velocity.y();
  const double xdd = flat.acceleration.x(), ydd = flat.acceleration.y();
  const double v = std::hypot(xd, yd);
  double theta = flat.yaw, omega = 0.0, v_dot = 0.0, omega_dot = 0.0;
  if (v > 1e-6) {
    theta = std::atan2(yd, xd);
    omega = (xd * ydd - yd * xdd) / (v * v);
    v_dot = (xd * xdd + yd * ydd) / v;
    omega_dot = (xd * flat.jerk.y() - yd * flat.jerk.x()) / (v * v) - 2.0 * omega * v_dot / v;
  } else {
    v_dot = std::hypot(xdd, ydd);  // starting from rest along the acceleration
    if (v_dot > 1e-9) theta = std::atan2(ydd, xdd);
  }
  const double v_w = v / p.traction_linear, omega_w = omega / p.traction_angular;
  ref.state << flat.position.x(), xd, flat.position.y(), yd, theta, omega,
      (v_w - 0.5 * p.track * omega_w) / p.wheel_radius,
      (v_w + 0.5 * p.track * omega_w) / p.wheel_radius;
  ref.input << v_w + v_dot / (p.traction_linear * p.K_f),
      omega_w + omega_dot / (p.traction_angular * p.K_tau);
  return ref;
}

}  // namespace epc
