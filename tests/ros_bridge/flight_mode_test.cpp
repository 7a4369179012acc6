// The controller node's supervisor: idle -> takeoff -> hover -> track -> hold -> land, and back
// from hold.
#include "flight_mode.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

namespace epc_ros {
namespace {

FlightObservation Fresh(double now) {
  FlightObservation o;
  o.now_s = now;
  o.has_estimate = true;
  o.estimate_stamp_s = now;
  o.estimate_finite = true;
  o.has_reference = true;
  o.distance_to_start_m = 0.0;
  o.reference_moving = true;
  return o;
}

FlightObservation StaleSince(double stamp, double now) {
  FlightObservation o = Fresh(now);
  o.estimate_stamp_s = stamp;
  return o;
}

TEST(FlightModeTest, TracksOnceEstimateAndReferenceArrive) {
  FlightModeMachine m;
  FlightObservation o = Fresh(0.0);
  o.has_reference = false;
  EXPECT_EQ(m.Update(o), FlightMode::kIdle);
  EXPECT_EQ(m.Update(Fresh(0.01)), FlightMode::kTrack);
}

TEST(FlightModeTest, AStaleEstimateHoldsThenLands) {
  FlightModeSettings s;
  s.stale_after_s = 0.05;
  s.hold_for_s = 1.0;
  FlightModeMachine m(s);
  ASSERT_EQ(m.Update(Fresh(0.0)), FlightMode::kTrack);
  EXPECT_EQ(m.Update(StaleSince(0.0, 0.04)), FlightMode::kTrack);  // within stale_after_s
  EXPECT_EQ(m.Update(StaleSince(0.0, 0.06)), FlightMode::kHold);
  EXPECT_EQ(m.reason(), "the estimate is stale");
  EXPECT_EQ(m.Update(StaleSince(0.0, 1.0)), FlightMode::kHold);
  EXPECT_EQ(m.Update(StaleSince(0.0, 1.07)), FlightMode::kLand);
  // Landing is final: a fresh estimate does not resume tracking.
  EXPECT_EQ(m.Update(Fresh(1.2)), FlightMode::kLand);
}

TEST(FlightModeTest, TheEstimateComingBackResumesTracking) {
  FlightModeMachine m;
  ASSERT_EQ(m.Update(Fresh(0.0)), FlightMode::kTrack);
  EXPECT_EQ(m.Update(StaleSince(0.0, 0.2)), FlightMode::kHold);
  EXPECT_EQ(m.Update(Fresh(0.3)), FlightMode::kTrack);
}

TEST(FlightModeTest, ANonFiniteEstimateHoldsAndSaysSo) {
  FlightModeMachine m;
  ASSERT_EQ(m.Update(Fresh(0.0)), FlightMode::kTrack);
  FlightObservation o = Fresh(0.005);
  o.estimate_finite = false;
  EXPECT_EQ(m.Update(o), FlightMode::kHold);
  EXPECT_EQ(m.reason(), "the estimate is not finite");
}

// A vehicle away from the start climbs to it, hovers there until the trajectory's clock starts,
// then tracks.
TEST(FlightModeTest, TakesOffToTheStartThenHoversUntilTheReferenceMoves) {
  FlightModeMachine m;
  FlightObservation o = Fresh(0.0);
  o.distance_to_start_m = 1.0;
  o.reference_moving = false;
  EXPECT_EQ(m.Update(o), FlightMode::kTakeoff);
  o = Fresh(0.5);
  o.distance_to_start_m = 0.11;  // arrive_within_m is 0.1
  o.reference_moving = false;
  EXPECT_EQ(m.Update(o), FlightMode::kTakeoff);
  o.now_s = o.estimate_stamp_s = 0.6;
  o.distance_to_start_m = 0.09;
  EXPECT_EQ(m.Update(o), FlightMode::kHover);
  EXPECT_EQ(m.reason(), "at the reference's start");
  o.now_s = o.estimate_stamp_s = 0.7;
  EXPECT_EQ(m.Update(o), FlightMode::kHover);
  o.reference_moving = true;
  EXPECT_EQ(m.Update(o), FlightMode::kTrack);
}

// Hold returns to the mode it interrupted, not straight to tracking.
TEST(FlightModeTest, HoldReturnsToTheModeItLeft) {
  FlightModeMachine m;
  FlightObservation o = Fresh(0.0);
  o.reference_moving = false;
  ASSERT_EQ(m.Update(o), FlightMode::kHover);
  FlightObservation stale = o;
  stale.now_s = 0.2;
  EXPECT_EQ(m.Update(stale), FlightMode::kHold);
  o.now_s = o.estimate_stamp_s = 0.3;
  EXPECT_EQ(m.Update(o), FlightMode::kHover);
}

TEST(FlightModeTest, BadSettingsNameTheField) {
  FlightModeSettings s;
  s.stale_after_s = 0.0;
  try {
    FlightModeMachine m(s);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("stale_after_s"), std::string::npos);
  }
}

}  // namespace
}  // namespace epc_ros
