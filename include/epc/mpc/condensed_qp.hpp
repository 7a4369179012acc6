#pragma once
/// @file
/// The condensed MPC QP (4.3), built with the problem's structure.
///
/// Stacking @f$ x = [\bar x_1; ...; \bar x_N] = \mathcal{B} u + c @f$ with
/// @f$ \mathcal{B}_{k,j} = A^{k-1-j} B @f$ (block lower-triangular, Toeplitz) and
/// @f$ c_1 = A \bar x_0 + \tilde c_0,\; c_{k+1} = A c_k + \tilde c_k @f$, (4.2) becomes
/// @f[ \min_u \tfrac12 u^T \mathcal{H} u + h^T u \;\; \text{s.t.}\;\; \Gamma u \le \gamma, @f]
/// @f$ \mathcal{H} = \mathcal{B}^T \mathcal{Q} \mathcal{B} + \mathcal{R} @f$,
/// @f$ h = \mathcal{B}^T \mathcal{Q}(c - r) - \mathcal{R} (u_{\hat p} + \bar u_r) @f$ (with
/// @f$ \bar u_r = 0 @f$ unless a per-step input reference is given, see MpcStepData) and, keeping
/// upper and lower bounds as separate row blocks (the @f$ g^+ / g^- @f$ split of (4.5)),
/// @f[ \Gamma = \begin{bmatrix} \mathcal{S}\mathcal{B} \\ -\mathcal{S}\mathcal{B} \\ I \\ -I
/// \end{bmatrix}, \quad
///     \gamma = \begin{bmatrix} g_x^+ - \mathcal{S} c \\ -g_x^- + \mathcal{S} c \\ g_u^+ \\ -g_u^-
///     \end{bmatrix}. @f]
/// The builder never multiplies dense zero blocks: with
/// @f$ M_N = Q_N,\; M_k = Q_k + A^T M_{k+1} A @f$, the blocks are
/// @f$ \mathcal{H}_{j,l} = B^T M_{j+1} A^{j-l} B \;(j \ge l) @f$ plus @f$ R_j @f$ on the diagonal,
/// and @f$ h_j = B^T v_{j+1} - R_j u_{\hat p} @f$ with @f$ v_N = Q_N e_N,\;
/// v_k = Q_k e_k + A^T v_{k+1} @f$, @f$ e = c - r @f$.
///
/// Per-step offsets. (4.1)-(4.2) use one offset @f$ \tilde c @f$ and one compensating input
/// @f$ u_{\hat p} @f$ at every step. A learned perturbation evaluated along the predicted
/// trajectory gives one per step instead, @f$ \bar x_{j+1} = A\bar x_j + B\bar u_j + \tilde c_j
/// @f$ and the input cost @f$ (\bar u_j - u_{\hat p,j})^T R_j (\bar u_j - u_{\hat p,j}) @f$
/// (MpcStepData::step_offsets / step_compensation), j = 0..N-1. Both enter only c (through the
/// recursion above), h and the constraint right-hand sides, affinely; @f$ \mathcal{B} @f$, H and
/// @f$ \Gamma @f$ do not change, so an active set's parameterized law (4.5)-(4.7) holds for any
/// offsets, with @f$ c = \Phi\bar x_0 + \sum_j \Psi_j \tilde c_j @f$ in place of
/// @f$ c = \Phi\bar x_0 + \Psi\tilde c @f$ and @f$ \mathcal{R} u_{\hat p} @f$ taken
/// block-wise. With every column equal, the arithmetic is exactly that of the single offset (the
/// same operations in the same order: bit-identical results).

#include <Eigen/Core>

#include "epc/core/linearize.hpp"
#include "epc/mpc/mpc_problem.hpp"

namespace epc {

/// The data of the condensed QP at one control step (deviation coordinates).
///
/// The solver-facing two-sided form is `state_lower <= S B u <= state_upper` (rows of
/// `SB`) and `input_lower <= u <= input_upper`; `Gamma()`/`gamma()` give the one-sided form of
/// (4.3) whose row order [x upper; x lower; u upper; u lower] is the row numbering of active sets.
struct CondensedQp {
  Eigen::MatrixXd Bcal;         ///< nN x mN prediction matrix
  Eigen::VectorXd c;            ///< nN free response (u = 0)
  Eigen::MatrixXd H;            ///< mN x mN Hessian
  Eigen::VectorXd h;            ///< mN gradient at u = 0
  Eigen::MatrixXd SB;           ///< |S|N x mN state-constraint rows
  Eigen::VectorXd state_lower;  ///< |S|N, g_x^- - S c (may be -inf)
  Eigen::VectorXd state_upper;  ///< |S|N, g_x^+ - S c (may be +inf)
  Eigen::VectorXd input_lower;  ///< mN, u^lo - u* (may be -inf)
  Eigen::VectorXd input_upper;  ///< mN, u^hi - u* (may be +inf)

