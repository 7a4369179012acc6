#include "flight_mode.hpp"

#include <cmath>
#include <stdexcept>

namespace epc_ros {

const char* ToString(FlightMode mode) {
  switch (mode) {
    case FlightMode::kIdle:
      return "idle";
    case FlightMode::kTakeoff:
      return "takeoff";
    case FlightMode::kHover:
      return "hover";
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
  if (!(arrive_within_m > 0.0) || !std::isfinite(arrive_within_m)) {
    throw std::invalid_argument("arrive_within_m: expected a positive distance, got " +
                                std::to_string(arrive_within_m));
  }
}

FlightModeMachine::FlightModeMachine(FlightModeSettings settings) : settings_(settings) {
  settings_.Validate();
}

bool FlightModeMachine::Controlled(FlightMode mode) {
  return mode == FlightMode::kTakeoff || mode == FlightMode::kHover || mode == FlightMode::kTrack;
}

void FlightModeMachine::Enter(FlightMode mode, const std::string& reason) {
  mode_ = mode;
  reason_ = reason;
}

bool FlightModeMachine::Step(const FlightObservation& o, bool fresh) {
  if (Controlled(mode_) && !fresh) {
    resume_ = mode_;
    stale_since_s_ = o.now_s;
    Enter(FlightMode::kHold, o.has_estimate && !o.estimate_finite ? "the estimate is not finite"
                                                                  : "the estimate is stale");
    return true;
  }
  switch (mode_) {
    case FlightMode::kIdle:
      if (fresh && o.has_reference) {
        Enter(FlightMode::kTakeoff, "estimate and reference received");
        return true;
      }
      return false;
    case FlightMode::kTakeoff:
      if (o.distance_to_start_m <= settings_.arrive_within_m) {
        Enter(FlightMode::kHover, "at the reference's start");
        return true;
      }
      return false;
    case FlightMode::kHover:
      if (o.reference_moving) {
        Enter(FlightMode::kTrack, "the reference moves");
        return true;
      }
      return false;
    case FlightMode::kTrack:
      return false;
    case FlightMode::kHold:
      if (fresh) {
        Enter(resume_, "the estimate is back");
        return true;
      }
      if (o.now_s - stale_since_s_ >= settings_.hold_for_s) {
        Enter(FlightMode::kLand, "no estimate for hold_for_s");
        return true;
      }
      return false;
    case FlightMode::kLand:
      return false;
  }
  return false;
}

FlightMode FlightModeMachine::Update(const FlightObservation& o) {
  const bool fresh = o.has_estimate && o.estimate_finite &&
                     o.now_s - o.estimate_stamp_s <= settings_.stale_after_s;
  // Each transition leaves a mode for another, so the chain is at most idle -> track (3 steps)
  // or hold -> its mode -> the next.
  for (int i = 0; i < 4 && Step(o, fresh); ++i) {
  }
  return mode_;
}

}  // namespace epc_ros
