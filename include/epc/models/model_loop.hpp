#pragma once
/// @file
/// A user's own nonlinear model as a control loop, in one line: any struct satisfying the
/// DynamicsModel concept (core/dynamics_model.hpp; a templated Derivative gives AutoDiff
/// Jacobians) becomes the ControlLoopSpec every registered controller is built on:
/// @code
/// const epc::ControlLoopSpec spec =
///     epc::ModelLoopSpec(MyModel{}, x_nominal, u_nominal, /*dt=*/0.02, u_lower, u_upper);
/// auto mpc = epc::ControllerRegistry::Instance().Create("explicit_nmpc", spec, settings);
/// @endcode
/// The spec carries the RK4 linearization about (x*, u*) at dt, successive linearization about
/// any (x, u), and the model integrated in RK4 substeps of at most 1 ms, which is what the
/// CL-RRT of Alg. 6.1 (planning/cl_rrt.hpp) simulates when it builds an explicit database; with
/// no flat-output map it draws references in the state box.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <functional>

#include "epc/controllers/registry.hpp"
#include "epc/core/integrators.hpp"
#include "epc/core/linearize.hpp"

namespace epc {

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

}  // namespace epc
