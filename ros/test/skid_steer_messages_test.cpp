// The ground robot's state through its ROS messages and back (vehicle/skid_steer_messages.hpp).
#include "../vehicle/skid_steer_messages.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace epc_ros {
namespace {

// A covariance with the blocks the messages carry (pose, twist, wheels) and nothing across.
std::vector<double> BlockCovariance() {
  const int group[8] = {0, 1, 0, 1, 0, 1, 2, 2};
  std::vector<double> P(64, 0.0);
  for (int i = 0; i < 8; ++i) {
    for (int j = 0; j < 8; ++j) {
      if (group[i] == group[j]) P[8 * i + j] = (i == j ? 1.0 + i : 0.1 * (i + j)) * 1e-3;
    }
  }
  return P;
}

TEST(SkidSteerMessagesTest, TheStateAndItsBlocksComeBack) {
  const std::vector<double> x = {1.5, 0.3, -2.0, 0.4, 0.7, -0.2, 11.0, 12.5};
  const std::vector<double> P = BlockCovariance();
  nav_msgs::Odometry odometry;
  std_msgs::Float64MultiArray wheels;
  SkidSteerStateToMessages(x, P, &odometry, &wheels);
  // The body frame: the velocity along the heading is v = x_dot cos + y_dot sin.
  EXPECT_NEAR(odometry.twist.twist.linear.x, 0.3 * std::cos(0.7) + 0.4 * std::sin(0.7), 1e-12);
  std::vector<double> back, P_back;
  ASSERT_TRUE(MessagesToSkidSteerState(odometry, wheels, std::numeric_limits<double>::quiet_NaN(),
                                       &back, &P_back));
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(back[i], x[i], 1e-12) << "state " << i;
  for (int i = 0; i < 64; ++i) EXPECT_NEAR(P_back[i], P[i], 1e-15) << "entry " << i;
}

// The quaternion wraps the heading; the receiver continues it from the last one it read.
TEST(SkidSteerMessagesTest, TheHeadingIsUnwrappedAgainstTheLastOne) {
  std::vector<double> x = {0, 0, 0, 0, 2 * M_PI + 0.1, 0, 0, 0};
  nav_msgs::Odometry odometry;
  std_msgs::Float64MultiArray wheels;
  SkidSteerStateToMessages(x, {}, &odometry, &wheels);
  std::vector<double> back, P;
  ASSERT_TRUE(MessagesToSkidSteerState(odometry, wheels, 2 * M_PI - 0.05, &back, &P));
  EXPECT_NEAR(back[4], 2 * M_PI + 0.1, 1e-12);
  ASSERT_TRUE(MessagesToSkidSteerState(odometry, wheels, std::nan(""), &back, &P));
  EXPECT_NEAR(back[4], 0.1, 1e-12);
}

TEST(SkidSteerMessagesTest, MalformedWheelSpeedsAreRefused) {
  nav_msgs::Odometry odometry;
  std_msgs::Float64MultiArray wheels;
  wheels.data = {1.0, 2.0};
  std::vector<double> x, P;
  EXPECT_FALSE(MessagesToSkidSteerState(odometry, wheels, 0.0, &x, &P));
}

TEST(SkidSteerMessagesTest, TheCommandIsTheTwistsForwardAndTurnRates) {
  geometry_msgs::Twist twist;
  SkidSteerCommandToTwist({0.4, -0.8}, &twist);
  EXPECT_EQ(twist.linear.x, 0.4);
  EXPECT_EQ(twist.angular.z, -0.8);
  EXPECT_EQ(TwistToSkidSteerCommand(twist), (std::vector<double>{0.4, -0.8}));
}

}  // namespace
}  // namespace epc_ros