  int num_variables() const { return static_cast<int>(H.rows()); }
  int num_state_rows() const { return static_cast<int>(SB.rows()); }
  /// Rows of the one-sided form: 2 (|S|N + mN).
  int num_one_sided_rows() const { return 2 * (num_state_rows() + num_variables()); }

  /// One-sided constraint matrix of (4.3), rows [SB; -SB; I; -I].
  Eigen::MatrixXd Gamma() const;
  /// One-sided right-hand side of (4.3), [x_hi; -x_lo; u_hi; -u_lo].
  Eigen::VectorXd gamma() const;
  /// The objective 1/2 u'Hu + h'u.
  double Objective(const Eigen::VectorXd& u) const { return 0.5 * u.dot(H * u) + h.dot(u); }
};

/// The per-step data the condensed QP depends on.
struct MpcStepData {
  const AffineModel* model = nullptr;  ///< (A, B, c~) about the nominal point
  Eigen::VectorXd x0;                  ///< current state (absolute)
  Eigen::VectorXd x_nominal;           ///< x* (absolute)
  Eigen::VectorXd u_nominal;           ///< u* (absolute)
  Eigen::MatrixXd reference;           ///< n x N, r_1..r_N (absolute)
  Eigen::VectorXd u_compensation;      ///< m, u_p in deviation coordinates (zero if empty)
  /// m x N nominal inputs u_r,0..u_r,N-1 along the reference (absolute), or empty. When given,
  /// the input cost is (u_k - u_r,k - u_p)' R (u_k - u_r,k - u_p) in absolute terms: the
  /// trajectory's feedforward (Sect. 6.1.1) is not penalized. Empty: u_r,k = u*.
  Eigen::MatrixXd input_reference;
  /// n x N offsets c~_0..c~_{N-1} of the prediction model x_{j+1} = A x_j + B u_j + c~_j (column
  /// j is the offset of the step from x_j to x_{j+1}), or empty: `model->c` at every step (4.1).
  /// When given, `model->c` is not read.
  Eigen::MatrixXd step_offsets;
  /// m x N compensating inputs u_p,0..u_p,N-1 (deviation coordinates) of the input cost
  /// (u_j - u_p,j)' R_j (u_j - u_p,j), or empty: `u_compensation` at every step. When given,
  /// `u_compensation` is not read.
  Eigen::MatrixXd step_compensation;
};

/// Sets `data->input_reference` to the first `problem.horizon` columns of `reference_input` when
/// the problem tracks the input reference and the window has them; empties it otherwise. Does not
/// allocate once the size is set.
void SetInputReference(const MpcProblem& problem, const Eigen::MatrixXd& reference_input,
                       MpcStepData* data);

/// Builds CondensedQp for a fixed MpcProblem. Holds preallocated workspace (Model/Data split):
/// after construction, `Build` does not allocate when `out` already has the right sizes.
class CondensedQpBuilder {
 public:
  /// @throws std::invalid_argument if `problem` is inconsistent.
  explicit CondensedQpBuilder(MpcProblem problem);

  /// Rebuilds every term from the model and the step data.
  /// @throws std::invalid_argument on size mismatch.
  void Build(const MpcStepData& data, CondensedQp* out);

  /// Recomputes only the terms that depend on x0, the reference, c~ and u_p (c, h and the
  /// constraint right-hand sides; per step when `data` has step offsets), reusing Bcal, H and SB
  /// from the last `Build` with the same (A, B). Used when only the affine offset adapts.
  void UpdateOffsets(const MpcStepData& data, CondensedQp* out);

  const MpcProblem& problem() const { return problem_; }

 private:
  void CheckStepData(const MpcStepData& data) const;
  void BuildPowers(const AffineModel& model);

  MpcProblem problem_;
  // Workspace.
  std::vector<Eigen::MatrixXd> AkB_;  // A^k B, k = 0..N-1
  std::vector<Eigen::MatrixXd> M_;    // M_1..M_N
  Eigen::MatrixXd BtM_;               // m x n
  Eigen::VectorXd e_, v_, v_next_, x_bar0_, u_p_, u_target_;
  Eigen::MatrixXd At_, Bt_;  // A', B' (column-major, for the column kernel)
};

}  // namespace epc
