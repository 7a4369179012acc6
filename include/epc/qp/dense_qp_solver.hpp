#pragma once
/// @file
/// Dense dual active-set QP solver (Goldfarb & Idnani, 1983).
///
/// Solves
/// @f[
///   \min_z \tfrac12 z^T H z + h^T z
///   \quad \text{s.t.} \quad l \le A z \le u, \qquad lb \le z \le ub,
/// @f]
/// for @f$ H \succ 0 @f$, and for @f$ H \succeq 0 @f$ through the proximal-point mode below
/// (conventions in qp_types.hpp). This is the QP behind every controller of
/// the library: the condensed MPC QP (4.3), the local QP (3.6)-(3.10) and, through
/// SoftQpSolver, the soft-constrained intermediate MPC (3.12)-(3.13).
///
/// Method. The dual method of Goldfarb and Idnani starts at the unconstrained minimiser
/// @f$ z_0 = -H^{-1} h @f$ and keeps, at every iterate, the optimum of the problem restricted to an
/// active set @f$ W @f$ of constraints @f$ n_i^T z \ge b_i @f$ (each side of a two-sided row is
/// written in this form) with multipliers @f$ u_W \ge 0 @f$. Each iteration picks the most violated
/// constraint p and moves along the primal direction @f$ s = J_2 J_2^T n_p @f$ and dual direction
/// @f$ r = R^{-1} J_1^T n_p @f$ until either p becomes active (full step) or a multiplier of W
/// reaches zero (partial step, that constraint leaves W). "Most violated": of the constraints
/// whose violation exceeds QpSettings::primal_tolerance times the row norm, the one with the
/// largest violation in the dual metric, @f$ v_p / \sqrt{n_p^T H^{-1} n_p} @f$ (the normalisation
/// of DAQP: D. Arnström, A. Bemporad, D. Axehill, "A dual active-set solver for embedded quadratic
/// programming using recursive LDL^T updates", IEEE TAC 67(8), 2022); by the row norm until H and
/// A have stayed unchanged from one solve to the next. The factorisation
/// @f[ J = L^{-T} Q, \qquad L^{-1} N_W = Q \begin{bmatrix} R \\ 0 \end{bmatrix}, \qquad H = L L^T,
/// @f] is updated by one Householder reflection of @f$ J_2 @f$ when a constraint is added and by
/// Givens rotations when one is dropped, so either costs O(n^2). If p is
/// linearly dependent on W and no multiplier blocks the dual step, the dual is unbounded and the
/// problem is infeasible.
///
/// Why a dual method for MPC: it needs no feasible starting point (no phase 1), detects
/// infeasibility as part of the iteration, starts from the cheap unconstrained optimum (one
/// Cholesky factor of H, reused across control steps when H is fixed), and typically activates
/// only the constraints that are active at the optimum, which in MPC are few compared with the
/// number of rows. A primal method (qpOASES' online active set) needs a feasible start or a
/// homotopy; an interior-point method cannot be warm-started from an active set.
///
/// Warm start. The constraints of a given active set (e.g. the previous control step's) are
/// factorised first, the equality-constrained optimum on them is computed, constraints with a
/// negative multiplier or dependent normals are removed, and the dual iteration continues from
/// this dual-feasible point. The answer is the same as a cold start; only the work changes. The
/// factorisation (J, R) of the last solve is kept while H and A are unchanged (SetHessian and
/// SetConstraints recognise an unchanged matrix), so a warm start only deletes the constraints
/// that left the active set and appends those that joined it, O(n^2) each, instead of
/// factorising the whole warm-start set again.
///
/// Fixed constraint rows. The checks and transformations of A (finiteness, the transposed copy,
/// the row norms) are done by SetConstraints(A), once for all following Solve(h, l, u, lb, ub)
/// calls; the MPC's A is fixed when its model is, and SetConstraints also computes the dual-metric
/// weights (O(m n^2)). Solve(h, A, ...) stores A as SetConstraints does, which for an unchanged A
/// is one comparison, and computes the weights at the first solve that finds H and A unchanged.
///
/// Final check. Before reporting kSolved the solver checks the answer on the problem as given:
/// every row (equalities and active rows included, where a drifting factorisation shows) and
/// bound within QpSettings::primal_tolerance (row-norm scaled, relative to 1 + |bound|), every
/// active constraint at its bound to the same tolerance (complementarity), and the
/// stationarity residual
/// @f$ \|Hz + h + A^T\lambda + \mu\|_\infty @f$ within QpSettings::stationarity_tolerance of its
/// largest term. On failure it factorises the active set afresh and continues the dual method from
/// there (QpSettings::max_refactorizations times), then reports kInaccurate with the residuals
/// (QpResult::residuals). A solution reported solved is within the tolerances, always. The check
/// costs O(n^2 + m n) per solve, except at an unconstrained optimum: there z is
/// @f$ -X h @f$ exactly as computed, with @f$ X = J_0 J_0^T \approx H^{-1} @f$ formed once per
/// Hessian (one product per solve instead of two triangular ones; for a condition number
/// @f$ \kappa_1(H) > 4 \cdot 10^8 @f$ z is @f$ -J_0 (J_0^T h) @f$, as forming X would cost
/// accuracy), and its residual @f$ H z + h @f$ is bounded by
/// @f$ \beta \|h\|_\infty @f$, with @f$ \beta @f$ measured once per Hessian (SetHessian: the
/// largest entry of @f$ |I - H X| @f$ row sums plus the rounding of the products,
/// Higham's @f$ \gamma_n |H| |X| @f$ bound, resp. @f$ \gamma_n |H| |J_0| |J_0^T| @f$); when that
/// bound meets the
/// tolerance the O(n^2) product H z is skipped (most closed-loop MPC steps are unconstrained),
/// otherwise it is computed as for any other point.
///
/// Range-space iterations (QpSettings::range_space, on by default). Once H and A have stayed
/// unchanged from one solve to the next and @f$ H^{-1} @f$ is formed (see "Final check"), the
/// solver forms @f$ y_k = H^{-1} a_k @f$ for every row (O(m n^2), once; a bound's is a column of
/// @f$ H^{-1} @f$) and runs the same dual method on the Gram matrix
/// @f$ G_W = N_W^T H^{-1} N_W = L D L^T @f$ of the active normals: on W the optimum is
/// @f$ z = z_0 + \sum_{i \in W} u_i y_i @f$ with @f$ G_W u = b_W - N_W^T z_0 @f$, an entry of G is
/// a lookup or one dot product, adding a constraint appends one row of L (O(q^2)) and removing one
/// is a rank-one update of the rows after it (O(q^2)), where the factorisation above costs
/// O(n^2) either way; each
/// step then costs O(q^2 + n q) plus the scan of the rows. It is the dual active-set method of
/// DAQP (Arnstroem et al. 2022) in the variables z, with the same ranking and warm start as
/// above. The Gram matrix squares the conditioning a QR of the normals sees, so a constraint whose
/// pivot falls below 1e-10 of its own G entry (dependent on W, or nearly) hands the solve over to
/// the factorisation from the warm start, as does an answer that fails the final check; the
/// factorisation alone proves infeasibility, refines and refactorises. A dual step costs about
/// @f$ q^2 + n q @f$ here against @f$ 3 n (n - q) @f$ in the factorisation, so a warm start of more
/// than 2n/3 constraints (an MPC whose inputs are nearly all at their bounds) goes to the bound
/// elimination below or the factorisation directly. QpResult::range_space says which one
/// answered.
///
/// Bound elimination (QpSettings::eliminate_bounds, on by default). Where the range space does
/// not answer and the warm start holds only simple bounds (no equality among the constraints),
/// the dual method runs on the free variables: the active bounds B fix their variables, the
/// optimum on W is @f$ z_F = -H_{FF}^{-1} (h_F + H_{FB} z_B) @f$, and the factorisation is
/// @f$ J_F @f$ with @f$ J_F^T H_{FF} J_F = I @f$ (f x f for f free variables; Goldfarb-Idnani's
/// @f$ J_2 @f$, whose rows at B vanish, without @f$ J_1 @f$ and R). A bound's multiplier is read
/// off the gradient, @f$ u_i = \pm (H z + h)_j @f$, and the dual direction of a new bound p from
/// @f$ H s = n_p - N_W r @f$ with @f$ s = J_F J_F^T n_p @f$. A bound joining W is one reflection of
/// @f$ J_F @f$ gathering the variable's row into one column, which leaves with the row; a bound
/// leaving W adds the variable's direction made H-orthogonal to @f$ J_F @f$; either costs
/// O(f^2), and a dual step O(f^2 + q f), where the factorisation costs O(n (n - q) + q^2). An MPC
/// whose inputs are nearly all at their bounds (f small) is where this pays. The factor is kept
/// for the next warm start, and built afresh from the Cholesky factor of @f$ H_{FF} @f$ (O(f^3))
/// when none is kept. The first row of A found violated, a released direction lost to
/// cancellation (@f$ s^2 < 10^{-10} H_{jj} @f$) or a failed final check hands the solve over to
/// the factorisation (from the bounds reached, resp. from the warm start).
/// QpResult::eliminated_bounds says when it answered.
///
/// Equilibration (QpSettings::equilibrate). The variables are scaled, z = D z~ with
/// @f$ d_j = 1/\sqrt{H_{jj}} @f$ rounded to a power of two (exact), and the Cholesky factor is that
/// of @f$ D H D @f$, whose unit diagonal makes its pivots and its singularity test independent of
/// the units of z. The factor enters only through @f$ J_0 = D \tilde L^{-T} @f$ (still upper
/// triangular, @f$ J_0^T H J_0 = I @f$): the iterations, the constraint rows and the final check
/// work on the problem as given. Rows need no scaling of their own: violations, ranking and the
/// final check already divide by the row norm.
///
/// Semidefinite H (proximal-point mode). With QpSettings::proximal kAuto, a Hessian found singular
/// (a zero diagonal entry, found in O(n) before any factorisation, or a Cholesky pivot below
/// 1e-14 max_i H_ii) is not refused: the solver factorises @f$ H + \rho I @f$,
/// @f$ \rho = @f$ QpSettings::proximal_rho @f$ \max_i H_{ii} @f$, and iterates
/// @f[ z_{k+1} = \arg\min_z \tfrac12 z^T (H + \rho I) z + (h - \rho z_k)^T z
///     \quad \text{s.t. the constraints}, \qquad z_0 = 0, @f]
/// the proximal-point method of DAQP (Arnström et al. 2022, Sect. VI). Each inner solve is the
/// dual method warm-started from the previous one's factorisation (only h changes); at
/// @f$ z_{k+1} @f$ the stationarity residual of the original QP is
/// @f$ \rho (z_k - z_{k+1}) @f$, so the final check on the original problem is the stopping test.
/// An unbounded problem ends at the iteration limit. kOn uses the mode for any H (e.g. a badly
/// conditioned one); kOff refuses a singular H (kBadInput).
///
/// Accuracy on the active set. The equality-constrained optimum on W is exact only to about
/// cond(H) eps |z| (and a kept factorisation drifts further): in the proximal mode, whose early
/// iterates lie far out (|z| ~ |h| / rho), active rows end up 1e-8 off their bounds. Every dual
/// iteration compares the active constraints with their bounds (O(q), A z being at hand) and,
/// when one is off by more than QpSettings::primal_tolerance, applies iterative refinement of
/// (z, u) on W through the same factors (O(n^2) a step; QpResult::refinements counts them), so
/// that neither a row at its bound nor a constraint dependent on W looks violated because of it.
///
/// Infeasibility. kInfeasible comes with a Farkas certificate when the proof is a dependent
/// constraint that no multiplier blocks (QpResult::ray_lambda, ray_mu); z is then the last primal
/// iterate, finite but not meaningful as an approximate solution. The certificate must prove more
/// than the tolerances allow, @f$ \sum_i y_i b_i < -\sum_i |y_i| \, tol (\|a_i\| + |b_i|) @f$
/// (a point within the tolerance of every constraint admits no less); a certificate that proves
/// nothing means that the dependent constraint looked violated only by the error on W amplified
/// by its coefficients on W. Then the active set is factorised afresh and refined to rounding
/// level, and the dual method continues (QpSettings::max_refactorizations times, counted in
/// QpResult::refactorizations) before kInaccurate is reported, never kInfeasible.
///
/// Equalities (l == u) are factorised first and never leave W. Rows with both sides infinite and
/// zero rows that are satisfied are ignored. Two-sided rows are handled as one row with a side.
///
/// Workspace. Setup(n, m) allocates everything; SetHessian and Solve then do no heap allocation
/// (checked by a test that counts every malloc), provided the arguments are plain
/// Eigen::MatrixXd / Eigen::VectorXd objects (an expression would be evaluated into a temporary
/// by Eigen::Ref).
///
/// Reference: D. Goldfarb, A. Idnani, "A numerically stable dual method for solving strictly
/// convex quadratic programs", Mathematical Programming 27 (1983) 1-33.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <limits>
#include <optional>
#include <span>
#include <vector>

