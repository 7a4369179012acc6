#pragma once
/// @file
/// The one virtual seam of the controller family (STYLE.md rule 3, Drake's NVI form).
///
/// `Compute(input)` is public and non-virtual: it checks sizes, rejects non-finite estimates,
/// times the call and records statistics, then calls the private `DoCompute`. If `DoCompute`
/// fails (throws, or returns a non-finite command), the controller returns its safe command with
/// status kFallback: the real-time path never emits NaN and never propagates an exception.

#include <Eigen/Core>
#include <chrono>
#include <string>
#include <vector>

namespace epc {

struct AffineModel;

/// What a controller is given at each control step.
struct ControllerInput {
  Eigen::VectorXd x;           ///< state estimate (mean), size n
  Eigen::MatrixXd covariance;  ///< state covariance (n x n), or empty when not estimated
  /// The estimator's sensor as the loop sees it: measurement matrix C (channels x n) and the
  /// covariance V it reported with its last measurement (channels x channels), so that Robust
  /// EPC propagates the belief with the measurements it will receive (5.3). Empty when not
  /// estimated or when the sensor observes none of the loop's states.
  Eigen::MatrixXd measurement_matrix;
  Eigen::MatrixXd measurement_covariance;
  Eigen::MatrixXd reference;  ///< n x N window r_1..r_N (absolute states)
  /// m x N nominal inputs u_r,1..u_r,N along the reference (from the trajectory by differential
  /// flatness, Sect. 6.1.1), or empty when the reference gives none. Controllers may ignore it.
  Eigen::MatrixXd reference_input;
  /// Quantities outside the loop's state that a model learner may condition on (e.g. the
  /// vehicle's position for an attitude loop, where a disturbance is defined by position), or
  /// empty. What it holds is the loop's ControlLoopSpec::context_names.
  Eigen::VectorXd context;
  /// The command the plant actually received from this loop over the previous step, after any
  /// saturation downstream of the controller (e.g. the cascade's thrust and tilt limits), size m;
  /// empty when it is the controller's own last command. Model learners build their sample
  /// p = x_k - x_k^nom from it (Sect. 4.1.1).
  Eigen::VectorXd applied_input;
  double time = 0.0;  ///< s
};

/// How a command was produced.
enum class ControllerStatus {
  kOk,            ///< the controller's primary law (optimal QP, database hit, ...)
  kIntermediate,  ///< a fallback law of the algorithm itself (e.g. EPC's intermediate QP)
  kFallback,      ///< the safe command: the algorithm failed this step
  kBadEstimate,   ///< the estimate contained NaN/Inf; the safe command was returned
};

/// Human-readable name of a ControllerStatus.
const char* ToString(ControllerStatus status);

/// A command and what produced it.
struct ControllerOutput {
  Eigen::VectorXd u;  ///< command, size m (always finite)
  /// The command before the controller's final saturation to its input box, size m: what the
  /// law (optimizer, database element, feedback) asked for. Equal to `u` when no clamp acted,
  /// so `u != u_unclamped` says the clamp changed the command, and a value outside the box says
  /// the law's own command left it (the thesis's controllers enforce the limits in the
  /// optimizer). A controller that wraps another carries the inner pre-clamp command through
  /// its own additions (e.g. Robust EPC's ancillary feedback), so no clamp anywhere in the chain
  /// is hidden. Controllers that never clamp leave it unset and `Compute` copies `u`; the safe
  /// command (kFallback, kBadEstimate) has u_unclamped = u.
  Eigen::VectorXd u_unclamped;
  ControllerStatus status = ControllerStatus::kOk;
  int controller_index = -1;  ///< database element used, -1 for none / intermediate
  int qp_iterations = 0;
  /// Stored controllers evaluated by a database query this step (EPC, explicit NMPC), else 0.
  int candidates = 0;
  double compute_time_us = 0.0;  ///< wall time of this Compute call
  /// Adaptive controllers: the estimated disturbance as an input-equivalent (the plant behaves
  /// as if it received u + d), size m. Empty for controllers that estimate none.
  Eigen::VectorXd disturbance_estimate;
};

/// Base class of every controller.
class Controller {
 public:
  virtual ~Controller() = default;
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  /// One control step. Never throws for a well-sized input; never returns a non-finite command.
  /// @throws std::invalid_argument if `input.x` or `input.reference` has the wrong size.
  const ControllerOutput& Compute(const ControllerInput& input);

  int state_size() const { return state_size_; }
  int input_size() const { return input_size_; }
  int horizon() const { return horizon_; }
  const std::string& name() const { return name_; }
  /// Wall times of the Compute calls so far, microseconds (up to the reserved capacity).
  const std::vector<double>& compute_times_us() const { return compute_times_us_; }
  /// Counts of each ControllerStatus so far, indexed by the enum value.
  const std::vector<long>& status_counts() const { return status_counts_; }
  /// The command returned when the algorithm fails.
  const Eigen::VectorXd& safe_command() const { return safe_command_; }

  /// Successive linearization: replaces the prediction model by `model` (A, B, c~ in deviation
  /// coordinates about the controller's nominal point) from the next Compute on.
  /// @returns false (and changes nothing) for controllers that keep a fixed model.
  /// @throws std::invalid_argument for a wrongly sized or non-finite model.
  bool SetAffineModel(const AffineModel& model);

  /// Learned compensation: the input u_p (deviation coordinates, size m; empty for zero) that the
  /// cost's input term is centred on, `(u - u_p)' R (u - u_p)` in (4.2) and (6.1), so a learned
  /// offset c~ is countered without the input penalty fighting it. Sent together with a model
  /// whose c~ holds the learned perturbation.
  /// @returns false (and changes nothing) for controllers whose cost has no such term.
  /// @throws std::invalid_argument for a wrongly sized or non-finite u_p.
  bool SetInputCompensation(const Eigen::VectorXd& u_p);

 protected:
  /// @param reference_steps number of reference columns Compute expects (the horizon N).
  Controller(std::string name, int state_size, int input_size, int reference_steps,
             Eigen::VectorXd safe_command, long reserve_steps = 200000);

 private:
  /// Writes `out->u` (size m, preallocated) and may set status, index and iterations. A law that
  /// saturates its command writes the command before the saturation to `out->u_unclamped` (size
  /// m, preallocated); left unset, it is taken to be `out->u`.
  virtual void DoCompute(const ControllerInput& input, ControllerOutput* out) = 0;
  /// Takes a new model (sizes and finiteness checked); the default keeps the fixed one.
  virtual bool DoSetAffineModel(const AffineModel& /*model*/) { return false; }
  /// Takes a new compensating input (size m, finite; checked); the default has none.
  virtual bool DoSetInputCompensation(const Eigen::VectorXd& /*u_p*/) { return false; }

  std::string name_;
  int state_size_;
  int input_size_;
  int horizon_;
  Eigen::VectorXd safe_command_;
  ControllerOutput output_;
  std::vector<double> compute_times_us_;
  std::vector<long> status_counts_;
};

}  // namespace epc
