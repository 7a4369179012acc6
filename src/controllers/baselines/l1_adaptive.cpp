#include "epc/controllers/baselines/l1_adaptive.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <numbers>

#include "epc/core/check.hpp"

namespace epc {

void L1AdaptiveSettings::Validate() const {
  const Eigen::Index n = model.A.rows(), m = model.B.cols();
  EPC_CHECK(n >= 1 && m >= 1, "L1AdaptiveSettings.model must be set");
  CheckSize(model.A, n, n, "L1AdaptiveSettings.model.A");
  CheckSize(model.B, n, m, "L1AdaptiveSettings.model.B");
  CheckSize(model.c, n, 1, "L1AdaptiveSettings.model.c");
  CheckSize(x_nominal, n, 1, "L1AdaptiveSettings.x_nominal");
  CheckSize(u_nominal, m, 1, "L1AdaptiveSettings.u_nominal");
  CheckSize(input_lower, m, 1, "L1AdaptiveSettings.input_lower");
  CheckSize(input_upper, m, 1, "L1AdaptiveSettings.input_upper");
  EPC_CHECK(dt > 0.0, "L1AdaptiveSettings.dt must be > 0, got " << dt);
  EPC_CHECK(predictor_pole >= 0.0 && predictor_pole < 1.0,
            "L1AdaptiveSettings.predictor_pole must be in [0, 1), got " << predictor_pole);
  EPC_CHECK(cutoff_hz > 0.0, "L1AdaptiveSettings.cutoff_hz must be > 0, got " << cutoff_hz);
  EPC_CHECK(observer_gain >= 0.0 && observer_gain < 2.0,
            "L1AdaptiveSettings.observer_gain must be in [0, 2), got " << observer_gain);
}

L1AdaptiveAugmentation::L1AdaptiveAugmentation(std::unique_ptr<Controller> nominal,
                                               L1AdaptiveSettings settings)
    : Controller("l1_adaptive", nominal ? nominal->state_size() : 1,
                 nominal ? nominal->input_size() : 1, nominal ? nominal->horizon() : 1,
                 nominal ? nominal->safe_command() : Eigen::VectorXd::Zero(1)),
      nominal_(std::move(nominal)),
      settings_((settings.Validate(), std::move(settings))) {
  EPC_CHECK(nominal_ != nullptr, "L1AdaptiveAugmentation: nominal controller must be given");
  EPC_CHECK(settings_.model.A.rows() == state_size() && settings_.model.B.cols() == input_size(),
            "L1AdaptiveAugmentation: model sizes differ from the nominal controller's");
  B_pinv_ = settings_.model.B.completeOrthogonalDecomposition().pseudoInverse();
  const int n = state_size();
  x_hat_ = Eigen::VectorXd::Zero(n);
  x_tilde_ = Eigen::VectorXd::Zero(n);
  sigma_ = Eigen::VectorXd::Zero(n);
  sigma_filtered_ = Eigen::VectorXd::Zero(n);
  compensation_ = Eigen::VectorXd::Zero(input_size());
  if (settings_.observer_gain > 0.0) {
    LuenbergerSettings ls;
    ls.gain = settings_.observer_gain;
    observer_ = std::make_unique<LuenbergerObserver>(n + input_size(), n, ls);
  }
  // Discrete first-order low-pass: y += alpha (x - y), alpha = 1 - exp(-omega_c dt).
  alpha_ = 1.0 - std::exp(-2.0 * std::numbers::pi * settings_.cutoff_hz * settings_.dt);
}

Eigen::VectorXd L1AdaptiveAugmentation::input_disturbance_estimate() const {
  return B_pinv_ * sigma_filtered_;
}

void L1AdaptiveAugmentation::DoCompute(const ControllerInput& input, ControllerOutput* out) {
  const double pole = settings_.predictor_pole;
  if (started_ && observer_ != nullptr) {
    // x_hat_ holds last step's nominal prediction F(x, u) (no estimate in it).
    observer_->Observe(input.x, x_hat_);
    sigma_ = observer_->estimate();
    sigma_filtered_ += alpha_ * (sigma_ - sigma_filtered_);
  } else if (started_) {
    // x_tilde_ holds the previous error; the new error uses the prediction made last step.
    const Eigen::VectorXd& x = input.x;
    sigma_ += pole * x_tilde_;
    x_tilde_ = x_hat_ - x;
    sigma_ -= x_tilde_;
    sigma_filtered_ += alpha_ * (sigma_ - sigma_filtered_);
  } else {
    x_tilde_.setZero();
    started_ = true;
  }
  const ControllerOutput& nominal = nominal_->Compute(input);
  compensation_.noalias() = B_pinv_ * sigma_filtered_;
  // Before any saturation: the nominal law's own pre-clamp command less the compensation.
  out->u_unclamped = nominal.u_unclamped - compensation_;
  out->u =
      (nominal.u - compensation_).cwiseMax(settings_.input_lower).cwiseMin(settings_.input_upper);
  out->status = nominal.status;
  out->qp_iterations = nominal.qp_iterations;
  out->disturbance_estimate = compensation_;
  // Predictor for the next step, with the command actually applied.
  const AffineModel& md = settings_.model;
  if (observer_ != nullptr) {
    x_hat_ = settings_.x_nominal + md.c;
  } else {
    x_hat_ = settings_.x_nominal + md.c + sigma_ + pole * x_tilde_;
  }
  x_hat_.noalias() += md.A * (input.x - settings_.x_nominal);
  x_hat_.noalias() += md.B * (out->u - settings_.u_nominal);
}

}  // namespace epc
