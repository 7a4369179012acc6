#pragma once
/// @file
/// The parameterized KKT test of EPC (Ch. 4.1.2, eqs. (4.4)-(4.7); Alg. 4.1 lines 6-8).
///
/// For the condensed QP (4.3) @f$ \min_u \tfrac12 u^T\mathcal{H}u + h^Tu \;\text{s.t.}\;
/// \Gamma u \le \gamma @f$ and a stored active set @f$ a @f$, the KKT system below (4.4)
/// @f[ \begin{bmatrix} \mathcal{H} & \Gamma_a^T \\ \Gamma_a & 0 \end{bmatrix}
///     \begin{bmatrix} u \\ \lambda_a \end{bmatrix} = \begin{bmatrix} -h \\ \gamma_a \end{bmatrix}
/// @f]
/// is solved by the Schur complement on @f$ \mathcal{H} = L L^T @f$:
/// @f[ u_0 = -\mathcal{H}^{-1} h, \qquad
///     M_{aa}\lambda_a = -s_a, \quad M_{aa} = \Gamma_a \mathcal{H}^{-1} \Gamma_a^T, \quad
///     s_a = \gamma_a - \Gamma_a u_0, \qquad
///     u = u_0 - \mathcal{H}^{-1} \Gamma_a^T \lambda_a , @f]
/// which is (4.5) and (4.7) written through the unconstrained optimum (@f$ \mathcal{E}_2 =
/// -M_{aa}^{-1} @f$, @f$ \mathcal{E}_4 = \mathcal{H}^{-1} + \mathcal{E}_3\mathcal{E}_1 @f$).
/// The element is optimal for the current data iff
/// @f[ \lambda_a \ge -\epsilon_d (1 + \max_i |\mathcal{H}_{ii}|) \quad\text{and}\quad
///     \Gamma_i u - \gamma_i \le \epsilon_p \|\Gamma_i\| \;\; \forall i @f]
/// (KktQuerySettings). The primal test is scaled by the row norm as in DenseQpSolver; the dual
/// one by the Hessian, since @f$ \lambda_a = -M_{aa}^{-1} s_a @f$ scales like @f$ \mathcal{H} @f$
/// for unit rows; a threshold fixed per structure lets the dual test stop at the first negative
/// multiplier.
///
/// Sharing work. Everything that does not depend on the element is computed once per step: the
/// two-sided constraint values of the unconstrained optimum @f$ y_0 = G u_0 @f$,
/// @f$ G = [\mathcal{S}\mathcal{B};\, I] @f$ (`SetOffsets`; @f$ \Gamma = [G; -G] @f$, so every
/// check is one value per pair of rows against @f$ [lo, hi] @f$; or given directly by
/// `SetConstraintValues`, e.g. from the UnconstrainedOptimumMap), and, per model version
/// (`SetStructure`, i.e. per (A, B)), the factor L and, lazily, the columns
/// @f$ W_p = L^{-1} G_p^T @f$ that some candidate needs.
///
/// Two evaluation paths, the same decision:
///  - setup path (A, B changed this step): @f$ M_{aa} = W_a^T W_a @f$ from the cached columns,
///    a small Cholesky, @f$ \lambda_a @f$, then @f$ w = L^{-T} W_a\lambda_a @f$,
///    @f$ u = u_0 - w @f$ and @f$ y = y_0 - G w @f$ block by block with early exit.
///    Cost per candidate @f$ O(|a|^2 n_v + n_s n_v) @f$.
///  - precomputed path (A, B unchanged since the element's law was built): the element stores
///    @f$ M_{aa}^{-1} @f$, its inactive pairs and @f$ R = G_{in}\mathcal{H}^{-1}\Gamma_a^T
///    M_{aa}^{-1} @f$, so that
///    @f[ \lambda_a = -M_{aa}^{-1} s_a, \qquad y_{in} = y_{0,in} + R\, s_a , @f]
///    the active pairs sitting on their bounds. With @f$ \theta = [\bar x_0; \bar r; \tilde c;
///    u_p] @f$ (c~ and u_p possibly one per horizon step, MpcStepData::step_offsets) the shared
///    map @f$ \theta \mapsto (y_0, s_a) @f$ is affine, so this is the affine
///    law (4.6) with its KKT certificate (4.7), kept in factored form: a hit costs
///    @f$ (n_s + n_v)|a| @f$ multiply-adds instead of @f$ (n_s + n_v)\dim\theta @f$, and a miss
///    usually stops in the first block of multipliers.
/// Both paths first re-check what rejected the element last time (on the precomputed path both
/// the multiplier and the row, before any block), then the rest in blocks of `check_block_rows`,
/// and stop at the first violation. The blocks' products are ColumnsTimes (column_kernels.hpp).
///
/// Linearly dependent active sets (a pivot of the Cholesky of the Gram matrix @f$ M_{aa} @f$
/// whose relative size gives a sine below `dependency_tolerance`) are rejected: such an element
/// never hits. This is the conservative choice; the minimum-norm multipliers suggested by
/// Bemporad et al. would accept KKT points whose multipliers are not unique. Active sets from
/// DenseQpSolver are independent.
///
/// `SetOffsets`, `Evaluate` and `FindFirst` do not allocate; `SetStructure` does not allocate after
/// the first call; `ComputeLaw` (a named growth call) may.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <span>
#include <vector>

