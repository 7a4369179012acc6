#pragma once
/// @file
/// The controller node's supervisor (thesis App. A.1's state machine): which reference the
/// controller tracks at each tick, or which command replaces it.
///
///   idle    --(fresh estimate and a reference)-->  takeoff
///   takeoff --(within arrive_within_m of the reference's first sample)-->  hover
///   hover   --(the reference moves: the trajectory's clock has started)-->  track
///   takeoff, hover, track --(estimate older than stale_after_s, or not finite)-->  hold
///   hold    --(fresh estimate again)-->  the mode it left
///   hold    --(still stale after hold_for_s)-->  land   (final until restart)
///
/// takeoff tracks a straight climb (or drive) from where it began to the reference's first
/// sample, hover and track the trajectory's window (held at its first sample until its clock
/// starts); idle and hold send the plant's safe command (the operating point: hover thrust, no
/// torques; a standing robot), land the vehicle's descent command. Transitions chain within one
/// update (a vehicle already at the start of a moving reference goes idle -> track at once).
/// Plain C++17 with no ROS type, so it is tested on its own.

#include <string>

namespace epc_ros {

enum class FlightMode { kIdle, kTakeoff, kHover, kTrack, kHold, kLand };

/// "idle", "takeoff", "hover", "track", "hold", "land".
const char* ToString(FlightMode mode);

/// Settings of FlightModeMachine.
struct FlightModeSettings {
  double stale_after_s = 0.05;   ///< an estimate older than this is stale (10 periods at 200 Hz)
  double hold_for_s = 1.0;       ///< hold this long on a stale estimate, then land
  double arrive_within_m = 0.1;  ///< takeoff ends this close to the reference's first sample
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
  double distance_to_start_m = 0.0;  ///< estimate to the reference's first sample
  bool reference_moving = false;     ///< the trajectory's clock has started
};

class FlightModeMachine {
 public:
  explicit FlightModeMachine(FlightModeSettings settings = {});
  /// Advances on one observation and returns the mode for this tick.
  FlightMode Update(const FlightObservation& observation);
  FlightMode mode() const { return mode_; }
  /// Why the last transition happened (empty before any).
  const std::string& reason() const { return reason_; }
  /// Whether the controller runs in `mode` (takeoff, hover, track).
  static bool Controlled(FlightMode mode);

 private:
  bool Step(const FlightObservation& o, bool fresh);  // one transition; false when none
  void Enter(FlightMode mode, const std::string& reason);
  FlightModeSettings settings_;
  FlightMode mode_ = FlightMode::kIdle;
  FlightMode resume_ = FlightMode::kTakeoff;  // the mode hold returns to
  double stale_since_s_ = 0.0;
  std::string reason_;
};

}  // namespace epc_ros
