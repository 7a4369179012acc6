#pragma once
/// @file
/// An element of the NPE mapping @f$ \mathcal{M} @f$ (Sect. 3.1.2) and the bounded,
/// importance-ordered table that holds them.
///
/// An element is built about an NLP solution @f$ (x^*, u_{NL}) @f$ of (3.1): the local QP (3.6)-
/// (3.7) is the QP of the linearization along the NLP trajectory (time-varying @f$ A_k, B_k @f$,
/// TrajectoryQp), and for its active set @f$ a @f$ (one-sided rows in the numbering of (4.5),
/// ConstraintLayout) the KKT system (3.9)
/// @f[ \begin{bmatrix} \mathcal{H} & \Gamma_a^T \\ \Gamma_a & 0 \end{bmatrix}
///     \begin{bmatrix} \bar u \\ \lambda_a \end{bmatrix} =
///     \begin{bmatrix} -h(\bar x_0, r) \\ \gamma_a(\bar x_0) \end{bmatrix} @f]
/// is solved once for the affine dependence on @f$ \bar x_0 = x_0 - x^* @f$ and the stacked
/// absolute reference @f$ r = [r_1; \dots; r_N] @f$. This gives the law (3.10),
/// @f[ u = u_{NL} + \bar u = K_1 \bar x_0 + K_2 r + k_{ff}, \qquad
///     \lambda_a = L_1 \bar x_0 + L_2 r + l_{ff}, @f]
/// for the whole input sequence (mN rows; the command is its first m rows), with
/// @f$ k_{ff} = u_{NL} + \bar u(0, 0) @f$. Here @f$ K_2 @f$ acts on the absolute reference, so the
/// nominal-state shift @f$ \bar r = r - x^* @f$ of the thesis is folded into @f$ k_{ff} @f$.
///
/// The local QP's own KKT tests (3.4), (3.5) are evaluated by `LocalDualOk` / `LocalPrimalOk`
/// from the stored constraint data (rows of @f$ S\mathcal{B} @f$ and the bound offsets); the
/// nonlinear test (3.11) needs the model and lives in the controller (npe.hpp).
#include <Eigen/Core>
#include <vector>

#include "epc/controllers/epc/experience_database.hpp"
#include "epc/nlp/trajectory_qp.hpp"

namespace epc {

/// One local affine controller of NPE.
struct NpeElement {
  Eigen::VectorXd x_nominal;    ///< x* (the x0 of the NLP), size n
  Eigen::VectorXd u_nominal;    ///< u_NL, stacked, size mN
  std::vector<int> rows;        ///< active set a: sorted one-sided rows of (4.5)
  Eigen::MatrixXd K1;           ///< mN x n
  Eigen::MatrixXd K2;           ///< mN x nN
  Eigen::VectorXd k_ff;         ///< mN (includes u_NL)
  Eigen::MatrixXd L1;           ///< |a| x n
  Eigen::MatrixXd L2;           ///< |a| x nN
  Eigen::VectorXd l_ff;         ///< |a| (one-sided multipliers, >= 0 at optimality)
  Eigen::MatrixXd SB;           ///< |S|N x mN, state rows of the local QP
  Eigen::MatrixXd SAcal;        ///< |S|N x n, effect of xbar0 on the state rows
  Eigen::VectorXd state_lower;  ///< |S|N, x_lo - S x*_k (at xbar0 = 0)
  Eigen::VectorXd state_upper;  ///< |S|N, x_hi - S x*_k
  Eigen::VectorXd input_lower;  ///< mN, u_lo - u_NL
  Eigen::VectorXd input_upper;  ///< mN, u_hi - u_NL
  double importance = 0.0;      ///< last use (creation or hit), s
  double created = 0.0;         ///< s
  long hits = 0;                ///< times the element was applied
  long id = -1;                 ///< stable identifier (creation order within a controller)

  /// Number of active constraints |a|.
  int size() const { return static_cast<int>(rows.size()); }

