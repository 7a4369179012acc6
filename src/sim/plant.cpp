#include "epc/sim/plant.hpp"

#include <utility>

namespace epc {

const char* ToString(PlantStatus status) {
  switch (status) {
    case PlantStatus::kOk:
      return "ok";
    case PlantStatus::kNonFiniteState:
      return "non-finite state";
    case PlantStatus::kCrashed:
      return "crashed";
  }
  return "unknown";
}

void PlantIntegratorSettings::Validate() const {
  EPC_CHECK(std::isfinite(max_step) && max_step > 0.0,
            "PlantIntegratorSettings.max_step must be > 0, got " << max_step);
  EPC_CHECK(abs_tol > 0.0, "PlantIntegratorSettings.abs_tol must be > 0, got " << abs_tol);
  EPC_CHECK(rel_tol >= 0.0, "PlantIntegratorSettings.rel_tol must be >= 0, got " << rel_tol);
}

Plant::Plant(std::string name, int state_size, int input_size)
    : name_(std::move(name)),
      input_size_(input_size),
      state_(Eigen::VectorXd::Zero(state_size)),
      scratch_(Eigen::VectorXd::Zero(state_size)) {}

PlantStatus Plant::Step(const Eigen::Ref<const Eigen::VectorXd>& command, double dt) {
  EPC_CHECK(command.size() == input_size_, name_ << " plant: command must have size " << input_size_
                                                 << ", got " << command.size());
  EPC_CHECK(command.allFinite(), name_ << " plant: command must be finite");
  EPC_CHECK(std::isfinite(dt) && dt > 0.0, name_ << " plant: dt must be > 0, got " << dt);
  if (status_ != PlantStatus::kOk) return status_;
  scratch_ = state_;
  // The derived plant may keep internal states (actuators, delay lines); a diverged step leaves
  // the published state at its last finite value and reports the outcome.
  if (!DoStep(command, time_, dt, &scratch_) || !scratch_.allFinite()) {
    status_ = PlantStatus::kNonFiniteState;
    return status_;
  }
  state_ = scratch_;
  time_ += dt;
  // A terminal state (a crash) is published, so the caller sees where the plant ended up.
  status_ = DoCheckState(state_, time_);
  return status_;
}

void Plant::Reset(const Eigen::Ref<const Eigen::VectorXd>& x0, double t0) {
  EPC_CHECK(x0.size() == state_.size(), name_ << " plant: initial state must have size "
                                              << state_.size() << ", got " << x0.size());
  EPC_CHECK(x0.allFinite(), name_ << " plant: initial state must be finite");
  EPC_CHECK(std::isfinite(t0), name_ << " plant: initial time must be finite");
  state_ = x0;
  time_ = t0;
  status_ = PlantStatus::kOk;
  DoReset(state_, t0);
}

}  // namespace epc
