#pragma once
/// @file
/// Settings, status and result shared by the dense QP solvers of epc (qp/).
///
/// The problem solved is the strictly convex dense QP
/// @f[
///   \min_z \tfrac12 z^T H z + h^T z
///   \quad \text{s.t.} \quad l \le A z \le u, \qquad lb \le z \le ub,
/// @f]
/// with @f$ H \succeq 0 @f$ (positive definite, or semidefinite through the proximal-point mode of
/// QpSettings::proximal), @f$ A \in R^{m \times n} @f$; any bound may be @f$ \pm\infty @f$,
/// `l_i == u_i` makes row i an equality. It is the condensed MPC QP (4.3) of the thesis
/// (`Gamma u <= gamma` written with two-sided rows), solved in the thesis with qpOASES (App. A.1).
///
/// Constraint indexing (used by ActiveConstraint and warm starts): indices `0 .. m-1` are the rows
/// of `A`; indices `m .. m+n-1` are the simple bounds, index `m + j` bounding `z_j`.
///
/// Multiplier sign convention: one signed multiplier per row and per bound, positive when the upper
/// side is active, negative when the lower side is active, zero when inactive, so that
/// @f[ H z + h + A^T \lambda + \mu = 0 . @f]

#include <Eigen/Core>
#include <vector>

namespace epc {

/// When the solver regularises H: the proximal-point method solves a sequence of strictly convex
/// QPs with Hessian H + rho I and linear term h - rho z_k (z_k the previous answer), which
/// converges to a solution of the semidefinite QP (DAQP's proximal-point mode, Arnström et al.
/// 2022, Sect. VI).
enum class QpProximal {
  kOff,   ///< never: a singular H is rejected (SetHessian returns false, solves report kBadInput)
  kAuto,  ///< only when H is found singular (a zero diagonal or a Cholesky pivot below 1e-14)
  kOn,    ///< always, also for a positive definite H (e.g. a badly conditioned one)
};

/// Tunables of the dense QP solvers. Defaults suit MPC problems scaled to O(1) data.
struct QpSettings {
  /// Largest number of active-set changes (additions plus removals) in one Solve.
  int max_iterations = 1000;
  /// Wall-clock budget of one Solve in seconds; <= 0 means no limit.
  double time_limit_s = 0.0;
  /// The clock is read once every this many iterations (reading it costs ~20 ns).
  int time_check_interval = 8;
  /// A constraint is violated when its row-norm-scaled violation exceeds this.
  double primal_tolerance = 1e-9;
  /// Warm-start constraints whose multiplier is below -dual_tolerance are dropped.
  double dual_tolerance = 1e-12;
  /// A constraint whose normal makes a sine below this with the span of the active normals
  /// (in the metric of H^-1) is treated as linearly dependent on them.
  double dependency_tolerance = 1e-10;
  /// The final check accepts a point whose stationarity residual
  /// @f$ \|Hz + h + A^T\lambda + \mu\|_\infty @f$ is at most this times 1 + the largest of
  /// @f$ \|Hz\|_\infty, \|h\|_\infty, \|A^T\lambda\|_\infty, \|\mu\|_\infty @f$.
  double stationarity_tolerance = 1e-7;
  /// Fresh factorisations of the active set tried when the final check fails, before
  /// QpStatus::kInaccurate is reported.
  int max_refactorizations = 1;
  /// When the proximal-point mode is used (see QpProximal).
  QpProximal proximal = QpProximal::kAuto;
  /// rho of the proximal-point mode, relative to max_i H_ii (absolute when H is zero).
  double proximal_rho = 1e-6;
  /// Factorise the equilibrated D H D (d_j = 1/sqrt(H_jj) as a power of two) instead of H, for
  /// variables of very different scales (see DenseQpSolver, "Equilibration"). Applies from the
  /// next SetHessian. Off by default: MPC Hessians are assembled in consistent units.
  bool equilibrate = false;
  /// Iterate in the range space of H first (see DenseQpSolver, "Range-space iterations"): the
  /// Gram matrix of the active normals in the metric of H^-1, updated in O(q^2) per active-set
  /// change, once H and A have stayed unchanged from one solve to the next and H^-1 is formed.
  /// The Goldfarb-Idnani factorisation takes over on a dependent constraint or a failed final
  /// check. Off: Goldfarb-Idnani only.
  bool range_space = true;
  /// Iterate on the free variables when every constraint is a simple bound (no row of A has a
  /// finite side, no bound is an equality) and the range space does not answer (see
  /// DenseQpSolver, "Bound elimination"): a bound joining or leaving the active set costs
  /// O(f^2) for f free variables. Off: the Goldfarb-Idnani factorisation there.
  bool eliminate_bounds = true;

