#pragma once
/// @file
/// Flat-output maps: full-state and input references from the flat outputs and their derivatives.
///
/// Quadrotor (A.1; the differential flatness of [81]): with
/// @f$ f = m(\ddot p + g e_3) @f$, @f$ F = \|f\| @f$, @f$ z_b = f / F @f$,
/// @f$ y_c = [-\sin\psi, \cos\psi, 0]^T @f$, @f$ x_b = y_c \times z_b / \|y_c \times z_b\| @f$,
/// @f$ y_b = z_b \times x_b @f$ and @f$ R = [x_b\; y_b\; z_b] @f$ (the ZYX rotation with yaw
/// @f$ \psi @f$), the body rates and their derivative follow from differentiating R twice
/// (jerk and snap enter through @f$ \dot f = m\dddot p @f$, @f$ \ddot f = m p^{(4)} @f$):
/// @f[ \hat\omega = R^T \dot R, \qquad \dot\omega = \mathrm{vee}\big(\mathrm{skew}(R^T\ddot
/// R)\big),
///     \qquad \tau = J\dot\omega + \omega \times J\omega, @f]
/// and @f$ \xi = (\mathrm{atan2}(R_{32}, R_{33}), -\arcsin R_{31}, \psi) @f$. Feeding
/// @f$ u = [F; \tau] @f$ to (A.1) from @f$ x = [p; \dot p; \xi; \omega] @f$ reproduces the
/// reference.
///
/// Attitude sub-model (A.3.1) from ZYX Euler angles @f$ \xi(t) @f$ as flat outputs (the
/// attitude loop simulated alone, Sect. 6.2.2): @f$ \omega = W(\xi)\dot\xi @f$ with W the
/// inverse of the Euler-rate map, @f$ \dot\omega = W\ddot\xi + \dot W\dot\xi @f$ and
/// @f$ \tau = J\dot\omega + \omega \times J\omega @f$.
///
/// Skid-steer robot (A.2) from the planar flat outputs (x, y): heading
/// @f$ \theta = \mathrm{atan2}(\dot y, \dot x) @f$, speed @f$ v = \|(\dot x, \dot y)\| @f$, yaw
/// rate @f$ \omega = (\dot x\ddot y - \dot y\ddot x)/v^2 @f$, wheel speeds from (v, omega), and
/// the commands that make the velocity loops produce @f$ \dot v, \dot\omega @f$:
/// @f$ v^{des} = v + \dot v / K_f @f$, @f$ \omega^{des} = \omega + \dot\omega / K_\tau @f$.
/// Below a speed of 1e-6 m/s the heading is the flat output's yaw.

#include <Eigen/Core>

#include "epc/models/quadrotor.hpp"
#include "epc/models/skid_steer.hpp"
#include "epc/traj/trajectory.hpp"

namespace epc {

/// Full-state and input reference of the quadrotor.
struct QuadrotorReference {
  Quadrotor::State state = Quadrotor::State::Zero();      ///< [p; v; xi; omega]
  Quadrotor::Input input = Quadrotor::Input::Zero();      ///< [F; tau]
  Eigen::Vector3d force_world = Eigen::Vector3d::Zero();  ///< f = m (a + g e3), the outer input
  Eigen::Vector3d body_acceleration = Eigen::Vector3d::Zero();  ///< omega_dot
};

/// The quadrotor flat-output map above (allocation-free).
/// @throws std::invalid_argument if the required thrust vanishes (free fall: no attitude).
QuadrotorReference FlatToQuadrotor(const FlatState& flat, const QuadrotorParameters& parameters);

/// State [xi; omega] and torque reference of the attitude sub-model.
struct AttitudeReference {
  QuadrotorAttitude::State state = QuadrotorAttitude::State::Zero();
  QuadrotorAttitude::Input input = QuadrotorAttitude::Input::Zero();
};

/// The attitude map above from roll, pitch, yaw in `flat.position` (and their derivatives in
/// velocity and acceleration). Allocation-free.
AttitudeReference FlatToAttitude(const FlatState& flat, const QuadrotorParameters& parameters);

/// State and input reference of the skid-steer robot.
struct SkidSteerReference {
  SkidSteer::State state = SkidSteer::State::Zero();
  SkidSteer::Input input = SkidSteer::Input::Zero();
};

/// The skid-steer flat-output map above (uses x, y of the flat outputs; allocation-free).
SkidSteerReference FlatToSkidSteer(const FlatState& flat, const SkidSteerParameters& parameters);

}  // namespace epc
