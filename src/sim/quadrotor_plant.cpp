#include "epc/sim/quadrotor_plant.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "epc/models/rotations.hpp"

namespace epc {

void QuadrotorRotorGeometry::Validate() const {
  EPC_CHECK(std::isfinite(arm_length) && arm_length > 0.0,
            "QuadrotorRotorGeometry.arm_length must be > 0 and finite, got " << arm_length);
  EPC_CHECK(std::isfinite(yaw_torque_coefficient) && yaw_torque_coefficient > 0.0,
            "QuadrotorRotorGeometry.yaw_torque_coefficient must be > 0 and finite, got "
                << yaw_torque_coefficient);
}

Eigen::Matrix4d QuadrotorRotorGeometry::Mixer() const {
  const double d = arm_length / std::sqrt(2.0), k = yaw_torque_coefficient;
  Eigen::Matrix4d M;
  // clang-format off
  M << 1.0, 1.0, 1.0, 1.0,
         d,   d,  -d,  -d,
        -d,   d,   d,  -d,
         k,  -k,   k,  -k;
  // clang-format on
  return M;
}

Eigen::Matrix4d QuadrotorRotorGeometry::Allocation() const {
  // The rows of M are orthogonal (a scaled Hadamard matrix): M^{-1} = M^T diag(1 / |row_i|^2).
  const Eigen::Matrix4d M = Mixer();
  return M.transpose() * M.rowwise().squaredNorm().cwiseInverse().asDiagonal();
}

void QuadrotorPlantSettings::Validate() const {
  parameters.Validate();
  integrator.Validate();
  EPC_CHECK(motor_time_constant >= 0.0,
            "QuadrotorPlantSettings.motor_time_constant must be >= 0, got " << motor_time_constant);
  EPC_CHECK((rotor_drag.array() >= 0.0).all() && rotor_drag.allFinite(),
            "QuadrotorPlantSettings.rotor_drag must be >= 0 and finite");
  EPC_CHECK(quadratic_drag >= 0.0,
            "QuadrotorPlantSettings.quadratic_drag must be >= 0, got " << quadratic_drag);
  EPC_CHECK(input_delay_steps >= 0,
            "QuadrotorPlantSettings.input_delay_steps must be >= 0, got " << input_delay_steps);
  EPC_CHECK(input_delay >= 0.0 && std::isfinite(input_delay),
            "QuadrotorPlantSettings.input_delay must be >= 0, got " << input_delay);
  EPC_CHECK(input_delay_steps == 0 || input_delay == 0.0,
            "QuadrotorPlantSettings: set only one of input_delay_steps and input_delay");
  EPC_CHECK(delay_buffer_capacity > input_delay_steps,
            "QuadrotorPlantSettings.delay_buffer_capacity must exceed input_delay_steps");
  for (std::size_t i = 0; i < parameter_changes.size(); ++i) {
    const auto& c = parameter_changes[i];
    EPC_CHECK(std::isfinite(c.time),
              "QuadrotorPlantSettings.parameter_changes[" << i << "].time must be finite");
    EPC_CHECK(i == 0 || c.time >= parameter_changes[i - 1].time,
              "QuadrotorPlantSettings.parameter_changes must be sorted by time");
    EPC_CHECK(c.mass_scale > 0.0,
              "QuadrotorPlantSettings.parameter_changes[" << i << "].mass_scale must be > 0");
    EPC_CHECK((c.inertia_scale.array() > 0.0).all(),
              "QuadrotorPlantSettings.parameter_changes[" << i << "].inertia_scale must be > 0");
    EPC_CHECK(c.motor_efficiency > 0.0 && c.motor_efficiency <= 1.5,
              "QuadrotorPlantSettings.parameter_changes["
                  << i << "].motor_efficiency must be in (0, 1.5]");
  }
  rotor_geometry.Validate();
  for (std::size_t i = 0; i < motor_failures.size(); ++i) {
    const auto& f = motor_failures[i];
    EPC_CHECK(std::isfinite(f.time), "QuadrotorPlantSettings.motor_failures["
                                         << i << "].time must be finite, got " << f.time);
    EPC_CHECK(i == 0 || f.time >= motor_failures[i - 1].time,
              "QuadrotorPlantSettings.motor_failures must be sorted by time (entry "
                  << i << " at " << f.time << " s follows " << motor_failures[i - 1].time << " s)");
    EPC_CHECK(f.rotor >= 0 && f.rotor < 4, "QuadrotorPlantSettings.motor_failures["
                                               << i << "].rotor must be in 0..3, got " << f.rotor);
    EPC_CHECK(f.remaining >= 0.0 && f.remaining <= 1.0,
              "QuadrotorPlantSettings.motor_failures[" << i << "].remaining must be in [0, 1], got "
                                                       << f.remaining);
  }
  EPC_CHECK(!std::isnan(ground_height) && ground_height < std::numeric_limits<double>::infinity(),
            "QuadrotorPlantSettings.ground_height must be a number below +infinity (-infinity: no "
            "ground), got "
                << ground_height);
}

QuadrotorPlantSettings QuadrotorPlantSettings::Thesis790g() { return QuadrotorPlantSettings{}; }

QuadrotorPlantSettings QuadrotorPlantSettings::Crazyflie() {
  QuadrotorPlantSettings s;
  s.parameters = QuadrotorParameters::Crazyflie();
  s.motor_time_constant = 0.02;
  s.rotor_drag = Eigen::Vector3d(9e-3, 9e-3, 2e-3);
  s.quadratic_drag = 5e-4;
  s.rotor_geometry = QuadrotorRotorGeometry::Crazyflie();
  return s;
}

QuadrotorPlantSettings QuadrotorPlantSettings::Ideal(const QuadrotorParameters& parameters) {
  QuadrotorPlantSettings s;
  s.parameters = parameters;
  s.motor_time_constant = 0.0;
  s.rotor_drag.setZero();
  s.quadratic_drag = 0.0;
  s.saturate = false;
  return s;
}

QuadrotorPlant::QuadrotorPlant(QuadrotorPlantSettings settings)
    : Plant("quadrotor", Quadrotor::kStateSize, Quadrotor::kInputSize),
      settings_(std::move(settings)),
      delay_line_(Quadrotor::kInputSize, std::max(1, settings_.delay_buffer_capacity)) {
  settings_.Validate();
  Reset(Eigen::VectorXd::Zero(Quadrotor::kStateSize));
}

void QuadrotorPlant::AddDisturbance(std::unique_ptr<Disturbance> disturbance) {
  EPC_CHECK(disturbance != nullptr, "QuadrotorPlant::AddDisturbance: disturbance is null");
  disturbance->Reset(DeriveSeed(settings_.seed, disturbances_.size()));
  disturbances_.push_back(std::move(disturbance));
}

void QuadrotorPlant::SetActuatorState(const Quadrotor::Input& actuator) {
  EPC_CHECK(actuator.allFinite(), "QuadrotorPlant::SetActuatorState: actuator must be finite");
  actuator_ = actuator;
  target_ = actuator;
  delay_line_.Reset(actuator);
}

void QuadrotorPlant::DoReset(const Eigen::VectorXd&, double) {
  current_ = settings_.parameters;
  efficiency_ = 1.0;
  next_change_ = 0;
  next_failure_ = 0;
  rotor_scale_.setOnes();
  motors_healthy_ = true;
  rotor_map_.setIdentity();
  step_count_ = 0;
  SetActuatorState(Quadrotor::Input(current_.HoverThrust(), 0.0, 0.0, 0.0));
  for (std::size_t i = 0; i < disturbances_.size(); ++i) {
    disturbances_[i]->Reset(DeriveSeed(settings_.seed, i));
  }
}

void QuadrotorPlant::ApplyParameterChanges(double t) {
  const auto& changes = settings_.parameter_changes;
  constexpr double kSlack = 1e-9;
  while (next_change_ < changes.size() && changes[next_change_].time <= t + kSlack) {
    const auto& c = changes[next_change_++];
    current_.mass = settings_.parameters.mass * c.mass_scale;
    current_.inertia = settings_.parameters.inertia.cwiseProduct(c.inertia_scale);
    efficiency_ = c.motor_efficiency;
  }
}

void QuadrotorPlant::ApplyMotorFailures(double t) {
  const auto& failures = settings_.motor_failures;
  constexpr double kSlack = 1e-9;  // as for parameter changes
  bool changed = false;
  while (next_failure_ < failures.size() && failures[next_failure_].time <= t + kSlack) {
    const auto& f = failures[next_failure_++];
    rotor_scale_(f.rotor) = f.remaining;
    changed = true;
  }
  if (!changed) return;
  motors_healthy_ = (rotor_scale_.array() == 1.0).all();
  const auto& g = settings_.rotor_geometry;
  rotor_map_ = g.Mixer() * rotor_scale_.asDiagonal() * g.Allocation();
}

Eigen::Vector4d QuadrotorPlant::AfterMotorFailures(
    const Eigen::Ref<const Eigen::Vector4d>& a) const {
  // Healthy motors skip the round trip through the mixer, so runs without failures stay
  // bit-identical.
  if (motors_healthy_) return a;
  return rotor_map_ * a;
}

Quadrotor::Input QuadrotorPlant::ProducedWrench() const {
  return efficiency_ * AfterMotorFailures(actuator_);
}

PlantStatus QuadrotorPlant::DoCheckState(const Eigen::VectorXd& x, double) const {
  return x(QuadrotorIndex::kPosition + 2) < settings_.ground_height ? PlantStatus::kCrashed
                                                                    : PlantStatus::kOk;
}

Quadrotor::Input QuadrotorPlant::Saturate(const Eigen::VectorXd& u) const {
  Quadrotor::Input s = u;
  if (!settings_.saturate) return s;
  const auto& p = settings_.parameters;
  s(0) = std::clamp(s(0), p.thrust_min, p.thrust_max);
  s.tail<3>() = s.tail<3>().cwiseMax(-p.torque_max).cwiseMin(p.torque_max);
  return s;
}

void QuadrotorPlant::Rhs(const Y& y, Y& dy, double t) const {
  using V3 = Eigen::Vector3d;
  const Eigen::Map<const V3> p(y.data()), v(y.data() + 3), xi(y.data() + 6), w(y.data() + 9);
  const Eigen::Vector4d a = AfterMotorFailures(Eigen::Map<const Eigen::Vector4d>(y.data() + 12));
  DisturbanceEffect effect;
  if (!disturbances_.empty()) {
    RigidBodySample body;
    body.position = p;
    body.velocity = v;
    body.attitude = xi;
    body.body_rate = w;
    for (const auto& d : disturbances_) d->Accumulate(body, t, &effect);
  }
  const Eigen::Matrix3d R = RotationZyx(xi(0), xi(1), xi(2));
  const V3 v_air = v - effect.wind_velocity;
  V3 force = (efficiency_ * a(0)) * R.col(2) + effect.force;
  if ((settings_.rotor_drag.array() != 0.0).any()) {
    force -= R * settings_.rotor_drag.cwiseProduct(R.transpose() * v_air);
  }
  if (settings_.quadratic_drag > 0.0) force -= settings_.quadratic_drag * v_air.norm() * v_air;
  Eigen::Map<V3>(dy.data()) = v;
  Eigen::Map<V3> v_dot(dy.data() + 3);
  v_dot = force / current_.mass;
  v_dot(2) -= current_.gravity;
  Eigen::Map<V3>(dy.data() + 6) = EulerRates<double>(xi(0), xi(1), V3(w));
  const V3 tau = efficiency_ * a.tail<3>() + effect.torque;
  Eigen::Map<V3>(dy.data() + 9) = BodyAngularAcceleration<double>(current_.inertia, V3(w), tau);
  Eigen::Map<Eigen::Vector4d> a_dot(dy.data() + 12);
  if (settings_.motor_time_constant > 0.0) {
    a_dot = (target_ - Eigen::Map<const Eigen::Vector4d>(y.data() + 12)) /
            settings_.motor_time_constant;
  } else {
    a_dot.setZero();
  }
}

bool QuadrotorPlant::DoStep(const Eigen::Ref<const Eigen::VectorXd>& command, double t, double dt,
                            Eigen::VectorXd* x) {
  const bool timed_delay = settings_.input_delay > 0.0;
  if (timed_delay) {
    delay_line_.Push(t, command);
  } else {
    delay_line_.Push(static_cast<double>(step_count_), command);
    target_ = Saturate(delay_line_.Active(static_cast<double>(step_count_),
                                          static_cast<double>(settings_.input_delay_steps)));
  }
  ++step_count_;

  Y y;
  Eigen::Map<Quadrotor::State>(y.data()) = *x;
  const bool lag = settings_.motor_time_constant > 0.0;
  const auto rhs = [this](const Y& s, Y& ds, double time) { Rhs(s, ds, time); };
  const int n = internal::FineStepCount(dt, settings_.integrator.max_step);
  const double h = dt / n;
  for (int i = 0; i < n; ++i) {
    const double ti = t + i * h;
    ApplyParameterChanges(ti);
    ApplyMotorFailures(ti);
    if (timed_delay) target_ = Saturate(delay_line_.Active(ti, settings_.input_delay));
    if (!lag) actuator_ = target_;
    Eigen::Map<Quadrotor::Input>(y.data() + 12) = actuator_;
    for (const auto& d : disturbances_) d->Advance(ti, h);
    internal::IntegrateFineStep(settings_.integrator, rhs, &y, ti, h);
    actuator_ = Eigen::Map<const Quadrotor::Input>(y.data() + 12);
  }
  *x = Eigen::Map<const Quadrotor::State>(y.data());
  return actuator_.allFinite();
}

DisturbanceEffect QuadrotorPlant::CurrentDisturbance() const {
  DisturbanceEffect effect;
  RigidBodySample body;
  body.position = state().segment<3>(0);
  body.velocity = state().segment<3>(3);
  body.attitude = state().segment<3>(6);
  body.body_rate = state().segment<3>(9);
  for (const auto& d : disturbances_) d->Accumulate(body, time(), &effect);
  return effect;
}

Quadrotor::State QuadrotorPlant::CurrentDerivative() const {
  Y y, dy;
  Eigen::Map<Quadrotor::State>(y.data()) = state();
  Eigen::Map<Quadrotor::Input>(y.data() + 12) = actuator_;
  Rhs(y, dy, time());
  return Eigen::Map<const Quadrotor::State>(dy.data());
}

}  // namespace epc