  /// u (stacked, size mN) and the one-sided multipliers lambda_a of the law at (x0, r).
  void Evaluate(const Eigen::VectorXd& x0, const Eigen::VectorXd& reference_stacked,
                Eigen::VectorXd* u, Eigen::VectorXd* lambda_a) const;
  /// The same for a given deviation xbar0 = x0 - x*, into preallocated storage (u: mN,
  /// lambda_a: |a|); does not allocate.
  void EvaluateDeviation(const Eigen::VectorXd& xbar0, const Eigen::VectorXd& reference_stacked,
                         Eigen::Ref<Eigen::VectorXd> u, Eigen::Ref<Eigen::VectorXd> lambda_a) const;
  /// The two halves of EvaluateDeviation, u = K1 xbar0 + K2 r + k_ff and lambda_a = L1 xbar0 +
  /// L2 r + l_ff (3.10), apart (so that (3.4) can be tested before u is formed), for a reference
  /// given by its nonzero entries (`nonzero`: `count` indices into the stacked r, shared by every
  /// element of a query): the columns of K2 and L2 at zero entries are skipped. Does not
  /// allocate.
  void EvaluateInputsSparse(const Eigen::VectorXd& xbar0, const Eigen::VectorXd& reference_stacked,
                            const int* nonzero, int count, Eigen::Ref<Eigen::VectorXd> u) const;
  void EvaluateMultipliersSparse(const Eigen::VectorXd& xbar0,
                                 const Eigen::VectorXd& reference_stacked, const int* nonzero,
                                 int count, Eigen::Ref<Eigen::VectorXd> lambda_a) const;
  /// (3.4) for the local QP: every lambda_a >= -tolerance.
  bool LocalDualOk(const Eigen::Ref<const Eigen::VectorXd>& lambda_a, double tolerance) const;
  /// (3.5) for the local QP: Gamma ubar <= gamma(xbar0) + tolerance, with ubar = u - u_NL.
  bool LocalPrimalOk(const Eigen::VectorXd& x0, const Eigen::VectorXd& u, double tolerance) const;
  /// The same test (3.5) as LocalPrimalOk for the query: the input rows first (they need ubar
  /// only), then the state rows as one product S B ubar + S Acal xbar0 into `slack` (|S|N).
  /// `ubar` (mN) and `slack` are workspaces; does not allocate.
  bool LocalPrimalOkAt(const Eigen::VectorXd& xbar0, const Eigen::VectorXd& u, double tolerance,
                       Eigen::Ref<Eigen::VectorXd> ubar, Eigen::Ref<Eigen::VectorXd> slack) const;
  /// Signed multipliers of the NLP layout (sqp_solver.hpp) from lambda_a: state rows (|S|N) and
  /// inputs (mN), positive for an upper bound.
  void SignedMultipliers(const Eigen::Ref<const Eigen::VectorXd>& lambda_a, Eigen::VectorXd* state,
                         Eigen::VectorXd* input) const;
};

/// Builds an element from the local QP `tqp` about (x*, u_NL) for the active set `rows`.
/// `tqp` must come from TrajectoryQpBuilder::Condense and UpdateOffsets with x0 = x* and a zero
/// reference (so that `tqp.qp.h` is the constant term of h).
/// @returns false (and leaves `out` unspecified) if a row is invalid or the active constraints
///   are linearly dependent (the KKT matrix of (3.9) is singular).
bool BuildNpeElement(const TrajectoryQp& tqp, const ConstraintLayout& layout,
                     const Eigen::VectorXd& x_nominal, const Eigen::VectorXd& u_nominal,
                     const std::vector<int>& rows, NpeElement* out);

/// The bounded table of elements, ordered by decreasing importance (last use, Alg. 3.1 line 10).
/// A hit moves its element to the front; a new element enters at the front; when full, the least
/// important (last) element is evicted (Alg. 3.2 lines 5-6). `Touch` does not allocate.
class NpeTable {
 public:
  /// @throws std::invalid_argument if capacity < 1.
  explicit NpeTable(int capacity);
  /// Adds `element` at the front with importance `time`; evicts the last element when full.
  /// @returns true if an element was evicted.
  bool Insert(NpeElement element, double time);
  /// Records a hit of the element at `position`: importance = time, hits++, moved to the front.
  void Touch(int position, double time);
  void Clear() { elements_.clear(); }
  int size() const { return static_cast<int>(elements_.size()); }
  int capacity() const { return capacity_; }
  /// Element at `position` in importance order (0 = most important).
  const NpeElement& at(int position) const { return elements_[position]; }

 private:
  int capacity_;
  std::vector<NpeElement> elements_;
};

}  // namespace epc
