#pragma once
/// @file
/// The unconstrained optimum of the condensed QP (4.3) and its constraint values as one linear
/// map of the step's parameters, for fixed (A, B) and a reference held over the window.
///
/// The per-step work of an EPC query (Alg. 4.1 line 6) is the data its KKT tests share: the
/// unconstrained optimum @f$ u_0 = -\mathcal{H}^{-1} h @f$ and the constraint values at it. With
/// (A, B) fixed, @f$ h = \mathcal{B}^T\mathcal{Q}(c - \bar r) - \mathcal{R}\bar u @f$ and
/// @f$ c = \Phi \bar x_0 + \Psi \tilde c @f$ are linear in the parameters, and when every column of
/// the reference window is the same @f$ r @f$ (a set point; likewise the input target
/// @f$ \bar u = u_{\hat p} + u_r - u^* @f$), so are
/// @f[ y = \begin{bmatrix} \mathcal{S}\bar x(u_0) \\ u_0 \end{bmatrix}
///       = \begin{bmatrix} \mathcal{S}\mathcal{B} u_0 + \mathcal{S} c \\ u_0 \end{bmatrix}
///       = Y_x \bar x_0 + Y_\theta \theta, \qquad
///   \theta = [\tilde c;\; r - x^*;\; \bar u]. @f]
/// The state rows are the predicted states themselves, so they are compared with the problem's
/// bounds minus the nominal point (Bounds), which do not depend on the step: the differences
/// @f$ \gamma - \Gamma u_0 @f$ the KKT test reads are those of (4.3), where both sides carry
/// @f$ -\mathcal{S}c @f$. One step then costs one product with @f$ Y_x @f$ (@f$ n_p \times n @f$,
/// @f$ n_p = |S|N + mN @f$) plus, when @f$ \theta @f$ changed since the last step, one with
/// @f$ Y_\theta @f$; the general path (CondensedQpBuilder::UpdateOffsets, then
/// @f$ \mathcal{H}^{-1}h @f$ and @f$ \mathcal{S}\mathcal{B}u_0 @f$) costs
/// @f$ O(N n^2 + (mN)^2 + |S|N\,mN) @f$.
///
/// Build probes the builder's own offsets with unit parameters (the map is linear, so each
/// column is exact up to rounding), which keeps the map consistent with the builder by
/// construction; Start/Continue spread it over control steps. `Evaluate` does not allocate.

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "epc/mpc/condensed_qp.hpp"

namespace epc {

/// y(x0, c~, r, u-bar) of the file comment for one (A, B).
class UnconstrainedOptimumMap {
 public:
  /// Sizes from `problem` (allocates).
  explicit UnconstrainedOptimumMap(const MpcProblem& problem);

  /// Builds the map for the (A, B) of `data.model`: `qp` comes from `builder->Build` with that
  /// model and `llt` factorizes its H. Start + Continue over every column.
  /// @throws std::invalid_argument on size mismatches.
  void Build(CondensedQpBuilder* builder, const CondensedQp& qp,
             const Eigen::LLT<Eigen::MatrixXd>& llt, const MpcStepData& data);

  /// Starts a build for the (A, B), x* and u* of `data` (forgets the current map). Does not
  /// allocate after the first call.
  /// @throws std::invalid_argument on size mismatches.
  void Start(const MpcStepData& data);
  /// Computes up to `columns` more of the 3n + m columns (one offset update, one solve with H and
  /// one product with SB each), so that a control loop can spread the build over steps;
  /// arguments as in Build, for the model given to Start. Does not allocate.
  /// @returns true once every column is done (then built()).
  bool Continue(CondensedQpBuilder* builder, const CondensedQp& qp,
                const Eigen::LLT<Eigen::MatrixXd>& llt, int columns);

  /// Forgets the map (the model changed).
  void Invalidate() {
    built_ = false;
    block_valid_[0] = block_valid_[1] = block_valid_[2] = false;
  }
  bool built() const { return built_; }

  /// True if `data` has one reference column repeated over the window and, if it has an input
  /// reference, step offsets or step compensating inputs (MpcStepData), one column of each
  /// repeated too: the map has one c~ and one u-bar (theta), so per-step offsets that differ
  /// between steps take the general path (CondensedQpBuilder::UpdateOffsets).
  static bool IsSetPoint(const MpcStepData& data);
  /// True if the map is built and IsSetPoint(data).
  bool Applies(const MpcStepData& data) const { return built_ && IsSetPoint(data); }

  /// y for `data` (Applies must hold; sizes as in Build). The products with the three blocks of
  /// Y_theta (c~, r, u-bar) are kept while their block is unchanged: a set-point loop pays
  /// Y_x x0 only, an adaptive one (c~ every step) Y_x x0 and Y_c c~. Does not allocate.
  const Eigen::VectorXd& Evaluate(const MpcStepData& data);

  /// The bounds y is compared with: [g_x^- - S x*; u^lo - u*] and [g_x^+ - S x*; u^hi - u*],
  /// stacked as y (step-major, bounded components / inputs within a step). Allocates.
  static void Bounds(const MpcProblem& problem, const Eigen::VectorXd& x_nominal,
                     const Eigen::VectorXd& u_nominal, Eigen::VectorXd* lower,
                     Eigen::VectorXd* upper);

  /// Y_x (n_p x n) and Y_theta (n_p x (2n + m)), for tests.
  const Eigen::MatrixXd& state_map() const { return Yx_; }
  const Eigen::MatrixXd& parameter_map() const { return Ytheta_; }

 private:
  // theta of `data` into theta_ (input target as the builder forms it).
  void Parameters(const MpcStepData& data);

  int n_, m_, N_, nb_, np_;
  std::vector<int> bounded_;
  bool built_ = false;
  Eigen::MatrixXd Yx_, Ytheta_;
  Eigen::VectorXd theta_, theta_cached_, y_, x_bar0_;
  // Y_theta's block products [Y_c c~, Y_r r, Y_u u-bar] (n_p x 3), valid per block.
  Eigen::MatrixXd block_products_;
  bool block_valid_[3] = {false, false, false};
  // Build workspace: the unit data of the next column.
  int next_column_ = 0;
  AffineModel unit_model_;
  MpcStepData unit_;
  CondensedQp probe_qp_;
  Eigen::VectorXd u_probe_;
};

}  // namespace epc
