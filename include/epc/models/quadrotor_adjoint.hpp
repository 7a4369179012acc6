#pragma once
/// @file
/// The vector-Jacobian product of the full quadrotor's derivative (A.1), by hand, for reverse
/// sweeps through a simulation (the NPE test (3.11), npe_nonlinear_test.hpp).
///
/// For @f$ f(x, u) @f$ of Quadrotor::Derivative and an adjoint @f$ a @f$ of its value,
/// `Apply` gives @f$ (\partial f/\partial x)^T a @f$ and @f$ (\partial f/\partial u)^T a @f$:
/// with @f$ a = [a_p; a_v; a_\xi; a_\omega] @f$ and @f$ s = F/m @f$,
/// @f[ \bar v = a_p, \quad \bar F = \tfrac1m a_v^T R_\xi e_3, \quad
///     \bar\xi = s\,(\partial R_\xi e_3/\partial\xi)^T a_v +
///               (\partial (S_\xi\omega)/\partial\xi)^T a_\xi, @f]
/// @f[ \bar\tau = J^{-1} a_\omega, \quad
///     \bar\omega = S_\xi^T a_\xi - (\partial(\omega \times J\omega)/\partial\omega)^T \bar\tau.
///     @f]
/// `Evaluate` computes f with the same operations, in the same order, as
/// Quadrotor::Derivative<double> (so the same value, bit for bit), keeping in a Point the sines,
/// cosines and products that `Apply` needs: one sincos per angle and one tangent per evaluation,
/// none in the product.
#include <cmath>

#include "epc/models/quadrotor.hpp"

namespace epc {

/// Evaluation and vector-Jacobian product of Quadrotor::Derivative (file comment).
class QuadrotorDerivativeAdjoint {
 public:
  using State = Quadrotor::State;
  using Input = Quadrotor::Input;

  /// What `Apply` needs from one evaluation of f.
  struct Point {
    double sphi = 0.0, cphi = 1.0, sth = 0.0, cth = 1.0, spsi = 0.0, cpsi = 1.0, tth = 0.0;
    double specific_thrust = 0.0;  ///< s = F / m
    double w[3] = {0.0, 0.0, 0.0};
  };

  explicit QuadrotorDerivativeAdjoint(const Quadrotor& model) : p_(model.parameters()) {}

  /// f(x, u), equal to Quadrotor::Derivative<double>(x, u); fills `point`.
  State Evaluate(const State& x, const Input& u, Point* point) const {
    Point& q = *point;
    Trig(x(6), &q.sphi, &q.cphi);
    Trig(x(7), &q.sth, &q.cth);
    Trig(x(8), &q.spsi, &q.cpsi);
    q.tth = std::tan(x(7));
    q.specific_thrust = u(0) / p_.mass;
    for (int c = 0; c < 3; ++c) q.w[c] = x(9 + c);
    const double s = q.specific_thrust, w0 = q.w[0], w1 = q.w[1], w2 = q.w[2];
    State dx;
    dx.segment<3>(0) = x.segment<3>(3);
    // BodyZInWorld, EulerRates and BodyAngularAcceleration (rotations.hpp), expression by
    // expression.
    dx(3) = s * (q.cpsi * q.sth * q.cphi + q.spsi * q.sphi);
    dx(4) = s * (q.spsi * q.sth * q.cphi - q.cpsi * q.sphi);
    dx(5) = s * (q.cth * q.cphi);
    dx(5) -= p_.gravity;
    dx(6) = w0 + q.sphi * q.tth * w1 + q.cphi * q.tth * w2;
    dx(7) = q.cphi * w1 - q.sphi * w2;
    dx(8) = (q.sphi * w1 + q.cphi * w2) / q.cth;
    const Eigen::Vector3d& J = p_.inertia;
    const double jw0 = J(0) * w0, jw1 = J(1) * w1, jw2 = J(2) * w2;
    dx(9) = (u(1) - (w1 * jw2 - w2 * jw1)) / J(0);
    dx(10) = (u(2) - (w2 * jw0 - w0 * jw2)) / J(1);
    dx(11) = (u(3) - (w0 * jw1 - w1 * jw0)) / J(2);
    return dx;
  }