#include "epc/qp/qp_types.hpp"

namespace epc {

class DenseQpSolver {
 public:
  using MatrixRef = Eigen::Ref<const Eigen::MatrixXd>;
  using VectorRef = Eigen::Ref<const Eigen::VectorXd>;

  DenseQpSolver() = default;
  /// Same as Setup(n, m, settings).
  DenseQpSolver(int n, int m, const QpSettings& settings = {});

  /// Allocates the workspace for n variables and m rows of A (m may be 0).
  /// @throws std::invalid_argument if n < 1, m < 0 or settings are invalid (the solver is left
  ///   as it was); std::bad_alloc if memory runs out, leaving the solver empty (as
  ///   default-constructed: Setup again before use) and safe to destroy.
  void Setup(int n, int m, const QpSettings& settings = {});

  /// @throws std::invalid_argument naming the invalid field. Settings that decide how H is
  /// factorised (QpSettings::proximal, proximal_rho) apply from the next SetHessian.
  void set_settings(const QpSettings& settings);
  /// True when the last SetHessian chose the proximal-point mode.
  bool proximal() const { return rho_ > 0.0; }
  const QpSettings& settings() const { return settings_; }
  int num_variables() const { return n_; }
  int num_rows() const { return m_; }

  /// Factorises H (n x n, symmetric) once; following Solve(h, ...) calls reuse the factor.
  /// A singular H switches the proximal-point mode on (QpSettings::proximal kAuto).
  /// @returns false (and later solves report kBadInput) if H has a non-finite entry, is not
  ///   symmetric (relative 1e-9), has a negative diagonal entry, or is not numerically positive
  ///   definite (a Cholesky pivot below 1e-14 max_i H_ii) where the settings do not allow the
  ///   proximal mode, or H + rho I is not either (H indefinite).
  /// @throws std::invalid_argument if H is not n x n.
  bool SetHessian(const MatrixRef& H);

