#pragma once
/// @file
/// How a scenario's controllers are wired to its plant: a loop structure turns the belief about
/// the plant's state into the plant's input once per step of the fastest loop. Structures are
/// plug-ins chosen by name (`control.structure`), like plants and controllers; the runner's
/// stepping, timing, logging and metrics code is the same for all of them.
///
/// Built-in structures (src/runner/structures/):
///  - `single`: one controller on the plant's own model (`control.loop`), the reference window
///    being the plant's full-state reference at the loop's prediction step. With
///    `relinearize: true` the loop's model is linearized each step about the current estimate and
///    the last command (successive linearization; controllers that keep a fixed model refuse it).
///  - `cascade` (quadrotor only, [81], Ch. 3-6): an outer loop on the translational sub-model whose
///    world-frame force becomes a thrust and attitude setpoint (differential flatness,
///    sim/cascade.hpp) for an inner loop on the attitude sub-model (`control.outer`,
///    `control.inner`, `control.max_tilt_rad`).
///
/// A loop's block:
/// @code
/// {controller: NAME, rate_hz: 200, settings: {...}, relinearize: false}
/// @endcode
/// The prediction step is the control period unless `settings.step_s` says otherwise (Sect. 3.2.1:
/// 200 Hz control, 20 ms prediction steps); reference windows are sampled at the prediction step.
/// An optional `compute_delay: {...}` (runner/compute_delay.hpp) makes the loop's output reach
/// what it drives only after the time the controller took; without it the output acts at once.

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "epc/controllers/controller.hpp"
#include "epc/controllers/registry.hpp"
#include "epc/io/config.hpp"
#include "epc/runner/compute_delay.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc/runner/run_log.hpp"
#include "epc/traj/trajectory.hpp"

namespace epc {

class RobustEpc;

/// One controller in a structure, with its preallocated input and its log columns
/// `<name>_status`, `<name>_index`, `<name>_us` (0 on steps it does not run),
/// `<name>_est_<input>` (the input-equivalent disturbance estimate of adaptive controllers) and
/// `<name>_raw_<input>` (the command before the controller's saturation to its input box,
/// ControllerOutput::u_unclamped; held between the loop's updates like its command). With a
/// compute delay it also gets `<name>_delay_ms`, the modelled time of the command computed at
/// that step (0 on steps it does not run).
///
/// A structure drives a loop once per runner step: StartStep says whether the loop computes,
/// Send hands it what the computation produced (its command, or what the structure derives from
/// it), and held() is what is in force at this step, after the compute delay if any.
class ControlLoop {
 public:
  /// Builds the controller of `block` on `spec_for(step)` (the loop's model at its prediction
  /// step); `input_names` name the loop's inputs in the log.
  /// @throws ConfigError for bad settings, or a controller whose sizes differ from the model's
  ///   (naming both).
  ControlLoop(std::string name, const ConfigNode& block,
              const std::function<ControlLoopSpec(double dt)>& spec_for,
              std::vector<std::string> input_names);

  const std::string& name() const { return name_; }
  const std::string& type() const { return type_; }
  Controller& controller() const { return *controller_; }
  double rate_hz() const { return rate_hz_; }
  double period() const { return 1.0 / rate_hz_; }
  /// The model's prediction step (the reference window's spacing).
  double step() const { return spec_.dt; }
  const ControlLoopSpec& spec() const { return spec_; }
  bool relinearize() const { return relinearize_; }
  /// The input the next Compute uses (x, covariance, reference n x N, reference_input m x N).
  ControllerInput& input() { return input_; }
  /// Runs the controller on input().
  const ControllerOutput& Compute();
  /// The last output (before the first Compute: the safe command).
  const Eigen::VectorXd& command() const { return command_; }
  /// The last output's command before the saturation (before the first Compute: the safe
  /// command).
  const Eigen::VectorXd& raw_command() const { return raw_command_; }
  /// The names of the loop's inputs (its log columns' suffixes).
  const std::vector<std::string>& input_names() const { return input_names_; }

  /// Turns on the block's `compute_delay` (if it has one) on the runner's step `step_s`, with
  /// `initial` in force until the first output arrives. Structures call it once, before the run.
  void PrepareOutput(double step_s, const Eigen::VectorXd& initial);
  /// At runner step k, with `due` whether the loop's rate schedules it: whether it computes now
  /// (due, and no earlier computation still under way). Delivers outputs that have arrived.
  bool StartStep(long k, bool due);
  /// Hands over the output of the Compute of step k (`payload`: what the loop sends on).
  void Send(long k, const Eigen::VectorXd& payload);
  /// The output in force at this step.
  const Eigen::VectorXd& held() const { return delay_ ? delay_->held() : held_; }
  /// Whether an output arrives strictly inside step k (`after_s` into it; `*payload` then points
  /// at it). Only with a compute delay.
  bool ArrivesWithin(long k, double* after_s, const Eigen::VectorXd** payload) const;
  /// The loop's compute delay, or null when it has none.
  const ComputeDelay* compute_delay() const { return delay_.get(); }

