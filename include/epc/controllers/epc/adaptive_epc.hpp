#pragma once
/// @file
/// EPC with online model adaptation (thesis Sect. 4.1.1-4.1.2): a learned perturbation
/// p_hat(z), z = [x_k; u_k], turns the nominal affine model into (4.1)
/// @f[ \bar{\mathbf{x}}_{k+1} = \mathbf{A}\bar{\mathbf{x}}_k + \mathbf{B}\bar{\mathbf{u}}_k
///     + \tilde{\mathbf{c}}, \qquad \tilde{\mathbf{c}} = \mathbf{c} + \hat{\mathbf{p}} . @f]
///
/// Each step, before the EPC query:
///  1. the sample of the last step is learned: p = x_k - (x* + A(x_{k-1} - x*) + B(u_{k-1} - u*)
///     + c), with u_{k-1} the command the plant received over that step
///     (ControllerInput::applied_input, after any saturation downstream; this controller's own
///     command when the loop gives none), at the query z_{k-1} of that step;
///  2. p_hat is predicted at the query z_k, gated by the learner's confidence and low-pass
///     filtered (PerturbationEstimator). The query (LearnerQuery) is
///     - kState (Sect. 4.1.1): z_k = [x_k; u_{k-1}] when predicting (the command about to be
///       replaced is the best guess of the next one) and [x_{k-1}; u_{k-1}] in the sample;
///     - kReference: z_k = [r_k; u_r,k], the reference window's first column and its nominal
///       input, in the prediction and in the sample alike (learner_config.hpp says why);
///  3. Robust EPC only: the learner's predictive standard deviation at z_k becomes process noise
///     of the belief propagation (RobustEpc::SetLearnedProcessNoise, when its settings ask);
///  4. Epc::SetOffset(c + p_hat, u_p) with the compensating input u_p = -B^+ p_hat, the input
///     that cancels p_hat in the least-squares sense, which (4.2) does not penalize.
///     With `along_horizon` (beyond the thesis), one offset per horizon step instead
///     (Epc::SetStepOffsets): c~_j = c + p_hat + (mu(zr_j) - mu(zr_0)), u_p,j = -B^+ (c~_j - c),
///     where zr_j = [r_j; u_r,j] is the reference window's column j and mu the learner's raw mean
///     there. The filtered, gated estimate stays the step's own; the learner adds how it expects
///     the perturbation to change over the window (where it knows: an element whose deviation at
///     zr_j exceeds the gate adds nothing at that step). c~ enters the QP affinely, so the stored
///     laws stay valid.
/// (A, B) never change, so every stored law stays precomputed and a hit stays cheap.
///
/// The learner may be LWPR, ISSGPR or the Luenberger observer (EPC-Luenberger of Sect. 4.2):
/// the same mechanism, chosen by name (learner_config.hpp). The controller adapted may also be
/// the explicit NMPC of Ch. 6, whose laws are parameterized by (A, B, c~) in the same way
/// (Sect. 6.2.2).

#include <memory>

#include "epc/controllers/controller.hpp"
#include "epc/controllers/epc/epc.hpp"
#include "epc/controllers/epc/robust/robust_epc.hpp"
#include "epc/controllers/explicit/explicit_nmpc.hpp"
#include "epc/learning/learner_config.hpp"
#include "epc/learning/perturbation_estimator.hpp"

namespace epc {

/// Tunables of AdaptiveEpc.
struct AdaptiveEpcSettings {
  /// Use u_p = -B^+ p_hat in the cost of (4.2); false: u_p = 0.
  bool compensate = true;
  /// Entries of ControllerInput::context appended to the query, z = [x; u; context]: what
  /// determines a disturbance may lie outside the loop's state (a torque region defined by
  /// position, for an attitude loop). 0: z = [x; u] as in Sect. 4.1.1.
  int context_size = 0;
  /// What the learner's query is built from (learner_config.hpp).
  LearnerQuery query = LearnerQuery::kState;
  /// One c~_j per horizon step from the learner along the reference window (step 4 above).
  /// Needs context_size == 0 (the loop gives the context of the current step only).
  bool along_horizon = false;
};

/// Epc whose offset c~ and compensating input u_p follow a learned perturbation model.
class AdaptiveEpc final : public Controller {
 public:
  /// @throws std::invalid_argument if either pointer is null or the estimator's sizes do not
  ///   match the controller (p of size n, z of size n + m + settings.context_size).
  AdaptiveEpc(std::unique_ptr<Epc> epc, std::unique_ptr<PerturbationEstimator> estimator,
              AdaptiveEpcSettings settings = {});
  /// The same for an explicit NMPC (Sect. 6.2.2).
  AdaptiveEpc(std::unique_ptr<ExplicitNmpc> explicit_nmpc,
              std::unique_ptr<PerturbationEstimator> estimator, AdaptiveEpcSettings settings = {});

