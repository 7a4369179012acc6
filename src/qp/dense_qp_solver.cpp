// The solve path must not allocate; with EIGEN_RUNTIME_NO_MALLOC Eigen asserts (in debug builds)
// if anything in this file reaches its allocator while allocation is disabled.
#define EIGEN_RUNTIME_NO_MALLOC

#include "epc/qp/dense_qp_solver.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "epc/core/check.hpp"

namespace epc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// A Cholesky pivot L_jj^2 below this times max_i H_ii means H is not numerically positive definite.
constexpr double kMinRelativePivot = 1e-14;
constexpr double kSymmetryTolerance = 1e-9;
constexpr double kEpsilon = std::numeric_limits<double>::epsilon();
// Multiplies the error estimate kappa eps |z| of the consistency test of dependent equalities.
constexpr double kConsistencySafety = 10.0;
// Largest condition number kappa_1 = |H|_1 |H^-1|_1 of the factorised H for which z0 comes from
// the explicit inverse. Both formulas have the rounding bound gamma_n |J0| |J0'| |h| (and beta is
// measured for the one in use), but nearly degenerate problems are sensitive to any perturbation:
// with the inverse, one of the 60 problems of FinalCheckCatchesAnInaccurateActiveRow (kappa_1
// 1.1e9) was reported solved 1e-8 outside the primal tolerance by an independent check. The
// closed-loop MPC Hessians measured (kappa_1 3e2 to 1.7e8) stay on the fast path; larger ones
// keep the two products (the same answers, slower).
constexpr double kMaxConditionForInverse = 4e8;

double NowSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Applies the reflection [c s; s -c] to the pair (x, y): x <- c x + s y, y <- s x - c y.
// Givens-type updates written as a symmetric reflection, as in Goldfarb-Idnani's paper.
inline void Reflect(double* x, double* y, int size, double c, double s) {
  for (int i = 0; i < size; ++i) {
    const double t1 = x[i];
    const double t2 = y[i];
    x[i] = c * t1 + s * t2;
    y[i] = s * t1 - c * t2;
  }
}

// Rotation (c, s) taking (a, b) to (hyp, 0), with hyp = sqrt(a^2 + b^2) computed without
// underflow or overflow of the squares. A kept factorisation is full of rounding-level entries
// (1e-170 and below where a fresh one has exact zeros): with a = 0 and b = 1e-169, a^2 + b^2
// underflows to 0 and a plain sqrt gives c = 0/0.
// Squares of magnitudes in [kSmall, kLarge] are normal numbers.
constexpr double kSmall = 1e-150;
constexpr double kLarge = 1e150;

inline double Rotation(double a, double b, double* c, double* s) {
  const double h2 = a * a + b * b;
  const double hyp =
      h2 > kSmall * kSmall && h2 < kLarge * kLarge ? std::sqrt(h2) : std::hypot(a, b);
  *c = a / hyp;
  *s = b / hyp;
  return hyp;
}

}  // namespace

DenseQpSolver::DenseQpSolver(int n, int m, const QpSettings& settings) { Setup(n, m, settings); }

void DenseQpSolver::Setup(int n, int m, const QpSettings& settings) {
  EPC_CHECK(n >= 1, "DenseQpSolver::Setup: n (number of variables) must be >= 1, got " << n);
  EPC_CHECK(m >= 0, "DenseQpSolver::Setup: m (number of rows of A) must be >= 0, got " << m);
  settings.Validate();
  ReleaseWorkspace();
  AllocateWorkspace(n, m);
  // Only a complete workspace makes the solver usable (a failed allocation above leaves it empty).
  settings_ = settings;
  n_ = n;
  m_ = m;
  q_ = 0;
  q_eq_ = 0;
  factorization_valid_ = false;
  range_kept_ = false;
  bounds_kept_ = false;
  j_is_j0_ = false;
  hessian_state_ = HessianState::kUnset;
  // With no rows there is nothing to set.
  constraints_state_ = m == 0 ? ConstraintsState::kOk : ConstraintsState::kUnset;
}

void DenseQpSolver::ReleaseWorkspace() {
  // Eigen 3.4 frees a matrix's block before allocating its new one and keeps the freed pointer
  // when that allocation throws (core/failsafe_eigen.hpp): resizing the old workspace in place
  // would leave a double free behind a std::bad_alloc. Empty storage has nothing to free, so
  // everything is emptied first and then allocated at its final size.
  n_ = 0;
  m_ = 0;
  hessian_state_ = HessianState::kUnset;
  constraints_state_ = ConstraintsState::kUnset;
  factorization_valid_ = false;
  range_kept_ = false;
  bounds_kept_ = false;
  free_.clear();
  free_pos_.clear();
  f_ = 0;
  for (Eigen::MatrixXd* matrix : {&H_, &J0_, &H_inv_, &J_, &R_, &A_, &At_, &Y_, &Lg_, &Jf_}) {
    matrix->resize(0, 0);
  }
  for (Eigen::VectorXd* vector :
       {&Az_,     &inv_norm_,    &rank_weight_, &lo_, &up_, &z0_,     &z_,   &d_,
        &z_step_, &r_,           &u_,           &w_,  &hw_, &z_prev_, &hz_,  &g_,
        &h_prox_, &prox_center_, &var_scale_,   &Dg_, &dW_, &lam_,    &lg_w_}) {
    vector->resize(0);
  }
  llt_.compute(Eigen::MatrixXd(0, 0));  // frees its factor; computing an empty one allocates none
  result_ = QpResult{};
}

