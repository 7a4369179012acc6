// `epc reproduce [--quick] [--chapter N]`: runs the thesis experiments that can run and writes
// out/reproduce/REPORT.md with, for each, the thesis's numbers beside ours and the plots.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "epc/io/atomic_file.hpp"
#include "epc/io/config.hpp"
#include "epc/runner/scenario_runner.hpp"

namespace epc::app {
namespace {

namespace fs = std::filesystem;

struct ReproduceOptions {
  bool quick = false;
  int chapter = 0;  // 0: all
  std::string out = "out/reproduce";
  double quick_duration_s = 20.0;
};

// Metrics shown in the report, in this order, when a run has them.
const char* kReportedMetrics[] = {"position_rmse_m",
                                  "angle_rmse_rad",
                                  "angle_max_error_rad",
                                  "position_max_error_m",
                                  "position_error_peak_mean_second_half_m",
                                  "cross_track_mean_m",
                                  "cross_track_std_m",
                                  "cross_track_mean_second_half_m",
                                  "cross_track_std_second_half_m",
                                  "max_violation_velocity_mps",
                                  "velocity_violation_count",
                                  "input_violation_count",
                                  "max_violation_torque_nm",
                                  "max_abs_roll_rad",
                                  "controllers_learned",
                                  "npe_nlp_solves",
                                  "intermediate_fraction",
                                  "outer_intermediate_fraction",
                                  "disturbance_rise_time_s_first",
                                  "disturbance_rise_time_s_last",
                                  "disturbance_rise_time_s_first_half_mean",
                                  "disturbance_rise_time_s_second_half_mean",
                                  "fallback_fraction",
                                  "laps",
                                  "aborted"};

std::string FormatNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

void RunPlots(const std::string& dir) {
  const std::string script =
      (fs::path(ScenarioDirectory()).parent_path() / "scripts" / "plot_run.py").string();
  if (!fs::exists(script) || !fs::exists("/usr/bin/python3")) return;
  const std::string cmd = "/usr/bin/python3 '" + script + "' '" + dir + "' > /dev/null 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "epc reproduce: plotting %s failed (continuing)\n", dir.c_str());
  }
}

void Reproduce(const ReproduceOptions& opts) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(ScenarioDirectory())) {
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  std::ostringstream md;
  md << "# Reproduction report\n\n"
     << "Each section is one thesis experiment: what the thesis reports (its `thesis:` block, "
        "copied from the scenario file) and what this build measures in simulation"
     << (opts.quick ? ", with runs shortened to " + std::to_string(opts.quick_duration_s) +
                          " s (`--quick`)"
                    : "")
     << ". Timings are from this machine, not the thesis's ODROID or laptop.\n\n";
  for (const fs::path& f : files) {
    const ConfigNode root = ConfigNode::LoadFile(f.string());
    const ConfigNode thesis = root.Child("thesis");
    const int chapter = thesis.Get<int>("chapter", 0);
    if (opts.chapter != 0 && chapter != opts.chapter) continue;
    const ScenarioInfo info = ReadScenarioInfo(f.string());
    std::printf("epc reproduce: %s\n", info.name.c_str());
    md << "## " << info.name << " (Ch. " << chapter << ")\n\n" << info.description << "\n\n";
    md << "Thesis:\n\n```yaml\n" << thesis.Dump() << "\n```\n\n";
    if (!info.waiting_for.empty()) {
      md << "Ours: **not run yet** - waiting for " << info.waiting_for << ".\n\n";
      continue;
    }
    // One run per variant (the rows of the thesis's comparison), or the file as written.
    std::vector<std::string> variants = info.variants;
    if (variants.empty()) variants.push_back("");
    std::vector<RunReport> reports;
    std::vector<std::string> labels;
    for (const std::string& v : variants) {
      RunOptions ro;
      ro.variant = v;
      ro.out_dir = opts.out + "/" + info.name + (v.empty() ? "" : "/" + v);
      ro.progress = true;
      if (opts.quick) {
        ro.overrides.push_back("duration_s=" + std::to_string(opts.quick_duration_s));
      }
      const std::string label = v.empty() ? info.name : v;
      if (!v.empty()) std::printf("  variant %s\n", v.c_str());
      try {
        reports.push_back(RunScenario(f.string(), ro));
        labels.push_back(label);
        RunPlots(ro.out_dir);
      } catch (const std::exception& e) {
        md << "Ours (" << label << "): **run failed**: " << e.what() << "\n\n";
      }
    }
    if (reports.empty()) continue;
    md << "Ours (seed " << reports.front().seed << ", " << reports.front().duration_s
       << " s simulated):\n\n| metric |";
    for (const std::string& l : labels) md << " " << l << " |";
    md << "\n|---|";
    for (std::size_t i = 0; i < labels.size(); ++i) md << "---|";
    md << "\n";
    for (const char* key : kReportedMetrics) {
      bool any = false;
      for (const RunReport& r : reports) any = any || r.metrics.count(key) > 0;
      if (!any) continue;
      md << "| `" << key << "` |";
      for (const RunReport& r : reports) {
        const auto it = r.metrics.find(key);
        md << " " << (it == r.metrics.end() ? std::string("-") : FormatNumber(it->second)) << " |";
      }
      md << "\n";
    }
    for (std::size_t i = 0; i < reports.size(); ++i) {
      const RunReport& r = reports[i];
      md << "\nCompute times, " << labels[i]
         << ":\n\n| component | median us | p99 us | max us | calls |\n|---|---|---|---|---|\n";
      for (const auto& [k, s] : r.timing_us) {
        md << "| " << k << " | " << FormatNumber(s.median) << " | " << FormatNumber(s.p99) << " | "
           << FormatNumber(s.max) << " | " << s.count << " |\n";
      }
      md << "\nPlots (" << labels[i] << "): ";
      const fs::path rel = fs::relative(r.out_dir, opts.out);
      for (const char* png : {"position", "angle", "velocity", "angle_rate", "path", "states",
                              "inputs", "tracking_and_disturbance", "controller_usage"}) {
        if (fs::exists(fs::path(r.out_dir) / (std::string(png) + ".png"))) {
          md << "[" << png << "](" << (rel / (std::string(png) + ".png")).string() << ") ";
        }
      }
      md << "\n";
    }
    md << "\n";
  }
  const std::string report = opts.out + "/REPORT.md";
  WriteFileAtomically(report, [&](std::ostream& o) { o << md.str(); });
  std::printf("wrote %s\n", report.c_str());
}

}  // namespace

void RegisterReproduceCommand(CLI::App& app) {
  auto opts = std::make_shared<ReproduceOptions>();
  CLI::App* cmd = app.add_subcommand(
      "reproduce", "Run the thesis experiments and write out/reproduce/REPORT.md");
  cmd->add_flag("--quick", opts->quick, "shorten every run so the whole set takes minutes");
  cmd->add_option("--chapter", opts->chapter, "only this thesis chapter (3-6)")
      ->check(CLI::Range(3, 6));
  cmd->add_option("--out", opts->out, "output directory")->capture_default_str();
  cmd->callback([opts] { Reproduce(*opts); });
}

}  // namespace epc::app
