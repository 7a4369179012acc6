#pragma once
// Writing a run's outputs (summary.json beside log.csv) and the terminal progress bar.
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "epc/runner/scenario_runner.hpp"

namespace epc::runner {

/// What the plotting script needs to draw any plant's run (summary.json's `plot` object).
struct PlotInfo {
  std::string plant;
  std::vector<std::string> states, inputs;
  std::vector<std::pair<std::string, std::string>> tracked;  ///< (state column, reference column)
  std::vector<std::string> rates;                            ///< state columns of their rates
  std::string tracked_quantity, tracked_unit;
  std::map<std::string, std::pair<double, double>> bounds;  ///< column -> (lower, upper)
  std::vector<std::string> loops;                           ///< slowest first
  std::map<std::string, std::string> units;                 ///< state/input column -> unit
};

/// Writes `path` atomically: scenario, variant, seed, git, duration_s, metrics, timing_us, plot.
void WriteSummary(const RunReport& report, const PlotInfo& plot, const std::string& path);

/// A one-line progress bar on stderr when it is a terminal.
class ProgressBar {
 public:
  explicit ProgressBar(bool enabled);
  void Update(double fraction);

 private:
  bool enabled_;
  int last_ = -1;
};

}  // namespace epc::runner
