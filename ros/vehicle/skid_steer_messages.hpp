#pragma once
/// @file
/// The skid-steer ground robot's state and command as ROS 1 messages (C++17; App. A.2's robot,
/// Ch. 5.2.1), in REP 103/105 conventions.
///
/// State x = [x, x_dot, y, y_dot, theta, theta_dot, w_left, w_right] (8, epc's skid_steer order):
///  - nav_msgs/Odometry, `header.frame_id` "map" (m, z up): pose.position = (x, y, 0);
///    pose.orientation = the quaternion of the heading theta about z;
///    `child_frame_id` "base_link" (x forward): twist.linear = the velocity (x_dot, y_dot) in the
///    body frame, twist.angular.z = theta_dot (rad/s). Covariances: the pose block (x, y, theta)
///    and the twist block (body velocity, theta_dot) of the estimator's 8 x 8 covariance, the
///    velocity's block rotated into the body frame; unused rows (z, roll, pitch) stay zero.
///  - the wheel speeds, which Odometry has no place for: `wheel_speeds`
///    (std_msgs/Float64MultiArray) = [w_left, w_right (rad/s), then their 2 x 2 covariance,
///    row-major].
/// Cross-covariances between the pose, the twist and the wheels have no place in the messages
/// and are dropped (zero on the way back), as for the quadrotor (quadrotor_messages.hpp).
/// The heading is continuous in epc (the reference unwraps it); the quaternion wraps it to
/// (-pi, pi], so the receiver unwraps each heading against the last one it read.
/// Command u = [v_des (m/s), omega_des (rad/s)] <-> geometry_msgs/Twist: linear.x, angular.z.

#include <geometry_msgs/Twist.h>
#include <nav_msgs/Odometry.h>
#include <std_msgs/Float64MultiArray.h>

#include <vector>

namespace epc_ros {

/// Number of states of the skid-steer robot.
inline constexpr int kSkidSteerStates = 8;

/// Fills `odometry` and `wheels` from the state (8) and covariance (64, row-major, or empty:
/// covariances zero).
void SkidSteerStateToMessages(const std::vector<double>& x, const std::vector<double>& covariance,
                              nav_msgs::Odometry* odometry, std_msgs::Float64MultiArray* wheels);

/// The state (8) and covariance (64, row-major) of `odometry` and `wheels`, the heading
/// unwrapped against `previous_theta` (NaN: none). @returns false for a malformed `wheels`.
bool MessagesToSkidSteerState(const nav_msgs::Odometry& odometry,
                              const std_msgs::Float64MultiArray& wheels, double previous_theta,
                              std::vector<double>* x, std::vector<double>* covariance);

/// The Twist of the command [v_des, omega_des].
void SkidSteerCommandToTwist(const std::vector<double>& u, geometry_msgs::Twist* twist);

/// The command [v_des, omega_des] of `twist`.
std::vector<double> TwistToSkidSteerCommand(const geometry_msgs::Twist& twist);

}  // namespace epc_ros
