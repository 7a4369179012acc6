// The final check of DenseQpSolver (see dense_qp_solver.hpp, "Final check"): a point is reported
// solved only if it meets the tolerances on every row, bound and the stationarity condition of
// the problem as given, whatever the state of the factorisation that produced it.
#define EIGEN_RUNTIME_NO_MALLOC

#include <algorithm>
#include <cmath>

#include "epc/qp/dense_qp_solver.hpp"

namespace epc {

double DenseQpSolver::PrimalResidual(bool az_current) {
  // Violations relative to 1 + |bound| (after the row-norm scaling): the rounding error of a'z
  // grows with |a| |z|, which for a row with a large bound is far above an absolute 1e-9.
  double worst = 0.0;
  // The dual iteration that found no violated constraint left A z in Az_; it is recomputed only
  // if snapping the active bounds moved z.
  if (!az_current) ComputeAz();
  for (int k = 0; k < m_; ++k) {
    if (kind_[k] == Kind::kFree) continue;
    // Equalities (also the dependent ones) and active rows included: their residual is what a
    // drifting factorisation spoils.
    const double below = (lo_[k] - Az_[k]) * inv_norm_[k];
    const double above = (Az_[k] - up_[k]) * inv_norm_[k];
    const double bound = (below >= above ? lo_[k] : up_[k]) * inv_norm_[k];
    worst = std::max(worst, std::max(below, above) / (1.0 + std::abs(bound)));
  }
  for (int j = 0; j < n_; ++j) {
    const int k = m_ + j;
    if (kind_[k] == Kind::kFree) continue;
    const double below = lo_[k] - z_[j];
    const double above = z_[j] - up_[k];
    const double bound = below >= above ? lo_[k] : up_[k];
    worst = std::max(worst, std::max(below, above) / (1.0 + std::abs(bound)));
  }
  return worst;
}

double DenseQpSolver::StationarityResidual(const VectorRef& h) {
  // H z + h + A' lambda + mu with lambda, mu from the multipliers u_i >= 0 of the normals
  // n_i = sign_i a_k (qp_types.hpp): A' lambda + mu = -sum_i u_i n_i. The bound elimination
  // leaves H z in hz_ (hz_of_z_), from which it read the multipliers.
  if (!hz_of_z_) hz_.noalias() = H_ * z_;
  g_.setZero();
  for (int i = 0; i < q_; ++i) {
    const int k = active_[i];
    const double weight = u_[i] * sign_[i];
    if (k < m_) {
      g_.noalias() -= weight * At_.col(k);
    } else {
      g_[k - m_] -= weight;
    }
  }
  const double scale =
      std::max({hz_.cwiseAbs().maxCoeff(), h.cwiseAbs().maxCoeff(), g_.cwiseAbs().maxCoeff()});
  g_ += hz_;
  g_ += h;
  // Relative to 1 + the largest term: a problem whose terms all vanish at the solution (h = 0,
  // z = 0) is judged by the absolute residual.
  return g_.cwiseAbs().maxCoeff() / (1.0 + scale);
}

void DenseQpSolver::MeasureUnconstrainedAccuracy() {
  // z0 = -fl(X h) with X = H_inv_ (J0 J0' as stored), or z0 = -fl(J0 fl(J0' h)) (X = J0 J0'
  // exactly). With M = I - H X and the rounding of the products (|dz| <= g |X| |h| for one,
  // |dw| <= g |J0'| |h| and |dz| <= g |J0| |w| for two, g = gamma_n, Higham, Accuracy and
  // Stability, Sect. 3.5): |H z0 + h| <= |M| |h| + c |H| |P| |h|, with P = X and c = g, resp.
  // P = |J0| |J0'| and c = g (2 + g). M is formed once here (O(n^3), like the factorisation), its
  // own rounding bounded by the same product term; the infinity norm of |H| |P| is the largest
  // entry of that product applied to ones, O(n^2).
  double c;
  Eigen::VectorXd& ones_image = hw_;  // |P| 1 (w_: |H| |P| 1)
  if (z0_from_inverse_) {
    J_.noalias() = H_ * H_inv_;
    for (int i = 0; i < n_; ++i) ones_image[i] = H_inv_.col(i).cwiseAbs().sum();  // symmetric
    c = 1.0;
  } else {
    R_.noalias() = H_ * J0_.triangularView<Eigen::Upper>();
    J_.noalias() = R_ * J0_.transpose().triangularView<Eigen::Lower>();
    R_.setZero();
    Eigen::VectorXd& j0t_ones = z_step_;  // |J0'| 1
    for (int j = 0; j < n_; ++j) j0t_ones[j] = J0_.col(j).head(j + 1).cwiseAbs().sum();
    ones_image.setZero();
    for (int j = 0; j < n_; ++j) {
      ones_image.head(j + 1) += J0_.col(j).head(j + 1).cwiseAbs() * j0t_ones[j];
    }
    c = 2.0;
  }
  J_.diagonal().array() -= 1.0;
  double m_norm = 0.0;
  for (int i = 0; i < n_; ++i) m_norm = std::max(m_norm, J_.row(i).cwiseAbs().sum());
  j_is_j0_ = false;  // J_ is scratch now
  w_.setZero();
  for (int j = 0; j < n_; ++j) w_ += H_.col(j).cwiseAbs() * ones_image[j];
  const double product_norm = w_.maxCoeff();
  const double u = std::numeric_limits<double>::epsilon() / 2.0;
  const double g = (n_ + 1) * u / (1.0 - (n_ + 1) * u);
  // The products: c g (+ g^2); forming M: the same again and the subtraction from I.
  unconstrained_residual_bound_ = m_norm + 2.0 * (c * g + g * g) * product_norm + 2.0 * u;
  if (!std::isfinite(unconstrained_residual_bound_)) {
    unconstrained_residual_bound_ = std::numeric_limits<double>::infinity();
  }
}

double DenseQpSolver::UnconstrainedStationarityBound(const VectorRef& h) const {
  // Only the exact z0 of this h qualifies (q = 0 and no step taken, or steps undone bit for bit);
  // the proximal mode's z0 is for h - rho z_k and has no bound.
  if (rho_ > 0.0 || q_ != 0 || !z0_of_h_ || z_ != z0_) {
    return std::numeric_limits<double>::infinity();
  }
  // The check's scale is at least |h|_inf.
  const double h_max = h.cwiseAbs().maxCoeff();
  return unconstrained_residual_bound_ * h_max / (1.0 + h_max);
}

bool DenseQpSolver::PassesFinalCheck(const VectorRef& h) {
  const bool moved = SnapActiveBounds();
  if (moved) hz_of_z_ = false;
  QpResiduals& res = result_.residuals;
  res.primal = PrimalResidual(!moved);
  // Complementarity: a constraint with a multiplier sits at its bound (PrimalResidual sees only
  // violations; an active row that drifted inside would go unnoticed). Az_ is current here.
  res.complementarity = ActiveResidual();
  // The bound when it is conclusive, the residual itself otherwise.
  const double bound = UnconstrainedStationarityBound(h);
  hz_current_ = !(bound <= settings_.stationarity_tolerance);
  res.stationarity = hz_current_ ? StationarityResidual(h) : bound;
  hz_of_z_ = false;
  // Written so that a NaN residual fails.
  return res.primal <= settings_.primal_tolerance &&
         res.complementarity <= settings_.primal_tolerance &&
         res.stationarity <= settings_.stationarity_tolerance;
}

}  // namespace epc
