#pragma once
/// @file
/// Robust Experience-driven Predictive Control, Alg. 5.1 (Ch. 5).
///
/// Each step, from the estimator's belief (mean x_0, covariance Sigma_0, and its sensor's C, V):
///  1. the ancillary gains S_k (5.16) for the current (A, B) and the tube deltas
///     delta^x, delta^u (5.7)-(5.8) by belief propagation (5.3) (ChanceConstraintTube);
///  2. the initial mean (5.18): @f$ \mu_0 = x_0 @f$ if x_0 lies in the tightened set
///     @f$ \tilde{\mathcal X}_0 @f$ (the step-1 box moved inwards by @f$ \delta_0 @f$), else its
///     projection onto it (a clamp of the bounded components, a box being the set), so that
///     @f$ x_0 \in \mu_0 \oplus Box(\delta_0) @f$ (5.17) holds whenever x_0 is in X_0. A state
///     outside the nominal set X_0 is recovered by the intermediate controller;
///  3. the EPC query on the robust QP (5.10)-(5.11) about @f$ x^* = \mu_0 @f$: the same
///     condensed H and Gamma as EPC, with the tightened right-hand side (5.9) (Epc::SetTightening).
///     The stored active sets therefore stay valid as the tube changes: their laws and KKT tests
///     (5.13), (5.15) are functions of (A, B, c~, delta^x, delta^u), and with fixed (A, B) the
///     precomputed-law fast path of Epc applies unchanged (the deltas enter only the offsets);
///  4. the applied command (5.4)/(5.14): @f$ u^S_0 = u_0 + S_0 (x_0 - \mu_0) @f$, clamped to the
///     input box (the tightened input bounds leave room for the ancillary term).
/// On a miss the intermediate soft-constrained QP with the tightened bounds runs while the full
/// robust QP (5.11) is solved on the background worker and its active set stored (lines 16-24);
/// the database, importance ordering, worker, model adaptation (AdaptiveEpc around this class)
/// and database files are EPC's.
///
/// `online` turns the same mechanism into the R-MPC baseline of Sect. 5.2.2: no database, the
/// soft-constrained robust QP of the intermediate horizon solved every step.
///
/// Learned process noise (thesis Sect. 7.2, Future Work). Model adaptation is not instantaneous:
/// while the learner's estimate p_hat of the one-step perturbation of (4.1) is still uncertain,
/// the adapted model (5.2), whose c~ contains p_hat, errs by the estimate's error. Modelled as a
/// zero-mean Gaussian with the learner's predictive standard deviation sigma_learn at the current
/// query z = [x_0; u_{-1}], that error is one more process noise term of (5.1):
/// @f[ w_k \sim \mathcal N(0, W_k), \qquad W_k = W + W_{learn}, \qquad
///     W_{learn} = \mathrm{diag}(\sigma_{learn}^2) , @f]
/// with W = diag(process_noise_std^2) the fixed term of the thesis. The belief propagation (5.3)
/// (with the ancillary gains (5.16) in P_k, Sect. 5.1.2) then widens the covariances
/// Sigma_1..Sigma_N and the deltas (5.7)-(5.8) tighten the constraints (5.9) by the learner's
/// uncertainty as well. Choices:
///  - W_learn is the same at every horizon step: the learner is queried once per control step
///    (AdaptiveEpc's z), its uncertainty at the predicted states is not, and p_hat itself is held
///    over the horizon (c~ is constant in (5.10)); sigma_learn is per prediction step, in the
///    units of process_noise_std (the learner fits the one-step perturbation p = x_{k+1} -
///    x^nom_{k+1});
///  - the elements are independent (diagonal W_learn): the learners predict each element apart;
///  - only the tightening changes: S (5.16), H and Gamma of (5.11) do not depend on W, and the
///    stored laws (5.13), (5.15) take the new deltas as parameters, so the database stays valid;
///    a wider tube may select another law or miss, exactly as a wider Sigma_0 does, and the
///    status and the fallbacks (saturated intervals at their midpoint, the intermediate
///    controller) are those of a wider covariance;
///  - an untrained learner reports +inf ("no information", e.g. LWPR away from its receptive
///    fields): with a cap (learned_noise_max_std(s)) every entry above it, +inf included, is
///    clamped to it (counted in RobustEpcStepInfo::learned_noise_capped); with no cap (+inf, the
///    library default) infinite entries are ignored, i.e. add nothing (counted in
///    learned_noise_ignored), so that an untrained learner cannot empty the tightened set.
///    Finite entries are never ignored; a huge finite one saturates the tube as a huge
///    covariance does. The settings reader defaults the cap to the learner's gate thresholds:
///    an element whose std exceeds its threshold is gated upstream (p_hat holds the last value
///    trusted at a std below the threshold), so the threshold bounds the uncertainty of the
///    estimate actually in use.
///  - learned_process_noise = false (the default, the thesis's fixed W) makes
///    SetLearnedProcessNoise a no-op, so the call can be made unconditionally.
///
/// A hit with fixed (A, B) does not allocate (tested), also with a learned noise term.