void DenseQpSolver::AllocateWorkspace(int n, int m) {
  const int nc = n + m;
  H_.setZero(n, n);
  llt_.compute(Eigen::MatrixXd::Identity(n, n));
  J0_.setZero(n, n);
  H_inv_.setZero(n, n);
  J_.setZero(n, n);
  R_.setZero(n, n);
  A_.setZero(m, n);
  At_.setZero(n, m);
  Y_.setZero(n, m);
  Lg_.setZero(n, n);
  Jf_.setZero(n, n);
  free_.assign(n, 0);
  free_pos_.assign(n, -1);
  f_ = 0;
  Dg_.setZero(n);
  dW_.setZero(n);
  lam_.setZero(n);
  lg_w_.setZero(n);
  Az_.setZero(m);
  inv_norm_.setZero(m);
  row_len_.assign(m, 0);
  rank_weight_.setZero(m + n);
  weights_ = Weights::kNone;
  changed_since_solve_ = true;
  lo_.setZero(nc);
  up_.setZero(nc);
  z0_.setZero(n);
  var_scale_.setOnes(n);
  z_.setZero(n);
  d_.setZero(n);
  z_step_.setZero(n);
  r_.setZero(n);
  u_.setZero(n);
  w_.setZero(n);
  hw_.setZero(n);
  z_prev_.setZero(n);
  hz_.setZero(n);
  g_.setZero(n);
  h_prox_.setZero(n);
  prox_center_.setZero(n);
  refactor_start_.clear();
  refactor_start_.reserve(n);
  rho_ = 0.0;
  condition_estimate_ = 1.0;
  unconstrained_residual_bound_ = kInf;
  kind_.assign(nc, Kind::kFree);
  state_.assign(nc, 0);
  want_.assign(nc, 0);
  col_len_.assign(n, n);
  active_.assign(n, 0);
  sign_.assign(n, 0);
  result_ = QpResult{};
  result_.z.setZero(n);
  result_.lambda.setZero(m);
  result_.mu.setZero(n);
  result_.ray_lambda.setZero(m);
  result_.ray_mu.setZero(n);
  result_.active_set.reserve(n);
}

void DenseQpSolver::set_settings(const QpSettings& settings) {
  settings.Validate();
  settings_ = settings;
}

bool DenseQpSolver::SetHessian(const MatrixRef& H) {
  EPC_CHECK(n_ > 0, "DenseQpSolver::SetHessian: call Setup(n, m) first");
  EPC_CHECK(H.rows() == n_ && H.cols() == n_, "DenseQpSolver::SetHessian: H must be "
                                                  << n_ << "x" << n_ << ", got " << H.rows() << "x"
                                                  << H.cols());
  if (hessian_state_ == HessianState::kOk && H == H_) return true;  // factor still valid
  hessian_state_ = HessianState::kBad;
  unconstrained_residual_bound_ = kInf;
  factorization_valid_ = false;
  range_kept_ = false;
  bounds_kept_ = false;
  weights_ = Weights::kNone;
  changed_since_solve_ = true;
  if (!H.allFinite()) return false;
  const double scale = H.cwiseAbs().maxCoeff();
  const bool proximal_allowed = settings_.proximal != QpProximal::kOff;
  if (!(scale > 0.0) && !proximal_allowed) return false;
  for (int j = 0; j < n_; ++j) {
    for (int i = j + 1; i < n_; ++i) {
      if (std::abs(H(i, j) - H(j, i)) > kSymmetryTolerance * scale) return false;
    }
  }
  H_ = H;
  rho_ = 0.0;
  const double max_diag = H_.diagonal().maxCoeff();
  // A negative diagonal entry is indefinite; a (numerically) zero one singular, found in O(n)
  // before a factorisation that would fail or be useless (the early refusal of issue 27, item 5).
  if (H_.diagonal().minCoeff() < 0.0) return false;
  // Relative to the largest entry, unless equilibrated: then only an exact zero has no scale.
  const double smallest_allowed = settings_.equilibrate ? 0.0 : kMinRelativePivot * max_diag;
  const bool zero_diagonal = !(H_.diagonal().minCoeff() > smallest_allowed);
  bool singular = zero_diagonal || settings_.proximal == QpProximal::kOn;
  if (!singular) {
    singular = !FactorizeHessian(0.0, max_diag);
  }
  if (singular) {
    if (!proximal_allowed) return false;
    // H + rho I with rho relative to H's scale; an indefinite H (an eigenvalue below -rho) still
    // fails here.
    rho_ = settings_.proximal_rho * (max_diag > 0.0 ? max_diag : 1.0);
    if (!FactorizeHessian(rho_, max_diag + rho_)) return false;
  }
  hessian_state_ = HessianState::kOk;
  return true;
}

void DenseQpSolver::ComputeVariableScaling(double shift) {
  // d_j = 1 / sqrt(H_jj + shift) rounded to a power of two, so that D (H + shift I) D has a
  // diagonal in [1/2, 2) and the scaling itself is exact. For a positive semidefinite matrix
  // |M_ij| <= sqrt(M_ii M_jj), so this is also the fixed point of Ruiz's equilibration of its
  // rows. A zero diagonal entry (no curvature to scale by) keeps d_j = 1.
  for (int j = 0; j < n_; ++j) {
    const double diagonal = H_(j, j) + shift;
    var_scale_[j] = diagonal > 0.0 ? std::exp2(-std::round(0.5 * std::log2(diagonal))) : 1.0;
  }
}

bool DenseQpSolver::FactorizeHessian(double shift, double max_diag) {
  if (settings_.equilibrate) {
    // Factorise D (H + shift I) D = L~ L~'; then J0 = D L~^-T is still upper triangular and
    // J0' (H + shift I) J0 = I, so nothing downstream changes but the accuracy of the factor.
    ComputeVariableScaling(shift);
    const auto D = var_scale_.asDiagonal();
    if (shift > 0.0) {
      llt_.compute(D * (H_ + shift * Eigen::MatrixXd::Identity(n_, n_)) * D);
    } else {
      llt_.compute(D * H_ * D);
    }
    max_diag = 0.0;
    for (int j = 0; j < n_; ++j) {
      max_diag = std::max(max_diag, (H_(j, j) + shift) * var_scale_[j] * var_scale_[j]);
    }
  } else if (shift > 0.0) {
    llt_.compute(H_ + shift * Eigen::MatrixXd::Identity(n_, n_));
  } else {
    llt_.compute(H_);
  }
  if (llt_.info() != Eigen::Success) return false;
  const auto& L = llt_.matrixLLT();
  double min_pivot = kInf;
  double max_pivot = 0.0;
  for (int j = 0; j < n_; ++j) {
    const double pivot = L(j, j) * L(j, j);
    if (!(pivot > kMinRelativePivot * max_diag)) return false;
    min_pivot = std::min(min_pivot, pivot);
    max_pivot = std::max(max_pivot, pivot);
  }
  // A lower bound on cond(H) from the pivots, for the consistency test of dependent equalities.
  condition_estimate_ = max_pivot / min_pivot;
  // J0 = L^-T = U^-1 with U = L' upper triangular: back substitution column by column.
  J0_.setIdentity();
  llt_.matrixU().solveInPlace(J0_);
  if (settings_.equilibrate) J0_.array().colwise() *= var_scale_.array();
  j_is_j0_ = false;
  if (!J0_.allFinite()) return false;
  // (H + shift I)^-1 = J0 J0', kept whole and exactly symmetric: every solve's z0 is then one
  // plain product instead of two triangular ones (half the operations, and Eigen's triangular
  // kernels are slower per operation at the sizes of an MPC); above kMaxConditionForInverse the
  // two products stay.
  H_inv_.noalias() = J0_.triangularView<Eigen::Upper>() * J0_.transpose();
  H_inv_.triangularView<Eigen::StrictlyLower>() = H_inv_.transpose();
  double norm_h = 0.0;  // |H + shift I|_1 and |(H + shift I)^-1|_1, column sums
  double norm_inv = 0.0;
  for (int j = 0; j < n_; ++j) {
    norm_h = std::max(norm_h, H_.col(j).cwiseAbs().sum() + shift);
    norm_inv = std::max(norm_inv, H_inv_.col(j).cwiseAbs().sum());
  }
  z0_from_inverse_ = norm_h * norm_inv <= kMaxConditionForInverse;  // false if not finite
  unconstrained_residual_bound_ = kInf;
  if (shift == 0.0) MeasureUnconstrainedAccuracy();
  return true;
}

