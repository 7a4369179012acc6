// `epc explicit-export DB --scenario S --out DIR [--cached]`: an explicit database as C source for
// the microcontroller runtime (embedded/, Sect. 6.3), with `--replay-s T` a recorded host run for
// the QEMU replay; `epc explicit-replay-check DIR`: the firmware's commands against the host's.
//
// Export. The database file holds the active sets and transition counts but not the problem's
// matrices; the scenario supplies them (its explicit_nmpc loop, built on the database, checks the
// problem fingerprint). The tables and the C source come from the library
// (codegen/explicit_c_export.hpp), which a user's own problem reaches from Python as well.
//
// Replay. The scenario runs closed loop on the host (plant, trajectory, loops as `epc run` builds
// them) with the safety controller replaced by the runtime's (the unconstrained optimum of the
// same QP, `lqr`), and every query of the explicit loop is recorded (CaptureQuery).
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "epc/codegen/explicit_c_export.hpp"
#include "epc/controllers/epc/adaptive_epc.hpp"
#include "epc/controllers/explicit/explicit_nmpc.hpp"
#include "epc/io/atomic_file.hpp"
#include "epc/io/replay_file.hpp"
#include "epc/io/section_sizes.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/runner/explicit_build.hpp"
#include "epc/runner/loop_structure.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc/runner/run_log.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "epc/runner/scenario_trajectory.hpp"
#include "epc/runner/user_problem.hpp"
#include "epc_embedded/epc_query.h"
#include "number_option.hpp"

