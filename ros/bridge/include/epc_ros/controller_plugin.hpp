#pragma once
/// @file
/// The controller plug-in interface (thesis App. A.1: "controllers are implemented as dynamically
/// loaded plug-ins"): the base class pluginlib's ClassLoader instantiates by name from
/// ros/plugins/controller_plugins.xml, one class per controller of epc's registry
/// (`epc_ros/epc`, `epc_ros/robust_epc`, ...). epc_controller_node sees a controller only
/// through it.
///
/// Every member is pure virtual, so the node reaches the library through the plug-in's vtable
/// alone: the library (C++20) and its registries live in the plug-in library
/// (libepc_ros_controllers.so), the node (C++17) links none of it. A plug-in is default
/// constructed (pluginlib's rule), then Initialize()d once.

#include <string>
#include <vector>

#include "epc_ros/bridge.hpp"

namespace epc_ros {

/// The name pluginlib knows the interface by (plug-in XML `base_class_type`).
inline constexpr const char* kControllerPluginBase = "epc_ros::ControllerPlugin";

class ControllerPlugin {
 public:
  virtual ~ControllerPlugin() = default;

  /// The registry name of the plug-in's controller ("epc", "lqr", ...).
  virtual std::string controller_name() const = 0;

  /// Builds the scenario's loop structure (ControllerBridge) with this plug-in's controller on
  /// `loop` (empty: the fastest), replacing the `controller:` the scenario names there.
  /// @throws std::invalid_argument naming the file, line and key for bad configuration.
  virtual void Initialize(const ScenarioSelection& selection, const std::string& loop) = 0;

  // After Initialize (ControllerBridge's members of the same names).
  virtual const std::string& scenario_name() const = 0;
  virtual const std::string& plant_type() const = 0;
  virtual const std::string& loop() const = 0;
  virtual double period_s() const = 0;
  virtual double reference_horizon_s() const = 0;
  virtual const std::vector<double>& safe_command() const = 0;
  /// Never throws; never returns a non-finite command.
  virtual ControllerCommand Step(double t, const std::vector<double>& x,
                                 const std::vector<double>& covariance,
                                 const std::vector<FlatSample>& reference) = 0;
  virtual long steps() const = 0;
  /// The loop's experience database: element count (-1: none), save, load.
  virtual int database_size() const = 0;
  virtual void SaveDatabase(const std::string& path) const = 0;
  virtual void LoadDatabase(const std::string& path) = 0;
};

/// The controller registry's names, sorted (what controller_plugins.xml must export).
std::vector<std::string> RegisteredControllers();

}  // namespace epc_ros
