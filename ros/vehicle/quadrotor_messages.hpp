#pragma once
/// @file
/// The quadrotor's state and command as ROS 1 messages (C++17; App. A.1's interface between the
/// controllers and the vehicle or simulator).
///
/// State x = [p; v; roll, pitch, yaw; wx, wy, wz] (12, epc's quadrotor order) <->
/// nav_msgs/Odometry in REP 103/105 conventions:
///  - `header.frame_id` "world" (ENU, z up, m): pose.position = p; pose.orientation = the
///    quaternion of R = Rz(yaw) Ry(pitch) Rx(roll) (body to world);
///  - `child_frame_id` "base_link" (x forward, z up through the rotors): twist.linear = R^T v
///    (m/s, body frame), twist.angular = the body rates (rad/s);
///  - covariances: pose (x, y, z, roll, pitch, yaw) and twist (body linear, angular) blocks of the
///    estimator's 12 x 12 covariance, the linear velocity's block rotated into the body frame.
///    The position-velocity cross terms have no place in the message and are dropped (zero on
///    the way back); the rotation covariance is read as the Euler angles' (small angles).
/// Command u = [thrust; tau_x, tau_y, tau_z] <-> geometry_msgs/WrenchStamped in "base_link":
/// wrench.force.z = thrust (N), wrench.torque = torques (N m); force.x, force.y are zero.

#include <geometry_msgs/WrenchStamped.h>
#include <nav_msgs/Odometry.h>

#include <vector>

namespace epc_ros {

/// Number of states of the quadrotor.
inline constexpr int kQuadrotorStates = 12;

/// Fills `odometry` (pose, twist, covariances) from the state (12) and covariance (144,
/// row-major, or empty: covariances zero).
void QuadrotorStateToOdometry(const std::vector<double>& x, const std::vector<double>& covariance,
                              nav_msgs::Odometry* odometry);

/// The state (12) and covariance (144, row-major) of `odometry`.
void OdometryToQuadrotorState(const nav_msgs::Odometry& odometry, std::vector<double>* x,
                              std::vector<double>* covariance);

/// Fills the wrench from the command [thrust, tau_x, tau_y, tau_z].
void QuadrotorCommandToWrench(const std::vector<double>& u, geometry_msgs::WrenchStamped* wrench);

/// The command [thrust, tau_x, tau_y, tau_z] of `wrench`.
std::vector<double> WrenchToQuadrotorCommand(const geometry_msgs::WrenchStamped& wrench);

}  // namespace epc_ros