namespace epc::app {
namespace {

struct ExportOptions {
  std::string database, scenario, out;
  std::vector<std::string> overrides;
  bool cached = false;
  double primal_tolerance = 1e-5;
  double dual_tolerance = 1e-5;
  double dependency_tolerance = 1e-3;
  double replay_s = 0.0;
};

/// The scenario with its explicit loop on `database` (the build block dropped).
struct LoadedScenario {
  explicit LoadedScenario(ConfigNode r) : root(std::move(r)) {}
  ConfigNode root;
  std::string loop;
  PlantSetup plant;
  ScenarioTrajectory trajectory;
  std::unique_ptr<LoopStructure> structure;
  ControlLoop* control_loop = nullptr;
  ExplicitNmpc* nmpc = nullptr;
  const AdaptiveEpc* adaptive = nullptr;
};

std::unique_ptr<LoadedScenario> LoadScenario(const ExportOptions& o, bool lqr_safety) {
  auto s = std::make_unique<LoadedScenario>(
      LoadScenarioConfig(ResolveScenario(o.scenario), "", o.overrides));
  const std::vector<std::string> loops = ExplicitLoopSettings(s->root);
  if (loops.empty()) {
    throw std::runtime_error(o.scenario +
                             ": the scenario has no loop with controller explicit_nmpc");
  }
  const std::string settings = loops.back();
  s->loop = settings.substr(8, settings.size() - 8 - 9);  // control.X.settings
  s->root.Override(settings + ".build=null");
  s->root.OverrideText(settings + ".database", o.database, "database '" + o.database + "'");
  if (lqr_safety) {
    // The runtime's safety controller: the unconstrained optimum of the same QP.
    const ConfigNode ls = s->root.Child("control").Child(s->loop).Child("settings");
    ConfigNode safety = ConfigNode::LoadString("{controller: lqr, settings: {}}", "replay");
    for (const char* key : {"horizon", "Q", "R", "Qf", "input_bounds", "state_bounds",
                            "track_reference_input", "step_s"}) {
      if (ls.Has(key)) safety.Override(std::string("settings.") + key, ls.Child(key));
    }
    s->root.Override(settings + ".safety", safety);
  }
  const long file_seed = s->root.Get<long>("seed", 0);
  const std::uint64_t seed = static_cast<std::uint64_t>(file_seed < 0 ? 0 : file_seed);
  const ConfigNode metrics =
      s->root.Has("metrics") ? s->root.Child("metrics") : ConfigNode::LoadString("{}", "metrics");
  std::unique_ptr<ConfigNode> dist;
  if (s->root.Has("disturbances")) {
    dist = std::make_unique<ConfigNode>(s->root.Child("disturbances"));
  }
  s->plant = PlantRegistry::Instance().Create(
      PlantContext{s->root.Child("plant"), dist.get(), metrics, seed});
  s->trajectory = BuildScenarioTrajectory(s->root.Child("trajectory"), seed);
  const ConfigNode control = s->root.Child("control");
  const std::string structure = control.Get<std::string>("structure", s->plant.default_structure);
  s->structure = StructureRegistry::Instance().Create(
      structure, StructureContext{control, s->plant, *s->trajectory.trajectory});
  for (ControlLoop* l : s->structure->loops()) {
    if (l->name() != s->loop) continue;
    Controller* c = &l->controller();
    s->adaptive = dynamic_cast<const AdaptiveEpc*>(c);
    s->nmpc = s->adaptive != nullptr ? const_cast<ExplicitNmpc*>(s->adaptive->explicit_nmpc())
                                     : dynamic_cast<ExplicitNmpc*>(c);
    s->control_loop = l;
  }
  if (s->nmpc == nullptr) {
    throw std::runtime_error(o.scenario + ": the " + s->loop + " loop built no explicit NMPC");
  }
  if (s->control_loop->relinearize()) {
    throw std::runtime_error(o.scenario + ": the " + s->loop +
                             " loop relinearizes each step; the embedded runtime keeps (A, B) "
                             "fixed and adapts c~ only");
  }
  return s;
}

/// Runs the scenario for `seconds` and records every query of the explicit loop.
std::vector<ReplayQuery> RecordReplay(LoadedScenario& s, double seconds) {
  const ExplicitNmpc& nmpc = *s.nmpc;
  if (nmpc.settings().max_query_us > 0.0) {
    throw std::runtime_error(
        "explicit-export --replay-s: the loop's max_query_us is a wall-clock budget the replay "
        "cannot reproduce; budget it by max_candidates");
  }
  std::vector<ControlLoop*> loops = s.structure->loops();
  const double dt = loops.back()->period();
  const long steps = static_cast<long>(std::round(seconds / dt));
  RunLog log;
  s.structure->AddColumns(&log);
  log.Reserve(static_cast<std::size_t>(steps));
  const FlatState f0 = s.trajectory.trajectory->Evaluate(0.0);
  s.plant.plant->Reset(s.plant.initial_state(f0), 0.0);
  if (s.plant.prepare) s.plant.prepare(*s.plant.plant);

  std::vector<ReplayQuery> records;
  Eigen::VectorXd u = s.plant.u_nominal;
  const Eigen::VectorXd& c_nominal = nmpc.setup().model.c;
  const int m = nmpc.setup().problem.input_size;
  for (long k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    const long before = nmpc.totals().queries;
    double* row = log.BeginRow();
    s.structure->Step(k, t, s.plant.plant->state(), BeliefView{}, &u, row);
    if (nmpc.totals().queries > before) {
      Eigen::VectorXd c_tilde = c_nominal, u_p = Eigen::VectorXd::Zero(m);
      if (s.adaptive != nullptr) {
        c_tilde = c_nominal + s.adaptive->perturbation_estimate();
        u_p = s.adaptive->compensation();
      }
      records.push_back(
          CaptureQuery(nmpc, s.control_loop->input(), c_tilde, u_p, s.control_loop->command()));
    }
    if (s.plant.plant->Step(u, dt) != PlantStatus::kOk) {
      throw std::runtime_error("explicit-export --replay-s: the plant failed at t = " +
                               std::to_string(t));
    }
  }
  return records;
}

/// The export of `nmpc` into --out, with the replay `record` gives when --replay-s asks for one;
/// `kind` ("scenario" or "problem") names the --scenario file in export.json.
void WriteExport(const ExplicitNmpc& nmpc, const ExplicitCExportSettings& settings,
                 const ExportOptions& o, const char* kind,
                 const std::function<std::vector<ReplayQuery>()>& record) {
  const ExplicitCExport exported(nmpc, settings);
  std::vector<ReplayQuery> records;
  if (o.replay_s > 0.0) records = record();
  exported.Write(o.out, std::filesystem::path(o.database).filename().string(),
                 o.replay_s > 0.0 ? &records : nullptr,
                 {{"database", o.database}, {kind, o.scenario}});
  std::printf("%s", exported.Describe(o.out).c_str());
  if (o.replay_s > 0.0) {
    std::printf("  recorded %zu queries of %.2f s closed loop (replay_in.bin, replay_host.bin)\n",
                records.size(), o.replay_s);
  }
}

/// A user's problem file (runner/user_problem.hpp): the replay follows setpoints in its box.
void ExportUserProblem(const ExportOptions& o, const std::string& path,
                       const ExplicitCExportSettings& settings) {
  ConfigNode root = LoadScenarioConfig(path, "", o.overrides);
  root.Override("settings.build=null");
  root.OverrideText("settings.database", o.database, "database '" + o.database + "'");
  const UserProblem problem = ParseUserProblem(root);
  const std::unique_ptr<Controller> c = MakeUserProblemController(problem);
  const auto* nmpc = dynamic_cast<const ExplicitNmpc*>(c.get());
  if (nmpc == nullptr) throw std::runtime_error(path + ": the problem built no explicit NMPC");
  if (o.replay_s > 0.0 && problem.replay_lower.size() == 0) {
    root.Child("problem").Fail(
        "--replay-s needs the setpoint box: problem.replay: {lower, upper} (or the build's "
        "sample_lower and sample_upper)");
  }
  WriteExport(*nmpc, settings, o, "problem", [&] {
    return RecordSetpointReplay(*nmpc, problem.spec, problem.replay_lower, problem.replay_upper,
                                o.replay_s, problem.replay_hold_s, problem.replay_seed);
  });
}

void RunExport(const ExportOptions& o) {
  if (!(o.replay_s >= 0.0) || !std::isfinite(o.replay_s)) {
    throw std::runtime_error("explicit-export: --replay-s must be finite and >= 0");
  }
  if (!std::filesystem::exists(o.database)) {
    throw std::runtime_error("explicit-export: no database file '" + o.database + "'");
  }
  ExplicitCExportSettings settings;
  settings.cached = o.cached;
  settings.primal_tolerance = o.primal_tolerance;
  settings.dual_tolerance = o.dual_tolerance;
  settings.dependency_tolerance = o.dependency_tolerance;
  try {
    settings.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(std::string("explicit-export: ") + e.what());
  }
  const std::string path = ResolveScenario(o.scenario);
  if (IsUserProblem(LoadScenarioConfig(path, "", o.overrides))) {
    ExportUserProblem(o, path, settings);
    return;
  }
  std::unique_ptr<LoadedScenario> s = LoadScenario(o, o.replay_s > 0.0);
  WriteExport(*s->nmpc, settings, o, "scenario", [&] { return RecordReplay(*s, o.replay_s); });
}

// ---- replay check ----

// The replay files are read by the library (io/replay_file.hpp, sizes checked before
// allocating); this is the comparison and its report.

/// The footprint line of the check, or what is missing when the size reports are absent.
std::string DescribeFootprint(const std::optional<SectionSizes>& firmware,
                              const std::optional<SectionSizes>& database,
                              const std::optional<SectionSizes>& runtime) {
  if (!firmware || !database || !runtime) {
    return "footprint not measured: size_firmware.txt, size_database.txt or size_runtime.txt "
           "is missing (arm-none-eabi-size was not run; scripts/install_deps.sh installs "
           "gcc-arm-none-eabi)";
  }
  return "firmware: text " + std::to_string(firmware->text) + " B, data " +
         std::to_string(firmware->data) + " B, bss " + std::to_string(firmware->bss) +
         " B; database object " + std::to_string(database->text + database->data) +
         " B (flash), runtime code " + std::to_string(runtime->text) + " B";
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t i = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size()))) - 1;
  return v[std::min(i, v.size() - 1)];
}

