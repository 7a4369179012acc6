#include "epc/controllers/controller.hpp"

#include <exception>
#include <limits>

#include "epc/core/check.hpp"
#include "epc/core/linearize.hpp"

namespace epc {
namespace {

// True when every entry of `m` is finite: x - x is 0 for a finite x and NaN otherwise, so the sum
// of the differences is 0 exactly then. One vectorised pass without a branch per entry (Eigen's
// allFinite tests them one at a time), for the checks every step pays; true when `m` is empty.
template <class Derived>
bool FiniteEntries(const Eigen::MatrixBase<Derived>& m) {
  const auto a = m.derived().array();
  return (a - a).sum() == 0;
}

}  // namespace

const char* ToString(ControllerStatus status) {
  switch (status) {
    case ControllerStatus::kOk:
      return "ok";
    case ControllerStatus::kIntermediate:
      return "intermediate";
    case ControllerStatus::kFallback:
      return "fallback";
    case ControllerStatus::kBadEstimate:
      return "bad_estimate";
  }
  return "unknown";
}

Controller::Controller(std::string name, int state_size, int input_size, int reference_steps,
                       Eigen::VectorXd safe_command, long reserve_steps)
    : name_(std::move(name)),
      state_size_(state_size),
      input_size_(input_size),
      horizon_(reference_steps),
      safe_command_(std::move(safe_command)),
      status_counts_(4, 0) {
  EPC_CHECK(state_size_ >= 1 && input_size_ >= 1, name_ << ": state and input sizes must be >= 1");
  EPC_CHECK(horizon_ >= 1, name_ << ": reference window must have >= 1 step");
  EPC_CHECK(safe_command_.size() == input_size_ && safe_command_.allFinite(),
            name_ << ": safe command must be a finite vector of size " << input_size_);
  output_.u = safe_command_;
  output_.u_unclamped = safe_command_;
  compute_times_us_.reserve(static_cast<std::size_t>(reserve_steps));
}

const ControllerOutput& Controller::Compute(const ControllerInput& input) {
  EPC_CHECK(input.x.size() == state_size_, name_ << ": ControllerInput.x must have " << state_size_
                                                 << " entries, got " << input.x.size());
  EPC_CHECK(input.reference.rows() == state_size_ && input.reference.cols() == horizon_,
            name_ << ": ControllerInput.reference must be " << state_size_ << "x" << horizon_
                  << ", got " << input.reference.rows() << "x" << input.reference.cols());
  EPC_CHECK(input.reference_input.size() == 0 || (input.reference_input.rows() == input_size_ &&
                                                  input.reference_input.cols() == horizon_),
            name_ << ": ControllerInput.reference_input must be empty or " << input_size_ << "x"
                  << horizon_ << ", got " << input.reference_input.rows() << "x"
                  << input.reference_input.cols());
  const auto t0 = std::chrono::steady_clock::now();
  output_.status = ControllerStatus::kOk;
  output_.controller_index = -1;
  output_.qp_iterations = 0;
  output_.candidates = 0;
  bool safe = true;  // the base substitutes the safe command
  if (!FiniteEntries(input.x) || !FiniteEntries(input.reference) ||
      !FiniteEntries(input.reference_input)) {
    output_.status = ControllerStatus::kBadEstimate;
  } else {
    // NaN marks "not set by DoCompute" (a law that sets it writes a finite command, or its u is
    // not finite either and the step falls back). No allocation: the size stays m.
    output_.u_unclamped.setConstant(std::numeric_limits<double>::quiet_NaN());
    try {
      DoCompute(input, &output_);
      safe = output_.u.size() != input_size_ || !FiniteEntries(output_.u);
    } catch (const std::exception&) {
      // safe stays true
    }
    if (safe) output_.status = ControllerStatus::kFallback;
  }
  if (safe) {
    output_.u = safe_command_;
    output_.u_unclamped = safe_command_;
  } else if (output_.u_unclamped.size() != input_size_ || !FiniteEntries(output_.u_unclamped)) {
    output_.u_unclamped = output_.u;
  }
  const double us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  output_.compute_time_us = us;
  if (compute_times_us_.size() < compute_times_us_.capacity()) compute_times_us_.push_back(us);
  ++status_counts_[static_cast<std::size_t>(output_.status)];
  return output_;
}

bool Controller::SetAffineModel(const AffineModel& model) {
  CheckSize(model.A, state_size_, state_size_, "Controller::SetAffineModel: A");
  CheckSize(model.B, state_size_, input_size_, "Controller::SetAffineModel: B");
  CheckSize(model.c, state_size_, 1, "Controller::SetAffineModel: c");
  EPC_CHECK(model.A.allFinite() && model.B.allFinite() && model.c.allFinite(),
            name_ << ": SetAffineModel: the model must be finite");
  return DoSetAffineModel(model);
}

bool Controller::SetInputCompensation(const Eigen::VectorXd& u_p) {
  EPC_CHECK(u_p.size() == 0 || u_p.size() == input_size_,
            name_ << ": SetInputCompensation: u_p must be empty or have " << input_size_
                  << " entries, got " << u_p.size());
  EPC_CHECK(u_p.allFinite(), name_ << ": SetInputCompensation: u_p must be finite");
  if (u_p.size() == 0) return DoSetInputCompensation(Eigen::VectorXd::Zero(input_size_));
  return DoSetInputCompensation(u_p);
}

}  // namespace epc