  /// Stores the constraint rows A (m x n) for the following solves: checks their finiteness and
  /// keeps @f$ A^T @f$ and the row norms @f$ \|a_k\| @f$; with a Hessian set, also the weights
  /// @f$ 1/\sqrt{n_k^T H^{-1} n_k} @f$ that rank violated constraints (O(m n^2)). Passing the
  /// matrix already set costs one comparison and keeps the factorisation of the last solve for
  /// warm starts; a different A discards it.
  /// @returns false (and later solves report kBadInput) if A has a non-finite entry.
  /// @throws std::invalid_argument if A is not m x n (0 x n or 0 x 0 when m == 0).
  bool SetConstraints(const MatrixRef& A);

  /// Solves the QP with the Hessian of the last SetHessian and the rows of the last
  /// SetConstraints (nothing to set when m == 0); arguments and result as in
  /// Solve(h, A, l, u, lb, ub, warm_start).
  /// @throws std::invalid_argument on a size mismatch (naming the argument), or if no Hessian or
  ///   (for m > 0) no constraint rows were set.
  const QpResult& Solve(const VectorRef& h, const VectorRef& l, const VectorRef& u,
                        const VectorRef& lb, const VectorRef& ub,
                        std::span<const ActiveConstraint> warm_start = {});

  /// Stores A as SetConstraints(A) does (its weights follow at the first solve that finds H and A
  /// unchanged, so that a caller changing A at every solve does not pay for them), then
  /// Solve(h, l, u, lb, ub, warm_start): solves the QP with the Hessian of the last SetHessian.
  /// @param h linear term, size n.
  /// @param A rows, m x n (0 x n or 0 x 0 when m == 0).
  /// @param l, u row bounds, size m; entries may be -inf / +inf.
  /// @param lb, ub simple bounds, size n, or size 0 for "none"; entries may be -inf / +inf.
  /// @param warm_start active set to start from (e.g. a previous QpResult::active_set); invalid,
  ///   dependent or wrongly signed entries are skipped.
  /// @returns the solver's result, valid until the next call.
  /// @throws std::invalid_argument on a size mismatch (naming the argument) or if no Hessian
  ///   was set.
  const QpResult& Solve(const VectorRef& h, const MatrixRef& A, const VectorRef& l,
                        const VectorRef& u, const VectorRef& lb, const VectorRef& ub,
                        std::span<const ActiveConstraint> warm_start = {});