bool DenseQpSolver::SetConstraints(const MatrixRef& A) {
  EPC_CHECK(n_ > 0, "DenseQpSolver::SetConstraints: call Setup(n, m) first");
  EPC_CHECK(A.rows() == m_ && (A.cols() == n_ || (m_ == 0 && A.cols() == 0)),
            "DenseQpSolver::SetConstraints: A must be " << m_ << "x" << n_ << ", got " << A.rows()
                                                        << "x" << A.cols());
  const bool ok = StoreConstraints(A);
  // Rows set explicitly are meant to stay: the dual weights are worth their O(m n^2) now.
  if (ok && hessian_state_ == HessianState::kOk && weights_ != Weights::kDual) {
    UpdateWeights(Weights::kDual);
  }
  return ok;
}

void DenseQpSolver::UpdateWeights(Weights weights) {
  if (weights == Weights::kDual) {
    // 1 / sqrt(n_k' H^-1 n_k) = 1 / |J0' n_k|, J0 = L^-T upper triangular.
    for (int k = 0; k < m_; ++k) {
      hw_.noalias() = J0_.triangularView<Eigen::Upper>().transpose() * At_.col(k);
      const double norm = hw_.norm();
      rank_weight_[k] = norm > 0.0 ? 1.0 / norm : 0.0;
    }
    for (int j = 0; j < n_; ++j) rank_weight_[m_ + j] = 1.0 / J0_.row(j).tail(n_ - j).norm();
    if (z0_from_inverse_ && rho_ == 0.0) FormRangeSpaceDirections();
  } else {
    rank_weight_.head(m_) = inv_norm_;
    rank_weight_.tail(n_).setOnes();
  }
  weights_ = weights;
}

bool DenseQpSolver::StoreConstraints(const MatrixRef& A) {
  if (m_ == 0) return true;
  if (constraints_state_ == ConstraintsState::kOk && A == A_) return true;  // kept as is
  constraints_state_ = ConstraintsState::kBad;
  factorization_valid_ = false;
  range_kept_ = false;
  bounds_kept_ = false;
  weights_ = Weights::kNone;
  changed_since_solve_ = true;
  if (!A.allFinite()) return false;
  A_ = A;
  At_.noalias() = A.transpose();
  for (int k = 0; k < m_; ++k) {
    const double norm = At_.col(k).norm();
    inv_norm_[k] = norm > 0.0 ? 1.0 / norm : 0.0;  // 0 marks a zero row
    int len = n_;
    while (len > 0 && At_(len - 1, k) == 0.0) --len;
    row_len_[k] = len;
  }
  constraints_state_ = ConstraintsState::kOk;
  return true;
}

const QpResult& DenseQpSolver::Solve(const MatrixRef& H, const VectorRef& h, const MatrixRef& A,
                                     const VectorRef& l, const VectorRef& u, const VectorRef& lb,
                                     const VectorRef& ub,
                                     std::span<const ActiveConstraint> warm_start) {
  SetHessian(H);
  return Solve(h, A, l, u, lb, ub, warm_start);
}

void DenseQpSolver::CheckSizes(const VectorRef& h, const VectorRef& l, const VectorRef& u,
                               const VectorRef& lb, const VectorRef& ub) const {
  EPC_CHECK(n_ > 0, "DenseQpSolver::Solve: call Setup(n, m) first");
  EPC_CHECK(hessian_set(), "DenseQpSolver::Solve: call SetHessian(H) or pass H");
  EPC_CHECK(h.size() == n_,
            "DenseQpSolver::Solve: h must have size " << n_ << ", got " << h.size());
  EPC_CHECK(l.size() == m_,
            "DenseQpSolver::Solve: l must have size " << m_ << ", got " << l.size());
  EPC_CHECK(u.size() == m_,
            "DenseQpSolver::Solve: u must have size " << m_ << ", got " << u.size());
  EPC_CHECK(lb.size() == n_ || lb.size() == 0, "DenseQpSolver::Solve: lb must have size "
                                                   << n_ << " (or 0 for none), got " << lb.size());
  EPC_CHECK(ub.size() == n_ || ub.size() == 0, "DenseQpSolver::Solve: ub must have size "
                                                   << n_ << " (or 0 for none), got " << ub.size());
}

bool DenseQpSolver::Classify(const VectorRef& l, const VectorRef& u, const VectorRef& lb,
                             const VectorRef& ub, int* num_equalities) {
  // The bounds are copied as whole vectors, then one branch-light pass sorts the constraints:
  // this runs at every solve, also at the unconstrained steps that make up most of a closed loop.
  const double tol = settings_.primal_tolerance;
  lo_.head(m_) = l;
  up_.head(m_) = u;
  if (lb.size() > 0) {
    lo_.tail(n_) = lb;
  } else {
    lo_.tail(n_).setConstant(-kInf);
  }
  if (ub.size() > 0) {
    up_.tail(n_) = ub;
  } else {
    up_.tail(n_).setConstant(kInf);
  }
  std::fill(state_.begin(), state_.end(), 0);
  constrained_rows_ = 0;
  for (int k = 0; k < m_ + n_; ++k) {
    const double lo = lo_[k];
    const double up = up_[k];
    if (lo > up || lo == kInf || up == -kInf) {
      result_.infeasible_constraint = k;  // no single-multiplier certificate: the bounds cross
      return false;
    }
    Kind kind = lo == up ? Kind::kEquality : Kind::kInequality;
    if (lo == -kInf && up == kInf) {
      kind = Kind::kFree;
    } else if (k < m_ && inv_norm_[k] == 0.0) {
      // A zero row: 0 must lie in [l, u]; its own multiplier is the certificate if not.
      if (lo > tol || up < -tol) {
        result_.ray_lambda.setZero();
        result_.ray_mu.setZero();
        result_.ray_lambda[k] = lo > tol ? -1.0 : 1.0;
        result_.has_certificate = true;
        result_.infeasible_constraint = k;
        return false;
      }
      kind = Kind::kFree;
    }
    kind_[k] = kind;
    if (kind == Kind::kEquality) ++*num_equalities;
    if (k < m_ && kind != Kind::kFree) ++constrained_rows_;
  }
  return true;
}