#include "epc/controllers/epc/experience_database.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/qp/qp_types.hpp"

namespace epc {

/// Tolerances of the parameterized KKT test.
struct KktQuerySettings {
  /// A row is violated when Gamma_i u - gamma_i > primal_tolerance * ||Gamma_i||.
  double primal_tolerance = 1e-9;
  /// A multiplier is negative when lambda_i < -dual_tolerance * (1 + max_i |H_ii|).
  double dual_tolerance = 1e-9;
  /// Active rows whose normals (in the H^-1 metric) make a sine below this are dependent.
  double dependency_tolerance = 1e-6;
  /// Rows checked per block before testing for a violation (early exit granularity).
  int check_block_rows = 16;

  /// @throws std::invalid_argument naming the first invalid field.
  void Validate() const;
};

/// Which path evaluated a candidate.
enum class KktPath { kPrecomputed, kSetup };

/// What one FindFirst call did.
struct KktQueryInfo {
  int hit_position = -1;  ///< position in the walked order of the first hit, -1 on a miss
  int hit_slot = -1;      ///< database slot of the hit, -1 on a miss
  int candidates = 0;     ///< elements evaluated
  int precomputed = 0;    ///< of which on the precomputed path
  int dependent = 0;      ///< rejected as linearly dependent
};

/// Maps an active set of DenseQpSolver on the two-sided form (rows of S B, then bounds on u) to
/// sorted one-sided rows of (4.5). `rows` is resized (may allocate).
void ToOneSidedRows(std::span<const ActiveConstraint> active_set, const ConstraintLayout& layout,
                    std::vector<int>* rows);

/// The precomputed law of one element (its rows, pair and sign must be set) for a factorized
/// H = L L' and state rows SB: Minv = (Gamma_a H^-1 Gamma_a')^-1, the inactive pairs and
/// R = G_in H^-1 Gamma_a' Minv (see the file comment). Thread-safe (touches only its arguments).
/// May allocate.
/// @returns false if the active rows are linearly dependent (the law is then not usable).
bool ComputeKktLaw(const Eigen::LLT<Eigen::MatrixXd>& llt, const Eigen::MatrixXd& SB,
                   double dependency_tolerance, ExperienceElement* element);

/// Evaluates stored active sets against the current QP (Model/Data split: the layout and
/// settings are fixed, the rest is preallocated workspace).
class KktQuery {
 public:
  /// @throws std::invalid_argument on invalid settings or layout.
  explicit KktQuery(ConstraintLayout layout, KktQuerySettings settings = {});

  /// New H and SB (A, B changed): factorizes H, starts a new model version (every stored law
  /// becomes stale) and empties the column cache.
  /// @returns false if H is not positive definite (queries then miss).
  /// @throws std::invalid_argument if the sizes do not match the layout.
  bool SetStructure(const CondensedQp& qp);

