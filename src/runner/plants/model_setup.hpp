#pragma once
// The parts of a PlantSetup that follow from the controllers' nominal model alone (its loop spec,
// successive linearization, estimators), shared by every plant registration.
#include <string>

#include "epc/core/linearize.hpp"
#include "epc/runner/plant_registry.hpp"

namespace epc::plants {

/// The loop of `model` at prediction step dt about (x*, u*) with the actuator box.
template <DynamicsModel Model>
ControlLoopSpec ModelLoopSpec(const Model& model, const Eigen::VectorXd& x_nominal,
                              const Eigen::VectorXd& u_nominal, double dt,
                              const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  ControlLoopSpec spec;
  spec.model_name = Model::kName;
  spec.dt = dt;
  spec.model = LinearizeDiscrete(model, StateOf<Model>(x_nominal), InputOf<Model>(u_nominal), dt);
  spec.x_nominal = x_nominal;
  spec.u_nominal = u_nominal;
  spec.input_lower = lower;
  spec.input_upper = upper;
  spec.nonlinear_model = model;
  return spec;
}

/// Fills loop_spec, linearize and make_estimator of `setup` from `model` (the controllers' model)
/// and the setup's nominal point and actuator box (which must be set).
template <DynamicsModel Model>
void SetModelParts(const Model& model, PlantSetup* setup) {
  const Eigen::VectorXd x_nom = setup->x_nominal, u_nom = setup->u_nominal;
  const Eigen::VectorXd lo = setup->input_lower, hi = setup->input_upper;
  setup->loop_spec = [=](double dt) { return ModelLoopSpec(model, x_nom, u_nom, dt, lo, hi); };
  setup->linearize = [=](const Eigen::VectorXd& x, const Eigen::VectorXd& u, double dt,
                         AffineModel* out) {
    LinearizeDiscrete(model, StateOf<Model>(x), InputOf<Model>(u), dt, out);
    // F(x, u) = x + c; about (x*, u*): x' - x* = A (x - x*) + B (u - u*) + c~ with
    // c~ = x + c - x* - A (x - x*) - B (u - u*).
    const Eigen::VectorXd dx = x - x_nom, du = u - u_nom;
    out->c += dx;
    out->c.noalias() -= out->A * dx;
    out->c.noalias() -= out->B * du;
  };
  setup->make_estimator = [model](const EstimatorSpec& spec) {
    return MakeModelEstimator(model, spec);
  };
}

}  // namespace epc::plants