double DenseQpSolver::RowDot(int k, const Eigen::VectorXd& x) const {
  if (k >= m_) return x[k - m_];
  const int len = row_len_[k];
  return At_.col(k).head(len).dot(x.head(len));
}

void DenseQpSolver::ComputeAz() {
  // Row by row over each row's support: a condensed MPC's state rows depend only on the inputs up
  // to their time step, so about half of A is trailing zeros that a full product would multiply.
  for (int k = 0; k < m_; ++k) {
    const int len = row_len_[k];
    Az_[k] = At_.col(k).head(len).dot(z_.head(len));
  }
}

double DenseQpSolver::Slack(int k, int sign) const {
  const double ax = RowDot(k, z_);
  return sign > 0 ? ax - lo_[k] : up_[k] - ax;
}

void DenseQpSolver::ComputeD(int k, int sign) {
  if (k < m_) {
    // Only the leading rows of J_ meet the support of a_k.
    const int len = row_len_[k];
    d_.noalias() = J_.topRows(len).transpose() * At_.col(k).head(len);
    if (sign < 0) d_ = -d_;
  } else {
    const int j = k - m_;
    if (sign > 0) {
      d_ = J_.row(j).transpose();
    } else {
      d_ = -J_.row(j).transpose();
    }
  }
}

bool DenseQpSolver::DIsDependent() const {
  const double tol = settings_.dependency_tolerance;
  const double d2 = d_.tail(n_ - q_).squaredNorm();
  return d2 <= tol * tol * d_.squaredNorm();
}

void DenseQpSolver::ResetJ() {
  if (j_is_j0_) return;  // e.g. after a solve that activated nothing
  j_is_j0_ = true;
  J_ = J0_;
  for (int c = 0; c < n_; ++c) col_len_[c] = c + 1;  // L^-T is upper triangular
}

void DenseQpSolver::ReflectColumns(int a, int b, double c, double s) {
  // Only the leading rows that can be nonzero in either column take part.
  j_is_j0_ = false;
  const int len = std::max(col_len_[a], col_len_[b]);
  col_len_[a] = col_len_[b] = len;
  Reflect(J_.col(a).data(), J_.col(b).data(), len, c, s);
}

void DenseQpSolver::AppendColumn(int k, int sign, double multiplier, const Eigen::VectorXd* J2d2) {
  EPC_ASSERT(q_ < n_);
  j_is_j0_ = false;
  // One Householder reflection P = I - v v' / (alpha (alpha + |t_0|)), v = t + sigma e_0, maps the
  // tail t = d(q .. n-1) to -sigma e_0 (sigma = sign(t_0) |t|); J_2 <- J_2 P costs one rank-1
  // update, about a third of the work of the n - q - 1 Givens reflections of the paper, and
  // J_2 v = J_2 t + sigma J_2 e_0 reuses the primal step J_2 t when the caller has it.
  const int q = q_;
  const int tail = n_ - q;
  auto t = d_.tail(tail);
  if (tail > 1 && t.tail(tail - 1).cwiseAbs().maxCoeff() > 0.0) {
    // P depends only on the direction of t: a tail whose squares underflow or overflow (the
    // rounding-level entries of a kept factorisation, see Rotation) is scaled first.
    double scale = 1.0;
    double alpha2 = t.squaredNorm();
    if (!(alpha2 > kSmall * kSmall && alpha2 < kLarge * kLarge)) {
      scale = t.cwiseAbs().maxCoeff();
      t /= scale;
      alpha2 = t.squaredNorm();
      J2d2 = nullptr;  // J_2 t of the unscaled t
    }
    const double alpha = std::sqrt(alpha2);
    const double t0 = t[0];
    const double sigma = t0 >= 0.0 ? alpha : -alpha;
    const double beta = 1.0 / (alpha * (alpha + std::abs(t0)));
    // Columns with v_c == 0 are left alone; the others share the longest nonzero length.
    int len = col_len_[q];
    for (int c = 1; c < tail; ++c) {
      if (t[c] != 0.0) len = std::max(len, col_len_[q + c]);
    }
    auto w = hw_.head(len);
    if (J2d2 != nullptr) {
      w = J2d2->head(len);
    } else {
      w.setZero();
      for (int c = 0; c < tail; ++c) {
        if (t[c] != 0.0) w.noalias() += t[c] * J_.col(q + c).head(len);
      }
    }
    w.noalias() += sigma * J_.col(q).head(len);
    t[0] += sigma;  // t is now v
    for (int c = 0; c < tail; ++c) {
      if (t[c] == 0.0) continue;
      J_.col(q + c).head(len).noalias() -= (beta * t[c]) * w;
      col_len_[q + c] = len;
    }
    // P t = -sigma e_0; column q is negated when sigma > 0, so that R keeps a positive diagonal.
    if (sigma > 0.0) J_.col(q).head(len) = -J_.col(q).head(len);
    t[0] = alpha * scale;
    t.tail(tail - 1).setZero();
  } else if (t[0] < 0.0) {
    J_.col(q) = -J_.col(q);
    t[0] = -t[0];
  }
  R_.col(q).head(q + 1) = d_.head(q + 1);
  active_[q] = k;
  sign_[q] = static_cast<signed char>(sign);
  u_[q] = multiplier;
  state_[k] = static_cast<signed char>(sign);
  ++q_;
}

