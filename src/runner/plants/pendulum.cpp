// The `pendulum` plant (Ch. 6.2.1): angle and rate, one torque input. Its unmodelled effects: the
// bob is heavier than the controllers' model says (`true_mass_scale`) and the pivot has viscous
// friction (`true_damping`) that the model lacks.
//
// plant: {type: pendulum, mass_kg: 0.5, length_m: 0.5,   # the controllers' model
//         true_mass_scale: 1.1, true_damping: 0.05,       # the plant's deviations from it
//         torque_max_nm: 3.0, integrator_step_s: 0.001}
// disturbances: [{type: input_offset, value: [tau]}]      # a constant torque on the plant
#include <cmath>

#include "epc/sim/model_plant.hpp"
#include "model_setup.hpp"
#include "plants.hpp"

namespace epc::plants {
namespace {

PlantSetup MakePendulum(const PlantContext& ctx) {
  const ConfigNode& c = ctx.plant;
  PendulumParameters nominal;
  nominal.mass = Ranged(c, "mass_kg", nominal.mass, 1e-3, 1e3);
  nominal.length = Ranged(c, "length_m", nominal.length, 1e-3, 100.0);
  PendulumParameters truth = nominal;
  truth.mass = nominal.mass * Ranged(c, "true_mass_scale", 1.1, 0.1, 10.0);
  truth.damping = Ranged(c, "true_damping", 0.05, 0.0, 100.0);
  const double torque_max = c.Get<double>("torque_max_nm", 3.0);
  if (!(torque_max > 0.0) || !std::isfinite(torque_max)) {
    c.Child("torque_max_nm").Fail("expected a positive finite torque");
  }
  ModelPlantSettings ps;
  ps.integrator.max_step = Ranged(c, "integrator_step_s", ps.integrator.max_step,
                                  kMinIntegratorStep, kMaxIntegratorStep);
  ps.input_lower = Eigen::VectorXd::Constant(1, -torque_max);
  ps.input_upper = Eigen::VectorXd::Constant(1, torque_max);
  const Eigen::VectorXd offset = ModelPlantInputOffset(ctx.disturbances, 1);
  ps.input_offset = offset;

  PlantSetup s;
  s.type = "pendulum";
  s.integrator_step_s = ps.integrator.max_step;
  s.plant = std::make_unique<PendulumPlant>(Pendulum(truth), ps);
  s.state_names = {"theta", "omega"};
  s.input_names = {"tau"};
  s.state_units = {"rad", "rad/s"};
  s.input_units = {"N m"};
  s.input_lower = ps.input_lower;
  s.input_upper = ps.input_upper;
  s.x_nominal = Eigen::Vector2d::Zero();  // hanging at rest
  s.u_nominal = Eigen::VectorXd::Zero(1);
  const Pendulum model(nominal);
  SetModelParts(model, &s);
  // The angle is the flat output (its x channel): u_r = m l^2 theta'' + m g l sin(theta).
  s.reference = [nominal](const FlatState& f, Eigen::Ref<Eigen::VectorXd> x,
                          Eigen::Ref<Eigen::VectorXd> u) {
    x << f.position.x(), f.velocity.x();
    const double ml = nominal.mass * nominal.length;
    u(0) = ml * nominal.length * f.acceleration.x() + ml * nominal.gravity * std::sin(x(0));
  };
  s.initial_state = [](const FlatState& f) {
    return Eigen::VectorXd(Eigen::Vector2d(f.position.x(), 0.0));
  };
  s.tracked = {0};
  s.tracked_rates = {1};
  s.tracked_quantity = "angle";
  s.tracked_unit = "rad";
  s.disturbance_names = {"tau"};
  s.disturbance_values = [offset](double* v) { v[0] = offset(0); };
  MeasurementSettings encoder;
  encoder.state_size = 2;
  encoder.measured = {0, 1};
  encoder.sigma = Eigen::Vector2d(1e-3, 1e-2);
  encoder.position_indices = Eigen::Vector3i(0, -1, -1);
  MeasurementSettings angle = encoder;
  angle.measured = {0};
  angle.sigma = Eigen::VectorXd::Constant(1, 1e-3);
  s.measurements = {{"encoder", encoder}, {"angle", angle}};
  s.process_noise_std = Eigen::Vector2d(1e-4, 1e-2);
  s.plot_bounds["tau"] = {-torque_max, torque_max};
  return s;
}

}  // namespace

void RegisterPendulum(PlantRegistry& registry) {
  registry.Register("pendulum",
                    "Ch. 6.2.1 pendulum (angle, rate; torque) with a heavier bob and pivot "
                    "friction than its model",
                    MakePendulum);
}

}  // namespace epc::plants