  /// x_bar = (df/dx)^T a and u_bar = (df/du)^T a at `point` (overwritten, not accumulated).
  void Apply(const Point& q, const State& a, State* x_bar, Input* u_bar) const {
    State& xb = *x_bar;
    Input& ub = *u_bar;
    const double s = q.specific_thrust, w0 = q.w[0], w1 = q.w[1], w2 = q.w[2];
    xb.segment<3>(0).setZero();
    xb.segment<3>(3) = a.segment<3>(0);  // p_dot = v
    // v_dot = s R e3 - g e3: thrust and attitude.
    const double bz0 = q.cpsi * q.sth * q.cphi + q.spsi * q.sphi;
    const double bz1 = q.spsi * q.sth * q.cphi - q.cpsi * q.sphi;
    const double bz2 = q.cth * q.cphi;
    ub(0) = (a(3) * bz0 + a(4) * bz1 + a(5) * bz2) / p_.mass;
    const double b0 = s * a(3), b1 = s * a(4), b2 = s * a(5);
    double phi_bar = b0 * (q.spsi * q.cphi - q.cpsi * q.sth * q.sphi) -
                     b1 * (q.spsi * q.sth * q.sphi + q.cpsi * q.cphi) - b2 * q.cth * q.sphi;
    double theta_bar = q.cphi * (q.cth * (b0 * q.cpsi + b1 * q.spsi) - b2 * q.sth);
    const double psi_bar = b0 * (q.cpsi * q.sphi - q.spsi * q.sth * q.cphi) + b1 * bz0;
    // xi_dot = S_xi w.
    const double e0 = a(6), e1 = a(7), e2 = a(8);
    const double sec = 1.0 / q.cth;
    const double rate_s = q.sphi * w1 + q.cphi * w2;  // d(S w)/d phi pieces
    const double rate_c = q.cphi * w1 - q.sphi * w2;
    phi_bar += e0 * q.tth * rate_c - e1 * rate_s + e2 * rate_c * sec;
    theta_bar += rate_s * (e0 * (1.0 + q.tth * q.tth) + e2 * q.sth * sec * sec);
    double wb0 = e0;
    double wb1 = e0 * q.sphi * q.tth + e1 * q.cphi + e2 * q.sphi * sec;
    double wb2 = e0 * q.cphi * q.tth - e1 * q.sphi + e2 * q.cphi * sec;
    // w_dot = J^-1 (tau - w x J w).
    const Eigen::Vector3d& J = p_.inertia;
    const double t0 = a(9) / J(0), t1 = a(10) / J(1), t2 = a(11) / J(2);
    ub(1) = t0;
    ub(2) = t1;
    ub(3) = t2;
    const double j21 = J(2) - J(1), j02 = J(0) - J(2), j10 = J(1) - J(0);
    wb0 -= t1 * j02 * w2 + t2 * j10 * w1;
    wb1 -= t0 * j21 * w2 + t2 * j10 * w0;
    wb2 -= t0 * j21 * w1 + t1 * j02 * w0;
    xb(6) = phi_bar;
    xb(7) = theta_bar;
    xb(8) = psi_bar;
    xb(9) = wb0;
    xb(10) = wb1;
    xb(11) = wb2;
  }

 private:
  // sin and cos of one angle by one call where the C library offers it (the compiler merges
  // std::sin and std::cos of the same argument into it in Quadrotor::Derivative<double>).
  static void Trig(double angle, double* s, double* c) {
#if defined(__GLIBC__)
    ::sincos(angle, s, c);
#else
    *s = std::sin(angle);
    *c = std::cos(angle);
#endif
  }

  QuadrotorParameters p_;
};

}  // namespace epc