void DenseQpSolver::DeleteColumn(int pos, bool rotate_d) {
  EPC_ASSERT(pos >= q_eq_ && pos < q_);
  state_[active_[pos]] = 0;
  for (int i = pos; i < q_ - 1; ++i) {
    active_[i] = active_[i + 1];
    sign_[i] = sign_[i + 1];
    u_[i] = u_[i + 1];
    R_.col(i).head(i + 2) = R_.col(i + 1).head(i + 2);
  }
  --q_;
  // R is now upper Hessenberg from column pos on; reflections on rows (i, i+1) restore it.
  for (int i = pos; i < q_; ++i) {
    const double a = R_(i, i);
    const double b = R_(i + 1, i);
    if (b == 0.0) continue;
    double c;
    double s;
    const double hyp = Rotation(a, b, &c, &s);
    R_(i, i) = hyp;
    R_(i + 1, i) = 0.0;
    for (int col = i + 1; col < q_; ++col) {
      const double t1 = R_(i, col);
      const double t2 = R_(i + 1, col);
      R_(i, col) = c * t1 + s * t2;
      R_(i + 1, col) = s * t1 - c * t2;
    }
    ReflectColumns(i, i + 1, c, s);
    if (rotate_d) {
      const double t1 = d_[i];
      const double t2 = d_[i + 1];
      d_[i] = c * t1 + s * t2;
      d_[i + 1] = s * t1 - c * t2;
    }
  }
}

void DenseQpSolver::SolveR(Eigen::Ref<Eigen::VectorXd> v) const {
  // Back substitution by columns (an axpy per column): for the q of an MPC's active set (tens)
  // this is faster than Eigen's blocked triangular solve, whose panels and inner products are
  // sized for larger systems.
  const int q = static_cast<int>(v.size());
  for (int i = q - 1; i >= 0; --i) {
    v[i] /= R_(i, i);
    if (i > 0) v.head(i).noalias() -= v[i] * R_.col(i).head(i);
  }
}

void DenseQpSolver::SolveRTransposed(Eigen::Ref<Eigen::VectorXd> v) const {
  // Forward substitution with R' (lower): an inner product with column i of R per entry.
  const int q = static_cast<int>(v.size());
  for (int i = 0; i < q; ++i) {
    v[i] = (v[i] - R_.col(i).head(i).dot(v.head(i))) / R_(i, i);
  }
}

void DenseQpSolver::SolveEqualityQp() {
  // With N the active normals (n_i'z >= b_i), L^-1 N = Q1 R and J1 = L^-T Q1:
  //   z = z0 + J1 R^-T (b - N' z0),   u = R^-1 R^-T (b - N' z0).
  const int q = q_;
  if (q == 0) {
    z_ = z0_;
    return;
  }
  for (int i = 0; i < q; ++i) {
    const int k = active_[i];
    const double bound = sign_[i] > 0 ? lo_[k] : up_[k];
    w_[i] = sign_[i] * (bound - RowDot(k, z0_));
  }
  auto w = w_.head(q);
  SolveRTransposed(w);
  z_ = z0_;
  z_.noalias() += J_.leftCols(q) * w;
  auto uq = u_.head(q);
  uq = w;
  SolveR(uq);
}

bool DenseQpSolver::TimeUp(double start_seconds) const {
  return settings_.time_limit_s > 0.0 && NowSeconds() - start_seconds > settings_.time_limit_s;
}

std::optional<QpStatus> DenseQpSolver::LimitReached(double start_seconds) const {
  if (result_.iterations >= settings_.max_iterations) return QpStatus::kIterationLimit;
  if (result_.iterations % settings_.time_check_interval == 0 && TimeUp(start_seconds)) {
    return QpStatus::kTimeLimit;
  }
  return std::nullopt;
}

DenseQpSolver::IterationOutcome DenseQpSolver::AsOutcome(QpStatus limit) {
  return limit == QpStatus::kTimeLimit ? IterationOutcome::kTimeLimit
                                       : IterationOutcome::kIterationLimit;
}

const QpResult& DenseQpSolver::Solve(const VectorRef& h, const MatrixRef& A, const VectorRef& l,
                                     const VectorRef& u, const VectorRef& lb, const VectorRef& ub,
                                     std::span<const ActiveConstraint> warm_start) {
  EPC_CHECK(n_ > 0, "DenseQpSolver::Solve: call Setup(n, m) first");
  EPC_CHECK(A.rows() == m_ && (A.cols() == n_ || (m_ == 0 && A.cols() == 0)),
            "DenseQpSolver::Solve: A must be " << m_ << "x" << n_ << ", got " << A.rows() << "x"
                                               << A.cols());
  StoreConstraints(A);  // a comparison only when A is the one already set
  return Solve(h, l, u, lb, ub, warm_start);
}

const QpResult& DenseQpSolver::Solve(const VectorRef& h, const VectorRef& l, const VectorRef& u,
                                     const VectorRef& lb, const VectorRef& ub,
                                     std::span<const ActiveConstraint> warm_start) {
  CheckSizes(h, l, u, lb, ub);
  EPC_CHECK(constraints_state_ != ConstraintsState::kUnset,
            "DenseQpSolver::Solve: call SetConstraints(A) or pass A");
  const double start = settings_.time_limit_s > 0.0 ? NowSeconds() : 0.0;
  result_.iterations = 0;
  result_.proximal_iterations = 0;
  result_.refactorizations = 0;
  result_.refinements = 0;
  result_.has_certificate = false;
  result_.infeasible_constraint = -1;
  result_.range_space = false;
  result_.eliminated_bounds = false;
  // The factorisation of the previous solve depends only on H and the normals of its active set,
  // which SetHessian and SetConstraints keep unless H or A change; a warm start edits it to the
  // requested active set instead of factorising that set again (the closed-loop case: the active
  // set moves by a few constraints per step).
  const bool reuse = factorization_valid_ && !warm_start.empty() && q_eq_ == 0;
  const bool keep_range_space = range_kept_ && !warm_start.empty();
  const bool keep_bounds = bounds_kept_ && !warm_start.empty();
  factorization_valid_ = false;
  range_kept_ = false;
  bounds_kept_ = false;
  if (!reuse && !keep_range_space && !keep_bounds) q_ = 0;
  q_eq_ = 0;
  if (hessian_state_ != HessianState::kOk || constraints_state_ != ConstraintsState::kOk ||
      !h.allFinite() || l.hasNaN() || u.hasNaN() || lb.hasNaN() || ub.hasNaN()) {
    return Finish(QpStatus::kBadInput, h);
  }
  // The dual weights once H and A have been seen unchanged from one solve to the next (a caller
  // that changes A at every solve does not pay O(m n^2) per solve); the row norms until then.
  if (weights_ != Weights::kDual) {
    if (!changed_since_solve_) {
      UpdateWeights(Weights::kDual);
    } else if (weights_ == Weights::kNone) {
      UpdateWeights(Weights::kRowNorm);
    }
  }
  changed_since_solve_ = false;
  num_equalities_ = 0;
  if (!Classify(l, u, lb, ub, &num_equalities_)) {
    q_ = 0;  // no active set to report
    return Finish(QpStatus::kInfeasible, h);
  }
  const DualStart how = reuse && num_equalities_ == 0 ? DualStart::kEditKept : DualStart::kFresh;
  QpStatus status;
  if (rho_ > 0.0) {
    status = SolveProximal(h, warm_start, how, start);
  } else if (RangeSpaceApplies() && RangeSpaceIsCheaper(warm_start)) {
    status = FinishFirstPath(RunRangeSpace(h, warm_start, keep_range_space, start), h, warm_start,
                             &range_kept_, &result_.range_space, start);
  } else if (BoundEliminationApplies(warm_start)) {
    status = FinishFirstPath(RunBoundElimination(h, warm_start, keep_bounds, start), h, warm_start,
                             &bounds_kept_, &result_.eliminated_bounds, start);
  } else {
    status = SolveChecked(h, warm_start, how, start);
  }
  return Finish(status, h);
}

