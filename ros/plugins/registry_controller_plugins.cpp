// The controllers of epc's registry as pluginlib plug-ins (controller_plugin.hpp): one exported
// class per registry name, each a ControllerBridge whose report loop runs that controller.
// Listed in controller_plugins.xml; the ROS test checks the two lists agree.
#include <memory>
#include <pluginlib/class_list_macros.hpp>
#include <stdexcept>

#include "epc_ros/bridge.hpp"
#include "epc_ros/controller_plugin.hpp"

namespace epc_ros {
namespace {

class RegistryControllerPlugin : public ControllerPlugin {
 public:
  explicit RegistryControllerPlugin(const char* name) : name_(name) {}

  std::string controller_name() const override { return name_; }
  void Initialize(const ScenarioSelection& selection, const std::string& loop) override {
    if (bridge_) throw std::logic_error("epc_ros/" + name_ + ": Initialize called twice");
    bridge_ = std::make_unique<ControllerBridge>(selection, loop, name_);
  }
  const std::string& scenario_name() const override { return Bridge().scenario_name(); }
  const std::string& plant_type() const override { return Bridge().plant_type(); }
  const std::string& loop() const override { return Bridge().report_loop(); }
  double period_s() const override { return Bridge().period_s(); }
  double reference_horizon_s() const override { return Bridge().reference_horizon_s(); }
  const std::vector<double>& safe_command() const override { return Bridge().safe_command(); }
  ControllerCommand Step(double t, const std::vector<double>& x,
                         const std::vector<double>& covariance,
                         const std::vector<FlatSample>& reference) override {
    return bridge_->Step(t, x, covariance, reference);
  }
  long steps() const override { return Bridge().steps(); }
  int database_size() const override { return Bridge().database_size(); }
  void SaveDatabase(const std::string& path) const override { Bridge().SaveDatabase(path); }
  void LoadDatabase(const std::string& path) override { bridge_->LoadDatabase(path); }

 private:
  const ControllerBridge& Bridge() const {
    if (!bridge_) throw std::logic_error("epc_ros/" + name_ + ": not initialized");
    return *bridge_;
  }
  std::string name_;
  std::unique_ptr<ControllerBridge> bridge_;
};

}  // namespace

// One class per registry name (pluginlib instantiates a type, so each name gets its own).
#define EPC_ROS_CONTROLLER_PLUGIN(Class, name)          \
  class Class final : public RegistryControllerPlugin { \
   public:                                              \
    Class() : RegistryControllerPlugin(name) {}         \
  };

namespace plugins {
EPC_ROS_CONTROLLER_PLUGIN(Pd, "pd")
EPC_ROS_CONTROLLER_PLUGIN(Lqr, "lqr")
EPC_ROS_CONTROLLER_PLUGIN(LinearMpc, "linear_mpc")
EPC_ROS_CONTROLLER_PLUGIN(L1Adaptive, "l1_adaptive")
EPC_ROS_CONTROLLER_PLUGIN(Epc, "epc")
EPC_ROS_CONTROLLER_PLUGIN(RobustEpc, "robust_epc")
EPC_ROS_CONTROLLER_PLUGIN(RobustMpc, "robust_mpc")
EPC_ROS_CONTROLLER_PLUGIN(OnlineNmpc, "online_nmpc")
EPC_ROS_CONTROLLER_PLUGIN(Npe, "npe")
EPC_ROS_CONTROLLER_PLUGIN(ExplicitNmpc, "explicit_nmpc")
}  // namespace plugins

}  // namespace epc_ros

PLUGINLIB_EXPORT_CLASS(epc_ros::plugins::Pd, epc_ros::ControllerPlugin)
PLUGINLIB_EXPORT_CLASS(epc_ros::plugins::Lqr, epc_ros::ControllerPlugin)
PLUGINLIB_EXPORT_CLASS(epc_ros::plugins::LinearMpc, epc_ros::ControllerPlugin)
PLUGINLIB_EXPORT_CLASS(epc_ros::plugins::L1Adaptive, epc_ros::ControllerPlugin)
PLUGINLIB_EXPORT_CLASS(epc_ros::plugins::Epc, epc_ros::ControllerPlugin)
PLUGINLIB_EXPORT_CLASS(epc_ros::plugins::RobustEpc, epc_ros::ControllerPlugin)
PLUGINLIB_EXPORT_CLASS(epc_ros::plugins::RobustMpc, epc_ros::ControllerPlugin)
PLUGINLIB_EXPORT_CLASS(epc_ros::plugins::OnlineNmpc, epc_ros::ControllerPlugin)
PLUGINLIB_EXPORT_CLASS(epc_ros::plugins::Npe, epc_ros::ControllerPlugin)
PLUGINLIB_EXPORT_CLASS(epc_ros::plugins::ExplicitNmpc, epc_ros::ControllerPlugin)
