#include "epc/estimation/ukf.hpp"

#include <cmath>

namespace epc {

const char* ToString(UkfStatus status) {
  switch (status) {
    case UkfStatus::kOk:
      return "ok";
    case UkfStatus::kInnovationNotPositiveDefinite:
      return "innovation covariance not positive definite";
    case UkfStatus::kCovarianceNotPositiveDefinite:
      return "state covariance not positive definite (repaired with jitter)";
  }
  return "unknown";
}

void UkfSettings::Validate() const {
  EPC_CHECK(std::isfinite(alpha) && alpha > 0.0 && alpha <= 1.0,
            "UkfSettings.alpha must be in (0, 1], got " << alpha);
  EPC_CHECK(std::isfinite(beta) && beta >= 0.0, "UkfSettings.beta must be >= 0, got " << beta);
  // kappa > -n is checked by the filter, which knows n.
  EPC_CHECK(std::isfinite(kappa), "UkfSettings.kappa must be finite, got " << kappa);
  EPC_CHECK(std::isfinite(repair_jitter) && repair_jitter > 0.0 && repair_jitter < 1.0,
            "UkfSettings.repair_jitter must be in (0, 1), got " << repair_jitter);
}

template class UnscentedKalmanFilter<QuadrotorTranslation>;
template class UnscentedKalmanFilter<QuadrotorAttitude>;
template class UnscentedKalmanFilter<Quadrotor>;
template class UnscentedKalmanFilter<SkidSteer>;
template class UnscentedKalmanFilter<Pendulum>;

}  // namespace epc
