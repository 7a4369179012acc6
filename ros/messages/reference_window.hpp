#pragma once
/// @file
/// The reference window on the wire: std_msgs/Float64MultiArray (no custom message, so no
/// message generation is needed), from epc_trajectory_node to epc_controller_node.
///
/// data[0] is the node clock's time (s, ROS time) at which the trajectory's time equals the
/// first sample's t; then per sample its t followed by the kFlatSampleValues values of
/// FlatSample (bridge.hpp): position (m), velocity (m/s), acceleration, jerk, snap (world frame,
/// ENU), yaw (rad), yaw rate, yaw acceleration. layout.dim[0] is "sample" (count),
/// layout.dim[1] "t+flat" (1 + kFlatSampleValues); layout.data_offset = 1.

#include <std_msgs/Float64MultiArray.h>

#include <vector>

#include "epc_ros/bridge.hpp"

namespace epc_ros {

/// Packs `samples`, with `stamp_s` the clock time of samples.front().t.
void PackReferenceWindow(double stamp_s, const std::vector<FlatSample>& samples,
                         std_msgs::Float64MultiArray* message);

/// Unpacks a window. @returns false (leaving `samples` empty) for a malformed message.
bool UnpackReferenceWindow(const std_msgs::Float64MultiArray& message, double* stamp_s,
                           std::vector<FlatSample>* samples);

}  // namespace epc_ros
