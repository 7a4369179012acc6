// Where `epc` finds the shipped scenarios (and, beside them, scripts/ and embedded/): the same
// layout in the source tree and in an install's share/epc, so that an installed tool needs no
// source clone and an installed tree can be moved as a whole.
#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>

#include "commands.hpp"

namespace epc::app {
namespace {

namespace fs = std::filesystem;

// The install's data folder as seen from this executable's folder (e.g. "../share/epc"), and the
// source tree's scenarios/ for a tool run from its build tree; both set by CMakeLists.txt.
constexpr const char* kDataDirFromExecutable = EPC_DATA_DIR_FROM_BINDIR;
constexpr const char* kSourceScenarioDir = EPC_SOURCE_SCENARIO_DIR;

// <executable's folder>/<kDataDirFromExecutable>/scenarios, or empty when this executable is
// not part of an install (its path unknown or no scenarios/ there).
std::string InstalledScenarioDirectory() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return {};
  const fs::path dir =
      (self.parent_path() / kDataDirFromExecutable / "scenarios").lexically_normal();
  return fs::is_directory(dir, ec) ? dir.string() : std::string();
}

}  // namespace

std::string ScenarioDirectory() {
  if (const char* env = std::getenv("EPC_SCENARIO_DIR")) return env;
  if (fs::is_directory("scenarios")) return "scenarios";
  // Found once: the executable does not move while it runs.
  static const std::string installed = InstalledScenarioDirectory();
  if (!installed.empty()) return installed;
  return kSourceScenarioDir;
}

}  // namespace epc::app