QpStatus DenseQpSolver::SolveChecked(const VectorRef& h,
                                     std::span<const ActiveConstraint> warm_start, DualStart how,
                                     double start) {
  QpStatus status = RunDualMethod(h, warm_start, how, start);
  for (;;) {
    if (status == QpStatus::kSolved) {
      if (PassesFinalCheck(h)) return status;
    } else if (!(status == QpStatus::kInaccurate && unproven_infeasibility_)) {
      return status;
    }
    if (result_.refactorizations >= settings_.max_refactorizations) {
      return GiveUpInaccurate(h);
    }
    // The factorisation drifted (or was inaccurate from the start), or a dependent constraint
    // looked violated only by the error of z on W: factorise the active set afresh and let the
    // dual method continue from the equality-constrained optimum on it, refined to rounding.
    RestartFresh(h, start, &status);
  }
}

QpStatus DenseQpSolver::FinishFirstPath(IterationOutcome outcome, const VectorRef& h,
                                        std::span<const ActiveConstraint> warm_start, bool* kept,
                                        bool* answered, double start) {
  switch (outcome) {
    case IterationOutcome::kSolved:
      if (PassesFinalCheck(h)) {
        *answered = true;
        *kept = true;
        return QpStatus::kSolved;
      }
      break;
    case IterationOutcome::kIterationLimit:
      return QpStatus::kIterationLimit;
    case IterationOutcome::kTimeLimit:
      return QpStatus::kTimeLimit;
    case IterationOutcome::kHandOver:
      break;
    case IterationOutcome::kRowNeeded:
      return SolveChecked(h, refactor_start_, DualStart::kFresh, start);
  }
  // A constraint (nearly) dependent on W, a direction lost to cancellation, or an answer that
  // missed the final check: the Goldfarb-Idnani factorisation takes over from the warm start,
  // with its own refinement, certificates and refactorisations.
  return SolveChecked(h, warm_start, DualStart::kFresh, start);
}

QpStatus DenseQpSolver::GiveUpInaccurate(const VectorRef& h) {
  if (unproven_infeasibility_) {
    // Not a proof: the residuals of the point reached are reported instead.
    result_.has_certificate = false;
    result_.infeasible_constraint = -1;
    PassesFinalCheck(h);
  }
  return QpStatus::kInaccurate;
}

void DenseQpSolver::RestartFresh(const VectorRef& h, double start, QpStatus* status) {
  ++result_.refactorizations;
  CopyActiveInequalities();
  refine_fully_ = true;
  *status = RunDualMethod(h, refactor_start_, DualStart::kFresh, start);
  refine_fully_ = false;
}

void DenseQpSolver::CopyActiveInequalities() {
  refactor_start_.clear();
  for (int i = q_eq_; i < q_; ++i) {
    refactor_start_.push_back(ActiveConstraint{active_[i], sign_[i] < 0});
  }
}

void DenseQpSolver::StartFresh(bool* has_redundant) {
  for (int i = 0; i < q_; ++i) state_[active_[i]] = 0;
  q_ = 0;
  ResetJ();
  // Equalities first; they never leave the active set. A rerun (refactorisation) decides the
  // dependent ones again.
  for (int k = 0; k < m_ + n_ && num_equalities_ > 0; ++k) {
    if (kind_[k] != Kind::kEquality && kind_[k] != Kind::kRedundant) continue;
    kind_[k] = Kind::kEquality;
    ComputeD(k, +1);
    if (q_ == n_ || DIsDependent()) {
      kind_[k] = Kind::kRedundant;
      *has_redundant = true;
    } else {
      AppendColumn(k, +1, 0.0);
    }
  }
  q_eq_ = q_;
}

void DenseQpSolver::EditKept(std::span<const ActiveConstraint> warm_start, KeptFactor factor) {
  for (const ActiveConstraint& c : warm_start) {
    const int sign = WarmSign(c);
    if (sign != 0 && want_[c.index] == 0) want_[c.index] = static_cast<signed char>(sign);
  }
  // Descending, so that removals at the end of the active set cost nothing. Equalities (kept
  // only by the proximal loop, whose constraints do not change) stay. A kept constraint's d of
  // the range space depends on h and its bound, both new.
  for (int i = q_ - 1; i >= q_eq_; --i) {
    const int k = active_[i];
    if (want_[k] == sign_[i]) {
      state_[k] = sign_[i];
      if (factor == KeptFactor::kGram) dW_[i] = GramRhs(k, sign_[i]);
    } else if (factor == KeptFactor::kGram) {
      RemoveGram(i);
    } else {
      DeleteColumn(i);
    }
  }
  for (const ActiveConstraint& c : warm_start) {
    if (c.index >= 0 && c.index < m_ + n_) want_[c.index] = 0;
  }
}

int DenseQpSolver::WarmSign(const ActiveConstraint& c) const {
  const int k = c.index;
  if (k < 0 || k >= m_ + n_ || kind_[k] != Kind::kInequality) return 0;
  const int sign = c.upper ? -1 : +1;
  return (sign > 0 ? lo_[k] : up_[k]) == (sign > 0 ? -kInf : kInf) ? 0 : sign;
}