  /// The same for Robust EPC (Sect. 5.1.4): the learner sees the estimate and the applied command
  /// (ancillary term included); its offset goes to the robust controller's EPC.
  AdaptiveEpc(std::unique_ptr<RobustEpc> robust_epc,
              std::unique_ptr<PerturbationEstimator> estimator, AdaptiveEpcSettings settings = {});

  /// The adapted EPC. @throws std::logic_error when the adapted controller is an explicit NMPC.
  Epc& epc();
  const Epc& epc() const { return const_cast<AdaptiveEpc*>(this)->epc(); }
  /// The adapted explicit NMPC, or null when it is an EPC.
  const ExplicitNmpc* explicit_nmpc() const { return explicit_; }
  /// The adapted controller.
  const Controller& inner() const { return *inner_; }
  const PerturbationEstimator& estimator() const { return *estimator_; }
  /// The p_hat used in the last step (zero before the first).
  const Eigen::VectorXd& perturbation_estimate() const { return p_hat_; }
  /// The compensating input of the last step (deviation coordinates).
  const Eigen::VectorXd& compensation() const { return u_p_; }
  /// Forgets the last sample (e.g. after a pause in the loop); the learner keeps its model.
  void ResetSample() { have_previous_ = false; }

 private:
  AdaptiveEpc(const char* name, Epc* epc, ExplicitNmpc* explicit_nmpc, const EpcSetup& setup,
              std::unique_ptr<PerturbationEstimator> estimator, AdaptiveEpcSettings settings);
  void DoCompute(const ControllerInput& input, ControllerOutput* out) override;

  std::unique_ptr<Controller> inner_;
  Epc* epc_ = nullptr;
  ExplicitNmpc* explicit_ = nullptr;
  RobustEpc* robust_ = nullptr;  // the adapted Robust EPC, or null
  const EpcSetup* setup_ = nullptr;
  std::unique_ptr<PerturbationEstimator> estimator_;
  AdaptiveEpcSettings settings_;
  Eigen::MatrixXd b_pinv_;       // B^+ (m x n)
  Eigen::VectorXd disturbance_;  // B^+ p_hat, the input-equivalent disturbance
  bool have_previous_ = false;
  void Stack(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
             const Eigen::VectorXd& context);
  /// Step 1: learns the sample of the previous step from the state x_k it led to.
  void LearnPreviousStep(const Eigen::VectorXd& x);
  /// Step 2's query z_k into z_.
  void StackPredictionQuery(const ControllerInput& input);
  /// Step 4 with along_horizon: the offsets per step into c_steps_, u_p_steps_.
  void EvaluateAlongHorizon(const ControllerInput& input);

  Eigen::VectorXd x_prev_, u_prev_, context_prev_, z_, x_next_nominal_, p_hat_, c_tilde_, u_p_;
  Eigen::VectorXd z_prev_;  // the reference query of the previous step (kReference)
  // along_horizon: the window's queries, the learner's raw mean and deviation there, the offsets
  Eigen::VectorXd z_window_, mu0_, sd0_, mu_j_, sd_j_, dp_;
  Eigen::MatrixXd c_steps_, u_p_steps_;
  Eigen::VectorXd dx_, du_;  // deviation workspaces of the learning step
};

/// The Robust EPC that `c` is or adapts, or null.
const RobustEpc* FindRobustEpc(const Controller& c);

}  // namespace epc
