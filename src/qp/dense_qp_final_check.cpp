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
  if (m_ > 0 && !az_current) Az_.noalias() = At_.transpose() * z_;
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
  // n_i = sign_i a_k (qp_types.hpp): A' lambda + mu = -sum_i u_i n_i.
  hz_.noalias() = H_ * z_;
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

bool DenseQpSolver::PassesFinalCheck(const VectorRef& h) {
  const bool moved = SnapActiveBounds();
  QpResiduals& res = result_.residuals;
  res.primal = PrimalResidual(!moved);
  res.stationarity = StationarityResidual(h);
  // Written so that a NaN residual fails.
  return res.primal <= settings_.primal_tolerance &&
         res.stationarity <= settings_.stationarity_tolerance;
}

}  // namespace epc
