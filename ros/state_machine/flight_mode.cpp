#include "flight_mode.hpp"

#include <cmath>
#include <stdexcept>

namespace epc_ros {

const char* ToString(FlightMode mode) {
  switch (mode) {
    case FlightMode::kIdle:
      return "idle";
    case FlightMode::kTrack:
      return "track";
    case FlightMode::kHold:
      return "hold";
    case FlightMode::kLand:
      return "land";
  }
  return "unknown";
}

void FlightModeSettings::Validate() const {
  if (!(stale_after_s > 0.0) || !std::isfinite(stale_after_s)) {
    throw std::invalid_argument("stale_after_s: expected a positive time, got " +
                                std::to_string(stale_after_s));
  }
  if (!(hold_for_s >= 0.0) || !std::isfinite(hold_for_s)) {
    throw std::invalid_argument("hold_for_s: expected a time >= 0, got " +
                                std::to_string(hold_for_s));
  }
}

FlightModeMachine::FlightModeMachine(FlightModeSettings settings) : settings_(settings) {
  settings_.Validate();
}

void FlightModeMachine::Enter(FlightMode mode, const std::string& reason) {
  mode_ = mode;
  reason_ = reason;
}

FlightMode FlightModeMachine::Update(const FlightObservation& o) {
  const bool fresh = o.has_estimate && o.estimate_finite &&
                     o.now_s - o.estimate_stamp_s <= settings_.stale_after_s;
  switch (mode_) {
    case FlightMode::kIdle:
      if (fresh && o.has_reference) Enter(FlightMode::kTrack, "estimate and reference received");
      break;
    case FlightMode::kTrack:
      if (!fresh) {
        stale_since_s_ = o.now_s;
        Enter(FlightMode::kHold, o.has_estimate && !o.estimate_finite ? "the estimate is not finite"
                                                                      : "the estimate is stale");
      }
      break;
    case FlightMode::kHold:
      if (fresh) {
        Enter(FlightMode::kTrack, "the estimate is back");
      } else if (o.now_s - stale_since_s_ >= settings_.hold_for_s) {
        Enter(FlightMode::kLand, "no estimate for hold_for_s");
      }
      break;
    case FlightMode::kLand:
      break;
  }
  return mode_;
}

}  // namespace epc_ros
