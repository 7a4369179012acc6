// The controller registry's names, for the plug-in description's check (controller_plugin.hpp).
#include "epc/controllers/registry.hpp"
#include "epc_ros/controller_plugin.hpp"

namespace epc_ros {

std::vector<std::string> RegisteredControllers() {
  std::vector<std::string> names;
  for (const auto& [name, description] : epc::ControllerRegistry::Instance().List()) {
    names.push_back(name);
  }
  return names;
}

}  // namespace epc_ros
