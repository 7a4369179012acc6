#pragma once
/// @file
/// L1 adaptive control as an augmentation of a nominal controller (Sect. 2.4.1, [23]; the
/// L1Quad structure the thesis compares with in Ch. 4), in discrete time at the control step.
///
/// State predictor with the nominal affine model
/// @f$ F(x, u) = x^* + A(x - x^*) + B(u - u^*) + c @f$ and error feedback @f$ A_e @f$:
/// @f[ \hat x_{k+1} = F(x_k, u_k) + \hat\sigma_k + A_e \tilde x_k, \quad \tilde x = \hat x - x. @f]
/// Piecewise-constant adaptation (the sampled-data law, one update per step) chooses the
/// estimate that would have zeroed the last prediction error,
/// @f$ \hat\sigma_{k+1} = \hat\sigma_k + A_e \tilde x_k - \tilde x_{k+1} @f$, so for a constant
/// disturbance the estimate is exact after one step and the prediction error decays with
/// @f$ A_e @f$. The estimate is low-pass filtered (first order, cutoff @f$ \omega_c @f$), and its
/// matched part is cancelled through the input: @f$ u = u_{nom} - B^{+} \hat\sigma_f @f$.
/// The compensation is added after the nominal law, so input constraints are not enforced
/// (the thesis's point in Ch. 4); the command is only clamped to the actuator box.
///
/// With `observer_gain` l > 0 the adaptation law is instead the Luenberger observer EPC-Luenberger
/// uses (learning/luenberger.hpp), @f$ \hat\sigma_{k+1} = \hat\sigma_k + l(x_{k+1} - F(x_k,
/// u_k) - \hat\sigma_k) @f$: Sect. 4.2.2 compares L1 and EPC-Luenberger with the same observer
/// and the same low-pass filter, so that only the use of the estimate differs (cancelled after
/// the law here, embedded in the prediction model by EPC).

#include <memory>

#include "epc/controllers/controller.hpp"
#include "epc/core/linearize.hpp"
#include "epc/learning/luenberger.hpp"

namespace epc {

/// Settings of L1AdaptiveAugmentation.
struct L1AdaptiveSettings {
  AffineModel model;            ///< nominal discrete (A, B, c) about (x*, u*)
  Eigen::VectorXd x_nominal;    ///< x*
  Eigen::VectorXd u_nominal;    ///< u*
  double dt = 0.005;            ///< control step, s
  double predictor_pole = 0.5;  ///< A_e = pole I, in [0, 1)
  double cutoff_hz = 5.0;       ///< low-pass filter bandwidth
  double observer_gain = 0.0;   ///< > 0: Luenberger adaptation with L = l I, l in (0, 2)
  Eigen::VectorXd input_lower;  ///< actuator box (m), may be -inf
  Eigen::VectorXd input_upper;  ///< actuator box (m), may be +inf
  void Validate() const;
};

/// Augments `nominal` with an L1 adaptive disturbance cancellation.
class L1AdaptiveAugmentation final : public Controller {
 public:
  L1AdaptiveAugmentation(std::unique_ptr<Controller> nominal, L1AdaptiveSettings settings);

  /// The filtered disturbance estimate in state coordinates (per step).
  const Eigen::VectorXd& disturbance_estimate() const { return sigma_filtered_; }
  /// Its matched part as an input disturbance, B^+ sigma_f.
  Eigen::VectorXd input_disturbance_estimate() const;

 private:
  void DoCompute(const ControllerInput& input, ControllerOutput* out) override;

  std::unique_ptr<Controller> nominal_;
  L1AdaptiveSettings settings_;
  std::unique_ptr<LuenbergerObserver> observer_;  // set when observer_gain > 0
  Eigen::MatrixXd B_pinv_;
  Eigen::VectorXd x_hat_, x_tilde_, sigma_, sigma_filtered_, compensation_;
  double alpha_ = 0.0;
  bool started_ = false;
};

}  // namespace epc
