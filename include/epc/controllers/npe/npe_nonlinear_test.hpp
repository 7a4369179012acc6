#pragma once
/// @file
/// The nonlinear acceptance test (3.11) of an NPE element, by reverse-mode differentiation.
///
/// At the element's input sequence @f$ u @f$ (its law (3.10) at @f$ (x_0, r) @f$) and its signed
/// multipliers @f$ (\lambda, \mu) @f$ (zero off the active set), the states
/// @f$ x_{k+1} = F(x_k, u_k) @f$ are simulated with the RK4 model (DiscreteStep) and the test is
/// @f[ \|\nabla_u \mathcal{L}(u)\|_\infty \le \epsilon, \qquad
///     \max_i |\lambda_i \, g_i(x(u), u)| \le \delta, @f]
/// with the Lagrangian of the NLP (3.1)
/// @f$ \mathcal{L}(u) = J(x(u), u) + \lambda^T S x(u) + \mu^T u @f$, where
/// @f$ J = \sum_k \tfrac12 (x_{k+1} - r_{k+1})^T Q_{k+1} (x_{k+1} - r_{k+1}) +
///        \tfrac12 (u_k - u^{ref}_k)^T R_k (u_k - u^{ref}_k) @f$,
/// and @f$ g_i @f$ the distance of row i from the side its multiplier's sign names (as
/// SqpSolver::KktAt, whose residuals these are).
///
/// SqpSolver::KktAt obtains @f$ \nabla_u \mathcal{L} @f$ by the adjoint recursion
/// @f$ p_k = Q_k e_k + S^T\lambda_k + A_k^T p_{k+1} @f$,
/// @f$ \nabla_{u_k}\mathcal{L} = B_k^T p_{k+1} + R_k (u_k - u^{ref}_k) + \mu_k @f$ on the full
/// Jacobians @f$ A_k, B_k @f$ of every step (forward-mode AutoDiff, n + m directions). Only the
/// products @f$ p^T [A_k\; B_k] @f$ are needed, which is what one reverse sweep gives: the
/// simulation is recorded once on a preallocated tape (values and local partial derivatives of each
/// elementary operation of the model and of RK4) and swept backwards from the seeds
/// @f$ \bar x_k = Q_k e_k + S^T \lambda_k @f$. Same mathematics, different rounding.
///
/// `Accepts` returns the decision with early exits that cannot change it: the complementarity of
/// the input rows needs u only, that of the state rows is checked as each step is simulated, and
/// the sweep stops at the first step whose @f$ \|\nabla_{u_k}\mathcal{L}\|_\infty @f$ exceeds
/// @f$ \epsilon @f$. `Residuals` evaluates everything (for tests and diagnostics).
///
/// Nothing allocates after construction. The tape's capacity is sized at construction from one
/// simulation; a model whose operation count depends on the data could exceed it, and then the
/// result is kTapeFull (the caller falls back to SqpSolver::KktAt).
#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "epc/core/dynamics_model.hpp"
#include "epc/mpc/mpc_problem.hpp"
#include "epc/nlp/sqp_solver.hpp"

namespace epc {
namespace npe_internal {

/// The recorded operations: node i has up to two parents (index < 0: none) and the partial
/// derivatives of its value with respect to them.
struct Tape {
  struct Node {
    int a, b;
    double da, db;
  };
  std::vector<Node> nodes;  // size = capacity, never resized after construction
  int size = 0;
  bool full = false;
  int Push(int a, double da, int b, double db) {
    if (size >= static_cast<int>(nodes.size())) {
      full = true;
      return -1;
    }
    nodes[static_cast<std::size_t>(size)] = {a, b, da, db};
    return size++;
  }
};

/// A scalar of the recorded computation: its value and its node (-1 and no tape for a constant).
struct Var {
  double v = 0.0;
  int i = -1;
  Tape* t = nullptr;
  Var() = default;
  Var(double value) : v(value) {}  // NOLINT(google-explicit-constructor): constants mix freely
  Var(double value, int index, Tape* tape) : v(value), i(index), t(tape) {}
  Var& operator+=(const Var& o) { return *this = *this + o; }
  Var& operator-=(const Var& o) { return *this = *this - o; }
  Var& operator*=(const Var& o) { return *this = *this * o; }
  Var& operator/=(const Var& o) { return *this = *this / o; }

