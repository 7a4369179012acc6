#pragma once
/// @file
/// Soft-constrained dense QP: the intermediate controller's QP (3.12)-(3.13).
///
/// Chosen rows @f$ i \in \mathcal{S} @f$ of @f$ l \le A z \le u @f$ may be violated by a slack
/// @f$ \varepsilon_i \ge 0 @f$ at a cost:
/// @f[
///   \min_{z,\,\varepsilon \ge 0} \tfrac12 z^T H z + h^T z
///      + \tfrac12 \varepsilon^T S \varepsilon + \rho^T \varepsilon
///   \quad \text{s.t.} \quad
///   l_i - \varepsilon_i \le a_i^T z \le u_i + \varepsilon_i \; (i \in \mathcal{S}), \quad
///   l_j \le a_j^T z \le u_j \; (j \notin \mathcal{S}), \quad lb \le z \le ub,
/// @f]
/// with @f$ S = \mathrm{diag}(s) \succ 0 @f$ and @f$ \rho \ge 0 @f$. The thesis's (3.13) is the
/// case @f$ \rho = 0 @f$ (its free slack is non-negative at the optimum anyway). With
/// @f$ \rho_i @f$ larger than the multiplier of row i in the hard problem the penalty is exact:
/// the soft problem returns the hard solution whenever that one is feasible. The soft problem is
/// feasible whenever the hard rows and the simple bounds are.
///
/// Implementation: the problem above is the QP of DenseQpSolver in the variables
/// @f$ (z, \varepsilon) @f$ with Hessian blkdiag(H, S), built in a preallocated workspace. Each
/// soft row i is split into the rows @f$ a_i^T z + \varepsilon_i \ge l_i @f$ (at index i) and
/// @f$ a_i^T z - \varepsilon_i \le u_i @f$ (at index m + position of i in `rows`); the bounds
/// @f$ \varepsilon \ge 0 @f$ follow the bounds on z. SoftQpResult::active_set uses the indices of
/// this augmented problem (rows 0..m+ns-1, then bounds on z, then bounds on the slacks) and is
/// meant to be fed back as a warm start. Setup allocates; SetHessian and Solve do not.

#include <Eigen/Core>
#include <span>
#include <vector>

#include "epc/qp/dense_qp_solver.hpp"
#include "epc/qp/qp_types.hpp"

namespace epc {

/// Which rows are soft and what a violation costs.
struct SoftConstraintSettings {
  /// Indices of the rows of A that may be violated (distinct, in [0, m)).
  std::vector<int> rows;
  /// Quadratic weight s_i of every slack (the diagonal of S in (3.13)); > 0.
  double quadratic_weight = 1e4;
  /// Linear (exact L1) weight rho_i of every slack; >= 0.
  double linear_weight = 0.0;
  /// Optional per-row quadratic weights (size rows.size()); overrides quadratic_weight.
  Eigen::VectorXd quadratic_weights;
  /// Optional per-row linear weights (size rows.size()); overrides linear_weight.
  Eigen::VectorXd linear_weights;

  /// Throws std::invalid_argument naming the first invalid field.
  void Validate() const;
};

struct SoftQpResult {
  QpStatus status = QpStatus::kBadInput;
  /// Primal solution z (size n).
  Eigen::VectorXd z;
  /// Slack of each soft row, in the order of SoftConstraintSettings::rows (>= 0; rounding below
  /// zero is clipped).
  Eigen::VectorXd slack;
  /// Signed multipliers of the rows of A (size m), convention of qp_types.hpp; for a soft row
  /// this is the multiplier of its softened constraint.
  Eigen::VectorXd lambda;
  /// Signed multipliers of the simple bounds on z (size n).
  Eigen::VectorXd mu;
  /// Active set of the augmented problem (see the file comment), for warm starts.
  std::vector<ActiveConstraint> active_set;
  int iterations = 0;
  /// Objective including the slack penalty.
  double objective = 0.0;
};

class SoftQpSolver {
 public:
  using MatrixRef = DenseQpSolver::MatrixRef;
  using VectorRef = DenseQpSolver::VectorRef;

