#pragma once
// The parts of a PlantSetup that follow from the controllers' nominal model alone (its loop spec,
// successive linearization, estimators), shared by every plant registration.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

#include "epc/core/linearize.hpp"
#include "epc/runner/plant_registry.hpp"

namespace epc::plants {

inline std::string FormatNumber(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

/// Optional number `key` of `node` (default `fallback`), which must lie in [lo, hi].
/// @throws ConfigError naming the key and the valid range.
inline double Ranged(const ConfigNode& node, const std::string& key, double fallback, double lo,
                     double hi) {
  const double v = node.Get<double>(key, fallback);
  if (!(v >= lo && v <= hi)) {
    node.Child(key).Fail("expected a value in [" + FormatNumber(lo) + ", " + FormatNumber(hi) +
                         "], got " + FormatNumber(v));
  }
  return v;
}

/// Optional 3-vector with every entry in [lo, hi].
inline Eigen::Vector3d Ranged3(const ConfigNode& node, const std::string& key,
                               const Eigen::Vector3d& fallback, double lo, double hi) {
  const Eigen::Vector3d v = node.Has(key) ? Eigen::Vector3d(node.GetVector(key, 3)) : fallback;
  if (!(v.array() >= lo).all() || !(v.array() <= hi).all()) {
    node.Child(key).Fail("expected entries in [" + FormatNumber(lo) + ", " + FormatNumber(hi) +
                         "]");
  }
  return v;
}

/// The fine integration step every plant accepts, s.
inline constexpr double kMinIntegratorStep = 1e-6, kMaxIntegratorStep = 0.1;

/// Successive linearization of `model`: its RK4 affine model at step dt about (x, u), written in
/// deviation coordinates about (x*, u*).
template <DynamicsModel Model>
std::function<void(const Eigen::VectorXd&, const Eigen::VectorXd&, double, AffineModel*)>
ModelLinearizer(const Model& model, const Eigen::VectorXd& x_nom, const Eigen::VectorXd& u_nom) {
  return [=](const Eigen::VectorXd& x, const Eigen::VectorXd& u, double dt, AffineModel* out) {
    LinearizeDiscrete(model, StateOf<Model>(x), InputOf<Model>(u), dt, out);
    // F(x, u) = x + c; about (x*, u*): x' - x* = A (x - x*) + B (u - u*) + c~ with
    // c~ = x + c - x* - A (x - x*) - B (u - u*).
    const Eigen::VectorXd dx = x - x_nom, du = u - u_nom;
    out->c += dx;
    out->c.noalias() -= out->A * dx;
    out->c.noalias() -= out->B * du;
  };
}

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
  spec.linearize = ModelLinearizer(model, x_nominal, u_nominal);
  spec.simulate = [model](const Eigen::VectorXd& x, const Eigen::VectorXd& u, double duration,
                          Eigen::VectorXd* next) {
    // RK4 substeps of at most 1 ms: the controller's own discretization, refined.
    const int substeps = std::max(1, static_cast<int>(std::ceil(duration / 1e-3 - 1e-9)));
    *next = DiscreteStep<Model, double>(model, StateOf<Model>(x), InputOf<Model>(u), duration,
                                        substeps);
  };
  return spec;
}

/// Fills loop_spec, linearize and make_estimator of `setup` from `model` (the controllers' model)
/// and the setup's nominal point and actuator box (which must be set).
template <DynamicsModel Model>
void SetModelParts(const Model& model, PlantSetup* setup) {
  const Eigen::VectorXd x_nom = setup->x_nominal, u_nom = setup->u_nominal;
  const Eigen::VectorXd lo = setup->input_lower, hi = setup->input_upper;
  setup->loop_spec = [=](double dt) { return ModelLoopSpec(model, x_nom, u_nom, dt, lo, hi); };
  setup->linearize = ModelLinearizer(model, x_nom, u_nom);
  setup->make_estimator = [model](const EstimatorSpec& spec) {
    return MakeModelEstimator(model, spec);
  };
}

}  // namespace epc::plants
