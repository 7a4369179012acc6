#pragma once
/// @file
/// Compute delay of a control loop: the command a loop computes at tick t_k reaches what it drives
/// (the plant, or the inner loop of a cascade) at t_k + d_k, where d_k is the time the controller
/// took, and until then the previous command is held (zero-order hold, as a real loop would).
///
/// The simulation otherwise applies every command at the instant its state was sampled, so the
/// thesis's findings that hinge on computation time cannot appear: R-MPC's online QP on the
/// ODROID-XU4 (Sect. 5.2.2, Table 5.1) and the full database search of Table 6.4 that took
/// "over 100 ms" and crashed the quadrotor (Sect. 6.2.2).
///
/// Two models of d_k (a loop block's `compute_delay:`; absent, the loop has no delay):
///  - `thesis_tables` (deterministic, the default for scenarios): each step's time is given by the
///    path the controller took, from the thesis's component tables,
///    @f[ d_k = t_{\mathrm{path}(k)} + t_{\mathrm{cand}} \, n_{\mathrm{cand}}(k), @f]
///    with path(k) the step's ControllerStatus (kOk: the primary law, e.g. a database hit or
///    R-MPC's QP; kIntermediate: EPC's intermediate QP or the explicit NMPC's safety controller;
///    kFallback/kBadEstimate: the safe command) and n_cand(k) the stored laws a database query
///    evaluated (ControllerOutput::candidates). E.g. Table 5.1 gives t_ok = 1.089 ms (query) and
///    t_intermediate = 1.303 ms; Table 6.4's ">100 ms" over a 570-law database gives
///    t_cand >= 0.175 ms.
///  - `host_scaled` (NOT deterministic: two runs differ): d_k is the wall time of the step on
///    this machine (ControllerOutput::compute_time_us) times a platform factor, `platform:` by
///    name (PlatformFactor) or `factor:` directly.
///
/// Timing is resolved on the runner's step grid (the fastest loop's period h). A command
/// computed at step k arrives at s = k + d_k / h steps. A loop whose previous command has not
/// arrived yet does not start a new computation (the computation is single-threaded): it skips
/// its ticks until the command arrives. An arrival inside a step (s not whole) is exact for the
/// loop that drives the plant: the runner splits that plant step at the arrival
/// (LoopStructure::InStepArrival). For a loop that feeds an inner loop, the command takes effect
/// at the inner loop's next tick, which is when a sampled inner loop would first read it.
///
/// Block:
/// @code
/// compute_delay: {model: thesis_tables, times_ms: {ok: 1.089, intermediate: 1.303,
///                 fallback: 1.089, per_candidate: 0.0}}
/// compute_delay: {model: host_scaled, platform: odroid_xu4}   # or factor: 120
/// @endcode
/// `times_ms.fallback` defaults to `times_ms.ok`; the others default to 0.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "epc/controllers/controller.hpp"
#include "epc/io/config.hpp"

namespace epc {

/// How a step's compute time is obtained.
enum class ComputeDelayModel {
  kThesisTables,  ///< from the step's path and the thesis's component times (deterministic)
  kHostScaled,    ///< the step's measured wall time times a platform factor (not deterministic)
};

/// Name of a ComputeDelayModel as written in a scenario.
const char* ToString(ComputeDelayModel model);

/// Settings of one loop's compute delay.
struct ComputeDelaySettings {
  ComputeDelayModel model = ComputeDelayModel::kThesisTables;
  double ok_ms = 0.0;             ///< thesis_tables: a step on the primary law
  double intermediate_ms = 0.0;   ///< thesis_tables: a step on the intermediate/safety law
  double fallback_ms = 0.0;       ///< thesis_tables: a step that returned the safe command
  double per_candidate_ms = 0.0;  ///< thesis_tables: each stored law a query evaluated
  std::string platform;           ///< host_scaled: the platform's name (empty: `factor` given)
  double factor = 1.0;            ///< host_scaled: platform time / this host's time

  bool deterministic() const { return model == ComputeDelayModel::kThesisTables; }
  /// @throws std::invalid_argument for a negative or non-finite time, or a factor <= 0.
  void Validate() const;
};

/// The named platforms of `host_scaled` and their factors (platform time / host time), each
/// with where it comes from.
struct PlatformFactorEntry {
  std::string name;
  double factor;
  std::string source;
};
const std::vector<PlatformFactorEntry>& PlatformFactors();

/// Reads a loop's `compute_delay:` block.
/// @throws ConfigError naming the key as written: an unknown `model`, an unknown `platform`
///   (listing the known ones), a negative time, a non-positive factor, a key the model does not
///   take, or `platform` together with `factor`.
ComputeDelaySettings ParseComputeDelay(const ConfigNode& block);

/// The modelled compute time d_k of a step that produced `out`, seconds (finite, >= 0).
double ModelledComputeTime(const ComputeDelaySettings& settings, const ControllerOutput& out);

/// What the delay did over a run.
struct ComputeDelayStats {
  long computed = 0;       ///< commands computed
  long skipped_ticks = 0;  ///< ticks the loop was due but still computing
  long late = 0;           ///< commands that took longer than the loop's period
  double sum_s = 0.0;      ///< sum of the modelled delays
  double max_s = 0.0;      ///< largest modelled delay
};

/// The zero-order hold of one loop's output under compute delay, on the runner's step grid.
/// Holds a payload (the loop's command, or what a structure derives from it, e.g. a cascade's
/// attitude setpoint). Does not allocate once sized.
class ComputeDelay {
 public:
  /// @param step_s the runner's step h (the fastest loop's period), > 0.
  /// @param loop_period_s the loop's own period (for ComputeDelayStats::late).
  ComputeDelay(ComputeDelaySettings settings, double step_s, double loop_period_s);

  const ComputeDelaySettings& settings() const { return settings_; }

  /// Sets the payload in force before the first command arrives.
  void Reset(const Eigen::VectorXd& initial);

  /// At step k: delivers a pending payload whose arrival is at or before k; returns whether the
  /// loop is free to compute (no computation still running). Call once per step, in order.
  bool Advance(long k, bool due);

  /// Submits the payload computed at step k by a step that produced `out`; it arrives after the
  /// modelled time (at once when that is 0).
  void Submit(long k, const ControllerOutput& out, const Eigen::VectorXd& payload);

  /// The payload in force at the current step.
  const Eigen::VectorXd& held() const { return held_; }

  /// Whether the pending payload arrives strictly inside step k, i.e. in (k, k + 1) steps;
  /// `after_s` receives the time into the step.
  bool ArrivesWithin(long k, double* after_s) const;
  /// The pending payload (valid while one is pending).
  const Eigen::VectorXd& pending() const { return pending_; }

  /// The modelled delay of the last command submitted, seconds.
  double last_delay_s() const { return last_delay_s_; }
  const ComputeDelayStats& stats() const { return stats_; }

 private:
  ComputeDelaySettings settings_;
  double step_s_;
  double loop_period_s_;
  Eigen::VectorXd held_, pending_;
  bool has_pending_ = false;
  double arrival_steps_ = 0.0;  // the pending payload's arrival, in steps
  double last_delay_s_ = 0.0;
  ComputeDelayStats stats_;
};

}  // namespace epc