int RunCheck(const std::string& dir, double rtol, double max_instructions) {
  const HostReplay host = ReadHostReplay(dir + "/replay_host.bin");
  const int m = host.input_size();
  const long steps = static_cast<long>(host.queries.size());
  const FirmwareReplay fw = ReadFirmwareReplay(dir + "/replay_out.bin", m, host.queries.size());
  const auto init_status = static_cast<epc_status>(fw.init_status);
  if (init_status != EPC_OK) {
    std::printf("explicit-replay-check: the firmware's epc_init failed: %s\n",
                epc_status_string(init_status));
    return 1;
  }
  const double calib_ticks = fw.calibration_ticks;
  const double calib_insns = fw.calibration_instructions;
  const double init_ticks = fw.init_ticks;
  const bool cached = fw.cached;
  const std::vector<double>& lo = host.input_lower;
  const std::vector<double>& hi = host.input_upper;
  const double ticks_per_insn = calib_ticks / calib_insns;
  long index_mismatch = 0, command_mismatch = 0, hits = 0, safety = 0;
  double max_abs = 0.0, max_rel_range = 0.0, max_rel = 0.0;
  long candidates_total = 0, candidates_max = 0;
  std::vector<double> insns;
  for (long k = 0; k < steps; ++k) {
    const HostReplayQuery& hq = host.queries[static_cast<std::size_t>(k)];
    const FirmwareReplayQuery& fq = fw.queries[static_cast<std::size_t>(k)];
    const int h_index = hq.index;
    const int h_candidates = hq.candidates;
    const std::vector<double>& hu = hq.u;
    const int status = fq.status;
    const int index = fq.index;
    const int candidates = fq.candidates;
    const double ticks = fq.ticks;
    insns.push_back(ticks / ticks_per_insn);
    candidates_total += candidates;
    candidates_max = std::max<long>(candidates_max, candidates);
    bool bad = false;
    // The same walk evaluates the same candidates: the counts must agree as well.
    if (index != h_index || candidates != h_candidates || (status == EPC_OK) != (index >= 0) ||
        (status != EPC_OK && status != EPC_SAFETY)) {
      ++index_mismatch;
      bad = true;
    }
    index >= 0 ? ++hits : ++safety;
    for (int i = 0; i < m; ++i) {
      const float u = fq.u[static_cast<std::size_t>(i)];
      const double d = std::abs(static_cast<double>(u) - hu[static_cast<std::size_t>(i)]);
      const double range = hi[static_cast<std::size_t>(i)] - lo[static_cast<std::size_t>(i)];
      max_abs = std::max(max_abs, d);
      max_rel_range = std::max(max_rel_range, d / range);
      max_rel = std::max(max_rel, d / std::max(std::abs(hu[static_cast<std::size_t>(i)]), 1e-12));
      if (!std::isfinite(u) || d > rtol * range) {
        if (!bad) ++command_mismatch;
        bad = true;
      }
    }
    if (bad && index_mismatch + command_mismatch <= 10) {
      std::printf(
          "  step %ld: host entry %d after %d candidates, firmware entry %d after %d "
          "(status %d)\n",
          k, h_index, h_candidates, index, candidates, status);
    }
  }
  const long stack = fw.stack_bytes;
  const long workspace = fw.workspace_bytes;
  double mean = 0.0;
  for (double v : insns) mean += v;
  mean /= static_cast<double>(std::max<std::size_t>(insns.size(), 1));
  const double p99 = Percentile(insns, 0.99);
  const double max = insns.empty() ? 0.0 : *std::max_element(insns.begin(), insns.end());
  const auto ms = [](double instructions) { return instructions / 168e3; };
  const std::optional<SectionSizes> fw_size = ReadSectionSizes(dir + "/size_firmware.txt");
  const std::optional<SectionSizes> db_size = ReadSectionSizes(dir + "/size_database.txt");
  const std::optional<SectionSizes> rt_size = ReadSectionSizes(dir + "/size_runtime.txt");
  std::printf(
      "explicit-replay-check: %ld queries, %ld hits (coverage %.3f%%), %ld safety calls; "
      "%ld index and %ld command mismatches (tolerance %.0e of each input's range)\n"
      "  max |u_fw - u_host| %.3g (%.3g of the range, %.3g relative)\n"
      "  instructions per query: mean %.0f, p99 %.0f, max %.0f (at 168 MHz and one instruction "
      "per cycle: %.4f / %.4f / %.4f ms; QEMU -icount counts instructions, it models neither "
      "flash wait states nor the FPU pipeline); candidates per query mean %.2f, max %ld; "
      "epc_init %.0f instructions\n"
      "  %s; epc_workspace %ld B (RAM); stack high-water %ld B; %s\n",
      steps, hits, 100.0 * static_cast<double>(hits) / static_cast<double>(std::max(steps, 1L)),
      safety, index_mismatch, command_mismatch, rtol, max_abs, max_rel_range, max_rel, mean, p99,
      max, ms(mean), ms(p99), ms(max),
      static_cast<double>(candidates_total) / static_cast<double>(std::max(steps, 1L)),
      candidates_max, init_ticks / ticks_per_insn,
      DescribeFootprint(fw_size, db_size, rt_size).c_str(), workspace, stack,
      cached ? "cached matrices in flash" : "matrices built at start-up in RAM");
  nlohmann::json j;
  j["queries"] = steps;
  j["hits"] = hits;
  j["coverage"] = static_cast<double>(hits) / static_cast<double>(std::max(steps, 1L));
  j["safety_calls"] = safety;
  j["index_mismatches"] = index_mismatch;
  j["command_mismatches"] = command_mismatch;
  j["command_tolerance_of_range"] = rtol;
  j["max_command_difference"] = max_abs;
  j["max_command_difference_of_range"] = max_rel_range;
  j["instructions_per_query"] = {{"mean", mean}, {"p99", p99}, {"max", max}};
  j["ms_at_168mhz"] = {{"mean", ms(mean)}, {"p99", ms(p99)}, {"max", ms(max)}};
  j["candidates"] = {
      {"mean", static_cast<double>(candidates_total) / static_cast<double>(std::max(steps, 1L))},
      {"max", candidates_max}};
  j["init_instructions"] = init_ticks / ticks_per_insn;
  j["ticks_per_instruction"] = ticks_per_insn;
  // null when the size reports are missing (the cross tools were not installed).
  j["firmware_bytes"] = nullptr;
  if (fw_size) {
    j["firmware_bytes"] = {{"text", fw_size->text}, {"data", fw_size->data}, {"bss", fw_size->bss}};
  }
  j["database_object_bytes"] = db_size ? nlohmann::json(db_size->text + db_size->data) : nullptr;
  j["runtime_code_bytes"] = rt_size ? nlohmann::json(rt_size->text) : nullptr;
  j["stack_high_water_bytes"] = stack;
  j["workspace_bytes"] = workspace;
  j["cached_matrices"] = cached;
  WriteFileAtomically(dir + "/replay_summary.json",
                      [&](std::ostream& f) { f << j.dump(2) << "\n"; });
  // Instruction counts under -icount are deterministic: the budget's bound is checkable.
  const bool counted = calib_insns > 1.0;
  if (counted && max > max_instructions) {
    std::printf("explicit-replay-check: a query took %.0f instructions, more than %.0f\n", max,
                max_instructions);
    return 1;
  }
  return index_mismatch == 0 && command_mismatch == 0 && steps > 0 ? 0 : 1;
}

}  // namespace

