#include "quadrotor_messages.hpp"

#include <cmath>

namespace epc_ros {
namespace {

using Matrix3 = double[3][3];

// R = Rz(yaw) Ry(pitch) Rx(roll), as models/rotations.hpp's RotationZyx.
void RotationZyx(double phi, double theta, double psi, Matrix3 R) {
  const double cf = std::cos(phi), sf = std::sin(phi), ct = std::cos(theta), st = std::sin(theta);
  const double cp = std::cos(psi), sp = std::sin(psi);
  const double rows[3][3] = {{cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf},
                             {sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf},
                             {-st, ct * sf, ct * cf}};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) R[i][j] = rows[i][j];
  }
}

// out = R^T a R (transpose = false) or R a R^T (transpose = true) for a 3 x 3 block.
void RotateBlock(const Matrix3 R, const double a[3][3], bool to_world, double out[3][3]) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double s = 0.0;
      for (int k = 0; k < 3; ++k) {
        for (int l = 0; l < 3; ++l) {
          s += to_world ? R[i][k] * a[k][l] * R[j][l] : R[k][i] * a[k][l] * R[l][j];
        }
      }
      out[i][j] = s;
    }
  }
}

}  // namespace

void QuadrotorStateToOdometry(const std::vector<double>& x, const std::vector<double>& covariance,
                              nav_msgs::Odometry* odometry) {
  odometry->header.frame_id = "world";
  odometry->child_frame_id = "base_link";
  const double phi = x[6], theta = x[7], psi = x[8];
  auto& pose = odometry->pose.pose;
  pose.position.x = x[0];
  pose.position.y = x[1];
  pose.position.z = x[2];
  const double cr = std::cos(phi / 2), sr = std::sin(phi / 2), cp = std::cos(theta / 2),
               sp = std::sin(theta / 2), cy = std::cos(psi / 2), sy = std::sin(psi / 2);
  pose.orientation.w = cr * cp * cy + sr * sp * sy;
  pose.orientation.x = sr * cp * cy - cr * sp * sy;
  pose.orientation.y = cr * sp * cy + sr * cp * sy;
  pose.orientation.z = cr * cp * sy - sr * sp * cy;
  Matrix3 R;
  RotationZyx(phi, theta, psi, R);
  auto& twist = odometry->twist.twist;
  double vb[3];
  for (int i = 0; i < 3; ++i) vb[i] = R[0][i] * x[3] + R[1][i] * x[4] + R[2][i] * x[5];
  twist.linear.x = vb[0];
  twist.linear.y = vb[1];
  twist.linear.z = vb[2];
  twist.angular.x = x[9];
  twist.angular.y = x[10];
  twist.angular.z = x[11];
  odometry->pose.covariance.fill(0.0);
  odometry->twist.covariance.fill(0.0);
  if (covariance.size() != 144) return;
  const auto P = [&](int i, int j) { return covariance[static_cast<std::size_t>(12 * i + j)]; };
  // Pose: states 0-2 (position) and 6-8 (attitude); twist: 3-5 (velocity) and 9-11 (rates).
  const int pose_states[6] = {0, 1, 2, 6, 7, 8}, twist_states[6] = {3, 4, 5, 9, 10, 11};
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      odometry->pose.covariance[static_cast<std::size_t>(6 * i + j)] =
          P(pose_states[i], pose_states[j]);
      odometry->twist.covariance[static_cast<std::size_t>(6 * i + j)] =
          P(twist_states[i], twist_states[j]);
    }
  }
  double vw[3][3], vbody[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) vw[i][j] = P(3 + i, 3 + j);
  }
  RotateBlock(R, vw, false, vbody);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      odometry->twist.covariance[static_cast<std::size_t>(6 * i + j)] = vbody[i][j];
  }
  // The velocity-rate cross block, rotated on its velocity side.
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double s = 0.0, t = 0.0;
      for (int k = 0; k < 3; ++k) {
        s += R[k][i] * P(3 + k, 9 + j);
        t += R[k][i] * P(9 + j, 3 + k);
      }
      odometry->twist.covariance[static_cast<std::size_t>(6 * i + 3 + j)] = s;
      odometry->twist.covariance[static_cast<std::size_t>(6 * (3 + j) + i)] = t;
    }
  }
}

void OdometryToQuadrotorState(const nav_msgs::Odometry& odometry, std::vector<double>* x,
                              std::vector<double>* covariance) {
  x->assign(12, 0.0);
  const auto& pose = odometry.pose.pose;
  const double w = pose.orientation.w, qx = pose.orientation.x, qy = pose.orientation.y,
               qz = pose.orientation.z;
  const double phi = std::atan2(2 * (w * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy));
  const double sinp = 2 * (w * qy - qz * qx);
  const double theta = std::asin(sinp > 1 ? 1 : (sinp < -1 ? -1 : sinp));
  const double psi = std::atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz));
  Matrix3 R;
  RotationZyx(phi, theta, psi, R);
  const auto& tw = odometry.twist.twist;
  const double vb[3] = {tw.linear.x, tw.linear.y, tw.linear.z};
  (*x)[0] = pose.position.x;
  (*x)[1] = pose.position.y;
  (*x)[2] = pose.position.z;
  for (int i = 0; i < 3; ++i)
    (*x)[static_cast<std::size_t>(3 + i)] = R[i][0] * vb[0] + R[i][1] * vb[1] + R[i][2] * vb[2];
  (*x)[6] = phi;
  (*x)[7] = theta;
  (*x)[8] = psi;
  (*x)[9] = tw.angular.x;
  (*x)[10] = tw.angular.y;
  (*x)[11] = tw.angular.z;
  covariance->assign(144, 0.0);
  const auto P = [&](int i, int j) -> double& {
    return (*covariance)[static_cast<std::size_t>(12 * i + j)];
  };
  const int pose_states[6] = {0, 1, 2, 6, 7, 8}, twist_states[6] = {3, 4, 5, 9, 10, 11};
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      P(pose_states[i], pose_states[j]) =
          odometry.pose.covariance[static_cast<std::size_t>(6 * i + j)];
      P(twist_states[i], twist_states[j]) =
          odometry.twist.covariance[static_cast<std::size_t>(6 * i + j)];
    }
  }
  double vbody[3][3], vw[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      vbody[i][j] = odometry.twist.covariance[static_cast<std::size_t>(6 * i + j)];
  }
  RotateBlock(R, vbody, true, vw);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) P(3 + i, 3 + j) = vw[i][j];
  }
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double s = 0.0, t = 0.0;
      for (int k = 0; k < 3; ++k) {
        s += R[i][k] * odometry.twist.covariance[static_cast<std::size_t>(6 * k + 3 + j)];
        t += R[i][k] * odometry.twist.covariance[static_cast<std::size_t>(6 * (3 + j) + k)];
      }
      P(3 + i, 9 + j) = s;
      P(9 + j, 3 + i) = t;
    }
  }
}

void QuadrotorCommandToWrench(const std::vector<double>& u, geometry_msgs::WrenchStamped* wrench) {
  wrench->header.frame_id = "base_link";
  wrench->wrench.force.x = 0.0;
  wrench->wrench.force.y = 0.0;
  wrench->wrench.force.z = u[0];
  wrench->wrench.torque.x = u[1];
  wrench->wrench.torque.y = u[2];
  wrench->wrench.torque.z = u[3];
}

std::vector<double> WrenchToQuadrotorCommand(const geometry_msgs::WrenchStamped& wrench) {
  return {wrench.wrench.force.z, wrench.wrench.torque.x, wrench.wrench.torque.y,
          wrench.wrench.torque.z};
}

}  // namespace epc_ros