  SoftQpSolver() = default;
  /// Same as Setup(n, m, soft, settings).
  SoftQpSolver(int n, int m, const SoftConstraintSettings& soft, const QpSettings& settings = {});

  /// Allocates the workspace for n variables, m rows, and soft.rows.size() slacks.
  /// @throws std::invalid_argument on invalid sizes or settings, or a soft row outside [0, m).
  void Setup(int n, int m, const SoftConstraintSettings& soft, const QpSettings& settings = {});

  int num_variables() const { return n_; }
  int num_rows() const { return m_; }
  int num_slacks() const { return static_cast<int>(rows_.size()); }

  /// Factorises blkdiag(H, S) once; see DenseQpSolver::SetHessian.
  /// @throws std::invalid_argument if H is not n x n.
  bool SetHessian(const MatrixRef& H);

  /// Builds the augmented rows from A (m x n) once and hands them to DenseQpSolver::
  /// SetConstraints, for all following Solve(h, l, u, lb, ub) calls: the MPC's rows are fixed
  /// while its model is, so a step then copies and compares no matrix.
  /// @returns false (and later solves report kBadInput) if A has a non-finite entry.
  /// @throws std::invalid_argument if A is not m x n (0 x n or 0 x 0 when m == 0).
  bool SetConstraints(const MatrixRef& A);

  /// Solves with the Hessian of the last SetHessian and the rows of the last SetConstraints (or
  /// of the last Solve that passed A); other arguments as in the form with A.
  /// @throws std::invalid_argument on a size mismatch naming the argument, or if no rows were
  ///   set (m > 0).
  const SoftQpResult& Solve(const VectorRef& h, const VectorRef& l, const VectorRef& u,
                            const VectorRef& lb, const VectorRef& ub,
                            std::span<const ActiveConstraint> warm_start = {});

  /// Solves with the Hessian of the last SetHessian. Arguments as in DenseQpSolver::Solve (on the
  /// original, not augmented, problem); `warm_start` is a previous SoftQpResult::active_set.
  /// Builds the augmented rows from A at every call (SetConstraints and the form without A
  /// avoid that when A is fixed).
  /// @throws std::invalid_argument on a size mismatch naming the argument.
  const SoftQpResult& Solve(const VectorRef& h, const MatrixRef& A, const VectorRef& l,
                            const VectorRef& u, const VectorRef& lb, const VectorRef& ub,
                            std::span<const ActiveConstraint> warm_start = {});

  /// SetHessian(H) followed by Solve(h, ...).
  const SoftQpResult& Solve(const MatrixRef& H, const VectorRef& h, const MatrixRef& A,
                            const VectorRef& l, const VectorRef& u, const VectorRef& lb,
                            const VectorRef& ub, std::span<const ActiveConstraint> warm_start = {});

  const SoftQpResult& result() const { return result_; }

 private:
  void CheckA(const MatrixRef& A, const char* where) const;
  void FillRows(const MatrixRef& A);
  void FillVectors(const VectorRef& h, const VectorRef& l, const VectorRef& u, const VectorRef& lb,
                   const VectorRef& ub);
  const SoftQpResult& Unpack(const QpResult& inner);

  int n_ = 0;
  int m_ = 0;
  bool hessian_set_ = false;
  bool rows_set_ = false;
  std::vector<int> rows_;
  Eigen::VectorXd quadratic_weights_, linear_weights_;
  DenseQpSolver solver_;
  Eigen::MatrixXd H_aug_, A_aug_;
  Eigen::VectorXd h_aug_, l_aug_, u_aug_, lb_aug_, ub_aug_;
  SoftQpResult result_;
};

}  // namespace epc
