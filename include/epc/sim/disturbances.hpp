#pragma once
/// @file
/// Exogenous disturbances of the thesis's quadrotor experiments, all deterministic for a seed:
///  - a constant body torque about x and y inside an axis-aligned box of positions (Ch. 4.2.1,
///    Ch. 6.2.2: "approximately 30% of the roll and pitch command limits");
///  - fan wind fields (Ch. 4.2.2: two fans, Ch. 5.2.2: eight fans, App. A.2: about 6 m/s): each fan
///    is a round turbulent jet with a potential core and a Gaussian radial profile,
///    @f[ u(\xi, r) = U_c(\xi)\, e^{-(r / b(\xi))^2}, \quad
///        U_c = U_0 \min(1, L_c / \xi), \quad b = r_0 + k_s \xi, @f]
///    @f$ \xi @f$ the distance along the fan axis, @f$ r @f$ the distance from it,
///    @f$ U_0 @f$ the exit speed, @f$ r_0 @f$ the exit radius, @f$ L_c @f$ the potential-core
///    length and @f$ k_s @f$ the spreading rate (far field @f$ U_c \propto 1/\xi @f$);
///    the jets of several fans combine by momentum superposition,
///    @f$ w = \sum_i |u_i| u_i / \sqrt{\sum_i |u_i|^2} @f$ (co-flowing jets add their momentum
///    flux, opposing ones cancel, a single jet is unchanged);
///  - turbulence: an Ornstein-Uhlenbeck gust velocity per axis,
///    @f$ d\eta = -\eta/\tau_c\,dt + \sqrt{2/\tau_c}\,dW @f$ (unit variance), scaled by
///    @f$ \sigma + I\,|w| @f$ with @f$ w @f$ the mean wind of the disturbances listed before it,
///    sampled exactly once per plant fine step;
///  - a timed wind gust (fault scenarios): a spatially uniform wind @f$ s(t - t_0)\, w_g @f$
///    during @f$ [t_0, t_0 + T) @f$ with a raised-cosine onset and offset of length @f$ t_r @f$,
///    @f$ s(\tau) = \tfrac12(1 - \cos(\pi\tau / t_r)) @f$ for @f$ 0 \le \tau < t_r @f$,
///    @f$ s = 1 @f$ for @f$ t_r \le \tau \le T - t_r @f$,
///    @f$ s(\tau) = \tfrac12(1 - \cos(\pi(T - \tau) / t_r)) @f$ for @f$ T - t_r < \tau < T @f$
///    and @f$ s = 0 @f$ otherwise (@f$ \tau = t - t_0 @f$):
///    continuous and once continuously differentiable in time for @f$ t_r > 0 @f$, a step for
///    @f$ t_r = 0 @f$.
/// Wind velocities are turned into force by the plant's drag model (sim/quadrotor_plant.hpp).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "epc/sim/random.hpp"

namespace epc {

/// The rigid-body part of a plant's state a disturbance may depend on (world frame; attitude as
/// ZYX Euler angles, body rates in the body frame).
struct RigidBodySample {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d attitude = Eigen::Vector3d::Zero();
  Eigen::Vector3d body_rate = Eigen::Vector3d::Zero();
};

/// Sum of the disturbances acting at one instant.
struct DisturbanceEffect {
  Eigen::Vector3d wind_velocity = Eigen::Vector3d::Zero();  ///< world frame, m/s
  Eigen::Vector3d force = Eigen::Vector3d::Zero();          ///< world frame, N
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();         ///< body frame, N m
  void SetZero() {
    wind_velocity.setZero();
    force.setZero();
    torque.setZero();
  }
};

/// A disturbance: adds wind, force and torque as a function of the body's state and time.
class Disturbance {
 public:
  virtual ~Disturbance() = default;
  /// Restarts any internal process from `seed` (called by the plant's Reset).
  virtual void Reset(std::uint64_t seed) { (void)seed; }
  /// Called once before each fine integration step [t, t + h]; stochastic disturbances draw their
  /// next sample here and hold it over the step.
  virtual void Advance(double t, double h) {
    (void)t;
    (void)h;
  }
  /// Adds this disturbance's contribution to `*effect`. Must be a pure function of its arguments
  /// and the state set by Advance (it is called at every Runge-Kutta stage).
  virtual void Accumulate(const RigidBodySample& body, double t,
                          DisturbanceEffect* effect) const = 0;
};

/// Constant body torque inside an axis-aligned box of positions, during [t_begin, t_end).
class RegionTorque final : public Disturbance {
 public:
  struct Settings {
    Eigen::AlignedBox3d region{Eigen::Vector3d(-0.5, -0.5, -10.0), Eigen::Vector3d(0.5, 0.5, 10.0)};
    Eigen::Vector3d torque = Eigen::Vector3d::Zero();  ///< body frame, N m
    double t_begin = -std::numeric_limits<double>::infinity();
    double t_end = std::numeric_limits<double>::infinity();
    void Validate() const;
  };

