#pragma once
/// @file
/// Reads the model-learning block of a controller's YAML settings (thesis Sect. 4.1.1) into a
/// PerturbationEstimator: the learner by name, its parameters, the uncertainty gate and the
/// low-pass filter. Every key is optional except `type`:
/// @code
/// learner:
///   type: lwpr                 # lwpr | issgpr | luenberger
///   gate_threshold: 0.5        # or gate_thresholds: [...] per element (default: never gate)
///   filter: {cutoff_hz: 2.0}   # or {time_constant: 0.1} (default: no filter)
///   compensate: true           # u_p = -B^+ p_hat in the cost (4.2) (default true)
///   lwpr: {init_D: 25, init_alpha: 50, w_gen: 0.1, w_prune: 1.0, penalty: 1e-6,
///          init_lambda: 0.999, final_lambda: 0.99999, tau_lambda: 0.9999, diag_only: true,
///          update_D: true, meta: false, meta_rate: 250, max_receptive_fields: 1000,
///          require_noise_estimate: false,
///          norm_in: [...], norm_out: [...]}
///   issgpr: {num_frequencies: 100, length_scales: [...], signal_std: 1, noise_std: 0.1,
///            norm_out: [...], seed: 1}
///   luenberger: {gain: 0.2}    # or gain_diagonal: [...]
///   context: true              # z = [x; u; context] with the loop's context (read by the
///                              # controller registry; norm_in / length_scales then cover it)
///   query: state               # state | reference: what z is built from (LearnerQuery)
///   along_horizon: false       # a c~_j per horizon step from the reference window (AdaptiveEpc)
/// @endcode

#include <memory>

#include "epc/io/config.hpp"
#include "epc/learning/learner_factory.hpp"
#include "epc/learning/perturbation_estimator.hpp"

namespace epc {

/// What the learner's query z = [x; u] is built from, in the samples it learns and in the
/// predictions it makes.
enum class LearnerQuery {
  /// z = [x_k; u_k], the state estimate and the command applied over the step (Sect. 4.1.1).
  kState,
  /// z = [r_k; u_r,k], the reference state and nominal input the loop tracks at the step (its
  /// window's first column; u* when the reference carries no input). The target p is unchanged.
  /// Why: the sample p = x_{k+1} - A x_k - B u_k - c of an estimated state carries the estimate's
  /// error e_k with the opposite sign of the query's x_k, and u_k = -K x_k + ... carries it too,
  /// so a learner fitted on z = [x; u] learns the error's reversion as a dependence on x and u.
  /// On the Ch. 5 line (EKF on motion capture, velocity error 0.021 m/s, white per step), a
  /// linear fit of p_vx on [x_k; u_k] has R^2 0.34 in the lateral axis where the true perturbation
  /// is nil (coefficient 1.08 per m/s), and LWPR fitted on it diverges (the -80 N estimate). The
  /// reference is exogenous: none of the estimate's error reaches it (an instrumental variable,
  /// as in closed-loop identification), and the learned map remains a function of where the
  /// vehicle is (position, velocity), which is what a learned model has over an observer.
  kReference,
};

/// Parses `query:` ("state" or "reference"). @throws ConfigError naming the key otherwise.
LearnerQuery ParseLearnerQuery(const ConfigNode& node);

/// A parsed learning block.
struct LearnerConfig {
  PerturbationLearnerSettings learner;
  PerturbationEstimatorSettings estimator;
  /// Subtract the compensating input u_p = -B^+ p_hat in the cost of (4.2).
  bool compensate = true;
  LearnerQuery query = LearnerQuery::kState;
  /// Evaluate the learned perturbation along the reference window: one c~_j per horizon step.
  bool along_horizon = false;
};

/// Parses `node` (the `learner:` block) for a loop with `state_size` states, `input_size`
/// inputs, control period `dt` and `context_size` context entries in the query.
/// @throws ConfigError naming the file, line and key of the first bad entry.
LearnerConfig ParseLearnerConfig(const ConfigNode& node, int state_size, int input_size, double dt,
                                 int context_size = 0);

/// Builds the estimator of a parsed block. @throws std::invalid_argument on invalid settings.
std::unique_ptr<PerturbationEstimator> MakePerturbationEstimator(const LearnerConfig& config);

}  // namespace epc