  /// SetHessian(H) followed by Solve(h, ...); kBadInput if H is rejected.
  const QpResult& Solve(const MatrixRef& H, const VectorRef& h, const MatrixRef& A,
                        const VectorRef& l, const VectorRef& u, const VectorRef& lb,
                        const VectorRef& ub, std::span<const ActiveConstraint> warm_start = {});

  /// The result of the last Solve.
  const QpResult& result() const { return result_; }

  /// beta of the final check's unconstrained shortcut (see "Final check"): for every h, the
  /// unconstrained minimiser z0 this solver computes satisfies
  /// @f$ \|H z_0 + h\|_\infty \le \beta \|h\|_\infty @f$. +inf in the proximal mode or
  /// without a Hessian.
  double unconstrained_residual_bound() const { return unconstrained_residual_bound_; }

  /// How far the kept factorisation is from exact, for tests: with @f$ N_W @f$ the normals of the
  /// active set of the last solve (the order of QpResult::active_set, each signed as
  /// @f$ n_i^T z \ge b_i @f$), the largest entries of @f$ J^T H J - I @f$ and of
  /// @f$ J^T N_W - [R; 0] @f$ (Goldfarb & Idnani 1983, Sect. 3).
  struct FactorizationResidual {
    double orthogonality = 0.0;  ///< max |J'HJ - I|
    double triangular = 0.0;     ///< max |J'N_W - [R; 0]|
    int active = 0;              ///< |W|
  };
  /// Computes FactorizationResidual for the current factorisation (allocates; not for the
  /// control path).
  FactorizationResidual CheckFactorization() const;