  friend Var Unary(const Var& x, double value, double d) {
    if (x.t == nullptr) return Var(value);
    return Var(value, x.t->Push(x.i, d, -1, 0.0), x.t);
  }
  friend Var Binary(const Var& x, const Var& y, double value, double dx, double dy) {
    Tape* t = x.t != nullptr ? x.t : y.t;
    if (t == nullptr) return Var(value);
    return Var(value, t->Push(x.i, dx, y.i, dy), t);
  }
  friend Var operator+(const Var& x, const Var& y) { return Binary(x, y, x.v + y.v, 1.0, 1.0); }
  friend Var operator-(const Var& x, const Var& y) { return Binary(x, y, x.v - y.v, 1.0, -1.0); }
  friend Var operator*(const Var& x, const Var& y) { return Binary(x, y, x.v * y.v, y.v, x.v); }
  friend Var operator/(const Var& x, const Var& y) {
    const double q = x.v / y.v;
    return Binary(x, y, q, 1.0 / y.v, -q / y.v);
  }
  friend Var operator-(const Var& x) { return Unary(x, -x.v, -1.0); }
  friend Var operator+(const Var& x) { return x; }
  friend Var sin(const Var& x) { return Unary(x, std::sin(x.v), std::cos(x.v)); }
  friend Var cos(const Var& x) { return Unary(x, std::cos(x.v), -std::sin(x.v)); }
  friend Var tan(const Var& x) {
    const double t = std::tan(x.v);
    return Unary(x, t, 1.0 + t * t);
  }
  friend Var sqrt(const Var& x) {
    const double s = std::sqrt(x.v);
    return Unary(x, s, 0.5 / s);
  }
  friend Var exp(const Var& x) {
    const double e = std::exp(x.v);
    return Unary(x, e, e);
  }
  friend Var abs(const Var& x) { return Unary(x, std::abs(x.v), x.v < 0.0 ? -1.0 : 1.0); }
  friend bool operator<(const Var& x, const Var& y) { return x.v < y.v; }
  friend bool operator>(const Var& x, const Var& y) { return x.v > y.v; }
  friend bool operator<=(const Var& x, const Var& y) { return x.v <= y.v; }
  friend bool operator>=(const Var& x, const Var& y) { return x.v >= y.v; }
  friend bool operator==(const Var& x, const Var& y) { return x.v == y.v; }
  friend bool operator!=(const Var& x, const Var& y) { return x.v != y.v; }
};

}  // namespace npe_internal
}  // namespace epc

namespace Eigen {
template <>
struct NumTraits<epc::npe_internal::Var> : NumTraits<double> {
  using Real = epc::npe_internal::Var;
  using NonInteger = epc::npe_internal::Var;
  using Nested = epc::npe_internal::Var;
  using Literal = epc::npe_internal::Var;
  enum { IsComplex = 0, IsInteger = 0, IsSigned = 1, RequireInitialization = 1 };
  enum { ReadCost = 1, AddCost = 3, MulCost = 3 };
};
}  // namespace Eigen

namespace epc {

/// The test (3.11) for one element (file comment). Configuration (model, problem) apart from the
/// preallocated tape; one instance per thread.
template <DynamicsModel Model>
class NpeNonlinearTest {
 public:
  /// Outcome of `Accepts`.
  enum class Outcome {
    kAccepted,  ///< both bounds of (3.11) hold
    kRejected,  ///< one of them fails (or the simulation is not finite)
    kTapeFull,  ///< the tape was too small; the decision is unknown (use SqpSolver::KktAt)
  };

  /// @param substeps RK4 substeps per step, as NlpSettings::integrator_substeps.
  /// @param x_probe, u_probe a state (n) and input (m) at which one step is recorded to size the
  ///   tape (e.g. hover).
  /// @throws std::invalid_argument if the sizes disagree with the model.
  NpeNonlinearTest(Model model, MpcProblem problem, int substeps, const Eigen::VectorXd& x_probe,
                   const Eigen::VectorXd& u_probe);

  /// The decision of (3.11) at (x0, r, u) with signed multipliers (layout of sqp_solver.hpp).
  /// @param reference n x N; @param input_reference m x N; @param u stacked, mN;
  /// @param state_multipliers |S|N; @param input_multipliers mN. Sizes are the caller's
  ///   invariant (debug-asserted). Does not allocate.
  Outcome Accepts(const Eigen::VectorXd& x0, const Eigen::MatrixXd& reference,
                  const Eigen::MatrixXd& input_reference, const Eigen::VectorXd& u,
                  const Eigen::VectorXd& state_multipliers,
                  const Eigen::VectorXd& input_multipliers, double epsilon, double delta);

  /// All residuals of (3.11) (stationarity, primal, complementarity), as SqpSolver::EvaluateKkt
  /// gives them (infinite if the simulation is not finite).
  /// @returns false if the tape was too small (`out` unspecified).
  bool Residuals(const Eigen::VectorXd& x0, const Eigen::MatrixXd& reference,
                 const Eigen::MatrixXd& input_reference, const Eigen::VectorXd& u,
                 const Eigen::VectorXd& state_multipliers, const Eigen::VectorXd& input_multipliers,
                 NlpKktResiduals* out);

  /// Number of tape nodes (capacity).
  int capacity() const { return static_cast<int>(tape_.nodes.size()); }

 private:
  // Records the simulation from x0 along u; fills x_ and the node indices. With a finite delta,
  // stops (returning false) at the first step whose state rows' complementarity exceeds delta or
  // whose state is not finite; `complementarity` and `primal` accumulate over the steps recorded.
  bool Record(const Eigen::VectorXd& x0, const Eigen::VectorXd& u,
              const Eigen::VectorXd& state_multipliers, double delta, double* complementarity,
              double* primal, bool* finite);
  // Seeds the adjoints and sweeps back; with a finite epsilon stops at the first step whose
  // gradient norm exceeds it. Returns the largest gradient norm seen.
  double Sweep(const Eigen::MatrixXd& reference, const Eigen::MatrixXd& input_reference,
               const Eigen::VectorXd& u, const Eigen::VectorXd& state_multipliers,
               const Eigen::VectorXd& input_multipliers, double epsilon);

  Model model_;
  MpcProblem problem_;
  int substeps_;
  npe_internal::Tape tape_;
  std::vector<double> adjoint_;
  Eigen::MatrixXd x_;           // n x (N+1) simulated states
  Eigen::MatrixXi x_node_;      // n x (N+1) their nodes (-1: constant)
  Eigen::MatrixXi u_node_;      // m x N the inputs' nodes
  Eigen::VectorXi step_start_;  // N: first node of step k
};

extern template class NpeNonlinearTest<Quadrotor>;

}  // namespace epc