void RegisterExplicitExportCommands(CLI::App& app) {
  auto o = std::make_shared<ExportOptions>();
  CLI::App* ex = app.add_subcommand(
      "explicit-export",
      "Write an explicit database as C source for the microcontroller runtime (embedded/)");
  ex->add_option("database", o->database, "database file (from epc explicit-build)")->required();
  ex->add_option(
        "--scenario", o->scenario,
        "the scenario it was built for (file or name), or a problem file (runner/user_problem.hpp)")
      ->required();
  ex->add_option("--out", o->out, "directory for epc_database.{c,h}, its config and export.json")
      ->required();
  ex->add_flag("--cached", o->cached,
               "also store H's factor L, W and S Bcal in flash (else built at start-up in RAM)");
  ex->add_option("--set", o->overrides, "override a scenario key: key=value (repeatable)")
      ->expected(1)
      ->allow_extra_args(false)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  ex->add_option("--primal-tolerance", o->primal_tolerance,
                 "single-precision primal KKT tolerance (relative to the row norm)")
      ->check(FiniteIn(0.0, 1.0, false, false));
  ex->add_option("--dual-tolerance", o->dual_tolerance,
                 "single-precision dual KKT tolerance (relative to 1 + max H_ii)")
      ->check(FiniteIn(0.0, 1.0, false, false));
  ex->add_option("--dependency-tolerance", o->dependency_tolerance,
                 "sine below which active rows count as dependent (single precision)")
      ->check(FiniteIn(0.0, 1.0, false, false));
  ex->add_option("--replay-s", o->replay_s,
                 "also record this many seconds of the closed loop for the QEMU replay")
      ->check(FiniteIn(0.0, 3600.0));
  ex->callback([o] { RunExport(*o); });

  auto dir = std::make_shared<std::string>();
  auto rtol = std::make_shared<double>(1e-4);
  CLI::App* check = app.add_subcommand(
      "explicit-replay-check",
      "Compare the firmware's replay (replay_out.bin) with the host's queries; exit 1 on a "
      "mismatch");
  check->add_option("dir", *dir, "the export directory holding the replay files")->required();
  check
      ->add_option("--tolerance", *rtol,
                   "largest command difference as a share of each input's range")
      ->check(FiniteIn(0.0, 1.0, false, true));
  auto max_insns = std::make_shared<double>(1.68e6);
  check
      ->add_option("--max-instructions", *max_insns,
                   "most instructions a query may take (default: 10 ms at 168 MHz, the 100 Hz "
                   "period)")
      ->check(FiniteIn(1.0, 1e12));
  check->callback([dir, rtol, max_insns] {
    if (RunCheck(*dir, *rtol, *max_insns) != 0) {
      throw std::runtime_error(
          "explicit-replay-check: the firmware's commands differ from the host's");
    }
  });
}

}  // namespace epc::app