 private:
  enum class Kind : signed char { kFree, kInequality, kEquality, kRedundant };

  bool hessian_set() const { return hessian_state_ != HessianState::kUnset; }
  // Stages of Setup: empty every member (nothing left to free), then size it for (n, m).
  void ReleaseWorkspace();
  void AllocateWorkspace(int n, int m);
  void CheckSizes(const VectorRef& h, const VectorRef& l, const VectorRef& u, const VectorRef& lb,
                  const VectorRef& ub) const;
  // Reads the constraints into lo_/up_/kind_; false if a row is trivially infeasible.
  bool Classify(const VectorRef& l, const VectorRef& u, const VectorRef& lb, const VectorRef& ub,
                int* num_equalities);
  // a_k' x for constraint k (row of A or unit vector).
  double RowDot(int k, const Eigen::VectorXd& x) const;
  // Az_ <- A z_, over the support of each row (row_len_).
  void ComputeAz();
  // Scaled slack n'z - b of constraint k on side `sign` (+1 lower, -1 upper) at z_.
  double Slack(int k, int sign) const;
  // d_ = J' n for constraint k on side sign.
  void ComputeD(int k, int sign);
  bool DIsDependent() const;
  // J_ <- L^-T.
  void ResetJ();
  // Reflection [c s; s -c] applied to columns a and b of J_.
  void ReflectColumns(int a, int b, double c, double s);
  // Appends constraint k (d_ = J'n already computed and independent) to the factorisation;
  // J2d2, if given, is J_2 d_2 for this d_ (the primal step direction).
  void AppendColumn(int k, int sign, double multiplier, const Eigen::VectorXd* J2d2 = nullptr);
  // Removes the active constraint at position pos and restores the factorisation; with
  // rotate_d, d_ = J'n (for some n) follows the rotations applied to J.
  void DeleteColumn(int pos, bool rotate_d = false);
  // v <- R^-1 v and v <- R^-T v with the leading v.size() x v.size() block of R_.
  void SolveR(Eigen::Ref<Eigen::VectorXd> v) const;
  void SolveRTransposed(Eigen::Ref<Eigen::VectorXd> v) const;
  // z_, u_ <- optimum and multipliers of the equality-constrained QP on the active set.
  void SolveEqualityQp();
  bool TimeUp(double start_seconds) const;
  // The limit that stops the solve before its next iteration: QpSettings::max_iterations, or
  // time_limit_s read every time_check_interval iterations; nullopt while both allow one more.
  std::optional<QpStatus> LimitReached(double start_seconds) const;
  const QpResult& Finish(QpStatus status, const VectorRef& h);
  // var_scale_ <- the equilibrating scaling of H_ + shift I (QpSettings::equilibrate).
  void ComputeVariableScaling(double shift);
  // llt_, J0_ and H_inv_ from H_ + shift I (equilibrated if set); false if a pivot is below
  // kMinRelativePivot max_diag (of the equilibrated matrix if so).
  bool FactorizeHessian(double shift, double max_diag);

  // How the range-space and the bound-elimination iterations end: kHandOver gives the solve to
  // the Goldfarb-Idnani factorisation from the warm start, kRowNeeded from the active set
  // reached (refactor_start_).
  enum class IterationOutcome { kSolved, kHandOver, kRowNeeded, kIterationLimit, kTimeLimit };
  // kIterationLimit or kTimeLimit for the QpStatus of LimitReached.
  static IterationOutcome AsOutcome(QpStatus limit);
  // Ends a solve that began in the range space or the bound elimination: the final check on
  // kSolved (the path's flag in result_ and its kept state on success), the limits as they are,
  // and the factorisation from the warm start otherwise.
  QpStatus FinishFirstPath(IterationOutcome outcome, const VectorRef& h,
                           std::span<const ActiveConstraint> warm_start, bool* kept, bool* answered,
                           double start);