  /// Per-step data (h and the bounds) for the current structure: u0 and y0. From the second call
  /// on the same structure, u0 uses an explicit H^-1 (computed once).
  void SetOffsets(const CondensedQp& qp);

  /// Per-step data given directly as the constraint values of the unconstrained optimum,
  /// `y0 = [S B u0 + d; u0]` (size n_s + n_v), compared with the bounds of the last
  /// SetConstraintBounds, where the same shift d is on the state rows of both (the
  /// UnconstrainedOptimumMap passes the predicted states and the problem's bounds, d = S c). The
  /// tests read only the differences, so the decisions are those of SetOffsets. Does not
  /// allocate.
  void SetConstraintValues(const Eigen::Ref<const Eigen::VectorXd>& y0);
  /// The bounds `[lower; upper]` (size n_s + n_v each) that SetConstraintValues' y0 are compared
  /// with, kept until the next SetConstraintBounds or SetOffsets (which sets its own). Does not
  /// allocate.
  void SetConstraintBounds(const Eigen::Ref<const Eigen::VectorXd>& lower,
                           const Eigen::Ref<const Eigen::VectorXd>& upper);

  /// Tests one element. `use_law` allows the precomputed path when the element's law is current.
  /// On a hit, solution() holds its u.
  bool Evaluate(ExperienceElement* element, bool use_law, KktPath* path = nullptr,
                bool* dependent = nullptr);

  /// Walks `order` (slots of `database`) and stops at the first hit, passing over the slots in
  /// `skip` (a few slots already tested, e.g. a successor prefix; checked linearly).
  /// @returns the position in `order` of the hit, or -1.
  int FindFirst(ExperienceDatabase* database, std::span<const int> order, bool use_laws,
                KktQueryInfo* info, std::span<const int> skip = {});

  /// Builds the element's law for the current model version (growth call; may allocate).
  /// @returns false if its rows are linearly dependent (the element then has no law).
  bool ComputeLaw(ExperienceElement* element);

  /// u (size n_v) of the last hit.
  const Eigen::VectorXd& solution() const { return u_; }
  /// lambda_a of the last evaluated element (leading |a| entries).
  const Eigen::VectorXd& multipliers() const { return lam_; }
  /// u0 = -H^-1 h of the current step.
  const Eigen::VectorXd& unconstrained() const { return u0_; }
  /// Incremented by every SetStructure.
  long model_version() const { return version_; }
  bool structure_ok() const { return structure_ok_; }
  const ConstraintLayout& layout() const { return layout_; }
  const KktQuerySettings& settings() const { return settings_; }
  const Eigen::LLT<Eigen::MatrixXd>& factorization() const { return llt_; }

 private:
  // W_.col(p) = L^-1 G_p' for pair p, computed on first use per model version.
  const double* WColumn(int pair);
  // First index in [begin, end) with y outside [lo_tol, hi_tol], or -1.
  int FirstViolation(const Eigen::VectorXd& y, int begin, int end) const;
  bool EvaluateUnconstrained();

  ConstraintLayout layout_;
  KktQuerySettings settings_;
  int ns_, nv_, np_;

  // Per model version.
  long version_ = 0;
  double dual_threshold_ = 0.0;  // -dual_tolerance (1 + max_i |H_ii|)
  bool structure_ok_ = false;
  int offsets_on_structure_ = 0;
  bool hinv_valid_ = false;
  // Computed in the constructor at its final size: a default LLT leaves its status unset, and
  // copying it is UB.
  Eigen::LLT<Eigen::MatrixXd> llt_;
  Eigen::MatrixXd Hinv_;
  Eigen::MatrixXd SB_;
  Eigen::VectorXd threshold_;  // primal_tolerance * ||G_p||
  Eigen::MatrixXd W_;
  std::vector<long> w_version_;

  // Per step.
  Eigen::VectorXd u0_, y0_, lo_tol_, hi_tol_, lo_, hi_;

  // Per candidate.
  Eigen::MatrixXd Wa_, Maa_;
  Eigen::VectorXd s_, lam_, v_, w_, t_, y_, u_;
};

}  // namespace epc
