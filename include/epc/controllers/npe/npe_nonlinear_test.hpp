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
/// products @f$ p_{k+1}^T [A_k\; B_k] @f$ are needed, which is what a reverse sweep gives: the
/// simulation is recorded once on a preallocated tape (the values and local partial derivatives
/// of each elementary operation of the four model evaluations @f$ k_i = f(z_i, u_k) @f$ of every
/// RK4 step) and swept backwards, through the RK4 combination as vectors,
/// @f[ x_{k+1} = x_k + \tfrac{h}{6}(k_1 + 2k_2 + 2k_3 + k_4), \quad z_1 = x_k, \quad
///     z_2 = x_k + \tfrac{h}{2} k_1, \quad z_3 = x_k + \tfrac{h}{2} k_2, \quad z_4 = x_k + h k_3,
/// @f]
/// and through each @f$ f @f$ on its recorded operations, giving @f$ A_k^T p_{k+1} @f$ and
/// @f$ B_k^T p_{k+1} @f$ for the recursion above. Same mathematics, different rounding.
///
/// `Accepts` returns the decision with early exits that cannot change it: the complementarity of
/// the input rows needs u only, that of the state rows is checked as each step is simulated, and
/// the sweep stops at the first step whose @f$ \|\nabla_{u_k}\mathcal{L}\|_\infty @f$ exceeds
/// @f$ \epsilon @f$. `Residuals` evaluates everything (for tests and diagnostics).
///
/// A model with a hand-written vector-Jacobian product of f (ModelAdjointOf; the quadrotor's,
/// quadrotor_adjoint.hpp) is differentiated by it instead (NpeDifferentiation::kModelAdjoint):
/// the simulation runs in plain doubles, keeping per evaluation of f only what the product needs
/// (its sines and cosines), and the sweep applies the product to each evaluation in the same
/// order. No operation is recorded, no transcendental function is evaluated twice, and the values
/// of the simulation are those of the tape's (the same operations). The tape stays the path of
/// every other model.
///
/// Nothing allocates after construction. The tape's capacity is sized at construction from one
/// evaluation of f (twice its operation count for every evaluation of the horizon); a model whose
/// operation count depends on the data could exceed it, and then the result is kTapeFull (the
/// caller falls back to SqpSolver::KktAt).
#include <Eigen/Core>
#include <cmath>
#include <type_traits>
#include <vector>

#include "epc/core/dynamics_model.hpp"
#include "epc/models/quadrotor_adjoint.hpp"
#include "epc/mpc/mpc_problem.hpp"
#include "epc/nlp/sqp_solver.hpp"

namespace epc {

/// How NpeNonlinearTest differentiates the model's f.
enum class NpeDifferentiation {
  kModelAdjoint,  ///< the model's hand-written product where it has one (else the tape)
  kTape,          ///< the recorded operations of Derivative<Var> (every model)
};

namespace npe_internal {

/// A model without a hand-written vector-Jacobian product: the tape differentiates it.
struct NoModelAdjoint {
  struct Point {};
  template <class Model>
  explicit NoModelAdjoint(const Model& /*model*/) {}
};
/// The hand-written vector-Jacobian product of a model's Derivative (Evaluate, Apply and Point as
/// QuadrotorDerivativeAdjoint), if it has one.
template <class Model>
struct ModelAdjointOf {
  using type = NoModelAdjoint;
};
template <>
struct ModelAdjointOf<Quadrotor> {
  using type = QuadrotorDerivativeAdjoint;
};

/// The recorded operations of one model evaluation: node i has two parents (a sink slot when it
/// has fewer) and the partial derivatives of its value with respect to them. Leaves (the
/// independent variables) have no parents. Only operations on two recorded operands become nodes;
/// see Var for the others.
struct Tape {
  struct Node {
    int a, b;
    double da, db;
  };
  std::vector<Node> nodes;  // size = capacity, never resized after construction
  int size = 0;
  bool full = false;
  int sink = 0;  // == capacity: the first of the adjoint slots that absorb missing parents
  static constexpr int kSinks = 8;
  // sin and cos of recent arguments (the model evaluates them repeatedly).
  struct Trig {
    double arg = 0.0, s = 0.0, c = 1.0;
  };
  static constexpr int kTrigSlots = 4;
  Trig trig[kTrigSlots];
  int next_trig = 0;

  void Reset(int capacity) {
    nodes.assign(static_cast<std::size_t>(capacity), {});
    sink = capacity;
    Clear();
  }
  void Clear() {
    size = 0;
    full = false;
    for (Trig& t : trig) t = Trig{};
  }
  int Push(int a, double da, int b, double db) {
    if (size >= sink) {
      full = true;
      return -1;
    }
    // Missing parents point at one of kSinks slots in turn, so that the sweep's writes to them
    // do not form one chain of dependent memory updates.
    const int spare = sink + (size & (kSinks - 1));
    nodes[static_cast<std::size_t>(size)] = {a < 0 ? spare : a, b < 0 ? spare : b, da, db};
    return size++;
  }
  int Leaf() { return Push(-1, 0.0, -1, 0.0); }
  const Trig& SinCos(double value) {
    for (const Trig& t : trig) {
      if (t.arg == value) return t;
    }
    Trig& t = trig[next_trig];
    next_trig = (next_trig + 1) % kTrigSlots;
    t.arg = value;
#if defined(__GLIBC__)
    ::sincos(value, &t.s, &t.c);  // one evaluation for both, as the compiler merges them in f
#else
    t.s = std::sin(value);
    t.c = std::cos(value);
#endif
    return t;
  }
};

/// A scalar of the recorded computation: its value v and its derivative s times that of node i
/// (no tape for a constant). An operation with one recorded operand (a function of one variable,
/// or a constant combined with a variable) is recorded without a node: its result is the same node
/// with the local derivative folded into s, by the chain rule.
struct Var {
  double v = 0.0;
  double s = 1.0;
  int i = -1;
  Tape* t = nullptr;
  Var() = default;
  Var(double value) : v(value) {}  // NOLINT(google-explicit-constructor): constants mix freely
  Var(double value, int index, Tape* tape) : v(value), i(index), t(tape) {}
  Var& operator+=(const Var& o) { return *this = *this + o; }
  Var& operator-=(const Var& o) { return *this = *this - o; }
  Var& operator*=(const Var& o) { return *this = *this * o; }
  Var& operator/=(const Var& o) { return *this = *this / o; }

