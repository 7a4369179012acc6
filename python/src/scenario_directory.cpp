// Where the module finds the shipped scenarios: looked up from the path of the module's own
// shared object, so a wheel or an install works without the source clone and can be moved.
#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>

#include "convert.hpp"

namespace epc::python {
namespace {

namespace fs = std::filesystem;

// The install's share/epc as seen from the installed package folder (e.g.
// "../../../../share/epc"), and the source tree's scenarios/; both set by python/CMakeLists.txt.
constexpr const char* kDataDirFromModule = EPC_DATA_DIR_FROM_MODULE;
constexpr const char* kSourceScenarioDir = EPC_SOURCE_SCENARIO_DIR;

// The folder of the shared object holding this function (the package folder epc/), or empty.
fs::path ModuleFolder() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<const void*>(&ModuleFolder), &info) == 0 ||
      info.dli_fname == nullptr) {
    return {};
  }
  std::error_code ec;
  const fs::path so = fs::canonical(info.dli_fname, ec);
  return ec ? fs::path() : so.parent_path();
}

// The first of the wheel's epc/data/scenarios and the install's share/epc/scenarios that
// exists, or empty (the module of a build tree).
std::string InstalledScenarioDirectory() {
  const fs::path package = ModuleFolder();
  if (package.empty()) return {};
  for (const fs::path& dir : {package / "data" / "scenarios",
                              (package / kDataDirFromModule / "scenarios").lexically_normal()}) {
    std::error_code ec;
    if (fs::is_directory(dir, ec)) return dir.string();
  }
  return {};
}

}  // namespace

std::string ScenarioDirectory() {
  if (const char* env = std::getenv("EPC_SCENARIO_DIR")) return env;
  // Found once: the module does not move while it is loaded.
  static const std::string installed = InstalledScenarioDirectory();
  if (!installed.empty()) return installed;
  return kSourceScenarioDir;
}

}  // namespace epc::python
