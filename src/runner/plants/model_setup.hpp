#pragma once
// The parts of a PlantSetup that follow from the controllers' nominal model alone (its loop spec,
// successive linearization, estimators), shared by every plant registration.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

#include "epc/core/linearize.hpp"
#include "epc/models/model_loop.hpp"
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
