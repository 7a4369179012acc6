#include "skid_steer_messages.hpp"

#include <cmath>

namespace epc_ros {
namespace {

// Odometry's 6 x 6 rows (x, y, z, roll, pitch, yaw / vx, vy, vz, wx, wy, wz) that carry states.
constexpr int kPoseRows[3] = {0, 1, 5}, kPoseStates[3] = {0, 2, 4};
constexpr int kTwistRows[3] = {0, 1, 5}, kTwistStates[3] = {1, 3, 5};

std::size_t At(int n, int i, int j) { return static_cast<std::size_t>(n * i + j); }

// A 3 x 3 covariance block of (velocity x, velocity y, a rate) with its velocity rotated by the
// heading's R^T (world to body, to_body) or R (body to world).
void RotateVelocityBlock(double theta, bool to_body, double b[3][3]) {
  const double c = std::cos(theta), s = to_body ? -std::sin(theta) : std::sin(theta);
  const double M[3][3] = {{c, -s, 0}, {s, c, 0}, {0, 0, 1}};
  double out[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double v = 0.0;
      for (int k = 0; k < 3; ++k) {
        for (int l = 0; l < 3; ++l) v += M[i][k] * b[k][l] * M[j][l];
      }
      out[i][j] = v;
    }
  }
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) b[i][j] = out[i][j];
  }
}

}  // namespace

void SkidSteerStateToMessages(const std::vector<double>& x, const std::vector<double>& covariance,
                              nav_msgs::Odometry* odometry, std_msgs::Float64MultiArray* wheels) {
  odometry->header.frame_id = "map";
  odometry->child_frame_id = "base_link";
  const double theta = x[4], c = std::cos(theta), s = std::sin(theta);
  auto& pose = odometry->pose.pose;
  pose.position.x = x[0];
  pose.position.y = x[2];
  pose.position.z = 0.0;
  pose.orientation.x = 0.0;
  pose.orientation.y = 0.0;
  pose.orientation.z = std::sin(theta / 2);
  pose.orientation.w = std::cos(theta / 2);
  auto& twist = odometry->twist.twist;
  twist.linear.x = c * x[1] + s * x[3];
  twist.linear.y = -s * x[1] + c * x[3];
  twist.linear.z = 0.0;
  twist.angular.x = 0.0;
  twist.angular.y = 0.0;
  twist.angular.z = x[5];
  odometry->pose.covariance.fill(0.0);
  odometry->twist.covariance.fill(0.0);
  wheels->data.assign({x[6], x[7], 0.0, 0.0, 0.0, 0.0});
  if (covariance.size() != 64) return;
  double pose_block[3][3], twist_block[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      pose_block[i][j] = covariance[At(8, kPoseStates[i], kPoseStates[j])];
      twist_block[i][j] = covariance[At(8, kTwistStates[i], kTwistStates[j])];
    }
  }
  RotateVelocityBlock(theta, true, twist_block);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      odometry->pose.covariance[At(6, kPoseRows[i], kPoseRows[j])] = pose_block[i][j];
      odometry->twist.covariance[At(6, kTwistRows[i], kTwistRows[j])] = twist_block[i][j];
    }
  }
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) wheels->data[At(2, i, j) + 2] = covariance[At(8, 6 + i, 6 + j)];
  }
}

bool MessagesToSkidSteerState(const nav_msgs::Odometry& odometry,
                              const std_msgs::Float64MultiArray& wheels, double previous_theta,
                              std::vector<double>* x, std::vector<double>* covariance) {
  if (wheels.data.size() != 6) return false;
  x->assign(8, 0.0);
  covariance->assign(64, 0.0);
  const auto& q = odometry.pose.pose.orientation;
  double theta = std::atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z));
  if (std::isfinite(previous_theta)) {
    theta = previous_theta + std::remainder(theta - previous_theta, 2.0 * M_PI);
  }
  const double c = std::cos(theta), s = std::sin(theta);
  const auto& tw = odometry.twist.twist;
  (*x)[0] = odometry.pose.pose.position.x;
  (*x)[2] = odometry.pose.pose.position.y;
  (*x)[4] = theta;
  (*x)[1] = c * tw.linear.x - s * tw.linear.y;
  (*x)[3] = s * tw.linear.x + c * tw.linear.y;
  (*x)[5] = tw.angular.z;
  (*x)[6] = wheels.data[0];
  (*x)[7] = wheels.data[1];
  double pose_block[3][3], twist_block[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      pose_block[i][j] = odometry.pose.covariance[At(6, kPoseRows[i], kPoseRows[j])];
      twist_block[i][j] = odometry.twist.covariance[At(6, kTwistRows[i], kTwistRows[j])];
    }
  }
  RotateVelocityBlock(theta, false, twist_block);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      (*covariance)[At(8, kPoseStates[i], kPoseStates[j])] = pose_block[i][j];
      (*covariance)[At(8, kTwistStates[i], kTwistStates[j])] = twist_block[i][j];
    }
  }
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) (*covariance)[At(8, 6 + i, 6 + j)] = wheels.data[At(2, i, j) + 2];
  }
  return true;
}

void SkidSteerCommandToTwist(const std::vector<double>& u, geometry_msgs::Twist* twist) {
  *twist = geometry_msgs::Twist();
  twist->linear.x = u[0];
  twist->angular.z = u[1];
}

std::vector<double> TwistToSkidSteerCommand(const geometry_msgs::Twist& twist) {
  return {twist.linear.x, twist.angular.z};
}

}  // namespace epc_ros
