// Iterative refinement of DenseQpSolver's iterate on its active set (see dense_qp_solver.hpp,
// "Accuracy on the active set"): the factorisation gives the equality-constrained optimum on W
// only to about cond(H) eps |z|, and a kept factorisation drifts further; one correction through
// the same factors brings the active rows back to rounding level, so that neither a row at its
// bound nor a constraint dependent on W looks violated because of that error.
#define EIGEN_RUNTIME_NO_MALLOC

#include <algorithm>
#include <cmath>

#include "epc/qp/dense_qp_solver.hpp"

namespace epc {

double DenseQpSolver::ActiveResidual() const {
  // Measured as the final check measures a row (PrimalResidual), on W only; Az_ is A z_.
  double worst = 0.0;
  for (int i = 0; i < q_; ++i) {
    const int k = active_[i];
    const double bound = sign_[i] > 0 ? lo_[k] : up_[k];
    const double scale = k < m_ ? inv_norm_[k] : 1.0;
    const double value = k < m_ ? Az_[k] : z_[k - m_];
    worst = std::max(worst, std::abs(value - bound) * scale / (1.0 + std::abs(bound) * scale));
  }
  // Dependent equalities are not in W but hold wherever W does, up to the same error.
  for (int k = 0; k < m_ + n_ && num_equalities_ > q_eq_; ++k) {
    if (kind_[k] != Kind::kRedundant) continue;
    const double scale = k < m_ ? inv_norm_[k] : 1.0;
    const double value = k < m_ ? Az_[k] : z_[k - m_];
    worst = std::max(worst, std::abs(value - lo_[k]) * scale / (1.0 + std::abs(lo_[k]) * scale));
  }
  return worst;
}

void DenseQpSolver::RefineOnActiveSet(const VectorRef& h) {
  // The KKT system of the QP restricted to W (normals N, n_i'z >= b_i, factorised Hessian
  // G = H + rho I):  G z + h - N u = 0,  N'z = b. With the residuals g = N u - G z - h and
  // r = b - N'z, the correction solves G dz - N du = g, N'dz = r; in the basis J = [J1 J2]
  // (J'GJ = I, J1'N = R, J2'N = 0):
  //   dz = J1 R^-T r + J2 J2' g,   du = R^-1 (R^-T r - J1' g).
  const int q = q_;
  hz_.noalias() = H_ * z_;
  if (rho_ > 0.0) hz_ += rho_ * z_;
  hz_current_ = false;  // hz_ is G z here, not the final check's H z
  g_ = -hz_;
  g_ -= h;
  for (int i = 0; i < q; ++i) {
    const int k = active_[i];
    const double force = u_[i] * sign_[i];
    if (k < m_) {
      g_.noalias() += force * At_.col(k);
    } else {
      g_[k - m_] += force;
    }
  }
  auto a = w_.head(q);
  for (int i = 0; i < q; ++i) {
    const int k = active_[i];
    const double bound = sign_[i] > 0 ? lo_[k] : up_[k];
    a[i] = sign_[i] * (bound - RowDot(k, z_));
  }
  SolveRTransposed(a);
  d_.noalias() = J_.transpose() * g_;
  auto du = r_.head(q);
  du = a - d_.head(q);
  SolveR(du);
  d_.head(q) = a;
  z_step_.noalias() = J_ * d_;
  z_ += z_step_;
  u_.head(q) += du;
  // Inequality multipliers stay dual feasible; the correction of one at zero is rounding.
  for (int i = q_eq_; i < q; ++i) u_[i] = std::max(u_[i], 0.0);
}

bool DenseQpSolver::KeepActiveSetAccurate(const VectorRef& h) {
  // Az_ holds A z_. Refines while the error on W exceeds the tolerance and the steps still halve
  // it; true if z_ moved (Az_ then recomputed).
  double residual = ActiveResidual();
  // After a restart for an unproven certificate, to rounding level: the dependent constraint's
  // apparent violation is the error on W amplified by its coefficients on W.
  const double wanted = refine_fully_ ? 0.0 : settings_.primal_tolerance;
  refine_fully_ = false;
  if (!(residual > wanted) || refinement_failures_ >= kMaxRefinementFailures) return false;
  bool moved = false;
  for (int step = 0; step < kMaxRefinementSteps; ++step) {
    RefineOnActiveSet(h);
    ++result_.refinements;
    moved = true;
    ComputeAz();
    const double refined = ActiveResidual();
    const bool halved = refined <= 0.5 * residual;
    residual = refined;
    if (!(residual > wanted) || !halved) break;
  }
  // A factorisation that cannot reach the tolerance is left to the final check's remedies
  // instead of being refined at every iteration.
  if (residual > settings_.primal_tolerance) ++refinement_failures_;
  return moved;
}

}  // namespace epc