  // Range-space iterations (dense_qp_range_space.cpp).
  bool RangeSpaceApplies() const;
  // The range space for a warm start of at most 2n/3 constraints, the factorisation beyond.
  bool RangeSpaceIsCheaper(std::span<const ActiveConstraint> warm_start) const;
  // Y_ <- H^-1 A' (needs H_inv_).
  void FormRangeSpaceDirections();
  // n_a' H^-1 n_b for constraints a and b (unsigned).
  double Gram(int a, int b) const;
  // Appends constraint k on side sign, with that multiplier, to W and to G_W = L D L'; false (W
  // unchanged) if its pivot is below kMinRelativeGramPivot of its own G entry.
  bool AppendGram(int k, int sign, double multiplier);
  // Removes the active constraint at position pos from W and G_W.
  void RemoveGram(int pos);
  // v <- G_W^-1 v (v of size q_).
  void SolveGram(Eigen::Ref<Eigen::VectorXd> v) const;
  // z_ <- z0_ + sum_i sign_i u_i y_i over W.
  void PrimalFromMultipliers();
  // d_k = sign (b_k - n_k' z0) of constraint k on side sign: its entry of G_W u = d_W.
  double GramRhs(int k, int sign) const;
  // keep: start from the last solve's W and G_W (range_kept_), edited to the warm start.
  IterationOutcome RunRangeSpace(const VectorRef& h, std::span<const ActiveConstraint> warm_start,
                                 bool keep, double start);

  // Bound elimination (dense_qp_bound_elimination.cpp).
  // Settings, H and the constraints allow it, and the warm start holds no row of A.
  bool BoundEliminationApplies(std::span<const ActiveConstraint> warm_start) const;
  // free_, free_pos_ from state_ and Jf_ = L_FF^-T from the Cholesky factor of H_FF; false if a
  // pivot is below kMinFreePivot of its diagonal entry.
  bool FactorizeFreeBlock();
  // Bound k (a variable of F) joins W on side sign with that multiplier; its variable leaves F.
  // False (nothing changed) if its row of Jf_ vanished.
  bool EliminateBound(int k, int sign, double multiplier);
  // The bound at position pos of W leaves it and its variable joins F; false (W without it, Jf_
  // unusable) if the variable's direction H-orthogonal to F is lost to cancellation.
  bool ReleaseBound(int pos);
  // z_ <- the optimum on W: the bounds of W, and z_F = -H_FF^-1 (h_F + H_FB z_B).
  void FreeOptimum(const VectorRef& h);
  // u_ <- the multipliers of W at z_, sign_i (H z + h)_j of each bound; hz_ <- H z_.
  void BoundMultipliers(const VectorRef& h);
  // keep: start from the last solve's W and Jf_ (bounds_kept_), edited to the warm start.
  IterationOutcome RunBoundElimination(const VectorRef& h,
                                       std::span<const ActiveConstraint> warm_start, bool keep,
                                       double start);
  // z0_ = -H^-1 h; z_ and z_prev_ start there.
  void ComputeUnconstrainedOptimum(const VectorRef& h);
  // The inequality not in W with the largest ranked violation beyond the tolerance (Az_ = A z_),
  // its side in *sign; -1 if none.
  int MostViolated(int* sign) const;

