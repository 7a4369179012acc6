// epc_trajectory_node: the scenario's trajectory (`trajectory:`) as a moving reference window
// (App. A.1's trajectory generator), published at ~rate_hz.
//
// The trajectory's clock starts ~start_delay_s after the first subscriber connects to
// `reference`; before that the window holds the first sample (the vehicle waits at the start).
// Topics: publishes `reference` (std_msgs/Float64MultiArray, messages/reference_window.hpp).
// Parameters: ~scenario, ~variant, ~seed, ~overrides (node_parameters.hpp); ~rate_hz (100),
// ~window_s (0.4, at least the controller's horizon plus the transport delay), ~spacing_s
// (0.005).
#include <ros/ros.h>
#include <std_msgs/Float64MultiArray.h>

#include <cmath>
#include <exception>

#include "../messages/reference_window.hpp"
#include "epc_ros/bridge.hpp"
#include "node_main.hpp"
#include "node_parameters.hpp"

namespace epc_ros {
namespace {

class TrajectoryNode {
 public:
  TrajectoryNode(ros::NodeHandle& nh, const ros::NodeHandle& pnh)
      : selection_(ReadScenarioSelection(pnh)), trajectory_(selection_) {
    const double rate = ReadTime(pnh, "rate_hz", 100.0, true);
    window_s_ = ReadTime(pnh, "window_s", 0.4, true);
    spacing_s_ = ReadTime(pnh, "spacing_s", 0.005, true);
    start_delay_s_ = ReadTime(pnh, "start_delay_s", 1.0, false);
    count_ = static_cast<int>(std::ceil(window_s_ / spacing_s_)) + 1;
    pub_ = nh.advertise<std_msgs::Float64MultiArray>("reference", 10);
    timer_ = nh.createTimer(ros::Duration(1.0 / rate), &TrajectoryNode::Tick, this);
  }

 private:
  void Tick(const ros::TimerEvent&) {
    const double now = ros::Time::now().toSec();
    if (!started_ && pub_.getNumSubscribers() > 0) {
      started_ = true;
      start_s_ = now + start_delay_s_;
      ROS_INFO("epc_trajectory_node: the trajectory (%.3g s) starts in %.3g s",
               trajectory_.duration_s(), start_delay_s_);
    }
    if (!started_) return;
    const double tau = std::max(0.0, now - start_s_);
    PackReferenceWindow(now, trajectory_.Window(tau, spacing_s_, count_), &message_);
    pub_.publish(message_);
  }

  ScenarioSelection selection_;
  TrajectoryBridge trajectory_;
  double window_s_ = 0.4, spacing_s_ = 0.005, start_delay_s_ = 1.0, start_s_ = 0.0;
  int count_ = 0;
  bool started_ = false;
  std_msgs::Float64MultiArray message_;
  ros::Publisher pub_;
  ros::Timer timer_;
};

}  // namespace
}  // namespace epc_ros

int main(int argc, char** argv) {
  return epc_ros::RunNode<epc_ros::TrajectoryNode>(argc, argv, "epc_trajectory_node");
}
