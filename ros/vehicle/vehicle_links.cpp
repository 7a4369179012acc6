#include "vehicle_links.hpp"

#include <geometry_msgs/Twist.h>
#include <geometry_msgs/WrenchStamped.h>
#include <nav_msgs/Odometry.h>
#include <std_msgs/Float64MultiArray.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "quadrotor_messages.hpp"
#include "skid_steer_messages.hpp"

namespace epc_ros {
namespace {

const ros::TransportHints kNoDelay = ros::TransportHints().tcpNoDelay();

[[noreturn]] void Unsupported(const std::string& plant_type) {
  throw std::invalid_argument("plant '" + plant_type +
                              "' has no ROS vehicle adapter (supported: quadrotor, skid_steer)");
}

class QuadrotorControllerLink final : public ControllerLink {
 public:
  explicit QuadrotorControllerLink(ros::NodeHandle& nh)
      : pub_(nh.advertise<geometry_msgs::WrenchStamped>("command", 10)),
        sub_(nh.subscribe("odometry", 1, &QuadrotorControllerLink::OnOdometry, this, kNoDelay)) {}
  void Position(double p[3]) const override {
    for (int i = 0; i < 3; ++i) p[i] = x_[static_cast<std::size_t>(i)];
  }
  void PublishCommand(const std::vector<double>& u, const ros::Time& stamp) override {
    command_.header.stamp = stamp;
    QuadrotorCommandToWrench(u, &command_);
    pub_.publish(command_);
  }
  std::vector<double> LandingCommand(const std::vector<double>& safe, double scale) const override {
    std::vector<double> u = safe;
    u[0] *= scale;
    return u;
  }

 private:
  void OnOdometry(const nav_msgs::Odometry& o) {
    OdometryToQuadrotorState(o, &x_, &covariance_);
    stamp_s_ = o.header.stamp.toSec();
    has_estimate_ = true;
  }
  geometry_msgs::WrenchStamped command_;
  ros::Publisher pub_;
  ros::Subscriber sub_;
};

class QuadrotorSimLink final : public SimLink {
 public:
  QuadrotorSimLink(ros::NodeHandle& nh, const std::vector<double>& safe)
      : SimLink(safe),
        odometry_pub_(nh.advertise<nav_msgs::Odometry>("odometry", 10)),
        truth_pub_(nh.advertise<nav_msgs::Odometry>("ground_truth", 10)),
        sub_(nh.subscribe("command", 10, &QuadrotorSimLink::OnCommand, this, kNoDelay)) {}
  void PublishSample(const PlantSample& s, const ros::Time& stamp) override {
    odometry_.header.stamp = stamp;
    QuadrotorStateToOdometry(s.estimate, s.covariance, &odometry_);
    odometry_pub_.publish(odometry_);
    truth_.header.stamp = stamp;
    QuadrotorStateToOdometry(s.truth, {}, &truth_);
    truth_pub_.publish(truth_);
  }

 private:
  void OnCommand(const geometry_msgs::WrenchStamped& w) { command_ = WrenchToQuadrotorCommand(w); }
  nav_msgs::Odometry odometry_, truth_;
  ros::Publisher odometry_pub_, truth_pub_;
  ros::Subscriber sub_;
};

// The wheel speeds arrive just before the odometry of the same step (SkidSteerSimLink's
// order); an odometry completes the estimate with the latest wheel speeds.
class SkidSteerControllerLink final : public ControllerLink {
 public:
  explicit SkidSteerControllerLink(ros::NodeHandle& nh)
      : pub_(nh.advertise<geometry_msgs::Twist>("command", 10)),
        odometry_sub_(
            nh.subscribe("odometry", 1, &SkidSteerControllerLink::OnOdometry, this, kNoDelay)),
        wheel_sub_(
            nh.subscribe("wheel_speeds", 1, &SkidSteerControllerLink::OnWheels, this, kNoDelay)) {}
  void Position(double p[3]) const override {
    p[0] = x_[0];
    p[1] = x_[2];
    p[2] = 0.0;
  }
  void PublishCommand(const std::vector<double>& u, const ros::Time&) override {
    SkidSteerCommandToTwist(u, &command_);
    pub_.publish(command_);
  }
  std::vector<double> LandingCommand(const std::vector<double>& safe, double) const override {
    return safe;
  }

