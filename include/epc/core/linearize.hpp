#pragma once
/// @file
/// Linearization of a DynamicsModel by forward-mode automatic differentiation (Eigen AutoDiff).
///
/// Continuous: @f$ \dot{x} \approx f(x^*, u^*) + A_c \bar{x} + B_c \bar{u} @f$.
/// Discrete (the model the MPC predicts with, Sect. 4.1.1): with @f$ \bar{x} = x - x^* @f$,
/// @f$ \bar{u} = u - u^* @f$ and the RK4 discretization @f$ F @f$ at step `dt`,
/// @f[ \bar{x}_{k+1} = A \bar{x}_k + B \bar{u}_k + c, \quad
///     A = \partial F / \partial x, \; B = \partial F / \partial u, \; c = F(x^*, u^*) - x^*. @f]
/// (`c` is zero exactly at an equilibrium.)

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include "epc/core/failsafe_eigen.hpp"
#include "epc/core/integrators.hpp"

namespace epc {

/// Discrete affine model @f$ \bar{x}_{k+1} = A \bar{x}_k + B \bar{u}_k + c @f$ (dynamic sizes, so
/// it can be handed to the MPC builders of any model).
struct AffineModel {
  Eigen::MatrixXd A;  ///< n x n
  Eigen::MatrixXd B;  ///< n x m
  Eigen::VectorXd c;  ///< n
  int state_size() const { return static_cast<int>(A.rows()); }
  int input_size() const { return static_cast<int>(B.cols()); }
};

/// Continuous-time Jacobians of a model at (x, u).
template <DynamicsModel Model>
struct ContinuousJacobians {
  Eigen::Matrix<double, Model::kStateSize, Model::kStateSize> A;
  Eigen::Matrix<double, Model::kStateSize, Model::kInputSize> B;
  StateOf<Model> f;  ///< f(x, u)
};

namespace internal {

template <DynamicsModel Model>
using Jet = Eigen::AutoDiffScalar<Eigen::Matrix<double, Model::kStateSize + Model::kInputSize, 1>>;

/// Seeds x and u as independent variables 0..n-1 and n..n+m-1.
template <DynamicsModel Model>
void SeedJets(const StateOf<Model>& x, const InputOf<Model>& u, StateOf<Model, Jet<Model>>* xj,
              InputOf<Model, Jet<Model>>* uj) {
  constexpr int n = Model::kStateSize;
  constexpr int m = Model::kInputSize;
  using Deriv = typename Jet<Model>::DerType;
  for (int i = 0; i < n; ++i) (*xj)(i) = Jet<Model>(x(i), Deriv::Unit(n + m, i));
  for (int j = 0; j < m; ++j) (*uj)(j) = Jet<Model>(u(j), Deriv::Unit(n + m, n + j));
}

template <DynamicsModel Model, class Out>
void UnpackJets(const StateOf<Model, Jet<Model>>& y, Out* value, Eigen::MatrixXd* A,
                Eigen::MatrixXd* B) {
  constexpr int n = Model::kStateSize;
  constexpr int m = Model::kInputSize;
  // The output may outlive a failed call (core/failsafe_eigen.hpp); no allocation once sized.
  FailsafeResize(A, n, n);
  FailsafeResize(B, n, m);
  FailsafeResize(value, n);
  for (int i = 0; i < n; ++i) {
    (*value)(i) = y(i).value();
    A->row(i) = y(i).derivatives().template head<n>().transpose();
    B->row(i) = y(i).derivatives().template tail<m>().transpose();
  }
}

}  // namespace internal

/// Jacobians of the continuous dynamics f at (x, u).
template <DynamicsModel Model>
ContinuousJacobians<Model> LinearizeContinuous(const Model& model, const StateOf<Model>& x,
                                               const InputOf<Model>& u) {
  using J = internal::Jet<Model>;
  StateOf<Model, J> xj;
  InputOf<Model, J> uj;
  internal::SeedJets<Model>(x, u, &xj, &uj);
  const StateOf<Model, J> y = model.template Derivative<J>(xj, uj);
  ContinuousJacobians<Model> out;
  Eigen::MatrixXd A, B;
  Eigen::VectorXd f;
  internal::UnpackJets<Model>(y, &f, &A, &B);
  out.A = A;
  out.B = B;
  out.f = f;
  return out;
}

/// Affine model of the RK4-discretized dynamics about (x*, u*), written into `out` (reuses its
/// storage when sizes already match).
template <DynamicsModel Model>
void LinearizeDiscrete(const Model& model, const StateOf<Model>& x_nominal,
                       const InputOf<Model>& u_nominal, double dt, AffineModel* out,
                       int substeps = 1) {
  using J = internal::Jet<Model>;
  StateOf<Model, J> xj;
  InputOf<Model, J> uj;
  internal::SeedJets<Model>(x_nominal, u_nominal, &xj, &uj);
  const StateOf<Model, J> y = DiscreteStep<Model, J>(model, xj, uj, dt, substeps);
  internal::UnpackJets<Model>(y, &out->c, &out->A, &out->B);
  out->c -= x_nominal;
}

/// Affine model of the RK4-discretized dynamics about (x*, u*).
template <DynamicsModel Model>
AffineModel LinearizeDiscrete(const Model& model, const StateOf<Model>& x_nominal,
                              const InputOf<Model>& u_nominal, double dt, int substeps = 1) {
  AffineModel out;
  LinearizeDiscrete(model, x_nominal, u_nominal, dt, &out, substeps);
  return out;
}

}  // namespace epc