bool DenseQpSolver::DependentEqualitiesHold() {
  // A dependent equality holds wherever the equalities it depends on hold, unless it contradicts
  // them. z is the optimum on the equalities, computed through a factorisation whose error grows
  // with the condition number of H: the test allows that error (an estimate, kappa eps |z|), and
  // the final check decides whether the answer meets the primal tolerance.
  SolveEqualityQp();
  const double zmax = z_.cwiseAbs().maxCoeff();
  for (int k = 0; k < m_ + n_; ++k) {
    if (kind_[k] != Kind::kRedundant) continue;
    const double scale = k < m_ ? inv_norm_[k] : 1.0;
    const double residual = RowDot(k, z_) - lo_[k];
    const double allowed = settings_.primal_tolerance + kConsistencySafety * kEpsilon *
                                                            condition_estimate_ *
                                                            (zmax + std::abs(lo_[k]) * scale);
    if (std::abs(residual) * scale > allowed) {
      const int side = residual > 0.0 ? -1 : +1;
      ComputeD(k, side);
      RecordCertificate(k, side);
      return false;
    }
  }
  return true;
}

void DenseQpSolver::RecordCertificate(int p, int p_sign) {
  // n_p = N_W r with r = R^-1 J_1' n_p (p dependent on W) and r_i <= 0 for every inequality of W
  // (no multiplier blocks the dual step): y = (1 for p, -r on W) >= 0 on the inequalities gives
  // sum y_i n_i = 0 and sum y_i b_i = b_p - n_p'z > 0 at the current z, Farkas' certificate.
  const int q = q_;
  auto r = r_.head(q);
  r = d_.head(q);
  SolveR(r);
  result_.ray_lambda.setZero();
  result_.ray_mu.setZero();
  auto put = [&](int k, double signed_value) {
    if (k < m_) {
      result_.ray_lambda[k] += signed_value;
    } else {
      result_.ray_mu[k - m_] += signed_value;
    }
  };
  put(p, -p_sign);  // multiplier 1 on side p_sign, signed as in qp_types.hpp
  for (int i = 0; i < q; ++i) put(active_[i], sign_[i] * r[i]);
  result_.has_certificate = true;
  result_.infeasible_constraint = p;
}

void DenseQpSolver::ComputeUnconstrainedOptimum(const VectorRef& h) {
  // z0 = -H^-1 h, H^-1 = J0 J0' (formed by SetHessian if well conditioned).
  if (z0_from_inverse_) {
    z0_.noalias() = H_inv_ * h;
  } else {
    w_.noalias() = J0_.triangularView<Eigen::Upper>().transpose() * h;
    z0_.noalias() = J0_.triangularView<Eigen::Upper>() * w_;
  }
  z0_ = -z0_;
  z0_of_h_ = true;
  z_ = z0_;
  z_prev_ = z_;
}

QpStatus DenseQpSolver::RunDualMethod(const VectorRef& h,
                                      std::span<const ActiveConstraint> warm_start, DualStart how,
                                      double start) {
  unproven_infeasibility_ = false;
  refinement_failures_ = 0;  // a budget per run: the proximal loop's first runs are the hardest
  ComputeUnconstrainedOptimum(h);
  bool has_redundant = false;
  if (how == DualStart::kFresh) {
    StartFresh(&has_redundant);
    if (has_redundant && !DependentEqualitiesHold()) return QpStatus::kInfeasible;
  } else {
    EditKept(warm_start, KeptFactor::kFactorisation);
  }
  // Warm-start constraints: factorise, then keep the largest dual-feasible subset found by
  // removing the most negative multiplier one at a time.
  for (const ActiveConstraint& c : warm_start) {
    const int sign = WarmSign(c);
    if (sign == 0 || state_[c.index] != 0) continue;
    if (q_ == n_) break;
    ComputeD(c.index, sign);
    if (DIsDependent()) continue;
    AppendColumn(c.index, sign, 0.0);
  }
  factorization_valid_ = true;
  if (q_ > 0) {
    for (;;) {
      SolveEqualityQp();
      int worst = -1;
      double worst_u = -settings_.dual_tolerance;
      for (int i = q_eq_; i < q_; ++i) {
        if (u_[i] < worst_u) {
          worst_u = u_[i];
          worst = i;
        }
      }
      if (worst < 0) break;
      DeleteColumn(worst);
      ++result_.iterations;
    }
    for (int i = q_eq_; i < q_; ++i) u_[i] = std::max(u_[i], 0.0);
  }
  z_prev_ = z_;
  return RunDualIterations(h, start);
}

int DenseQpSolver::MostViolated(int* p_sign) const {
  // A constraint is violated when its violation scaled by the row norm exceeds the tolerance;
  // of these, p has the largest violation in the dual metric, v_k / sqrt(n_k' H^-1 n_k) (the
  // distance to the constraint in the norm of H, DAQP's normalisation), which in closed-loop
  // MPC needs a third fewer dual steps than the row norm. Az_ must be A z_.
  const double primal_tol = settings_.primal_tolerance;
  int p = -1;
  double best = 0.0;
  *p_sign = 0;
  for (int k = 0; k < m_; ++k) {
    if (kind_[k] != Kind::kInequality || state_[k] != 0) continue;
    const double lower_violation = lo_[k] - Az_[k];
    const double upper_violation = Az_[k] - up_[k];
    if (lower_violation * inv_norm_[k] > primal_tol) {
      const double score = lower_violation * rank_weight_[k];
      if (score > best) {
        best = score;
        p = k;
        *p_sign = +1;
      }
    } else if (upper_violation * inv_norm_[k] > primal_tol) {
      const double score = upper_violation * rank_weight_[k];
      if (score > best) {
        best = score;
        p = k;
        *p_sign = -1;
      }
    }
  }
  for (int j = 0; j < n_; ++j) {
    const int k = m_ + j;
    if (kind_[k] != Kind::kInequality || state_[k] != 0) continue;
    const double lower_violation = lo_[k] - z_[j];
    const double upper_violation = z_[j] - up_[k];
    if (lower_violation > primal_tol) {
      const double score = lower_violation * rank_weight_[k];
      if (score > best) {
        best = score;
        p = k;
        *p_sign = +1;
      }
    } else if (upper_violation > primal_tol) {
      const double score = upper_violation * rank_weight_[k];
      if (score > best) {
        best = score;
        p = k;
        *p_sign = -1;
      }
    }
  }
  return p;
}