 private:
  void OnWheels(const std_msgs::Float64MultiArray& m) {
    wheels_ = m;
    has_wheels_ = true;
  }
  void OnOdometry(const nav_msgs::Odometry& o) {
    if (!has_wheels_) return;
    const double previous = has_estimate_ ? x_[4] : std::numeric_limits<double>::quiet_NaN();
    if (!MessagesToSkidSteerState(o, wheels_, previous, &x_, &covariance_)) {
      ROS_ERROR_ONCE("epc_controller_node: malformed wheel_speeds (expected 6 values; ignored)");
      return;
    }
    stamp_s_ = o.header.stamp.toSec();
    has_estimate_ = true;
  }
  geometry_msgs::Twist command_;
  std_msgs::Float64MultiArray wheels_;
  bool has_wheels_ = false;
  ros::Publisher pub_;
  ros::Subscriber odometry_sub_, wheel_sub_;
};

class SkidSteerSimLink final : public SimLink {
 public:
  SkidSteerSimLink(ros::NodeHandle& nh, const std::vector<double>& safe)
      : SimLink(safe),
        odometry_pub_(nh.advertise<nav_msgs::Odometry>("odometry", 10)),
        truth_pub_(nh.advertise<nav_msgs::Odometry>("ground_truth", 10)),
        wheel_pub_(nh.advertise<std_msgs::Float64MultiArray>("wheel_speeds", 10)),
        truth_wheel_pub_(
            nh.advertise<std_msgs::Float64MultiArray>("ground_truth_wheel_speeds", 10)),
        sub_(nh.subscribe("command", 10, &SkidSteerSimLink::OnCommand, this, kNoDelay)) {}
  void PublishSample(const PlantSample& s, const ros::Time& stamp) override {
    odometry_.header.stamp = stamp;
    SkidSteerStateToMessages(s.estimate, s.covariance, &odometry_, &wheels_);
    wheel_pub_.publish(wheels_);
    odometry_pub_.publish(odometry_);
    truth_.header.stamp = stamp;
    SkidSteerStateToMessages(s.truth, {}, &truth_, &truth_wheels_);
    truth_wheel_pub_.publish(truth_wheels_);
    truth_pub_.publish(truth_);
  }

 private:
  void OnCommand(const geometry_msgs::Twist& t) { command_ = TwistToSkidSteerCommand(t); }
  nav_msgs::Odometry odometry_, truth_;
  std_msgs::Float64MultiArray wheels_, truth_wheels_;
  ros::Publisher odometry_pub_, truth_pub_, wheel_pub_, truth_wheel_pub_;
  ros::Subscriber sub_;
};

}  // namespace

std::unique_ptr<ControllerLink> MakeControllerLink(const std::string& plant_type,
                                                   ros::NodeHandle& nh) {
  if (plant_type == "quadrotor") return std::make_unique<QuadrotorControllerLink>(nh);
  if (plant_type == "skid_steer") return std::make_unique<SkidSteerControllerLink>(nh);
  Unsupported(plant_type);
}

std::unique_ptr<SimLink> MakeSimLink(const std::string& plant_type, ros::NodeHandle& nh,
                                     const std::vector<double>& safe_command) {
  if (plant_type == "quadrotor") return std::make_unique<QuadrotorSimLink>(nh, safe_command);
  if (plant_type == "skid_steer") return std::make_unique<SkidSteerSimLink>(nh, safe_command);
  Unsupported(plant_type);
}

}  // namespace epc_ros
