// epc_trajectory_node: the scenario's trajectory (`trajectory:`) as a moving reference window
// (App. A.1's trajectory generator), published at ~rate_hz.
//
// The trajectory's clock starts ~start_delay_s after the first subscriber connects to
// `reference`; before that the window holds the first sample (the vehicle waits at the start).
// Topics: publishes `reference` (std_msgs/Float64MultiArray, messages/reference_window.hpp).
// Service: ~set_waypoints (std_srvs/Trigger) replaces the trajectory by the minimum-snap spline
// through ~waypoints ([[x, y, z], ...], at least two; m), at rest at both ends and timed to
// ~max_speed_mps and ~max_acceleration_mps2 (the scenario's `type: waypoints`, read at each
// call). Its clock starts ~start_delay_s after the call; until then the window holds the first
// waypoint, so that should be where the vehicle is.
// Parameters: ~scenario, ~variant, ~seed, ~overrides (node_parameters.hpp); ~rate_hz (100),
// ~window_s (0.4, at least the controller's horizon plus the transport delay), ~spacing_s
// (0.005).
#include <ros/ros.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_srvs/Trigger.h>

#include <cmath>
#include <exception>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "../messages/reference_window.hpp"
#include "epc_ros/bridge.hpp"
#include "node_main.hpp"
#include "node_parameters.hpp"

namespace epc_ros {
namespace {

// `trajectory=...`, the override of a waypoint trajectory from the parameters named in the
// file comment. @throws std::invalid_argument naming the parameter.
std::string WaypointOverride(const ros::NodeHandle& pnh) {
  XmlRpc::XmlRpcValue points;
  if (!pnh.getParam("waypoints", points)) {
    throw std::invalid_argument("~waypoints: required, a list of [x, y, z]");
  }
  if (points.getType() != XmlRpc::XmlRpcValue::TypeArray || points.size() < 2) {
    throw std::invalid_argument("~waypoints: expected a list of at least two [x, y, z]");
  }
  std::ostringstream o;
  o.precision(17);
  o << "trajectory={type: waypoints, points: [";
  for (int i = 0; i < points.size(); ++i) {
    XmlRpc::XmlRpcValue& p = points[i];
    if (p.getType() != XmlRpc::XmlRpcValue::TypeArray || p.size() != 3) {
      throw std::invalid_argument("~waypoints[" + std::to_string(i) + "]: expected [x, y, z]");
    }
    o << (i ? ", [" : "[");
    for (int j = 0; j < 3; ++j) {
      XmlRpc::XmlRpcValue& v = p[j];
      double d = 0.0;
      if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble) {
        d = static_cast<double>(v);
      } else if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) {
        d = static_cast<int>(v);
      } else {
        throw std::invalid_argument("~waypoints[" + std::to_string(i) + "][" + std::to_string(j) +
                                    "]: expected a number");
      }
      if (!std::isfinite(d)) {
        throw std::invalid_argument("~waypoints[" + std::to_string(i) + "]: not finite");
      }
      o << (j ? ", " : "") << d;
    }
    o << "]";
  }
  o << "], max_speed_mps: " << ReadTime(pnh, "max_speed_mps", std::nan(""), true)
    << ", max_acceleration_mps2: " << ReadTime(pnh, "max_acceleration_mps2", std::nan(""), true)
    << "}";
  return o.str();
}

class TrajectoryNode {
 public:
  TrajectoryNode(ros::NodeHandle& nh, const ros::NodeHandle& pnh)
      : selection_(ReadScenarioSelection(pnh)),
        trajectory_(std::make_unique<TrajectoryBridge>(selection_)),
        pnh_(pnh) {
    const double rate = ReadTime(pnh, "rate_hz", 100.0, true);
    window_s_ = ReadTime(pnh, "window_s", 0.4, true);
    spacing_s_ = ReadTime(pnh, "spacing_s", 0.005, true);
    start_delay_s_ = ReadTime(pnh, "start_delay_s", 1.0, false);
    count_ = static_cast<int>(std::ceil(window_s_ / spacing_s_)) + 1;
    pub_ = nh.advertise<std_msgs::Float64MultiArray>("reference", 10);
    waypoint_service_ =
        pnh_.advertiseService("set_waypoints", &TrajectoryNode::OnSetWaypoints, this);
    timer_ = nh.createTimer(ros::Duration(1.0 / rate), &TrajectoryNode::Tick, this);
  }

 private:
  // Runs on the spinner's thread, between ticks: the window never mixes two trajectories.
  bool OnSetWaypoints(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& r) {
    try {
      ScenarioSelection s = selection_;
      s.overrides.push_back(WaypointOverride(pnh_));
      auto next = std::make_unique<TrajectoryBridge>(s);
      trajectory_ = std::move(next);
      started_ = true;
      start_s_ = ros::Time::now().toSec() + start_delay_s_;
      r.success = true;
      std::ostringstream m;
      m << "minimum-snap trajectory through the waypoints, " << trajectory_->duration_s()
        << " s, starts in " << start_delay_s_ << " s";
      r.message = m.str();
      ROS_INFO("epc_trajectory_node: %s", r.message.c_str());
    } catch (const std::exception& e) {
      r.success = false;
      r.message = e.what();
      ROS_ERROR("epc_trajectory_node: set_waypoints: %s", e.what());
    }
    return true;
  }

  void Tick(const ros::TimerEvent&) {
    const double now = ros::Time::now().toSec();
    if (!started_ && pub_.getNumSubscribers() > 0) {
      started_ = true;
      start_s_ = now + start_delay_s_;
      ROS_INFO("epc_trajectory_node: the trajectory (%.3g s) starts in %.3g s",
               trajectory_->duration_s(), start_delay_s_);
    }
    if (!started_) return;
    const double tau = std::max(0.0, now - start_s_);
    PackReferenceWindow(now, trajectory_->Window(tau, spacing_s_, count_), &message_);
    pub_.publish(message_);
  }

  ScenarioSelection selection_;
  std::unique_ptr<TrajectoryBridge> trajectory_;
  ros::NodeHandle pnh_;
  ros::ServiceServer waypoint_service_;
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