  // d result / d x = d.
  friend Var Unary(const Var& x, double value, double d) {
    Var r(value);
    if (x.t == nullptr) return r;
    r.s = x.s * d;
    r.i = x.i;
    r.t = x.t;
    return r;
  }
  // d result / d x = dx, d result / d y = dy.
  friend Var Binary(const Var& x, const Var& y, double value, double dx, double dy) {
    if (y.t == nullptr) return Unary(x, value, dx);
    if (x.t == nullptr) return Unary(y, value, dy);
    return Var(value, x.t->Push(x.i, dx * x.s, y.i, dy * y.s), x.t);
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
  friend Var sin(const Var& x) {
    if (x.t == nullptr) return Var(std::sin(x.v));
    const Tape::Trig& c = x.t->SinCos(x.v);
    return Unary(x, c.s, c.c);
  }
  friend Var cos(const Var& x) {
    if (x.t == nullptr) return Var(std::cos(x.v));
    const Tape::Trig& c = x.t->SinCos(x.v);
    return Unary(x, c.c, -c.s);
  }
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
  /// @param differentiation the model's adjoint where it has one, or the tape (file comment).
  /// @throws std::invalid_argument if the sizes disagree with the model.
  NpeNonlinearTest(Model model, MpcProblem problem, int substeps, const Eigen::VectorXd& x_probe,
                   const Eigen::VectorXd& u_probe,
                   NpeDifferentiation differentiation = NpeDifferentiation::kModelAdjoint);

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

  /// Number of tape nodes (capacity); 0 when the model's adjoint is used.
  int capacity() const { return static_cast<int>(tape_.nodes.size()); }
  /// Whether the model's hand-written adjoint differentiates f (else the tape).
  bool uses_model_adjoint() const { return use_adjoint_; }

 private:
  using Adjoint = typename npe_internal::ModelAdjointOf<Model>::type;
  static constexpr bool kHasAdjoint = !std::is_same_v<Adjoint, npe_internal::NoModelAdjoint>;

  // Records the simulation from x0 along u (RK4 as Rk4Step, the evaluations of f on the tape);
  // fills x_ and the node indices. With a finite delta,
  // stops (returning false) at the first step whose state rows' complementarity exceeds delta or
  // whose state is not finite; `complementarity` and `primal` accumulate over the steps recorded.
  bool Record(const Eigen::VectorXd& x0, const Eigen::VectorXd& u,
              const Eigen::VectorXd& state_multipliers, double delta, double* complementarity,
              double* primal, bool* finite);
  // One evaluation of f at stage state z for the input of step k, recorded as `segment`.
  StateOf<Model> EvaluateStage(int segment, const StateOf<Model>& z, const Eigen::VectorXd& u,
                               int k, InputOf<Model, npe_internal::Var>* u_var);
  // Adjoint of the value of evaluation `segment` -> adjoint of its z (`z_bar`); that of its u is
  // added to `u_bar` (model adjoint) or to the tape's u leaves.
  void SweepStage(int segment, const StateOf<Model>& out_bar, StateOf<Model>* z_bar,
                  InputOf<Model>* u_bar);
  // Seeds the adjoints and sweeps back; with a finite epsilon stops at the first step whose
  // gradient norm exceeds it. Returns the largest gradient norm seen.
  double Sweep(const Eigen::MatrixXd& reference, const Eigen::MatrixXd& input_reference,
               const Eigen::VectorXd& u, const Eigen::VectorXd& state_multipliers,
               const Eigen::VectorXd& input_multipliers, double epsilon);

  Model model_;
  MpcProblem problem_;
  int substeps_;
  bool use_adjoint_;
  Adjoint adjoint_;
  std::vector<typename Adjoint::Point> points_;  // 4 N substeps: the model adjoint's points
  npe_internal::Tape tape_;
  std::vector<double> adjoint_bar_;              // the tape's adjoints (+ its sinks)
  Eigen::MatrixXd x_;                            // n x (N+1) simulated states
  Eigen::MatrixXi out_node_;                     // n x (4 N substeps): nodes of the k_i
  Eigen::MatrixXd out_scale_;                    // and their scales (Var::s)
  Eigen::VectorXi segment_start_, segment_end_;  // 4 N substeps: nodes of one evaluation of f
  Eigen::VectorXi step_start_;                   // N: first node of step k (its m input leaves)
};

extern template class NpeNonlinearTest<Quadrotor>;

}  // namespace epc