  /// Where the loop's state starts in the plant's state (its states are the contiguous block
  /// [offset, offset + n)); set by the structure.
  int state_offset() const { return state_offset_; }
  void set_state_offset(int offset) { state_offset_ = offset; }

  /// Adds the columns; a Robust EPC loop also gets `<name>_tight`, the tightened bounds of x_1
  /// its law planned on (RobustEpcStepInfo::active_first_step).
  void AddColumns(RunLog* log);
  /// Writes this loop's columns; `ran` says whether Compute ran this step.
  void Log(double* row, bool ran) const;
  /// The Robust EPC this loop runs (plain or adaptive), or null.
  const RobustEpc* robust() const { return robust_; }

 private:
  std::string name_, type_;
  double rate_hz_ = 0.0;
  bool relinearize_ = false;
  ControlLoopSpec spec_;
  std::unique_ptr<Controller> controller_;
  std::vector<std::string> input_names_;
  ControllerInput input_;
  Eigen::VectorXd command_, raw_command_, estimate_;
  int status_ = 0, index_ = -1;
  double time_us_ = 0.0;
  int first_column_ = -1;
  int raw_column_ = -1;
  const RobustEpc* robust_ = nullptr;  // found once at construction
  int tight_column_ = -1;
  int state_offset_ = 0;
  double tight_ = 0.0;
  const ControllerOutput* last_output_ = nullptr;
  std::unique_ptr<ComputeDelaySettings> delay_settings_;  // parsed at construction
  std::unique_ptr<ComputeDelay> delay_;                   // built by PrepareOutput
  Eigen::VectorXd held_;                                  // the output without a delay
  int delay_column_ = -1;
};

/// What the estimator tells the loops besides its mean: the state covariance and its sensor's
/// measurement matrix C (channels x n) with the covariance V of its last measurement.
struct BeliefView {
  const Eigen::MatrixXd* covariance = nullptr;
  const Eigen::MatrixXd* measurement_matrix = nullptr;
  const Eigen::MatrixXd* measurement_covariance = nullptr;
};

/// Writes into `in` the covariance and measurement model of the loop whose state is the
/// contiguous block [first, first + size) of the plant's state: the block of P, and the sensor
/// channels that observe only that block (their columns of C and their rows/columns of V).
/// Leaves them empty when `belief.covariance` is null. Does not allocate once sized.
void SetLoopBelief(const BeliefView& belief, int first, int size, ControllerInput* in);

/// The seam: belief in, plant input out, once per step of the fastest loop.
class LoopStructure {
 public:
  virtual ~LoopStructure() = default;
  /// The loops, slowest first; the last runs at every step (its rate is the run's step rate).
  virtual std::vector<ControlLoop*> loops() = 0;
  /// Adds the loops' and the structure's own columns.
  virtual void AddColumns(RunLog* log) = 0;
  /// The plant input `u` (size m, preallocated) for step k at time t from the belief: mean `x`
  /// and `belief` (all null when the controllers see the true state). Writes its columns.
  virtual void Step(long k, double t, const Eigen::VectorXd& x, const BeliefView& belief,
                    Eigen::VectorXd* u, double* row) = 0;
  /// After Step(k): whether a delayed command reaches the plant strictly inside step k
  /// (runner/compute_delay.hpp). Then `after_s` is its time into the step and `u_after` (size m)
  /// the plant input from then on; the runner splits the plant step there.
  virtual bool InStepArrival(long k, double* after_s, Eigen::VectorXd* u_after) const {
    (void)k;
    (void)after_s;
    (void)u_after;
    return false;
  }
};

/// What a structure factory reads.
struct StructureContext {
  const ConfigNode& control;  ///< the `control:` block
  const PlantSetup& plant;
  const Trajectory& trajectory;
};

using StructureFactory = std::function<std::unique_ptr<LoopStructure>(const StructureContext&)>;

/// The name -> structure table.
class StructureRegistry {
 public:
  static StructureRegistry& Instance();
  void Register(const std::string& name, const std::string& description, StructureFactory factory);
  /// @throws ConfigError naming `control.structure` for an unknown name (listing the known ones).
  std::unique_ptr<LoopStructure> Create(const std::string& name,
                                        const StructureContext& context) const;
  std::vector<std::pair<std::string, std::string>> List() const;

 private:
  StructureRegistry();
  struct Entry {
    std::string description;
    StructureFactory factory;
  };
  std::vector<std::pair<std::string, Entry>> entries_;
};

}  // namespace epc
