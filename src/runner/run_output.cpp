#include "run_output.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "epc/io/atomic_file.hpp"
#include "epc/io/path_for_json.hpp"

namespace epc::runner {
namespace {

std::string GitDescribe() {
#ifdef EPC_GIT_HASH
  return EPC_GIT_HASH;
#else
  return "unknown";
#endif
}

}  // namespace

void WriteSummary(const RunReport& r, const PlotInfo& plot, const std::string& path) {
  nlohmann::json j;
  // Names come from the scenario file (its name, its variants, its metrics): any bytes.
  j["scenario"] = PathForJson(r.scenario);
  if (!r.variant.empty()) j["variant"] = PathForJson(r.variant);
  j["seed"] = r.seed;
  j["git"] = GitDescribe();
  j["duration_s"] = r.duration_s;
  nlohmann::json metrics = nlohmann::json::object();
  for (const auto& [k, v] : r.metrics) {
    metrics[PathForJson(k)] = std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
  }
  j["metrics"] = metrics;
  nlohmann::json timing = nlohmann::json::object();
  for (const auto& [k, s] : r.timing_us) {
    timing[PathForJson(k)] = {
        {"median", s.median}, {"p99", s.p99}, {"max", s.max}, {"mean", s.mean}, {"count", s.count}};
  }
  j["timing_us"] = timing;
  nlohmann::json p;
  p["plant"] = plot.plant;
  p["states"] = plot.states;
  p["inputs"] = plot.inputs;
  p["tracked"] = nlohmann::json::array();
  for (const auto& [x, ref] : plot.tracked) p["tracked"].push_back({x, ref});
  p["rates"] = plot.rates;
  p["tracked_quantity"] = plot.tracked_quantity;
  p["tracked_unit"] = plot.tracked_unit;
  p["bounds"] = nlohmann::json::object();
  for (const auto& [c, b] : plot.bounds) p["bounds"][c] = {b.first, b.second};
  p["loops"] = plot.loops;
  p["units"] = plot.units;
  j["plot"] = p;
  WriteFileAtomically(path, [&](std::ostream& o) { o << j.dump(2) << '\n'; });
}

ProgressBar::ProgressBar(bool enabled) : enabled_(enabled && ::isatty(STDERR_FILENO)) {}

void ProgressBar::Update(double fraction) {
  if (!enabled_) return;
  const int pct = static_cast<int>(100.0 * fraction);
  if (pct == last_) return;
  last_ = pct;
  const int width = 40, filled = pct * width / 100;
  std::fprintf(stderr, "\r  [%s%s] %3d%%", std::string(filled, '#').c_str(),
               std::string(width - filled, ' ').c_str(), pct);
  if (pct >= 100) std::fprintf(stderr, "\n");
}

}  // namespace epc::runner
