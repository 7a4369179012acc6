#pragma once
/// @file
/// The controller node's supervisor (thesis App. A.1's state machine, reduced to what a closed
/// loop needs): which command the node sends at each tick.
///
///   idle  --(fresh estimate and a reference)-->  track
///   track --(estimate older than stale_after_s, or not finite)-->  hold
///   hold  --(fresh estimate again)-->  track
///   hold  --(still stale after hold_for_s)-->  land   (final until restart)
///
/// idle and hold send the plant's safe command (the operating point: hover thrust, no torques);
/// land sends the vehicle's descent command; track sends the controller's. Plain C++17 with no
/// ROS type, so it is tested on its own.

#include <string>

namespace epc_ros {

enum class FlightMode { kIdle, kTrack, kHold, kLand };

/// "idle", "track", "hold", "land".
const char* ToString(FlightMode mode);

/// Settings of FlightModeMachine.
struct FlightModeSettings {
  double stale_after_s = 0.05;  ///< an estimate older than this is stale (10 periods at 200 Hz)
  double hold_for_s = 1.0;      ///< hold this long on a stale estimate, then land
  /// @throws std::invalid_argument naming the field.
  void Validate() const;
};

/// What the supervisor sees at a tick.
struct FlightObservation {
  double now_s = 0.0;             ///< the node's clock
  bool has_estimate = false;      ///< an estimate has ever arrived
  double estimate_stamp_s = 0.0;  ///< its time on the same clock
  bool estimate_finite = false;   ///< it (and its covariance) had no NaN/Inf
  bool has_reference = false;
};

class FlightModeMachine {
 public:
  explicit FlightModeMachine(FlightModeSettings settings = {});
  /// Advances on one observation and returns the mode for this tick.
  FlightMode Update(const FlightObservation& observation);
  FlightMode mode() const { return mode_; }
  /// Why the last transition happened (empty before any).
  const std::string& reason() const { return reason_; }

 private:
  void Enter(FlightMode mode, const std::string& reason);
  FlightModeSettings settings_;
  FlightMode mode_ = FlightMode::kIdle;
  double stale_since_s_ = 0.0;
  std::string reason_;
};

}  // namespace epc_ros
