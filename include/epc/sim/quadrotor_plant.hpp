#pragma once
/// @file
/// The simulated quadrotor (App. A.1, A.3.1): the rigid body of eq. (A.1) with the effects the
/// controllers do not model. With the actuator state @f$ a = [F_a; \tau_a] @f$,
/// @f[ \dot p = v, \quad
///     \dot v = \tfrac{1}{m}\big(\eta F_a R_\xi e_3 + f_{drag} + f_{dist}\big) - g e_3, \quad
///     \dot\xi = S_\xi\omega, \quad
///     \dot\omega = J^{-1}\big(\eta\tau_a + \tau_{dist} - \omega \times J\omega\big), @f]
/// @f[ \dot a = \big(\mathrm{sat}(u(t - \Delta)) - a\big) / T_m, \qquad
///     f_{drag} = -R_\xi K_d R_\xi^T v_a - c_q |v_a| v_a, \quad v_a = v - w(p, t), @f]
/// where @f$ T_m @f$ is the motor (thrust) time constant, @f$ \mathrm{sat} @f$ clamps to the
/// thrust and torque limits of QuadrotorParameters, @f$ \Delta @f$ is the input delay,
/// @f$ K_d @f$ the linear rotor drag (body frame), @f$ c_q @f$ a quadratic body drag,
/// @f$ w @f$ the wind of the disturbances, @f$ f_{dist}, \tau_{dist} @f$ their force and torque,
/// and @f$ \eta @f$ the motor efficiency. Scheduled parameter changes (mass, inertia, efficiency)
/// take effect at the first fine step starting at or after their time (fault scenarios).
///
/// Motor failures (fault scenarios) replace @f$ a @f$ in the force and torque above by the wrench
/// the four rotors actually produce,
/// @f[ a_{prod} = M\, \mathrm{diag}(s)\, M^{-1} a, @f]
/// with @f$ M @f$ the X-configuration mixer of QuadrotorRotorGeometry (rotor thrusts to
/// @f$ [F; \tau] @f$) and @f$ s_i \in [0, 1] @f$ the fraction of its thrust rotor i still
/// produces; a failure takes effect at the first fine step starting at or after its time, like a
/// parameter change. Approximations: saturation still clamps the commanded @f$ [F; \tau] @f$ (not
/// the individual rotor thrusts, which are not clipped at zero or a maximum), and the rotors'
/// drag torque is proportional to their thrust.
///
/// The ground: with a finite `ground_height` the vehicle has crashed when its height z is below it
/// at the end of a Step, which then returns PlantStatus::kCrashed (checked once per Step, not
/// per fine step).
/// The published state is the 12-state [p; v; xi; omega] of eq. (A.1).

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "epc/models/quadrotor.hpp"
#include "epc/sim/delay_line.hpp"
#include "epc/sim/disturbances.hpp"
#include "epc/sim/plant.hpp"

namespace epc {

/// A sudden change of the true parameters, as factors of the plant's nominal true parameters (not
/// cumulative: each change replaces the previous one).
struct QuadrotorParameterChange {
  double time = 0.0;        ///< s
  double mass_scale = 1.0;  ///< true mass = scale * nominal mass
  Eigen::Vector3d inertia_scale = Eigen::Vector3d::Ones();
  double motor_efficiency = 1.0;  ///< fraction of the commanded thrust and torques produced
};

/// The rotor layout the motor-failure model splits [F; tau] with. X configuration in the body
/// frame (x forward, y left, z up); rotor i sits at azimuth 45 + 90 i degrees from body x, at
/// distance l from the centre:
///   0 front-left (+x, +y), 1 rear-left (-x, +y), 2 rear-right (-x, -y), 3 front-right (+x, -y).
/// Rotors 0 and 2 turn clockwise seen from above (drag torque +k f_i about body z on the frame),
/// rotors 1 and 3 counter-clockwise (-k f_i). With @f$ d = l / \sqrt 2 @f$ and rotor thrusts f_i,
/// @f[ F = \textstyle\sum_i f_i, \quad \tau_x = d (f_0 + f_1 - f_2 - f_3), \quad
///     \tau_y = d (-f_0 + f_1 + f_2 - f_3), \quad \tau_z = k (f_0 - f_1 + f_2 - f_3). @f]
/// (QuadrotorParameters has no arm length, so it lives here.)
struct QuadrotorRotorGeometry {
  /// l, m: centre to rotor axis. Default: the 790 g vehicle's 0.25 m motor-to-motor diagonal.
  double arm_length = 0.125;
  /// k, m: rotor drag torque per newton of thrust. Default: the 790 g vehicle's yaw limit
  /// (0.1 N m) is what its hover thrust (7.75 N) allows, k = 0.1 / 7.75.
  double yaw_torque_coefficient = 0.013;

  /// @throws std::invalid_argument naming the field unless both are > 0 and finite.
  void Validate() const;
  /// The mixer M: [F; tau] = M f.
  Eigen::Matrix4d Mixer() const;
  /// Its inverse M^{-1}: the rotor thrusts f = M^{-1} [F; tau].
  Eigen::Matrix4d Allocation() const;

