// epc_sim_node: the scenario's plant (plant registry, with its disturbances and sensors) at the
// simulation rate, publishing the estimate as a real sensor stack would (App. A.1's simulator
// behind the hardware's topics).
//
// Topics: subscribes `command` (geometry_msgs/WrenchStamped); publishes `odometry`
// (nav_msgs/Odometry: the scenario's estimator on its noisy sensors, with covariance) and
// `ground_truth` (nav_msgs/Odometry: the true state, for evaluation only).
// Parameters: ~scenario, ~variant, ~seed, ~overrides (node_parameters.hpp); ~rate_hz (default:
// the scenario's fastest loop rate).
#include <geometry_msgs/WrenchStamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>

#include <cmath>
#include <exception>

#include "../vehicle/quadrotor_messages.hpp"
#include "epc_ros/bridge.hpp"
#include "node_main.hpp"
#include "node_parameters.hpp"

namespace epc_ros {
namespace {

class SimNode {
 public:
  SimNode(ros::NodeHandle& nh, const ros::NodeHandle& pnh)
      : selection_(ReadScenarioSelection(pnh)), plant_(selection_) {
    const ControllerBridge probe(selection_);  // the loop rate the scenario runs at
    if (probe.plant_type() != "quadrotor") {
      throw std::invalid_argument("the sim node publishes quadrotor odometry; plant '" +
                                  probe.plant_type() + "' has no ROS vehicle adapter yet");
    }
    dt_ = 1.0 / ReadTime(pnh, "rate_hz", 1.0 / probe.period_s(), true);
    command_ = plant_.safe_command();
    odometry_pub_ = nh.advertise<nav_msgs::Odometry>("odometry", 10);
    truth_pub_ = nh.advertise<nav_msgs::Odometry>("ground_truth", 10);
    command_sub_ =
        nh.subscribe("command", 10, &SimNode::OnCommand, this, ros::TransportHints().tcpNoDelay());
    timer_ = nh.createTimer(ros::Duration(dt_), &SimNode::Tick, this);
    ROS_INFO("epc_sim_node: %s, plant stepped every %.4g s", probe.scenario_name().c_str(), dt_);
  }

 private:
  void OnCommand(const geometry_msgs::WrenchStamped& w) { command_ = WrenchToQuadrotorCommand(w); }

  void Tick(const ros::TimerEvent&) {
    const PlantSample& s = plant_.Step(command_, dt_);
    if (!s.ok && !reported_failure_) {
      ROS_ERROR("epc_sim_node: the plant reports '%s' at t = %.3f s", s.status.c_str(), s.t);
      reported_failure_ = true;
    }
    const ros::Time now = ros::Time::now();
    odometry_.header.stamp = now;
    QuadrotorStateToOdometry(s.estimate, s.covariance, &odometry_);
    odometry_pub_.publish(odometry_);
    truth_.header.stamp = now;
    QuadrotorStateToOdometry(s.truth, {}, &truth_);
    truth_pub_.publish(truth_);
  }

  ScenarioSelection selection_;
  PlantBridge plant_;
  double dt_ = 0.005;
  std::vector<double> command_;
  bool reported_failure_ = false;
  nav_msgs::Odometry odometry_, truth_;
  ros::Publisher odometry_pub_, truth_pub_;
  ros::Subscriber command_sub_;
  ros::Timer timer_;
};

}  // namespace
}  // namespace epc_ros

int main(int argc, char** argv) {
  return epc_ros::RunNode<epc_ros::SimNode>(argc, argv, "epc_sim_node");
}
