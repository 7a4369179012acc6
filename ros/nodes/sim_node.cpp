// epc_sim_node: the scenario's plant (plant registry, with its disturbances and sensors) at the
// simulation rate, publishing the estimate as a real sensor stack would (App. A.1's simulator
// behind the hardware's topics).
//
// Topics (vehicle/vehicle_links.hpp): subscribes `command` (geometry_msgs/WrenchStamped for the
// quadrotor, geometry_msgs/Twist for the ground robot); publishes `odometry` (nav_msgs/Odometry:
// the scenario's estimator on its noisy sensors, with covariance; the ground robot's wheel
// speeds on `wheel_speeds`) and `ground_truth` (the true state, for evaluation only).
// Parameters: ~scenario, ~variant, ~seed, ~overrides (node_parameters.hpp); ~rate_hz (default:
// the scenario's fastest loop rate).
#include <ros/ros.h>

#include <cmath>
#include <exception>
#include <memory>

#include "../vehicle/vehicle_links.hpp"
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
    dt_ = 1.0 / ReadTime(pnh, "rate_hz", 1.0 / probe.period_s(), true);
    vehicle_ = MakeSimLink(probe.plant_type(), nh, plant_.safe_command());
    timer_ = nh.createTimer(ros::Duration(dt_), &SimNode::Tick, this);
    ROS_INFO("epc_sim_node: %s, plant stepped every %.4g s", probe.scenario_name().c_str(), dt_);
  }

 private:
  void Tick(const ros::TimerEvent&) {
    const PlantSample& s = plant_.Step(vehicle_->command(), dt_);
    if (!s.ok && !reported_failure_) {
      ROS_ERROR("epc_sim_node: the plant reports '%s' at t = %.3f s", s.status.c_str(), s.t);
      reported_failure_ = true;
    }
    vehicle_->PublishSample(s, ros::Time::now());
  }

  ScenarioSelection selection_;
  PlantBridge plant_;
  double dt_ = 0.005;
  std::unique_ptr<SimLink> vehicle_;
  bool reported_failure_ = false;
  ros::Timer timer_;
};

}  // namespace
}  // namespace epc_ros

int main(int argc, char** argv) {
  return epc_ros::RunNode<epc_ros::SimNode>(argc, argv, "epc_sim_node");
}