#include <cstdint>
#include <limits>
#include <memory>

#include "epc/controllers/controller.hpp"
#include "epc/controllers/epc/epc.hpp"
#include "epc/controllers/epc/robust/chance_constraint_tube.hpp"

namespace epc {

/// Tunables of RobustEpc.
struct RobustEpcSettings {
  TubeSettings tube;
  /// R-MPC: skip the database and solve the intermediate (soft) robust QP every step; its
  /// status is then kOk.
  bool online = false;
  /// Sect. 7.2: SetLearnedProcessNoise adds the learner's predictive variance to W (false: the
  /// call is ignored, the fixed W of the thesis).
  bool learned_process_noise = false;
  /// Cap on the learned standard deviation, one for every element (+inf: no cap; then infinite
  /// entries are ignored) ...
  double learned_noise_max_std = std::numeric_limits<double>::infinity();
  /// ... or one per state element (n) when non-empty.
  Eigen::VectorXd learned_noise_max_stds;

  /// @throws std::invalid_argument naming the first invalid field for n states.
  void Validate(int n) const;
};

/// What the last Compute did besides the EPC step.
struct RobustEpcStepInfo {
  bool projected = false;        ///< mu_0 != x_0 (5.18)
  bool outside_nominal = false;  ///< x_0 outside X_0: the intermediate controller recovered
  int saturated_rows = 0;        ///< tightened intervals shrunk to their midpoint
  /// Inputs whose interval at the current step the tube consumed (delta_u_0 reached half of
  /// it): the optimizer's first command is pinned to the box's midpoint, whatever the state.
  /// A robust controller that "does nothing" says so here (and the runner warns).
  int emptied_inputs = 0;
  /// Tightened bounds of x_1 on which the planned x_1 = A mu_0 + B u_0 + c~ sits (hits only):
  /// bit 2s for the upper bound of bounded component s, bit 2s + 1 for its lower bound. The
  /// chance constraint (5.6) says the true x_1 then leaves the nominal bound with probability
  /// at most alpha (the calibration of Ch. 5's tube).
  std::uint64_t active_first_step = 0;
  /// The learned standard deviations sigma_learn whose squares were added to W in this step's
  /// propagation, after the cap / +inf rule (n; zero when none or learned_process_noise is off).
  Eigen::VectorXd learned_std;
  /// Entries of the learner's std clamped to the cap (+inf entries with a finite cap included).
  int learned_noise_capped = 0;
  /// Infinite entries ignored (added nothing) because no finite cap was given.
  int learned_noise_ignored = 0;
};

class RobustEpc final : public Controller {
 public:
  /// @throws std::invalid_argument if `epc` is null or the tube settings are invalid.
  RobustEpc(std::unique_ptr<Epc> epc, RobustEpcSettings settings = {});

  Epc& epc() { return *epc_; }
  const Epc& epc() const { return *epc_; }
  const ChanceConstraintTube& tube() const { return tube_; }
  const RobustEpcSettings& settings() const { return settings_; }
  const RobustEpcStepInfo& last_step() const { return info_; }
  /// Whether the learned process noise is enabled (settings().learned_process_noise): the caller
  /// that owns the learner (AdaptiveEpc) feeds SetLearnedProcessNoise when it is.
  bool learned_process_noise() const { return settings_.learned_process_noise; }

