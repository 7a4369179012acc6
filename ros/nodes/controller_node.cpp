// epc_controller_node: a controller plug-in (plugins/controller_plugins.xml, loaded by name
// through pluginlib's ClassLoader) running the scenario's loop structure on the received
// estimate and reference, at the fastest loop's rate from a timer, under the flight-mode
// supervisor (state_machine/flight_mode.hpp). App. A.1's controller plug-ins and state machine.
//
// Topics: subscribes the vehicle's estimate (vehicle/vehicle_links.hpp: `odometry`, and for the
// ground robot `wheel_speeds`) and `reference` (messages/reference_window.hpp); publishes
// `command` (geometry_msgs/WrenchStamped for the quadrotor, geometry_msgs/Twist for the ground
// robot) every tick and `controller_diagnostics`
// (diagnostic_msgs/DiagnosticArray: mode, status, controller index, query time, tick period,
// estimate age).
// Parameters: ~scenario, ~variant, ~seed, ~overrides (node_parameters.hpp); ~loop (the loop
// whose status and index are reported, default the fastest); ~stale_after_s (0.05);
// ~hold_for_s (1.0); ~arrive_within_m (0.1); ~takeoff_speed_mps (0.5: the takeoff's climb, or
// drive, to the reference's start); ~land_thrust_scale (0.9: the landing command's share of hover
// thrust).
//
// The background worker: launch files set the loops' `worker.mode=thread`, so database updates
// run off the timer; the tick itself never waits for them.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/WrenchStamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_srvs/Trigger.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <memory>
#include <pluginlib/class_loader.hpp>
#include <string>

#include "../messages/reference_window.hpp"
#include "../state_machine/flight_mode.hpp"
#include "../vehicle/vehicle_links.hpp"
#include "epc_ros/bridge.hpp"
#include "epc_ros/controller_plugin.hpp"
#include "node_main.hpp"
#include "node_parameters.hpp"

namespace epc_ros {
namespace {

bool Finite(const std::vector<double>& v) {
  for (double d : v) {
    if (!std::isfinite(d)) return false;
  }
  return true;
}

FlightModeSettings ReadModeSettings(const ros::NodeHandle& pnh) {
  FlightModeSettings s;
  s.stale_after_s = ReadTime(pnh, "stale_after_s", s.stale_after_s, true);
  s.hold_for_s = ReadTime(pnh, "hold_for_s", s.hold_for_s, false);
  s.arrive_within_m = ReadTime(pnh, "arrive_within_m", s.arrive_within_m, true);
  return s;
}

std::string ReadLoop(const ros::NodeHandle& pnh) {
  std::string loop;
  if (pnh.hasParam("loop") && !pnh.getParam("loop", loop)) {
    throw std::invalid_argument("~loop: expected a loop name");
  }
  return loop;
}

using PluginLoader = pluginlib::ClassLoader<ControllerPlugin>;

std::string ReadString(const ros::NodeHandle& pnh, const std::string& name, const char* what) {
  std::string v;
  if (pnh.hasParam(name) && !pnh.getParam(name, v)) {
    throw std::invalid_argument("~" + name + ": expected " + what);
  }
  return v;
}

// The plug-in `~controller` names, initialized on the scenario. pluginlib's error for an unknown
// name lists the declared ones.
pluginlib::UniquePtr<ControllerPlugin> LoadController(PluginLoader& loader,
                                                      const ros::NodeHandle& pnh) {
  const std::string name = ReadString(pnh, "controller", "a plug-in name");
  if (name.empty()) {
    std::string known;
    for (const std::string& c : loader.getDeclaredClasses()) known += " " + c;
    throw std::invalid_argument("~controller: required, a controller plug-in (declared:" + known +
                                ")");
  }
  pluginlib::UniquePtr<ControllerPlugin> plugin;
  try {
    plugin = loader.createUniqueInstance(name);
  } catch (const pluginlib::PluginlibException& e) {
    throw std::invalid_argument("~controller: cannot load plug-in '" + name + "': " + e.what());
  }
  plugin->Initialize(ReadScenarioSelection(pnh), ReadLoop(pnh));
  return plugin;
}

class ControllerNode {
 public:
  ControllerNode(ros::NodeHandle& nh, const ros::NodeHandle& pnh)
      : loader_("epc_ros", kControllerPluginBase),
        controller_(LoadController(loader_, pnh)),
        bridge_(*controller_),
        modes_(ReadModeSettings(pnh)),
        pnh_(pnh) {
    vehicle_ = MakeControllerLink(bridge_.plant_type(), nh);
    land_scale_ = ReadTime(pnh, "land_thrust_scale", 0.9, false);
    takeoff_speed_ = ReadTime(pnh, "takeoff_speed_mps", 0.5, true);
    diagnostics_pub_ = nh.advertise<diagnostic_msgs::DiagnosticArray>("controller_diagnostics", 10);
    const ros::TransportHints hints = ros::TransportHints().tcpNoDelay();
    reference_sub_ = nh.subscribe("reference", 1, &ControllerNode::OnReference, this, hints);
    save_service_ = pnh_.advertiseService("save_database", &ControllerNode::OnSave, this);
    load_service_ = pnh_.advertiseService("load_database", &ControllerNode::OnLoad, this);
    timer_ = nh.createTimer(ros::Duration(bridge_.period_s()), &ControllerNode::Tick, this);
    ROS_INFO(
        "epc_controller_node: %s, plug-in epc_ros/%s on the %s loop, loops at %.4g s, "
        "reference horizon %.3g s",
        bridge_.scenario_name().c_str(), controller_->controller_name().c_str(),
        bridge_.loop().c_str(), bridge_.period_s(), bridge_.reference_horizon_s());
  }

