// When DenseQpSolver's Farkas certificate proves infeasibility (see dense_qp_solver.hpp,
// "Infeasibility"): a constraint dependent on the active set with no multiplier to block the dual
// step proves it only if the contradiction exceeds what the tolerances allow; otherwise its
// apparent violation is the error of z on W, amplified by its coefficients on W.
#define EIGEN_RUNTIME_NO_MALLOC

#include <cmath>
#include <limits>

#include "epc/qp/dense_qp_solver.hpp"

namespace epc {

bool DenseQpSolver::CertificateProvesInfeasibility() const {
  // y signed as lambda and mu: for every z, sum_i y_i a_i'z = 0, and a z within the tolerance of
  // every constraint (violation e_i <= tol (|a_i| + |b_i|), the final check's measure) gives
  // sum y_i b_i >= -sum |y_i| e_i. The certificate proves infeasibility only below that margin.
  double value = 0.0;
  double margin = 0.0;
  const double tol = settings_.primal_tolerance;
  for (int k = 0; k < m_ + n_; ++k) {
    const double y = k < m_ ? result_.ray_lambda[k] : result_.ray_mu[k - m_];
    if (y == 0.0) continue;
    const double bound = y > 0.0 ? up_[k] : lo_[k];
    if (!std::isfinite(bound)) return false;  // never in a valid certificate
    const double norm = k < m_ ? 1.0 / inv_norm_[k] : 1.0;
    value += y * bound;
    margin += std::abs(y) * tol * (norm + std::abs(bound));
  }
  return value < -margin;
}

QpStatus DenseQpSolver::CertificateStatus() {
  if (CertificateProvesInfeasibility()) return QpStatus::kInfeasible;
  unproven_infeasibility_ = true;
  return QpStatus::kInaccurate;
}

}  // namespace epc