  /// Sect. 7.2: the learner's predictive standard deviation of the one-step perturbation at the
  /// current query (n, per prediction step, the units of process_noise_std); its squares are
  /// added to the diagonal of W at every horizon step of the following Computes' belief
  /// propagation (W_k = W + diag(stddev^2)) until the next call. Entries above the cap are
  /// clamped to it; without a cap +inf entries are ignored (see the file comment). Empty or all
  /// zero: no learned term. Ignored (returns false) when settings().learned_process_noise is
  /// off. Does not allocate; the term is validated in full before any of it is applied.
  /// @returns whether a nonzero learned term is in use for the next Compute.
  /// @throws std::invalid_argument naming `stddev` on a wrong size, a NaN or a negative entry.
  bool SetLearnedProcessNoise(const Eigen::Ref<const Eigen::VectorXd>& stddev);
  /// sigma_learn in use for the next Compute (n), after the cap / +inf rule.
  const Eigen::VectorXd& learned_std() const { return learned_std_; }
  /// mu_0 of the last step.
  const Eigen::VectorXd& initial_mean() const { return mu0_; }
  /// Largest delta applied so far to each bounded state component (over the horizon and the
  /// run) and to each input: the fixed bound of Fig. 5.11.
  const Eigen::VectorXd& max_state_delta() const { return max_delta_x_; }
  const Eigen::VectorXd& max_input_delta() const { return max_delta_u_; }
  /// Mean over the steps so far of each bounded component's delta at the first step (x_1).
  Eigen::VectorXd mean_state_delta() const {
    return steps_ > 0 ? Eigen::VectorXd(sum_delta_x_ / static_cast<double>(steps_))
                      : Eigen::VectorXd(sum_delta_x_);
  }
  /// The state deltas (|S| x N) of the first step: the tube at the start of tracking (Fig. 5.12).
  const Eigen::MatrixXd& first_state_delta() const { return first_delta_x_; }
  /// The first step k whose tightened state set was empty at the start, or 0 (Fig. 5.12).
  int first_empty_step() const { return first_empty_; }
  /// The belief of the most uncertain step so far (largest trace of Sigma_0): its Sigma_0 and the
  /// sensor's C, V, to compare tubes at the same belief (Fig. 5.12). Empty before the first step.
  const Eigen::MatrixXd& peak_covariance() const { return peak_sigma_; }
  const Eigen::MatrixXd& peak_measurement_matrix() const { return peak_C_; }
  const Eigen::MatrixXd& peak_measurement_covariance() const { return peak_V_; }
  /// The belief of the first step: the start of trajectory tracking, where Fig. 5.12 compares
  /// the tubes. Empty before the first step.
  const Eigen::MatrixXd& start_covariance() const { return start_sigma_; }
  const Eigen::MatrixXd& start_measurement_matrix() const { return start_C_; }
  const Eigen::MatrixXd& start_measurement_covariance() const { return start_V_; }
  /// Steps so far whose state x_0 was outside X_0, and whose mu_0 was a projection.
  long outside_nominal_steps() const { return outside_steps_; }
  long projected_steps() const { return projected_steps_; }
  /// Steps so far in which the tube consumed the interval of at least one current input
  /// (RobustEpcStepInfo::emptied_inputs > 0).
  long input_emptied_steps() const { return input_emptied_steps_; }

 private:
  void DoCompute(const ControllerInput& input, ControllerOutput* out) override;
  bool DoSetAffineModel(const AffineModel& model) override;

  std::unique_ptr<Epc> epc_;
  RobustEpcSettings settings_;
  ChanceConstraintTube tube_;
  Eigen::MatrixXd tube_A_, tube_B_;  // the model the gains belong to
  ControllerInput inner_;
  Eigen::VectorXd mu0_, ancillary_, max_delta_x_, max_delta_u_, sum_delta_x_;
  long steps_ = 0;
  Eigen::MatrixXd no_rows_, no_channels_, first_delta_x_, peak_sigma_, peak_C_, peak_V_;
  Eigen::MatrixXd start_sigma_, start_C_, start_V_;
  double peak_trace_ = -1.0;
  Eigen::VectorXd x1_, dx_;  // workspaces: the planned x_1 and a state deviation
  int first_empty_ = 0;
  RobustEpcStepInfo info_;
  long outside_steps_ = 0, projected_steps_ = 0, input_emptied_steps_ = 0;
  Eigen::VectorXd learned_cap_, learned_std_, learned_var_;  // preallocated (n)
  int learned_capped_ = 0, learned_ignored_ = 0;
};

}  // namespace epc