QpStatus DenseQpSolver::RunDualIterations(const VectorRef& h, double start) {
  for (;;) {
    ComputeAz();
    // z_ off W by more than the tolerance (the factorisation's error) would make constraints at or
    // dependent on W look violated; refined first, at O(q) per iteration when it is not.
    KeepActiveSetAccurate(h);
    int p_sign = 0;
    const int p = MostViolated(&p_sign);
    if (p < 0) return QpStatus::kSolved;

    // Dual steps until p is active; u_p accumulates its multiplier. A partial step changes J only
    // by the rotations of DeleteColumn, so d = J'n_p is rotated with it (O(q) instead of a new
    // O(n^2) product) and the primal direction J_2 d_2 gains one column (O(n)).
    double u_p = 0.0;
    bool d_current = false;     // d_ is J'n_p for the current J
    bool step_current = false;  // z_step_ is J_2 d_2 for the current J and q_
    for (;;) {
      if (const auto limit = LimitReached(start)) return *limit;
      if (!d_current) {
        ComputeD(p, p_sign);
        step_current = false;
      }
      d_current = false;
      const int q = q_;
      const bool dependent = q == n_ || DIsDependent();
      auto r = r_.head(q);
      if (q > 0) {
        r = d_.head(q);
        SolveR(r);
      }
      // Partial step: the first inequality multiplier to reach zero along -r.
      double t1 = kInf;
      int drop = -1;
      for (int i = q_eq_; i < q; ++i) {
        if (r[i] > 0.0) {
          const double ratio = u_[i] / r[i];
          if (ratio < t1) {
            t1 = ratio;
            drop = i;
          }
        }
      }
      ++result_.iterations;
      if (dependent) {
        if (drop < 0) {
          RecordCertificate(p, p_sign);
          return CertificateStatus();
        }
        u_.head(q) -= t1 * r;
        u_p += t1;
        DeleteColumn(drop, /*rotate_d=*/true);
        d_current = true;
        step_current = false;
        continue;
      }
      const double d2 = d_.tail(n_ - q).squaredNorm();
      if (!step_current) z_step_.noalias() = J_.rightCols(n_ - q) * d_.tail(n_ - q);
      const double t2 = -Slack(p, p_sign) / d2;
      if (!std::isfinite(t2)) {
        // d2 underflowed: p is numerically dependent on the active set; proceed as in the
        // dependent case above (never a step through drop = -1).
        if (drop < 0) {
          RecordCertificate(p, p_sign);
          return CertificateStatus();
        }
        u_.head(q) -= t1 * r;
        u_p += t1;
        DeleteColumn(drop, /*rotate_d=*/true);
        d_current = true;
        step_current = false;
        continue;
      }
      z_prev_ = z_;
      if (t2 <= t1) {
        z_.noalias() += t2 * z_step_;
        u_.head(q) -= t2 * r;
        AppendColumn(p, p_sign, u_p + t2, &z_step_);
        break;
      }
      z_.noalias() += t1 * z_step_;
      u_.head(q) -= t1 * r;
      u_p += t1;
      DeleteColumn(drop, /*rotate_d=*/true);
      d_current = true;
      z_step_.noalias() += d_[q_] * J_.col(q_);  // column q_ has joined J_2
      step_current = true;
    }
  }
}

DenseQpSolver::FactorizationResidual DenseQpSolver::CheckFactorization() const {
  FactorizationResidual res;
  res.active = q_;
  if (!hessian_set()) return res;
  // The factorised matrix is H + rho I (rho = 0 unless in the proximal mode).
  const Eigen::MatrixXd JtHJ =
      J_.transpose() * H_.selfadjointView<Eigen::Lower>() * J_ + rho_ * J_.transpose() * J_;
  res.orthogonality = (JtHJ - Eigen::MatrixXd::Identity(n_, n_)).cwiseAbs().maxCoeff();
  Eigen::VectorXd normal(n_);
  for (int i = 0; i < q_; ++i) {
    const int k = active_[i];
    normal.setZero();
    if (k < m_) {
      normal = At_.col(k);
    } else {
      normal[k - m_] = 1.0;
    }
    const Eigen::VectorXd d = sign_[i] * (J_.transpose() * normal);
    for (int r = 0; r < n_; ++r) {
      const double expected = r <= i ? R_(r, i) : 0.0;
      res.triangular = std::max(res.triangular, std::abs(d[r] - expected));
    }
  }
  return res;
}

const QpResult& DenseQpSolver::Finish(QpStatus status, const VectorRef& h) {
  QpResult& res = result_;
  res.status = status;
  res.lambda.setZero();
  res.mu.setZero();
  res.active_set.clear();
  if (!res.has_certificate) {
    res.ray_lambda.setZero();
    res.ray_mu.setZero();
  }
  if (status != QpStatus::kSolved && status != QpStatus::kInaccurate) res.residuals = {};
  if (status == QpStatus::kBadInput) {
    res.z.setConstant(std::numeric_limits<double>::quiet_NaN());
    res.objective = std::numeric_limits<double>::quiet_NaN();
    q_ = 0;
    return res;
  }
  if (!z_.allFinite()) z_ = z_prev_;  // a step overflowed: report the iterate before it
  if (!z_.allFinite()) z_ = z0_;
  SnapActiveBounds();
  res.z = z_;
  for (int i = 0; i < q_; ++i) {
    const int k = active_[i];
    const double multiplier = -sign_[i] * u_[i];
    if (k < m_) {
      res.lambda[k] = multiplier;
    } else {
      res.mu[k - m_] = multiplier;
    }
    const bool upper = kind_[k] == Kind::kEquality ? multiplier > 0.0 : sign_[i] < 0;
    res.active_set.push_back(ActiveConstraint{k, upper});
  }
  // The final check has H z in hz_ (the original H, also in the proximal mode), unless it took
  // the unconstrained bound: then H z = -h + r with |r| within that bound, and 1/2 z'Hz + h'z is
  // 1/2 h'z to within 1/2 |z|_1 |r|_inf.
  const bool checked = status == QpStatus::kSolved || status == QpStatus::kInaccurate;
  if (checked && !hz_current_) {
    res.objective = 0.5 * h.dot(z_);
    return res;
  }
  if (!checked) hz_.noalias() = H_.selfadjointView<Eigen::Lower>() * z_;
  res.objective = 0.5 * z_.dot(hz_) + h.dot(z_);
  return res;
}

bool DenseQpSolver::SnapActiveBounds() {
  // Active simple bounds hold exactly (the iterate satisfies them up to rounding).
  bool moved = false;
  for (int i = 0; i < q_; ++i) {
    const int k = active_[i];
    if (k < m_) continue;
    const double bound = sign_[i] > 0 ? lo_[k] : up_[k];
    moved |= z_[k - m_] != bound;
    z_[k - m_] = bound;
  }
  return moved;
}

}  // namespace epc