  // Stages of Solve. How the dual method starts: factorise the equalities and the warm start
  // afresh, or edit the factorisation kept from the last solve to the warm start.
  enum class DualStart { kFresh, kEditKept };
  // The dual method with the final check and up to max_refactorizations fresh restarts.
  QpStatus SolveChecked(const VectorRef& h, std::span<const ActiveConstraint> warm_start,
                        DualStart how, double start);
  // The proximal-point outer loop (dense_qp_proximal.cpp).
  QpStatus SolveProximal(const VectorRef& h, std::span<const ActiveConstraint> warm_start,
                         DualStart how, double start);
  // One run of the dual method for linear term h on the constraints Classify read.
  QpStatus RunDualMethod(const VectorRef& h, std::span<const ActiveConstraint> warm_start,
                         DualStart how, double start);
  // The dual iterations from a dual-feasible point until no constraint is violated; h is the
  // linear term of the problem being solved (h - rho z_k in the proximal mode).
  QpStatus RunDualIterations(const VectorRef& h, double start);
  // Accuracy on the active set (dense_qp_refinement.cpp). Largest error of a constraint of W (and
  // of a dependent equality), measured as the final check measures rows; Az_ must be A z_.
  double ActiveResidual() const;
  // One step of iterative refinement of z_, u_ on W for linear term h.
  void RefineOnActiveSet(const VectorRef& h);
  // Refines when ActiveResidual exceeds the primal tolerance; true if z_ moved (Az_ recomputed).
  bool KeepActiveSetAccurate(const VectorRef& h);
  static constexpr int kMaxRefinementSteps = 2;     // per call of KeepActiveSetAccurate
  static constexpr int kMaxRefinementFailures = 3;  // calls that missed the tolerance, per solve
  // Empties the active set and factorises the equalities; marks dependent ones kRedundant.
  void StartFresh(bool* has_redundant);
  // Which factorisation of the last solve's active set EditKept edits.
  enum class KeptFactor { kFactorisation, kGram };
  // Keeps the equalities and the warm start's constraints of the kept factorisation (J, R) or
  // range-space factor (G_W = L D L', d_W anew) and removes the others.
  void EditKept(std::span<const ActiveConstraint> warm_start, KeptFactor factor);
  // Side (+1 lower, -1 upper) of a usable warm-start entry, 0 for one to skip.
  int WarmSign(const ActiveConstraint& c) const;
  // Consistency of the dependent equalities at the optimum on the independent ones; records a
  // certificate if one contradicts them.
  bool DependentEqualitiesHold();
  // refactor_start_ <- the active inequalities, as a warm start.
  void CopyActiveInequalities();
  // The Farkas certificate of constraint p (side p_sign) dependent on W, d_ = J'n_p computed.
  void RecordCertificate(int p, int p_sign);
  // Infeasibility beyond the tolerances (dense_qp_certificate.cpp): true if the recorded
  // certificate's contradiction exceeds what constraints met within the tolerance allow.
  bool CertificateProvesInfeasibility() const;
  // kInfeasible for a proving certificate; otherwise kInaccurate with unproven_infeasibility_.
  QpStatus CertificateStatus();
  // The run ends inaccurate; an unproven certificate is withdrawn and the residuals at z filled.
  QpStatus GiveUpInaccurate(const VectorRef& h);
  // A fresh factorisation of the active inequalities, refined to rounding at the first scan, and
  // the dual method continued from there (counted in QpResult::refactorizations).
  void RestartFresh(const VectorRef& h, double start, QpStatus* status);
  // Active simple bounds set exactly in z_; true if that moved z_.
  bool SnapActiveBounds();
  // Final check (dense_qp_final_check.cpp): fills result_.residuals, true if within tolerance.
  bool PassesFinalCheck(const VectorRef& h);
  // az_current: Az_ holds A z_ (left by the last scan of the dual iterations).
  double PrimalResidual(bool az_current);
  double StationarityResidual(const VectorRef& h);
  // Upper bound of the relative stationarity residual at z_ from unconstrained_residual_bound_,
  // or +inf when z_ is not the unconstrained minimiser z0_ of this h.
  double UnconstrainedStationarityBound(const VectorRef& h) const;
  // unconstrained_residual_bound_ for the z0 formula of z0_from_inverse_ just chosen for H_ (no
  // shift); uses J_, R_ and three n-vectors of workspace.
  void MeasureUnconstrainedAccuracy();

  enum class HessianState { kUnset, kOk, kBad };
  enum class ConstraintsState { kUnset, kOk, kBad };
  // How violations are ranked: by the row norm, or in the dual metric (see Solve).
  enum class Weights { kNone, kRowNorm, kDual };
  // A_ etc. from A; false if A has a non-finite entry. A comparison only for the A already set.
  bool StoreConstraints(const MatrixRef& A);
  // rank_weight_ <- 1 / |a_k| and 1 (kRowNorm) or 1 / sqrt(n_k' H^-1 n_k) (kDual).
  void UpdateWeights(Weights weights);

  QpSettings settings_;
  int n_ = 0;
  int m_ = 0;
  int q_ = 0;     // active constraints
  int q_eq_ = 0;  // of which equalities (the first q_eq_)
  HessianState hessian_state_ = HessianState::kUnset;
  ConstraintsState constraints_state_ = ConstraintsState::kUnset;
  // J_, R_ and active_ describe the active set of the last solve (for warm-start reuse).
  bool factorization_valid_ = false;
  bool j_is_j0_ = false;  // J_ == J0_ (nothing appended or rotated since ResetJ)

