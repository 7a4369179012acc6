// libFuzzer target: the scenario reader of `epc run` (ConfigNode, include/epc/io/config.hpp, and
// RunScenario's checks of every key). The input is a scenario file (the seeds in
// fuzz/corpus/scenario/ are shipped scenarios). Lines "#set key=value" (YAML comments) are also
// applied as --set overrides. RunScenario is given an output directory that cannot exist
// (/dev/null/...), so it reads and checks the whole scenario, builds its plant, trajectory and
// controllers, and stops with an error before the closed loop runs. A refusal is
// std::invalid_argument (ConfigError) or std::runtime_error; anything else escaping, or a crash,
// is a finding.
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "epc/io/config.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "fuzz_support.hpp"

namespace {

void Run(const std::string& path, const epc::RunOptions& options) {
  try {
    epc::RunScenario(path, options);
  } catch (const std::invalid_argument&) {
  } catch (const std::runtime_error&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text = epc::fuzz::Text(data, size);
  epc::RunOptions options;
  options.out_dir = "/dev/null/epc_fuzz";
  options.progress = false;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("#set ", 0) == 0 && options.overrides.size() < 4) {
      options.overrides.push_back(line.substr(5));
    }
  }

  // The YAML layer alone: the document checks, then every walk over the tree.
  std::vector<std::string> variants;
  try {
    epc::ConfigNode root = epc::ConfigNode::LoadString(text, "fuzz.yaml");
    for (const std::string& o : options.overrides) root.Override(o);
    if (root.Has("variants")) variants = root.Child("variants").Keys();
    root.Dump();
    root.CheckAllKeysUsed();
    root.MarkSubtreeUsed();
    root.CheckAllKeysUsed();
  } catch (const epc::ConfigError&) {
  }

  // The scenario as written, then with its first variant.
  const std::string path = epc::fuzz::WriteFile("scenario.yaml", text);
  try {
    epc::ReadScenarioInfo(path);
  } catch (const epc::ConfigError&) {
  }
  Run(path, options);
  if (!variants.empty()) {
    options.variant = variants.front();
    Run(path, options);
  }
  return 0;
}