  explicit RegionTorque(Settings settings);
  /// Torque of magnitude `fraction` of the roll and pitch limits: [f tau_x_max, f tau_y_max, 0].
  static Eigen::Vector3d TorqueFromLimitFraction(double fraction,
                                                 const Eigen::Vector3d& torque_limit);

  void Accumulate(const RigidBodySample& body, double t, DisturbanceEffect* effect) const override;
  const Settings& settings() const { return settings_; }

 private:
  Settings settings_;
};

/// One fan: a round jet leaving `position` along `direction`.
struct Fan {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();    ///< centre of the exit, m
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();  ///< blowing direction (any length > 0)
  double exit_speed = 6.0;                               ///< U_0, m/s (App. A.2)
  double exit_radius = 0.3;                              ///< r_0, m
  double core_length = 3.0;     ///< L_c, m (about 5 exit diameters for a round jet)
  double spreading_rate = 0.1;  ///< k_s, jet widening per metre
  void Validate() const;
  /// Wind velocity of this fan alone at `p` (zero behind the exit plane).
  Eigen::Vector3d Velocity(const Eigen::Vector3d& p) const;
};

/// Superposition of fan jets.
class FanWindField final : public Disturbance {
 public:
  explicit FanWindField(std::vector<Fan> fans);
  Eigen::Vector3d Velocity(const Eigen::Vector3d& p) const;
  void Accumulate(const RigidBodySample& body, double t, DisturbanceEffect* effect) const override;
  const std::vector<Fan>& fans() const { return fans_; }

  /// Ch. 4.2.2: two fans blowing along -x across a line trajectory on the y axis. The thesis gives
  /// no placement; we put them 2.5 m from the line at y = -0.9 and y = +0.9, 1 m high, so the
  /// wind along the line varies strongly in y.
  static std::vector<Fan> Chapter4LineLayout();
  /// Ch. 5.2.2: eight fans around the flight volume. The thesis gives no placement; we put them
  /// every 30 degrees from -105 to +105 degrees on a 3.5 m circle at 1 m height (three sides of
  /// the arena, open towards -x), aimed at the centre. Along a horizontal circle of 1.5 m radius
  /// the wind then ranges from about 0.6 to 6 m/s (mean 3.6 m/s), net towards -x.
  static std::vector<Fan> Chapter5CircleLayout();

 private:
  std::vector<Fan> fans_;
};

/// Spatially uniform constant wind.
class UniformWind final : public Disturbance {
 public:
  explicit UniformWind(const Eigen::Vector3d& velocity) : velocity_(velocity) {}
  void Accumulate(const RigidBodySample&, double, DisturbanceEffect* effect) const override {
    effect->wind_velocity += velocity_;
  }

 private:
  Eigen::Vector3d velocity_;
};

/// A timed, spatially uniform wind gust with raised-cosine onset and offset (see file comment).
/// Added to the wind before any Turbulence added after it, which then scales with it.
class WindGust final : public Disturbance {
 public:
  struct Settings {
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  ///< w_g, full gust wind (world), m/s
    double t_begin = 0.0;                                ///< t_0, s: the gust starts rising
    double duration = 1.0;  ///< T, s: the gust is zero again from t_0 + T on (> 0)
    double ramp = 0.0;      ///< t_r, s: onset and offset time each (0: a step; 2 t_r <= T)
    /// @throws std::invalid_argument naming the field unless every value is finite,
    ///   duration > 0, ramp >= 0 and 2 ramp <= duration.
    void Validate() const;
  };

  explicit WindGust(Settings settings);
  /// The gust's shape factor s(t - t_0) in [0, 1].
  double Envelope(double t) const;
  /// The gust's wind at time t, s(t - t_0) w_g (world frame, m/s).
  Eigen::Vector3d Velocity(double t) const { return Envelope(t) * settings_.velocity; }
  void Accumulate(const RigidBodySample& body, double t, DisturbanceEffect* effect) const override;
  const Settings& settings() const { return settings_; }

 private:
  Settings settings_;
};

/// Ornstein-Uhlenbeck gusts added to the wind (see file comment).
class Turbulence final : public Disturbance {
 public:
  struct Settings {
    Eigen::Vector3d sigma{0.2, 0.2, 0.1};  ///< stationary std of the gust velocity, m/s
    double intensity = 0.15;        ///< extra std per m/s of the mean wind accumulated before it
    double correlation_time = 0.3;  ///< tau_c, s
    void Validate() const;
  };

  explicit Turbulence(Settings settings);
  void Reset(std::uint64_t seed) override;
  void Advance(double t, double h) override;
  void Accumulate(const RigidBodySample& body, double t, DisturbanceEffect* effect) const override;
  /// The current unit-variance OU state eta.
  const Eigen::Vector3d& eta() const { return eta_; }

 private:
  Settings settings_;
  NormalSampler normal_;
  Eigen::Vector3d eta_ = Eigen::Vector3d::Zero();
};

}  // namespace epc
