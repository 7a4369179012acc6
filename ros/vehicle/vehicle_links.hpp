#pragma once
/// @file
/// The vehicle on ROS topics, one implementation per plant type (quadrotor_messages.hpp,
/// skid_steer_messages.hpp), so the simulator and controller nodes are the same for every
/// vehicle. Topic names are relative to the node's namespace:
///   quadrotor:  odometry, ground_truth (nav_msgs/Odometry); command (geometry_msgs/WrenchStamped)
///   skid_steer: odometry, ground_truth (nav_msgs/Odometry), wheel_speeds,
///   ground_truth_wheel_speeds
///               (std_msgs/Float64MultiArray); command (geometry_msgs/Twist)

#include <ros/ros.h>

#include <memory>
#include <string>
#include <vector>

#include "epc_ros/bridge.hpp"

namespace epc_ros {

/// The controller node's side: the latest estimate received, and the command sent.
class ControllerLink {
 public:
  virtual ~ControllerLink() = default;
  bool has_estimate() const { return has_estimate_; }
  /// The estimate's header stamp, s (ROS time).
  double estimate_stamp_s() const { return stamp_s_; }
  /// State (n) and covariance (n x n, row-major) in the plant's order and units.
  const std::vector<double>& x() const { return x_; }
  const std::vector<double>& covariance() const { return covariance_; }
  /// The estimate's position in the reference's frame (m; the ground robot's z is 0).
  virtual void Position(double p[3]) const = 0;
  virtual void PublishCommand(const std::vector<double>& u, const ros::Time& stamp) = 0;
  /// The command of the land mode: the quadrotor descends on a share `scale` of the hover
  /// thrust, the ground robot stops (its safe command).
  virtual std::vector<double> LandingCommand(const std::vector<double>& safe,
                                             double scale) const = 0;

 protected:
  bool has_estimate_ = false;
  double stamp_s_ = 0.0;
  std::vector<double> x_, covariance_;
};

/// The simulator node's side: the command received (the safe command until one arrives), and
/// the estimate and true state sent.
class SimLink {
 public:
  explicit SimLink(std::vector<double> safe_command) : command_(std::move(safe_command)) {}
  virtual ~SimLink() = default;
  const std::vector<double>& command() const { return command_; }
  virtual void PublishSample(const PlantSample& sample, const ros::Time& stamp) = 0;

 protected:
  std::vector<double> command_;
};

/// @throws std::invalid_argument naming the plant type and the supported ones.
std::unique_ptr<ControllerLink> MakeControllerLink(const std::string& plant_type,
                                                   ros::NodeHandle& nh);
std::unique_ptr<SimLink> MakeSimLink(const std::string& plant_type, ros::NodeHandle& nh,
                                     const std::vector<double>& safe_command);

}  // namespace epc_ros