  Eigen::MatrixXd H_;  // copy of H, for the objective
  Eigen::LLT<Eigen::MatrixXd> llt_{Eigen::MatrixXd::Identity(
      1, 1)};  // computed once: a default LLT leaves its status unset, and copying it is UB
  Eigen::MatrixXd J0_;     // L^-T
  Eigen::MatrixXd H_inv_;  // J0 J0' = (H + rho I)^-1, symmetric and stored whole
  // z0 = -H_inv_ h (one product) rather than -J0 (J0' h) (two triangular ones): only for a
  // well-conditioned H, where forming the inverse costs no accuracy (SetHessian decides).
  bool z0_from_inverse_ = false;
  Eigen::MatrixXd J_;   // L^-T Q
  Eigen::MatrixXd R_;   // upper triangular, leading q_ x q_ block used
  Eigen::MatrixXd A_;   // A of the last SetConstraints, to recognise it when passed again
  Eigen::MatrixXd At_;  // A', so that a row of A is a contiguous column
  Eigen::VectorXd Az_;
  Eigen::VectorXd inv_norm_;     // 1 / |a_k| per row of A, 0 for a zero row
  std::vector<int> row_len_;     // a_kj == 0 for j >= row_len_[k]: the support of row k
  Eigen::VectorXd rank_weight_;  // per constraint, ranks the violated ones
  Weights weights_ = Weights::kNone;
  bool changed_since_solve_ = true;  // H or A changed since the last Solve
  Eigen::VectorXd lo_, up_;          // bounds of all m + n constraints
  Eigen::VectorXd z0_, z_, d_, z_step_, r_, u_, w_, hw_;
  Eigen::VectorXd var_scale_;  // D of the equilibrated factorisation (ones without)
  std::vector<Kind> kind_;
  std::vector<signed char> state_;  // 0 inactive, +1 lower active, -1 upper active
  std::vector<signed char> want_;   // side requested by the warm start, scratch
  std::vector<int> col_len_;        // rows 0..col_len_[c]-1 of column c of J_ may be nonzero
  std::vector<int> active_;         // constraint index per active position
  std::vector<signed char> sign_;   // side per active position
  int num_equalities_ = 0;
  int refinement_failures_ = 0;          // KeepActiveSetAccurate calls that missed the tolerance
  bool refine_fully_ = false;            // the next KeepActiveSetAccurate refines to rounding level
  bool unproven_infeasibility_ = false;  // the last run ended at a certificate that proves nothing
  double rho_ = 0.0;                     // proximal shift of the factorised H + rho I, 0 if none
  double condition_estimate_ = 1.0;      // max / min Cholesky pivot of the factorised matrix
  Eigen::VectorXd z_prev_;               // iterate before the last step (z_ if that overflowed)
  Eigen::VectorXd hz_, g_;               // H z and the stationarity residual, final check
  bool hz_current_ = false;              // hz_ is H z_ (the final check computed it)
  bool z0_of_h_ = false;                 // z0_ is -H^-1 h for the h of this solve
  bool hz_of_z_ = false;  // hz_ is H z_ already, for the next final check (bound elimination)
  // beta: |H z0 + h|_inf <= beta |h|_inf for z0 = -H_inv_ h as RunDualMethod computes it, for
  // every h (see "Final check"); +inf in the proximal mode.
  double unconstrained_residual_bound_ = std::numeric_limits<double>::infinity();
  Eigen::VectorXd h_prox_, prox_center_;  // proximal mode: h - rho z_k and z_k
  // Range-space iterations: Y_ = H^-1 A' (formed with the dual weights), Lg_ the unit lower
  // factor of the signed Gram matrix G_W (leading q_ x q_) and Dg_ its pivots, dW_ = b_W - N_W' z0
  // (signed), lam_ the optimum on W, lg_w_ scratch.
  Eigen::MatrixXd Y_, Lg_;
  Eigen::VectorXd Dg_, dW_, lam_, lg_w_;
  bool range_kept_ = false;  // the last solve ended in the range space: W, G_W kept for H and A
  // Bound elimination: the free variables F (free_[r] is the variable of row r of Jf_, free_pos_
  // its inverse, -1 for a variable at an active bound), f_ = |F|, and Jf_ (leading f_ x f_) with
  // Jf_' H_FF Jf_ = I.
  Eigen::MatrixXd Jf_;
  std::vector<int> free_, free_pos_;
  int f_ = 0;
  bool bounds_kept_ = false;  // the last solve ended in the bound elimination: W, Jf_ kept for H
  int constrained_rows_ = 0;  // rows of A with a finite side (Classify)
  std::vector<ActiveConstraint> refactor_start_;  // warm start of a rerun, capacity n
  QpResult result_;
};

}  // namespace epc
