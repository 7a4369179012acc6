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
/// A hit with fixed (A, B) does not allocate (tested).

#include <cstdint>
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
};

/// What the last Compute did besides the EPC step.
struct RobustEpcStepInfo {
  bool projected = false;        ///< mu_0 != x_0 (5.18)
  bool outside_nominal = false;  ///< x_0 outside X_0: the intermediate controller recovered
  int saturated_rows = 0;        ///< tightened intervals shrunk to their midpoint
  /// Tightened bounds of x_1 on which the planned x_1 = A mu_0 + B u_0 + c~ sits (hits only):
  /// bit 2s for the upper bound of bounded component s, bit 2s + 1 for its lower bound. The
  /// chance constraint (5.6) says the true x_1 then leaves the nominal bound with probability
  /// at most alpha (the calibration of Ch. 5's tube).
  std::uint64_t active_first_step = 0;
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
  /// Steps so far whose state x_0 was outside X_0, and whose mu_0 was a projection.
  long outside_nominal_steps() const { return outside_steps_; }
  long projected_steps() const { return projected_steps_; }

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
  double peak_trace_ = -1.0;
  Eigen::VectorXd x1_, dx_;  // workspaces: the planned x_1 and a state deviation
  int first_empty_ = 0;
  RobustEpcStepInfo info_;
  long outside_steps_ = 0, projected_steps_ = 0;
};

}  // namespace epc