 private:
  // The database services: the callbacks run on the spinner's thread, between ticks, so the
  // database is never read or replaced during a controller step.
  bool OnSave(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& r) {
    return DatabaseCall(&r, "saved to", [this](const std::string& p) { bridge_.SaveDatabase(p); });
  }
  bool OnLoad(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& r) {
    return DatabaseCall(&r, "loaded from",
                        [this](const std::string& p) { bridge_.LoadDatabase(p); });
  }
  template <class Action>
  bool DatabaseCall(std_srvs::Trigger::Response* r, const char* done, Action action) {
    try {
      const std::string path = ReadString(pnh_, "database_path", "a file path");
      if (path.empty()) throw std::invalid_argument("~database_path: required, a file path");
      action(path);
      r->success = true;
      r->message = std::to_string(bridge_.database_size()) + " controllers " + done + " " + path;
      ROS_INFO("epc_controller_node: %s", r->message.c_str());
    } catch (const std::exception& e) {
      r->success = false;
      r->message = e.what();
      ROS_ERROR("epc_controller_node: %s", e.what());
    }
    return true;
  }

  void OnReference(const std_msgs::Float64MultiArray& m) {
    double stamp = 0.0;
    if (UnpackReferenceWindow(m, &stamp, &reference_)) {
      reference_stamp_s_ = stamp;
      has_reference_ = true;
    } else if (!reported_bad_reference_) {
      ROS_ERROR("epc_controller_node: malformed reference window on '%s' (ignored)",
                reference_sub_.getTopic().c_str());
      reported_bad_reference_ = true;
    }
  }

  void Tick(const ros::TimerEvent& event) {
    const auto t0 = std::chrono::steady_clock::now();
    const double now = ros::Time::now().toSec();
    FlightObservation o;
    o.now_s = now;
    const ControllerLink& v = *vehicle_;
    o.has_estimate = v.has_estimate();
    o.estimate_stamp_s = v.estimate_stamp_s();
    o.estimate_finite = Finite(v.x()) && Finite(v.covariance());
    o.has_reference = has_reference_;
    double position[3] = {0, 0, 0};
    if (v.has_estimate() && has_reference_) {
      v.Position(position);
      o.distance_to_start_m = Distance(position, reference_.front().position);
      o.reference_moving = reference_.front().t > 0.0;
    }
    const FlightMode before = modes_.mode();
    const FlightMode mode = modes_.Update(o);
    if (mode != before) {
      ROS_WARN("epc_controller_node: %s -> %s: %s", ToString(before), ToString(mode),
               modes_.reason().c_str());
      if (mode == FlightMode::kTakeoff && before == FlightMode::kIdle) {
        std::copy(position, position + 3, takeoff_from_);
        takeoff_start_s_ = now;
      }
    }
    ControllerCommand c;
    std::string status;
    if (FlightModeMachine::Controlled(mode)) {
      // The trajectory's time now, from the window's clock stamp.
      const double tau = reference_.front().t + (now - reference_stamp_s_);
      const std::vector<FlatSample>& window =
          mode == FlightMode::kTakeoff ? TakeoffWindow(tau, now) : reference_;
      c = bridge_.Step(tau, v.x(), v.covariance(), window);
      status = ToString(c.status);
      if (c.status == CommandStatus::kError && !reported_error_) {
        ROS_ERROR("epc_controller_node: the controller failed: %s", c.message.c_str());
        reported_error_ = true;
      }
    } else {
      c.u = mode == FlightMode::kLand ? v.LandingCommand(bridge_.safe_command(), land_scale_)
                                      : bridge_.safe_command();
      status = Why(mode, o);
    }
    vehicle_->PublishCommand(c.u, ros::Time(now));
    const double tick_us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    Publish(event, mode, status, c, now, tick_us);
  }