  /// The Crazyflie 2.x: 46 mm arms, 0.006 m torque-to-thrust ratio (QuadrotorParameters).
  static QuadrotorRotorGeometry Crazyflie() { return {0.046, 0.006}; }
};

/// Loss of one rotor's thrust from `time` on (not cumulative: a later failure of the same rotor
/// replaces its fraction, so remaining = 1 repairs it).
struct QuadrotorMotorFailure {
  double time = 0.0;       ///< s
  int rotor = 0;           ///< 0..3, numbered as in QuadrotorRotorGeometry
  double remaining = 0.0;  ///< fraction of its thrust the rotor still produces, in [0, 1]
};

struct QuadrotorPlantSettings {
  QuadrotorParameters parameters;  ///< the *true* parameters (limits used for saturation)
  PlantIntegratorSettings integrator;
  double motor_time_constant = 0.03;           ///< T_m, s (0: no lag)
  Eigen::Vector3d rotor_drag{0.2, 0.2, 0.05};  ///< K_d diagonal (body frame), N s/m
  double quadratic_drag = 0.015;               ///< c_q, N s^2/m^2
  bool saturate = true;                        ///< clamp to the actuator limits
  int input_delay_steps = 0;                   ///< delay of whole Step() calls (control steps)
  double input_delay = 0.0;                    ///< s (only one of the two delays may be non-zero)
  int delay_buffer_capacity = 1024;            ///< most commands waiting in the delay line
  std::vector<QuadrotorParameterChange> parameter_changes;  ///< sorted by time
  /// Single-motor failures (see file comment), sorted by time; none by default.
  std::vector<QuadrotorMotorFailure> motor_failures;
  /// Rotor layout of the motor-failure model (unused without motor_failures).
  QuadrotorRotorGeometry rotor_geometry;
  /// m, world z: the vehicle has crashed once its z is below this height (Step returns
  /// PlantStatus::kCrashed). -infinity (the default): no ground. Must not be NaN or +infinity.
  double ground_height = -std::numeric_limits<double>::infinity();
  std::uint64_t seed = 0;  ///< seeds the stochastic disturbances (each from its own stream)

  void Validate() const;

  /// The 790 g quadrotor (Ch. 3-5).
  static QuadrotorPlantSettings Thesis790g();
  /// The 32 g Crazyflie (Ch. 6): rotor drag scaled with mass (Foerster 2015 order of magnitude),
  /// its rotor geometry.
  static QuadrotorPlantSettings Crazyflie();
  /// An ideal plant: eq. (A.1) exactly (no lag, drag, saturation or delay).
  static QuadrotorPlantSettings Ideal(const QuadrotorParameters& parameters);
};

/// The quadrotor plant; input [F, tau] (4), state [p; v; xi; omega] (12).
class QuadrotorPlant final : public Plant {
 public:
  explicit QuadrotorPlant(QuadrotorPlantSettings settings = {});

  /// Adds a disturbance (evaluated in the order added; Turbulence scales with the wind of the
  /// disturbances added before it). Takes effect at once; call Reset to restart its process.
  void AddDisturbance(std::unique_ptr<Disturbance> disturbance);

  /// Sets the actuator (lag) state and the delay line's initial command; Reset sets both to the
  /// hover input.
  void SetActuatorState(const Quadrotor::Input& actuator);

  /// Actuator state [F_a; tau_a] (before efficiency), the force and torque the motors produce.
  const Quadrotor::Input& actuator_state() const { return actuator_; }
  /// The true parameters now in effect (after scheduled changes).
  const QuadrotorParameters& current_parameters() const { return current_; }
  double motor_efficiency() const { return efficiency_; }
  /// Fraction of its thrust each rotor produces now (after scheduled motor failures; all ones
  /// when healthy).
  const Eigen::Vector4d& rotor_thrust_scale() const { return rotor_scale_; }
  /// The wrench [F; tau] (N, N m; body frame) the motors deliver to the rigid body now, after
  /// efficiency and motor failures, before disturbances.
  Quadrotor::Input ProducedWrench() const;
  const QuadrotorPlantSettings& settings() const { return settings_; }
  /// The disturbances' wind, force and torque at the current state (for logging).
  DisturbanceEffect CurrentDisturbance() const;
  /// The full derivative of the published state at the current state and actuator state.
  Quadrotor::State CurrentDerivative() const;

 private:
  static constexpr int kAugmented = 16;  // [p v xi omega | F_a tau_a]
  using Y = std::array<double, kAugmented>;

  bool DoStep(const Eigen::Ref<const Eigen::VectorXd>& command, double t, double dt,
              Eigen::VectorXd* x) override;
  void DoReset(const Eigen::VectorXd& x0, double t0) override;
  PlantStatus DoCheckState(const Eigen::VectorXd& x, double t) const override;
  void Rhs(const Y& y, Y& dy, double t) const;
  void ApplyParameterChanges(double t);
  void ApplyMotorFailures(double t);
  /// The actuator wrench a after motor failures (a itself when all motors are healthy).
  Eigen::Vector4d AfterMotorFailures(const Eigen::Ref<const Eigen::Vector4d>& a) const;
  Quadrotor::Input Saturate(const Eigen::VectorXd& u) const;

  QuadrotorPlantSettings settings_;
  std::vector<std::unique_ptr<Disturbance>> disturbances_;
  DelayLine delay_line_;
  QuadrotorParameters current_;
  double efficiency_ = 1.0;
  std::size_t next_change_ = 0;
  std::size_t next_failure_ = 0;
  Eigen::Vector4d rotor_scale_ = Eigen::Vector4d::Ones();
  bool motors_healthy_ = true;
  Eigen::Matrix4d rotor_map_ = Eigen::Matrix4d::Identity();  // M diag(s) M^{-1}
  long step_count_ = 0;
  Quadrotor::Input actuator_ = Quadrotor::Input::Zero();
  Quadrotor::Input target_ = Quadrotor::Input::Zero();  // saturated command being tracked
};

}  // namespace epc
