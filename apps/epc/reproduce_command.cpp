// `epc reproduce [--quick] [--chapter N] [--scenario NAME] [--seeds K]`: runs the thesis
// experiments that can run, each row over K seeds, and writes out/reproduce/REPORT.md with, for
// each, the thesis's numbers beside ours (mean ± std), a verdict per thesis finding
// (runner/findings.hpp), the halved/doubled reruns of parameters the thesis leaves open, and the
// plots of the first seed (one overlay per finding of the rows it compares). Under `mpirun -np K`
// the runs are scheduled over the ranks (distributed/work_queue.hpp) and rank 0 writes the same
// report; `--resume` reuses the runs a previous reproduce finished (distributed/run_records.hpp).
#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "epc/distributed/run_records.hpp"
#include "epc/distributed/session.hpp"
#include "epc/distributed/work_queue.hpp"
#include "epc/io/atomic_file.hpp"
#include "epc/io/config.hpp"
#include "epc/runner/findings.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "microcontroller_report.hpp"

namespace epc::app {
namespace {

namespace fs = std::filesystem;

struct ReproduceOptions {
  bool quick = false;
  int chapter = 0;   // 0: all
  std::string only;  // one scenario by name (empty: all)
  int seeds = 5;
  bool sensitivity = true;  // halve/double the parameters findings name (off with --quick)
  std::string out = "out/reproduce";
  double quick_duration_s = kQuickDurationS;
  bool resume = false;  // reuse the runs whose record matches (distributed/run_records.hpp)
};

const char* kReportedMetrics[] = {"position_rmse_m",
                                  "angle_rmse_rad",
                                  "angle_max_error_rad",
                                  "position_max_error_m",
                                  "position_error_peak_mean_second_half_m",
                                  "region_position_error_peak_mean_m",
                                  "region_position_error_peak_mean_second_half_m",
                                  "outside_region_position_error_peak_mean_second_half_m",
                                  "cross_track_mean_m",
                                  "cross_track_abs_mean_m",
                                  "cross_track_std_m",
                                  "cross_track_mean_second_half_m",
                                  "cross_track_std_second_half_m",
                                  "max_violation_velocity_mps",
                                  "velocity_violation_count",
                                  "input_violation_count",
                                  "max_violation_torque_nm",
                                  "preclamp_input_violation_count",
                                  "preclamp_max_violation_torque_nm",
                                  "clamp_fraction_torque",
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

// `s` as one word of a POSIX shell command line (single-quoted).
std::string ShellWord(const std::string& s) {
  std::string out = "'";
  for (const char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// `claim` cut at a word boundary to at most `width` characters (with " ..." when cut).
std::string ShortClaim(const std::string& claim, std::size_t width) {
  if (claim.size() <= width) return claim;
  std::size_t cut = claim.rfind(' ', width - 4);
  if (cut == std::string::npos || cut == 0) cut = width - 4;
  return claim.substr(0, cut) + " ...";
}

// One row of a comparison (a variant, or the file as written) with its runs over seeds.
struct Row {
  std::string variant;  // empty: the file as written
  std::string label;
  std::string database_from;    // the row whose database (same seed) this row starts from
  bool keeps_database = false;  // another row starts from this row's database
  std::vector<RunReport> runs;
  std::string error;
};

// The runs of a reproduce, planned first, then run (on every rank of the job), then read back by
// the report in any order: by output folder, which names each run uniquely.
class RunBook {
 public:
  struct Job {
    std::string scenario_path;
    RunOptions options;
    bool plots = false;
    std::string label;
    std::string depends_on;  // the out_dir of the run whose database this one loads
  };
  void Plan(Job job) {
    index_[job.options.out_dir] = static_cast<int>(jobs_.size());
    jobs_.push_back(std::move(job));
  }
  const std::vector<Job>& jobs() const { return jobs_; }
  int IndexOf(const std::string& out_dir) const {
    const auto it = index_.find(out_dir);
    return it == index_.end() ? -1 : it->second;
  }
  void SetOutcome(int j, const distributed::JobOutcome& o) {
    outcomes_.resize(jobs_.size());
    outcomes_[static_cast<std::size_t>(j)] = o;
  }
  // The report of the run planned with `ro`, or its failure rethrown.
  RunReport Take(const RunOptions& ro) const {
    const int j = IndexOf(ro.out_dir);
    if (j < 0 || static_cast<std::size_t>(j) >= outcomes_.size()) {
      throw std::logic_error("epc reproduce: the run into " + ro.out_dir + " was not planned");
    }
    const distributed::JobOutcome& o = outcomes_[static_cast<std::size_t>(j)];
    if (!o.ok) throw std::runtime_error(o.error);
    return distributed::DecodeRunReport(o.result);
  }

 private:
  std::vector<Job> jobs_;
  std::map<std::string, int> index_;
  std::vector<distributed::JobOutcome> outcomes_;
};

// Counts runs and prints "[k/total] ... elapsed, about T left" as they go.
class Progress {
 public:
  explicit Progress(int total) : total_(total), start_(std::chrono::steady_clock::now()) {}
  void Begin(const std::string& what) {
    ++done_;
    const double elapsed = Seconds();
    std::string eta;
    if (done_ > 1) {
      const double left = elapsed / (done_ - 1) * (total_ - done_ + 1);
      eta = ", about " + Clock(left) + " left";
    }
    std::printf("[%d/%d] %s (%s elapsed%s)\n", done_, total_, what.c_str(), Clock(elapsed).c_str(),
                eta.c_str());
    std::fflush(stdout);
  }
  void SetTotal(int total) { total_ = total; }  // the runs left to do (--resume reuses some)
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  static std::string Clock(double s) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%d:%02d", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
    return buf;
  }

 private:
  int total_;
  int done_ = 0;
  std::chrono::steady_clock::time_point start_;
};

// `thesis.calibration`: the row rerun over many seeds at each alpha (Ch. 5's chance constraints).
struct CalibrationSpec {
  std::vector<std::string> rows;  // the variants (empty name: the file as written)
  std::string key;                // the dotted key of alpha
  std::vector<double> alphas;
  int seeds = 200;
};

struct Scenario {
  fs::path path;
  ScenarioInfo info;
  int chapter = 0;
  std::string thesis_dump;
  std::vector<FindingSpec> findings;
  std::vector<ScenarioOverlay> overlays;    // `thesis.overlays`: figures no finding decides
  std::vector<std::string> report_metrics;  // `thesis.report_metrics`, `prefix*` allowed
  bool has_calibration = false;
  CalibrationSpec calibration;
  long seed = 0;
  std::vector<Row> rows;
};

// The metrics of the table: the common list, then the scenario's own (a trailing `*` matches
// every metric with that prefix).
std::vector<std::string> TableMetrics(const Scenario& sc, const RowSamples& samples) {
  std::vector<std::string> out(std::begin(kReportedMetrics), std::end(kReportedMetrics));
  for (const std::string& m : sc.report_metrics) {
    if (!m.empty() && m.back() == '*') {
      std::vector<std::string> matched;
      const std::string prefix = m.substr(0, m.size() - 1);
      for (const auto& [row, metrics] : samples) {
        for (const auto& [k, v] : metrics) {
          if (k.rfind(prefix, 0) == 0) matched.push_back(k);
        }
      }
      std::sort(matched.begin(), matched.end());
      matched.erase(std::unique(matched.begin(), matched.end()), matched.end());
      for (const std::string& k : matched) {
        if (std::find(out.begin(), out.end(), k) == out.end()) out.push_back(k);
      }
    } else if (std::find(out.begin(), out.end(), m) == out.end()) {
      out.push_back(m);
    }
  }
  return out;
}

// Runs the calibration sweep and writes its table (and calibration.csv, calibration.png).
// The calibration run of `variant` at `alpha` and seed index i.
RunOptions CalibrationRun(const Scenario& sc, const ReproduceOptions& opts,
                          const std::string& variant, double alpha, int i) {
  const std::string row_name = variant.empty() ? sc.info.name : variant;
  RunOptions ro;
  ro.variant = variant;
  ro.has_seed = true;
  ro.seed = static_cast<unsigned long>(sc.seed + i);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", alpha);
  // One folder per run: runs of the sweep may run at once on different ranks.
  ro.out_dir = opts.out + "/" + sc.info.name + "/calibration/runs/" + row_name + "/alpha_" +
               FormatNumber(alpha) + "/seed_" + std::to_string(ro.seed);
  ro.progress = false;
  ro.overrides.push_back(sc.calibration.key + "=" + buf);
  if (opts.quick) ro.overrides.push_back("duration_s=" + std::to_string(opts.quick_duration_s));
  return ro;
}

void PlanCalibration(const Scenario& sc, const ReproduceOptions& opts, RunBook* book) {
  for (const std::string& variant : sc.calibration.rows) {
    const std::string row_name = variant.empty() ? sc.info.name : variant;
    for (double alpha : sc.calibration.alphas) {
      for (int i = 0; i < sc.calibration.seeds; ++i) {
        RunOptions ro = CalibrationRun(sc, opts, variant, alpha, i);
        const std::string label = sc.info.name + "/" + row_name + " calibration alpha " +
                                  FormatNumber(alpha) + " seed " + std::to_string(ro.seed);
        book->Plan({sc.path.string(), std::move(ro), false, label, ""});
      }
    }
  }
}

std::string CalibrationSection(const Scenario& sc, const ReproduceOptions& opts,
                               const RunBook& book) {
  const CalibrationSpec& c = sc.calibration;
  const std::string dir = opts.out + "/" + sc.info.name + "/calibration";
  fs::create_directories(dir);
  std::ostringstream csv, md;
  csv << "alpha,row,active_steps,violations\n";
  md << "\nCalibration (beyond the thesis): over " << c.seeds << " seeds per row and alpha. A "
     << "step counts for a tightened bound when the law planned the next state on it; it is "
     << "violated when the true state one loop period later is outside the nominal bound. (5.6) "
     << "promises a rate of at most alpha.\n\n"
     << "| row | alpha | chi^2 | bound | active steps | violations | rate | rate / alpha |\n"
     << "|---|---|---|---|---|---|---|---|\n";
  for (const std::string& variant : c.rows) {
    const std::string row_name = variant.empty() ? sc.info.name : variant;
    for (double alpha : c.alphas) {
      std::map<std::string, std::pair<double, double>> per_row;  // active, violations
      double chi2 = 0.0;
      for (int i = 0; i < c.seeds; ++i) {
        const RunOptions ro = CalibrationRun(sc, opts, variant, alpha, i);
        RunReport r;
        try {
          r = book.Take(ro);
        } catch (const std::exception& e) {
          md << "\nCalibration run failed at alpha " << alpha << ": " << e.what() << "\n";
          return md.str();
        }
        chi2 = r.metrics.count("tube_chi_square") ? r.metrics.at("tube_chi_square") : 0.0;
        for (const auto& [k, v] : r.metrics) {
          const std::string a = "calibration_active_steps_", b = "calibration_violations_";
          if (k.rfind(a, 0) == 0) per_row[k.substr(a.size())].first += v;
          if (k.rfind(b, 0) == 0) per_row[k.substr(b.size())].second += v;
        }
      }
      for (const auto& [bound, av] : per_row) {
        const double rate = av.first > 0 ? av.second / av.first : 0.0;
        csv << alpha << "," << row_name << ":" << bound << "," << av.first << "," << av.second
            << "\n";
        md << "| " << row_name << " | " << FormatNumber(alpha) << " | " << FormatNumber(chi2)
           << " | `" << bound << "` | " << av.first << " | " << av.second << " | "
           << FormatNumber(rate) << " | " << FormatNumber(rate / alpha) << " |\n";
      }
    }
  }
  const std::string csv_path = dir + "/calibration.csv";
  WriteFileAtomically(csv_path, [&](std::ostream& o) { o << csv.str(); });
  const std::string script =
      (fs::path(ScenarioDirectory()).parent_path() / "scripts" / "plot_calibration.py").string();
  const std::string png = dir + "/calibration.png";
  if (fs::exists(script) && fs::exists("/usr/bin/python3")) {
    const std::string cmd =
        "/usr/bin/python3 '" + script + "' '" + csv_path + "' '" + png + "' > /dev/null 2>&1";
    if (std::system(cmd.c_str()) != 0) {
      std::fprintf(stderr, "epc reproduce: plotting %s failed (continuing)\n", png.c_str());
    }
  }
  if (fs::exists(png)) {
    md << "\nPlot: [calibration](" << fs::relative(png, opts.out).string() << ")\n";
  }
  return md.str();
}

// The run of `row` at seed index i; `extra` overrides go after the quick duration.
RunOptions RowRun(const Scenario& sc, const ReproduceOptions& opts, const std::string& out_dir,
                  const std::vector<std::string>& extra, const Row& row, int i) {
  {
    RunOptions ro;
    ro.variant = row.variant;
    ro.has_seed = true;
    ro.seed = static_cast<unsigned long>(sc.seed + i);
    ro.out_dir = out_dir + "/seed_" + std::to_string(ro.seed);
    ro.progress = false;
    if (row.keeps_database) ro.db_out = ro.out_dir + "/database.json";
    if (!row.database_from.empty()) {
      ro.db_in = (fs::path(out_dir).parent_path() / row.database_from /
                  ("seed_" + std::to_string(ro.seed)) / "database.json")
                     .string();
    }
    if (opts.quick) {
      ro.overrides.push_back("duration_s=" + std::to_string(opts.quick_duration_s));
      ro.overrides.insert(ro.overrides.end(), sc.info.quick_overrides.begin(),
                          sc.info.quick_overrides.end());
    }
    ro.overrides.insert(ro.overrides.end(), extra.begin(), extra.end());
    return ro;
  }
}

// Plans the runs of one row over `seeds` seeds (the plots of the first).
void PlanRow(const Scenario& sc, const ReproduceOptions& opts, const std::string& out_dir,
             const std::vector<std::string>& extra, bool plots, const Row& row, RunBook* book) {
  for (int i = 0; i < opts.seeds; ++i) {
    RunOptions ro = RowRun(sc, opts, out_dir, extra, row, i);
    const std::string label = sc.info.name + (row.variant.empty() ? "" : "/" + row.variant) +
                              " seed " + std::to_string(ro.seed);
    std::string producer;
    if (!ro.db_in.empty()) producer = fs::path(ro.db_in).parent_path().string();
    book->Plan({sc.path.string(), std::move(ro), plots && i == 0, label, producer});
  }
}

// Reads one row's runs back, up to the first that failed (the row's error).
void TakeRow(const Scenario& sc, const ReproduceOptions& opts, const std::string& out_dir,
             const std::vector<std::string>& extra, const RunBook& book, Row* row) {
  for (int i = 0; i < opts.seeds; ++i) {
    const RunOptions ro = RowRun(sc, opts, out_dir, extra, *row, i);
    try {
      row->runs.push_back(book.Take(ro));
    } catch (const std::exception& e) {
      row->error = e.what();
      std::fprintf(stderr, "epc reproduce: %s failed: %s\n", row->label.c_str(), e.what());
      return;
    }
  }
}

// The overlay of one finding: the PNG drawn ("" when none), and whether plotting failed.
struct Overlay {
  std::string png;
  bool failed = false;
};

// What one overlay draws: a title, the metric its signal may derive from (empty: none), the
// figure (signal, thesis figure) and the rows.
struct OverlayRequest {
  std::string title;
  std::string metric;
  FindingFigure figure;
  std::vector<std::string> rows;
};

// Draws overlay `k` (from 1) of `sc` over the first seed of each requested row (plot_overlay.py)
// into <out>/<scenario>/overlay_<k>.png. Nothing is drawn, quietly as in RunPlots, without
// python3, matplotlib or the script; a failing plot is reported with the command to rerun.
Overlay DrawOverlay(const Scenario& sc, const ReproduceOptions& opts, const OverlayRequest& q,
                    int k) {
  const std::string png = opts.out + "/" + sc.info.name + "/overlay_" + std::to_string(k) + ".png";
  fs::remove(png);  // a stale overlay of an earlier reproduce is not this one's
  const std::string script =
      (fs::path(ScenarioDirectory()).parent_path() / "scripts" / "plot_overlay.py").string();
  if (!fs::exists(script) || !fs::exists("/usr/bin/python3")) return {};
  std::string runs;
  for (const std::string& v : q.rows) {
    const auto row =
        std::find_if(sc.rows.begin(), sc.rows.end(), [&](const Row& r) { return r.variant == v; });
    if (row == sc.rows.end() || row->runs.empty()) continue;  // a failed row is reported above
    runs += " " + ShellWord(row->label + "=" + row->runs.front().out_dir);
  }
  if (runs.empty()) return {};
  fs::create_directories(fs::path(png).parent_path());
  std::string cmd = "/usr/bin/python3 " + ShellWord(script) + " " + ShellWord(png) + " --title " +
                    ShellWord(sc.info.name + ": " + ShortClaim(q.title, 150));
  if (!q.metric.empty()) cmd += " --metric " + ShellWord(q.metric);
  if (!q.figure.signal.empty()) cmd += " --signal " + ShellWord(q.figure.signal);
  if (!q.figure.thesis.empty()) cmd += " --thesis " + ShellWord(q.figure.thesis);
  cmd += runs;
  if (std::system((cmd + " > /dev/null 2>&1").c_str()) != 0) {
    std::fprintf(stderr, "epc reproduce: the overlay of '%s' failed (continuing); rerun: %s\n",
                 q.title.c_str(), cmd.c_str());
    return {"", true};
  }
  return {fs::exists(png) ? png : "", false};
}

std::string MarkdownCell(const std::string& s);

// The REPORT.md line of an overlay under its finding or figure ("" when nothing was drawn).
std::string OverlayLine(const Overlay& overlay, const std::string& title,
                        const ReproduceOptions& opts) {
  if (overlay.failed) return "  - Overlay: **plotting failed** (the command is on stderr)\n";
  if (overlay.png.empty()) return "";
  std::string text;  // brackets of the claim (z = [x_k; u_k]) would end the link text
  for (const char c : MarkdownCell(ShortClaim(title, 70))) {
    text += c == '[' || c == ']' ? std::string("\\") + c : std::string(1, c);
  }
  return "  - Overlay: [" + text + "](" + fs::relative(overlay.png, opts.out).string() + ")\n";
}

RowSamples Samples(const std::vector<Row>& rows) {
  RowSamples s;
  for (const Row& r : rows) {
    for (const RunReport& run : r.runs) {
      for (const auto& [k, v] : run.metrics) s[r.variant][k].push_back(v);
    }
  }
  return s;
}

// The scalar at a dotted key of the resolved scenario, if present.
bool FindScalar(ConfigNode node, const std::string& dotted, double* value) {
  std::size_t pos = 0;
  while (true) {
    const std::size_t dot = dotted.find('.', pos);
    const std::string key = dotted.substr(pos, dot == std::string::npos ? dot : dot - pos);
    if (!node.IsMap() || !node.Has(key)) return false;
    node = node.Child(key);
    if (dot == std::string::npos) break;
    pos = dot + 1;
  }
  if (!node.IsScalar()) return false;
  *value = node.As<double>();
  return true;
}

// The `key=value` overrides that scale a sensitivity parameter in one row.
std::vector<std::string> ScaledOverrides(const Scenario& sc, const std::string& variant,
                                         const FindingSensitivity& p, double scale) {
  const ConfigNode root = LoadScenarioConfig(sc.path.string(), variant, {});
  std::vector<std::string> out;
  for (const std::string& key : p.keys) {
    double v = 0.0;
    if (FindScalar(root, key, &v)) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.17g", v * scale);
      out.push_back(key + "=" + buf);
    }
  }
  return out;
}

std::string MarkdownCell(const std::string& s) {
  std::string out;
  for (const char c : s) {
    if (c == '|') {
      out += "\\|";
    } else {
      out += c == '\n' ? ' ' : c;
    }
  }
  return out;
}

std::string RowDir(const ReproduceOptions& opts, const Scenario& sc, const Row& row) {
  return opts.out + "/" + sc.info.name + (row.variant.empty() ? "" : "/" + row.variant);
}

std::string SensitivityDir(const ReproduceOptions& opts, const Scenario& sc,
                           const FindingSensitivity& p, double scale, const Row& row) {
  return opts.out + "/" + sc.info.name + "/sensitivity/" + p.label +
         (scale < 1.0 ? "_half/" : "_double/") + row.label;
}

// Every run the report reads, in the order one process runs them.
RunBook PlanRuns(const std::vector<Scenario>& scenarios, const ReproduceOptions& opts) {
  RunBook book;
  for (const Scenario& sc : scenarios) {
    if (!sc.info.waiting_for.empty()) continue;
    for (const Row& row : sc.rows) PlanRow(sc, opts, RowDir(opts, sc, row), {}, true, row, &book);
    for (const FindingSpec& f : sc.findings) {
      if (!opts.sensitivity) break;
      for (const FindingSensitivity& p : f.sensitivity) {
        for (const double scale : {0.5, 2.0}) {
          for (const std::string& v : f.Rows()) {
            const Row row{v, v.empty() ? sc.info.name : v, "", false, {}, {}};
            PlanRow(sc, opts, SensitivityDir(opts, sc, p, scale, row),
                    ScaledOverrides(sc, v, p, scale), false, row, &book);
          }
        }
      }
    }
    if (sc.has_calibration) PlanCalibration(sc, opts, &book);
  }
  return book;
}

// Runs the planned runs over the ranks of `session` (rank 0 prints the progress and keeps the
// records); with `opts.resume`, the runs whose record matches are read back instead.
void ExecuteRuns(const ReproduceOptions& opts, distributed::Session& session, RunBook* book,
                 Progress* progress) {
  const std::vector<RunBook::Job>& all = book->jobs();
  std::vector<std::string> keys;
  for (const RunBook::Job& job : all)
    keys.push_back(distributed::RunKey(job.scenario_path, job.options));
  // Rank 0 decides which runs to reuse and tells the others (same job list on every rank).
  std::string reused(all.size(), '0');
  if (session.root() && opts.resume) {
    for (std::size_t j = 0; j < all.size(); ++j) {
      if (auto r = distributed::ReadRunRecord(keys[j], all[j].options)) {
        distributed::JobOutcome o;
        o.ok = true;
        o.result = distributed::EncodeRunReport(*r);
        book->SetOutcome(static_cast<int>(j), o);
        reused[j] = '1';
      }
    }
  }
  reused = session.Broadcast(reused);
  std::vector<int> todo, position(all.size(), -1);
  for (std::size_t j = 0; j < all.size(); ++j) {
    if (reused[j] == '1') continue;
    position[j] = static_cast<int>(todo.size());
    todo.push_back(static_cast<int>(j));
  }
  if (session.root() && opts.resume) {
    std::printf("epc reproduce: %zu runs reused from %s, %zu to run\n", all.size() - todo.size(),
                opts.out.c_str(), todo.size());
  }
  progress->SetTotal(static_cast<int>(todo.size()));
  distributed::JobList jobs;
  jobs.count = static_cast<int>(todo.size());
  for (const int j : todo) {
    const int producer = all[static_cast<std::size_t>(j)].depends_on.empty()
                             ? -1
                             : book->IndexOf(all[static_cast<std::size_t>(j)].depends_on);
    jobs.depends_on.push_back(producer < 0 ? -1 : position[static_cast<std::size_t>(producer)]);
  }
  jobs.run = [&](int t) {
    const RunBook::Job& job = all[static_cast<std::size_t>(todo[static_cast<std::size_t>(t)])];
    const RunReport r = RunScenario(job.scenario_path, job.options);
    if (job.plots) RunPlots(job.options.out_dir);
    return distributed::EncodeRunReport(r);
  };
  jobs.on_start = [&](int t, int rank) {
    const RunBook::Job& job = all[static_cast<std::size_t>(todo[static_cast<std::size_t>(t)])];
    progress->Begin(job.label + (session.distributed() ? " (rank " + std::to_string(rank) + ")"
                                                       : std::string()));
  };
  jobs.on_done = [&](int t, const distributed::JobOutcome& o) {
    const int j = todo[static_cast<std::size_t>(t)];
    const RunBook::Job& job = all[static_cast<std::size_t>(j)];
    book->SetOutcome(j, o);
    if (o.ok) {
      distributed::WriteRunRecord(keys[static_cast<std::size_t>(j)], job.options,
                                  distributed::DecodeRunReport(o.result));
    } else {
      std::fprintf(stderr, "epc reproduce: run %s failed (rank %d): %s\n", job.label.c_str(),
                   o.rank, o.error.c_str());
    }
  };
  distributed::RunJobs(session, jobs);
}

void Reproduce(const ReproduceOptions& opts, distributed::Session& session) {
  // Gather the scenarios and their rows first, so that progress can count the runs.
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(ScenarioDirectory())) {
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  std::vector<Scenario> scenarios;
  int total_runs = 0;
  for (const fs::path& f : files) {
    const ConfigNode root = ConfigNode::LoadFile(f.string());
    const ConfigNode thesis = root.Child("thesis");
    Scenario sc;
    sc.path = f;
    sc.chapter = thesis.Get<int>("chapter", 0);
    if (opts.chapter != 0 && sc.chapter != opts.chapter) continue;
    sc.info = ReadScenarioInfo(f.string());
    if (!opts.only.empty() && sc.info.name != opts.only) continue;
    sc.thesis_dump = thesis.Dump();
    sc.findings = ParseFindings(thesis);
    sc.overlays = ParseOverlays(thesis);
    if (thesis.Has("report_metrics")) {
      const ConfigNode r = thesis.Child("report_metrics");
      for (std::size_t i = 0; i < r.size(); ++i) {
        sc.report_metrics.push_back(r.Element(i).As<std::string>());
      }
    }
    if (thesis.Has("calibration")) {
      const ConfigNode c = thesis.Child("calibration");
      sc.has_calibration = true;
      if (c.Has("rows")) {
        const ConfigNode r = c.Child("rows");
        for (std::size_t i = 0; i < r.size(); ++i) {
          sc.calibration.rows.push_back(r.Element(i).As<std::string>());
        }
      } else {
        sc.calibration.rows.push_back(c.Get<std::string>("row", ""));
      }
      sc.calibration.key = c.Get<std::string>("key");
      sc.calibration.alphas = [&] {
        const Eigen::VectorXd a = c.GetVector("alphas");
        return std::vector<double>(a.data(), a.data() + a.size());
      }();
      sc.calibration.seeds = c.Get<int>("seeds", sc.calibration.seeds);
      if (sc.calibration.seeds < 1) c.Child("seeds").Fail("expected at least one seed");
      for (double a : sc.calibration.alphas) {
        if (!(a > 0.0 && a < 1.0)) c.Child("alphas").Fail("expected values in (0, 1)");
      }
    }
    sc.seed = root.Get<long>("seed", 0);
    std::vector<std::string> variants = sc.info.variants;
    if (variants.empty()) variants.push_back("");
    for (const std::string& v : variants) {
      sc.rows.push_back(Row{v, v.empty() ? sc.info.name : v, "", false, {}, {}});
    }
    // `database_from: {row: earlier_row}`: the row starts from the database the earlier row
    // stored (same seed), e.g. Fig. 3.6's rerun with the learned table.
    if (thesis.Has("database_from")) {
      const ConfigNode d = thesis.Child("database_from");
      for (const std::string& consumer : d.Keys()) {
        const std::string producer = d.Get<std::string>(consumer);
        auto find = [&](const std::string& v) {
          return std::find_if(sc.rows.begin(), sc.rows.end(),
                              [&](const Row& r) { return r.variant == v; });
        };
        const auto c = find(consumer), p = find(producer);
        if (c == sc.rows.end() || p == sc.rows.end() || p >= c) {
          d.Child(consumer).Fail("expected a variant taking the database of an earlier variant");
        }
        c->database_from = producer;
        p->keeps_database = true;
      }
    }
    for (const FindingSpec& fnd : sc.findings) {
      for (const std::string& r : fnd.FigureRows()) {
        if (std::find(variants.begin(), variants.end(), r) == variants.end()) {
          throw ConfigError(f.string() + ": finding '" + fnd.claim + "' names row '" + r +
                            "', which is not a variant of the scenario");
        }
      }
    }
    for (const ScenarioOverlay& o : sc.overlays) {
      for (const std::string& r : o.figure.rows) {
        if (std::find(variants.begin(), variants.end(), r) == variants.end()) {
          throw ConfigError(f.string() + ": overlay '" + o.title + "' names row '" + r +
                            "', which is not a variant of the scenario");
        }
      }
    }
    if (sc.info.waiting_for.empty()) {
      total_runs += static_cast<int>(sc.rows.size()) * opts.seeds;
      if (sc.has_calibration) {
        total_runs += static_cast<int>(sc.calibration.alphas.size() * sc.calibration.rows.size()) *
                      sc.calibration.seeds;
      }
      if (opts.sensitivity) {
        for (const FindingSpec& fnd : sc.findings) {
          total_runs +=
              static_cast<int>(fnd.sensitivity.size() * 2 * fnd.Rows().size()) * opts.seeds;
        }
      }
    }
    scenarios.push_back(std::move(sc));
  }
  if (scenarios.empty()) throw std::runtime_error("epc reproduce: no scenario matches");
  if (session.root()) {
    std::printf(
        "epc reproduce: %zu scenarios, %d runs (%d seeds per row)%s%s\n", scenarios.size(),
        total_runs, opts.seeds, opts.quick ? ", quick" : "",
        session.distributed() ? (", " + std::to_string(session.size()) + " ranks").c_str() : "");
  }
  RunBook book = PlanRuns(scenarios, opts);
  Progress progress(total_runs);
  ExecuteRuns(opts, session, &book, &progress);
  if (!session.root()) return;  // rank 0 writes the report

  std::ostringstream findings_md, body;
  findings_md << "| scenario | finding | thesis | ours (mean ± std over seeds) | verdict |\n"
              << "|---|---|---|---|---|\n";
  int verdicts[std::size(kFindingVerdicts)] = {};  // counted in kFindingVerdicts's order
  for (Scenario& sc : scenarios) {
    body << "## " << sc.info.name << " (Ch. " << sc.chapter << ")\n\n"
         << sc.info.description << "\n\n"
         << "Thesis:\n\n```yaml\n"
         << sc.thesis_dump << "\n```\n\n";
    if (!sc.info.waiting_for.empty()) {
      body << "Ours: **not run yet** - waiting for " << sc.info.waiting_for << ".\n\n";
      continue;
    }
    for (Row& row : sc.rows) TakeRow(sc, opts, RowDir(opts, sc, row), {}, book, &row);
    // Metrics: mean ± std over seeds per row.
    body << "Ours (" << opts.seeds << " seeds from " << sc.seed << ", "
         << (sc.rows.front().runs.empty() ? 0.0 : sc.rows.front().runs.front().duration_s)
         << " s simulated; mean ± std):\n\n| metric |";
    for (const Row& r : sc.rows) body << " " << r.label << " |";
    body << "\n|---|";
    for (std::size_t i = 0; i < sc.rows.size(); ++i) body << "---|";
    body << "\n";
    const RowSamples samples = Samples(sc.rows);
    for (const std::string& key : TableMetrics(sc, samples)) {
      bool any = false;
      for (const auto& [row, m] : samples) any = any || m.count(key) > 0;
      if (!any) continue;
      body << "| `" << key << "` |";
      for (const Row& r : sc.rows) {
        const std::vector<double>* values = nullptr;
        if (const auto it = samples.find(r.variant); it != samples.end()) {
          if (const auto jt = it->second.find(key); jt != it->second.end()) values = &jt->second;
        }
        if (values == nullptr) {
          body << " - |";
          continue;
        }
        const SeedStats ms = ComputeSeedStats(*values);
        body << " " << FormatNumber(ms.mean)
             << (ms.count > 1 ? " ± " + FormatNumber(ms.std) : std::string()) << " |";
      }
      body << "\n";
    }
    for (const Row& r : sc.rows) {
      if (!r.error.empty()) body << "\nRow " << r.label << ": **run failed**: " << r.error << "\n";
    }
    // Findings, with the halved/doubled reruns of the parameters the thesis leaves open.
    if (!sc.findings.empty()) body << "\nFindings:\n\n";
    int finding_number = 0;
    for (const FindingSpec& f : sc.findings) {
      ++finding_number;
      const FindingResult res = EvaluateFinding(f, samples);
      const auto idx =
          std::find(std::begin(kFindingVerdicts), std::end(kFindingVerdicts), res.verdict) -
          std::begin(kFindingVerdicts);
      if (idx < static_cast<std::ptrdiff_t>(std::size(kFindingVerdicts))) ++verdicts[idx];
      std::string ours = res.ours;
      if (res.verdict != "reproduced" && !f.cause.empty()) ours += "; cause: " + f.cause;
      findings_md << "| " << sc.info.name << " | " << MarkdownCell(f.claim) << " | "
                  << MarkdownCell(f.thesis) << " | " << MarkdownCell(ours) << " | **" << res.verdict
                  << "** |\n";
      body << "- " << f.claim << " (`" << f.metric << "`): **" << res.verdict << "**, " << ours
           << (f.thesis.empty() ? "" : "; thesis: " + f.thesis) << "\n";
      body << OverlayLine(
          DrawOverlay(sc, opts, {f.claim, f.metric, f.figure, f.FigureRows()}, finding_number),
          f.claim, opts);
      if (!opts.sensitivity) continue;
      for (const FindingSensitivity& p : f.sensitivity) {
        for (const double scale : {0.5, 2.0}) {
          std::vector<Row> rows;
          for (const std::string& v : f.Rows()) {
            Row row{v, v.empty() ? sc.info.name : v, "", false, {}, {}};
            TakeRow(sc, opts, SensitivityDir(opts, sc, p, scale, row),
                    ScaledOverrides(sc, v, p, scale), book, &row);
            rows.push_back(std::move(row));
          }
          const FindingResult s = EvaluateFinding(f, Samples(rows));
          body << "  - " << p.label << (scale < 1.0 ? " halved" : " doubled") << ": **" << s.verdict
               << "**, " << s.ours << "\n";
        }
      }
    }
    // The thesis's figures no finding decides, numbered after the findings' overlays.
    if (!sc.overlays.empty()) body << "\nFigures:\n\n";
    for (const ScenarioOverlay& o : sc.overlays) {
      const std::string title =
          o.title + (o.figure.thesis.empty() ? "" : " (Fig. " + o.figure.thesis + ")");
      body << "- " << title << "\n"
           << OverlayLine(
                  DrawOverlay(sc, opts, {o.title, "", o.figure, o.figure.rows}, ++finding_number),
                  o.title, opts);
    }
    // Compute times of the first seed.
    for (const Row& r : sc.rows) {
      if (r.runs.empty()) continue;
      const RunReport& run = r.runs.front();
      body << "\nCompute times, " << r.label << " (seed " << run.seed
           << "):\n\n| component | median us | p99 us | max us | calls |\n|---|---|---|---|---|\n";
      for (const auto& [k, s] : run.timing_us) {
        body << "| " << k << " | " << FormatNumber(s.median) << " | " << FormatNumber(s.p99)
             << " | " << FormatNumber(s.max) << " | " << s.count << " |\n";
      }
      body << "\nPlots (" << r.label << "): ";
      const fs::path rel = fs::relative(run.out_dir, opts.out);
      for (const char* png : {"position", "angle", "velocity", "angle_rate", "path", "states",
                              "inputs", "tracking_and_disturbance", "controller_usage",
                              "database_growth", "transitions", "tube_growth"}) {
        if (fs::exists(fs::path(run.out_dir) / (std::string(png) + ".png"))) {
          body << "[" << png << "](" << (rel / (std::string(png) + ".png")).string() << ") ";
        }
      }
      body << "\n";
    }
    if (sc.has_calibration) body << CalibrationSection(sc, opts, book);
    body << "\n";
    // Sect. 6.3 flies this database on the Crazyflie's microcontroller: the firmware's row.
    if (sc.info.name == "ch6_crazyflie_line") {
      body << MicrocontrollerSection(opts.out + "/" + sc.info.name + "/embedded");
    }
  }
  std::ostringstream md;
  md << "# Reproduction report\n\n"
     << "Each section is one thesis experiment: what the thesis reports (its `thesis:` block, "
        "copied from the scenario file) and what this build measures in simulation over "
     << opts.seeds << " seeds per row"
     << (opts.quick ? ", with runs shortened to " + FormatNumber(opts.quick_duration_s) +
                          " s (`--quick`: findings about later laps need the full runs)"
                    : "")
     << ". Timings are from this machine, not the thesis's ODROID or laptop. Produced by `epc "
        "reproduce"
     << (opts.quick ? " --quick" : "")
     << (opts.chapter ? " --chapter " + std::to_string(opts.chapter) : "")
     << (opts.only.empty() ? "" : " --scenario " + opts.only) << " --seeds " << opts.seeds
     << "` in " << Progress::Clock(progress.Seconds()) << " (min:s).\n\n"
     << "## Findings\n\n"
     << "Verdict rules (runner/findings.hpp): seeds are independent trials only where they give "
        "different runs (seeds whose simulated metrics all agree are one run), and each finding "
        "states its seeds and distinct runs. A comparison is **reproduced** when Welch's test "
        "finds the difference of the means significant (it exceeds the one-sided 97.5% Student-t "
        "quantile, for the Welch-Satterthwaite degrees of freedom, times its standard error: a "
        "two-sided 95% interval excludes zero) and, where the thesis gives a reduction, the "
        "difference reaches half of it; **partly** when it goes the thesis's way otherwise; a "
        "bound is reproduced when every seed holds it. Where every row checked has a single "
        "distinct run the verdict is **single run**, with the direction or whether the bound "
        "holds: one deterministic run is not a statistical reproduction. A metric taken before "
        "a saturation is reported with its companion metric (how often or how much the "
        "saturation acted). ";
  for (std::size_t i = 0; i < std::size(kFindingVerdicts); ++i) {
    md << (i == 0 ? "" : ", ") << verdicts[i] << " " << kFindingVerdicts[i];
  }
  md << ".\n\n" << findings_md.str() << "\n" << body.str();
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
  cmd->add_option("--scenario", opts->only, "only this scenario (by name)");
  cmd->add_option("--seeds", opts->seeds, "seeds per row (the file's seed, +1, ...)")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  cmd->add_flag(
      "--no-sensitivity", [opts](std::int64_t) { opts->sensitivity = false; },
      "skip the halved/doubled reruns of unspecified parameters");
  cmd->add_option("--out", opts->out, "output directory")->capture_default_str();
  cmd->add_flag("--resume", opts->resume,
                "reuse the runs a previous reproduce into --out finished (same scenario file, "
                "row, seed and overrides); run only what is missing");
  cmd->footer(
      "Under `mpirun -np K epc reproduce ...` the runs are scheduled over the K ranks (rank 0 "
      "hands out the next run to whichever rank is free and writes the report; the output "
      "folder must be shared by the ranks). A run that fails is reported by name and the rest "
      "go on; --resume then reruns only what is missing.");
  cmd->callback([opts] {
    if (opts->quick) opts->sensitivity = false;
    distributed::Session session;
    try {
      Reproduce(*opts, session);
    } catch (const std::exception& e) {
      // The ranks plan the same runs from the same files: an error here on one rank alone
      // (e.g. rank 0's report) must not leave the others waiting.
      if (session.distributed()) session.Abort(e.what());
      throw;
    }
  });
}

}  // namespace epc::app