  // A straight line at takeoff_speed_mps from where takeoff began to the reference's first
  // sample, sampled as the reference window is (its times, from trajectory time `tau`).
  const std::vector<FlatSample>& TakeoffWindow(double tau, double now) {
    const FlatSample& start = reference_.front();
    double direction[3], length = Distance(start.position, takeoff_from_);
    for (int i = 0; i < 3; ++i) {
      direction[i] = length > 0.0 ? (start.position[i] - takeoff_from_[i]) / length : 0.0;
    }
    takeoff_window_.resize(reference_.size());
    for (std::size_t k = 0; k < reference_.size(); ++k) {
      FlatSample& f = takeoff_window_[k];
      f = FlatSample();
      f.t = tau + (reference_[k].t - start.t);
      const double travelled = takeoff_speed_ * (now - takeoff_start_s_ + f.t - tau);
      const bool moving = travelled < length;
      for (int i = 0; i < 3; ++i) {
        f.position[i] = takeoff_from_[i] + direction[i] * (moving ? travelled : length);
        f.velocity[i] = moving ? direction[i] * takeoff_speed_ : 0.0;
      }
      f.yaw = start.yaw;
    }
    return takeoff_window_;
  }

  static double Distance(const double a[3], const double b[3]) {
    return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                     (a[2] - b[2]) * (a[2] - b[2]));
  }

  // Why the controller did not run this tick.
  static std::string Why(FlightMode mode, const FlightObservation& o) {
    if (!o.has_estimate) return "no_estimate";
    if (!o.estimate_finite) return "bad_estimate";
    if (mode != FlightMode::kIdle) return "stale_estimate";
    return o.has_reference ? "stale_estimate" : "no_reference";
  }

  void Publish(const ros::TimerEvent& event, FlightMode mode, const std::string& status,
               const ControllerCommand& c, double now, double tick_us) {
    diagnostic_msgs::DiagnosticArray array;
    array.header.stamp = ros::Time(now);
    array.status.resize(1);
    diagnostic_msgs::DiagnosticStatus& d = array.status[0];
    d.name = "epc_controller_node";
    d.hardware_id = bridge_.scenario_name();
    d.level = FlightModeMachine::Controlled(mode) &&
                      (c.status == CommandStatus::kOk || c.status == CommandStatus::kIntermediate)
                  ? diagnostic_msgs::DiagnosticStatus::OK
              : mode == FlightMode::kLand || c.status == CommandStatus::kError
                  ? diagnostic_msgs::DiagnosticStatus::ERROR
                  : diagnostic_msgs::DiagnosticStatus::WARN;
    d.message = std::string(ToString(mode)) + ": " + status +
                (modes_.reason().empty() ? "" : " (" + modes_.reason() + ")");
    const double period_us =
        event.last_real.isZero() ? 0.0 : (event.current_real - event.last_real).toSec() * 1e6;
    const auto value = [&d](const std::string& key, const std::string& v) {
      diagnostic_msgs::KeyValue kv;
      kv.key = key;
      kv.value = v;
      d.values.push_back(kv);
    };
    value("mode", ToString(mode));
    value("status", status);
    value("controller_index", std::to_string(c.controller_index));
    value("query_us", std::to_string(c.compute_us));
    value("database_size", std::to_string(bridge_.database_size()));
    value("tick_us", std::to_string(tick_us));
    value("period_us", std::to_string(period_us));
    value("estimate_age_us",
          std::to_string(vehicle_->has_estimate()
                             ? (now - vehicle_->estimate_stamp_s()) * 1e6 + tick_us
                             : 0.0));
    diagnostics_pub_.publish(array);
  }

  PluginLoader loader_;  // outlives the plug-in it loaded
  pluginlib::UniquePtr<ControllerPlugin> controller_;
  ControllerPlugin& bridge_;
  FlightModeMachine modes_;
  ros::NodeHandle pnh_;
  ros::ServiceServer save_service_, load_service_;
  double land_scale_ = 0.9, takeoff_speed_ = 0.5;
  double takeoff_from_[3] = {0, 0, 0}, takeoff_start_s_ = 0.0;
  std::vector<FlatSample> takeoff_window_;
  std::unique_ptr<ControllerLink> vehicle_;
  std::vector<FlatSample> reference_;
  double reference_stamp_s_ = 0.0;
  bool has_reference_ = false;
  bool reported_bad_reference_ = false, reported_error_ = false;
  ros::Publisher diagnostics_pub_;
  ros::Subscriber reference_sub_;
  ros::Timer timer_;
};

}  // namespace
}  // namespace epc_ros

int main(int argc, char** argv) {
  return epc_ros::RunNode<epc_ros::ControllerNode>(argc, argv, "epc_controller_node");
}
