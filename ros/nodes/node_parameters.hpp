#pragma once
/// @file
/// The private parameters every epc node reads, checked with errors that name the parameter:
/// `~scenario` (a scenarios/*.yaml path, required), `~variant` (string), `~seed` (integer >= 0;
/// absent: the file's), `~overrides` (list of `key=value` strings, as `epc run --set`).

#include <ros/ros.h>

#include <string>

#include "epc_ros/bridge.hpp"

namespace epc_ros {

/// @throws std::invalid_argument naming the parameter, e.g. "~seed: expected an integer >= 0".
ScenarioSelection ReadScenarioSelection(const ros::NodeHandle& private_nh);

/// A double parameter `~name` (default when absent). @throws std::invalid_argument naming it
///   when it is not a number or fails `positive` (> 0 when true, >= 0 otherwise).
double ReadTime(const ros::NodeHandle& private_nh, const std::string& name, double fallback,
                bool positive);

}  // namespace epc_ros
