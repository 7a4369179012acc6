#pragma once
// Helpers for runner tests: write a scenario file, read a run's log.csv.
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace epc::testing {

/// Writes `yaml` as <EPC_BINARY_DIR>/runner_tests/<name>.yaml and returns the path.
inline std::string WriteScenario(const std::string& name, const std::string& yaml) {
  const std::filesystem::path dir = std::filesystem::path(EPC_BINARY_DIR) / "runner_tests";
  std::filesystem::create_directories(dir);
  const std::filesystem::path p = dir / (name + ".yaml");
  std::ofstream(p) << "name: " << name << "\ndescription: test\n" << yaml;
  return p.string();
}

/// The columns of a log.csv by name.
inline std::map<std::string, std::vector<double>> ReadLog(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  std::stringstream header(line);
  for (std::string c; std::getline(header, c, ',');) names.push_back(c);
  std::map<std::string, std::vector<double>> cols;
  while (std::getline(in, line)) {
    std::stringstream row(line);
    std::size_t i = 0;
    for (std::string v; std::getline(row, v, ',') && i < names.size(); ++i) {
      cols[names[i]].push_back(std::stod(v));
    }
  }
  return cols;
}

}  // namespace epc::testing