  /// Throws std::invalid_argument naming the first invalid field.
  void Validate() const;
};

/// Outcome of one Solve. Only kSolved carries an optimal solution.
enum class QpStatus {
  kSolved,          ///< z is optimal within the tolerances.
  kInfeasible,      ///< the constraints admit no point within the tolerances (proved by the
                    ///< dual method; QpResult::ray_lambda, ray_mu carry the certificate).
  kIterationLimit,  ///< stopped after QpSettings::max_iterations; z is not primal feasible.
  kTimeLimit,       ///< stopped after QpSettings::time_limit_s; z is not primal feasible.
  kBadInput,        ///< NaN/Inf in H, h or A, NaN in a bound, or H not positive definite
                    ///< (semidefinite with QpProximal::kOff, indefinite otherwise).
  kInaccurate,      ///< the dual method stopped at a point that fails the final check (within
                    ///< the tolerances on every row, bound and stationarity) even after
                    ///< QpSettings::max_refactorizations fresh factorisations; z is that point and
                    ///< QpResult::residuals says by how much it misses. Not a solution.
                    ///< Also when a Farkas certificate proved nothing beyond the tolerances
                    ///< after those factorisations (neither feasibility nor infeasibility shown).
};

/// Human-readable name of `status` ("solved", "infeasible", ...).
const char* ToString(QpStatus status);

/// One constraint of an active set: `index` as in the file comment (rows, then bounds) and the
/// side that is active. For an equality (l == u) `upper` records the sign of its multiplier.
struct ActiveConstraint {
  int index = 0;
  bool upper = false;
  friend bool operator==(const ActiveConstraint&, const ActiveConstraint&) = default;
};

/// The final check of a solve, on the problem as given (unscaled, unregularised).
struct QpResiduals {
  /// Largest violation of a row or a bound, equalities and active rows included, relative to
  /// 1 + |bound| (a row's violation and bound scaled by its norm); compared with
  /// QpSettings::primal_tolerance.
  double primal = 0.0;
  /// @f$ \|Hz + h + A^T\lambda + \mu\|_\infty @f$ relative to 1 + the largest of its terms;
  /// compared with QpSettings::stationarity_tolerance.
  double stationarity = 0.0;
  /// Largest distance of an active constraint (equalities included) from its bound, measured as
  /// primal; compared with QpSettings::primal_tolerance.
  double complementarity = 0.0;
};

/// Solution of one QP. The vectors are sized once by the solver's Setup and then reused.
struct QpResult {
  QpStatus status = QpStatus::kBadInput;
  /// Primal solution (kSolved). Otherwise the last primal iterate of the dual method, always finite
  /// (NaN only for kBadInput): the minimiser on the last active set, which violates some
  /// constraint and, for kInfeasible, can be far from the feasible region of any row.
  Eigen::VectorXd z;
  /// Signed multipliers of the rows of A (size m), convention in the file comment.
  Eigen::VectorXd lambda;
  /// Signed multipliers of the simple bounds (size n), convention in the file comment.
  Eigen::VectorXd mu;
  /// Active set at exit, in the order the constraints were factorized; feed it back as the warm
  /// start of the next, similar problem.
  std::vector<ActiveConstraint> active_set;
  /// Active-set changes performed (see QpSettings::max_iterations), over all outer iterations.
  int iterations = 0;
  /// Outer iterations of the proximal-point mode (0 when it was not used).
  int proximal_iterations = 0;
  /// Fresh factorisations after a failed final check.
  int refactorizations = 0;
  /// Iterative-refinement steps on the active set (see DenseQpSolver, "Accuracy on the active
  /// set"); 0 when the factorisation stayed accurate.
  int refinements = 0;
  /// The range-space iterations found the answer (false: the Goldfarb-Idnani factorisation
  /// did, after a hand-over or where they do not apply; QpSettings::range_space).
  bool range_space = false;
  /// The bound elimination found the answer (QpSettings::eliminate_bounds).
  bool eliminated_bounds = false;
  /// The final check at z (kSolved and kInaccurate; zero otherwise).
  QpResiduals residuals;
  /// kInfeasible: a Farkas certificate (dual ray) when has_certificate. Signed like lambda and mu,
  /// it satisfies @f$ A^T y_\lambda + y_\mu = 0 @f$ (to rounding) and
  /// @f$ \sum_{y_i > 0} y_i u_i + \sum_{y_i < 0} y_i l_i < 0 @f$ over rows and bounds, which no
  /// feasible z allows. No certificate (has_certificate false) when the two bounds of one
  /// constraint cross; infeasible_constraint names it.
  Eigen::VectorXd ray_lambda;
  Eigen::VectorXd ray_mu;  ///< see ray_lambda
  bool has_certificate = false;
  /// kInfeasible: the constraint (index as in the file comment) whose addition proved it, or -1.
  int infeasible_constraint = -1;
  /// 1/2 z'Hz + h'z at z.
  double objective = 0.0;
};

}  // namespace epc
