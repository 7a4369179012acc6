#define EIGEN_RUNTIME_NO_MALLOC

#include "epc/qp/soft_qp_solver.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "epc/core/check.hpp"

namespace epc {
namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

void SoftConstraintSettings::Validate() const {
  const auto ns = static_cast<Eigen::Index>(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EPC_CHECK(rows[i] >= 0,
              "SoftConstraintSettings::rows[" << i << "] must be >= 0, got " << rows[i]);
    for (std::size_t j = 0; j < i; ++j) {
      EPC_CHECK(rows[j] != rows[i],
                "SoftConstraintSettings::rows must be distinct, row " << rows[i] << " repeats");
    }
  }
  EPC_CHECK(
      std::isfinite(quadratic_weight) && quadratic_weight > 0.0,
      "SoftConstraintSettings::quadratic_weight must be finite and > 0, got " << quadratic_weight);
  EPC_CHECK(std::isfinite(linear_weight) && linear_weight >= 0.0,
            "SoftConstraintSettings::linear_weight must be finite and >= 0, got " << linear_weight);
  EPC_CHECK(quadratic_weights.size() == 0 || quadratic_weights.size() == ns,
            "SoftConstraintSettings::quadratic_weights must have size "
                << ns << " (or 0), got " << quadratic_weights.size());
  EPC_CHECK(linear_weights.size() == 0 || linear_weights.size() == ns,
            "SoftConstraintSettings::linear_weights must have size " << ns << " (or 0), got "
                                                                     << linear_weights.size());
  EPC_CHECK(quadratic_weights.size() == 0 ||
                (quadratic_weights.allFinite() && quadratic_weights.minCoeff() > 0.0),
            "SoftConstraintSettings::quadratic_weights must be finite and > 0");
  EPC_CHECK(linear_weights.size() == 0 ||
                (linear_weights.allFinite() && linear_weights.minCoeff() >= 0.0),
            "SoftConstraintSettings::linear_weights must be finite and >= 0");
}

SoftQpSolver::SoftQpSolver(int n, int m, const SoftConstraintSettings& soft,
                           const QpSettings& settings) {
  Setup(n, m, soft, settings);
}

void SoftQpSolver::Setup(int n, int m, const SoftConstraintSettings& soft,
                         const QpSettings& settings) {
  EPC_CHECK(n >= 1, "SoftQpSolver::Setup: n (number of variables) must be >= 1, got " << n);
  EPC_CHECK(m >= 0, "SoftQpSolver::Setup: m (number of rows of A) must be >= 0, got " << m);
  soft.Validate();
  for (int row : soft.rows) {
    EPC_CHECK(row < m, "SoftQpSolver::Setup: soft row " << row << " must be < m = " << m);
  }
  // Eigen 3.4 frees a matrix's block before allocating its new one and keeps the freed pointer
  // when that allocation throws (core/failsafe_eigen.hpp): every member is emptied first and then
  // allocated at its final size, so a std::bad_alloc leaves an empty solver, not a double free.
  n_ = 0;
  m_ = 0;
  hessian_set_ = false;
  rows_set_ = false;
  for (Eigen::MatrixXd* matrix : {&H_aug_, &A_aug_}) matrix->resize(0, 0);
  for (Eigen::VectorXd* vector :
       {&quadratic_weights_, &linear_weights_, &h_aug_, &l_aug_, &u_aug_, &lb_aug_, &ub_aug_}) {
    vector->resize(0);
  }
  result_ = SoftQpResult{};
  rows_ = soft.rows;
  const int ns = static_cast<int>(rows_.size());
  quadratic_weights_ = soft.quadratic_weights.size() > 0
                           ? soft.quadratic_weights
                           : Eigen::VectorXd::Constant(ns, soft.quadratic_weight);
  linear_weights_ = soft.linear_weights.size() > 0
                        ? soft.linear_weights
                        : Eigen::VectorXd::Constant(ns, soft.linear_weight);
  const int na = n + ns;
  const int ma = m + ns;
  solver_.Setup(na, ma, settings);
  H_aug_.setZero(na, na);
  A_aug_.setZero(ma, na);
  h_aug_.setZero(na);
  l_aug_.setZero(ma);
  u_aug_.setZero(ma);
  lb_aug_.setZero(na);
  ub_aug_.setZero(na);
  result_.z.setZero(n);
  result_.slack.setZero(ns);
  result_.lambda.setZero(m);
  result_.mu.setZero(n);
  result_.active_set.reserve(na);
  // Only a complete workspace makes the solver usable.
  n_ = n;
  m_ = m;
}

bool SoftQpSolver::SetHessian(const MatrixRef& H) {
  EPC_CHECK(n_ > 0, "SoftQpSolver::SetHessian: call Setup first");
  EPC_CHECK(H.rows() == n_ && H.cols() == n_, "SoftQpSolver::SetHessian: H must be "
                                                  << n_ << "x" << n_ << ", got " << H.rows() << "x"
                                                  << H.cols());
  const int ns = num_slacks();
  H_aug_.topLeftCorner(n_, n_) = H;
  H_aug_.bottomRightCorner(ns, ns).diagonal() = quadratic_weights_;
  hessian_set_ = true;
  return solver_.SetHessian(H_aug_);
}

const SoftQpResult& SoftQpSolver::Solve(const MatrixRef& H, const VectorRef& h, const MatrixRef& A,
                                        const VectorRef& l, const VectorRef& u, const VectorRef& lb,
                                        const VectorRef& ub,
                                        std::span<const ActiveConstraint> warm_start) {
  SetHessian(H);
  return Solve(h, A, l, u, lb, ub, warm_start);
}

void SoftQpSolver::CheckA(const MatrixRef& A, const char* where) const {
  EPC_CHECK(A.rows() == m_ && (A.cols() == n_ || (m_ == 0 && A.cols() == 0)),
            "SoftQpSolver::" << where << ": A must be " << m_ << "x" << n_ << ", got " << A.rows()
                             << "x" << A.cols());
}

// The rows of the augmented problem that depend only on A: A itself, +epsilon on each soft row
// (its lower side) and a copy of the soft row with -epsilon (its upper side).
void SoftQpSolver::FillRows(const MatrixRef& A) {
  if (m_ > 0) A_aug_.topLeftCorner(m_, n_) = A;
  for (int s = 0; s < num_slacks(); ++s) {
    const int row = rows_[s];
    A_aug_(row, n_ + s) = 1.0;
    A_aug_.row(m_ + s).head(n_) = A.row(row);
    A_aug_(m_ + s, n_ + s) = -1.0;
  }
  rows_set_ = true;
}

void SoftQpSolver::FillVectors(const VectorRef& h, const VectorRef& l, const VectorRef& u,
                               const VectorRef& lb, const VectorRef& ub) {
  EPC_CHECK(n_ > 0, "SoftQpSolver::Solve: call Setup first");
  EPC_CHECK(hessian_set_, "SoftQpSolver::Solve: call SetHessian(H) or pass H");
  EPC_CHECK(h.size() == n_, "SoftQpSolver::Solve: h must have size " << n_ << ", got " << h.size());
  EPC_CHECK(l.size() == m_, "SoftQpSolver::Solve: l must have size " << m_ << ", got " << l.size());
  EPC_CHECK(u.size() == m_, "SoftQpSolver::Solve: u must have size " << m_ << ", got " << u.size());
  EPC_CHECK(lb.size() == n_ || lb.size() == 0, "SoftQpSolver::Solve: lb must have size "
                                                   << n_ << " (or 0 for none), got " << lb.size());
  EPC_CHECK(ub.size() == n_ || ub.size() == 0, "SoftQpSolver::Solve: ub must have size "
                                                   << n_ << " (or 0 for none), got " << ub.size());
  const int ns = num_slacks();
  h_aug_.head(n_) = h;
  h_aug_.tail(ns) = linear_weights_;
  if (m_ > 0) {
    l_aug_.head(m_) = l;
    u_aug_.head(m_) = u;
  }
  for (int s = 0; s < ns; ++s) {
    const int row = rows_[s];
    u_aug_[row] = kInf;
    l_aug_[m_ + s] = -kInf;
    u_aug_[m_ + s] = u[row];
  }
  if (lb.size() > 0) {
    lb_aug_.head(n_) = lb;
  } else {
    lb_aug_.head(n_).setConstant(-kInf);
  }
  if (ub.size() > 0) {
    ub_aug_.head(n_) = ub;
  } else {
    ub_aug_.head(n_).setConstant(kInf);
  }
  lb_aug_.tail(ns).setZero();
  ub_aug_.tail(ns).setConstant(kInf);
}

bool SoftQpSolver::SetConstraints(const MatrixRef& A) {
  EPC_CHECK(n_ > 0, "SoftQpSolver::SetConstraints: call Setup first");
  CheckA(A, "SetConstraints");
  FillRows(A);
  return solver_.SetConstraints(A_aug_);
}

const SoftQpResult& SoftQpSolver::Solve(const VectorRef& h, const VectorRef& l, const VectorRef& u,
                                        const VectorRef& lb, const VectorRef& ub,
                                        std::span<const ActiveConstraint> warm_start) {
  FillVectors(h, l, u, lb, ub);
  EPC_CHECK(rows_set_ || m_ == 0,
            "SoftQpSolver::Solve: call SetConstraints(A) or pass A (m = " << m_ << ")");
  return Unpack(solver_.Solve(h_aug_, l_aug_, u_aug_, lb_aug_, ub_aug_, warm_start));
}

const SoftQpResult& SoftQpSolver::Solve(const VectorRef& h, const MatrixRef& A, const VectorRef& l,
                                        const VectorRef& u, const VectorRef& lb,
                                        const VectorRef& ub,
                                        std::span<const ActiveConstraint> warm_start) {
  FillVectors(h, l, u, lb, ub);
  CheckA(A, "Solve");
  FillRows(A);
  return Unpack(solver_.Solve(h_aug_, A_aug_, l_aug_, u_aug_, lb_aug_, ub_aug_, warm_start));
}

const SoftQpResult& SoftQpSolver::Unpack(const QpResult& inner) {
  const int ns = num_slacks();
  SoftQpResult& res = result_;
  res.status = inner.status;
  res.z = inner.z.head(n_);
  res.slack = inner.z.tail(ns).cwiseMax(0.0);
  res.lambda = inner.lambda.head(m_);
  for (int s = 0; s < ns; ++s) res.lambda[rows_[s]] += inner.lambda[m_ + s];
  res.mu = inner.mu.head(n_);
  res.active_set.clear();
  res.active_set.insert(res.active_set.end(), inner.active_set.begin(), inner.active_set.end());
  res.iterations = inner.iterations;
  res.objective = inner.objective;
  return res;
}

}  // namespace epc
