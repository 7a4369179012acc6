// CommandStatus's names: the C++17 part of the interface, linked by the controller node, which
// reaches the library only through a plug-in (controller_plugin.hpp).
#include "epc_ros/bridge.hpp"

namespace epc_ros {

const char* ToString(CommandStatus status) {
  switch (status) {
    case CommandStatus::kOk:
      return "ok";
    case CommandStatus::kIntermediate:
      return "intermediate";
    case CommandStatus::kFallback:
      return "fallback";
    case CommandStatus::kBadEstimate:
      return "bad_estimate";
    case CommandStatus::kNoReference:
      return "no_reference";
    case CommandStatus::kBadCommand:
      return "bad_command";
    case CommandStatus::kError:
      return "error";
  }
  return "unknown";
}

}  // namespace epc_ros
