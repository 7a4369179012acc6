// Reads a scenario, builds its plant, trajectory, estimator and loop structure from the
// registries, steps the closed loop, and writes the log, the metrics and the summary. Nothing here
// knows which plant or structure it runs.
#include "epc/runner/scenario_runner.hpp"

#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <set>

#include "epc/controllers/epc/adaptive_epc.hpp"
#include "epc/controllers/epc/epc.hpp"
#include "epc/controllers/explicit/explicit_nmpc.hpp"
#include "epc/controllers/npe/npe.hpp"
#include "epc/io/atomic_file.hpp"
#include "epc/io/config.hpp"
#include "epc/learning/lwpr.hpp"
#include "epc/runner/compute_delay.hpp"
#include "epc/runner/explicit_build.hpp"
#include "epc/runner/loop_structure.hpp"
#include "epc/runner/metrics.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc/runner/run_metrics.hpp"
#include "epc/runner/scenario_setup.hpp"
#include "epc/runner/scenario_trajectory.hpp"
#include "run_output.hpp"

namespace epc {
namespace {

using Clock = std::chrono::steady_clock;

double MicrosSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

/// The EPC inside a controller (plain or adaptive), or null.
Epc* FindEpc(Controller* c) {
  if (auto* e = dynamic_cast<Epc*>(c)) return e;
  if (auto* r = dynamic_cast<RobustEpc*>(c)) return &r->epc();
  if (auto* a = dynamic_cast<AdaptiveEpc*>(c)) {
    return a->explicit_nmpc() == nullptr ? &a->epc() : nullptr;
  }
  return nullptr;
}

/// Fig. 5.12 at one belief (Sigma_0 and the sensor's C, V): the belief-propagation and the
/// set-propagation tubes of Robust EPC's problem and model, per bounded state and step, with the
/// first step whose tightened set is empty (0: none), as `tube_<at>_{belief,set}_...`.
void AddTubeComparison(const RobustEpc& r, const std::string& at, const Eigen::MatrixXd& sigma,
                       const Eigen::MatrixXd& C_in, const Eigen::MatrixXd& V_in,
                       std::map<std::string, double>* m) {
  if (sigma.size() == 0) return;
  const MpcProblem& p = r.epc().setup().problem;
  TubeSettings ts = r.tube().settings();
  ts.type = TubeType::kBelief;
  ChanceConstraintTube belief(p, ts);
  ts.type = TubeType::kSetPropagation;
  ChanceConstraintTube set(p, ts);
  const AffineModel& model = r.epc().model();
  belief.SetModel(model.A, model.B);
  set.SetModel(model.A, model.B);
  const Eigen::MatrixXd C = C_in.rows() > 0 ? C_in : Eigen::MatrixXd(0, p.state_size);
  const Eigen::MatrixXd V = C.rows() > 0 ? V_in : Eigen::MatrixXd();
  belief.Update(sigma, C, V);
  set.Update(sigma, C, V);
  auto& out = *m;
  const std::string prefix = "tube_" + at + "_";
  for (int s = 0; s < p.num_bounded_states(); ++s) {
    const std::string x = "x" + std::to_string(p.bounded_states[static_cast<std::size_t>(s)]);
    for (int k = 0; k < p.horizon; ++k) {
      const std::string key = x + "_k" + std::to_string(k + 1);
      out[prefix + "belief_delta_" + key] = belief.state_delta()(s, k);
      out[prefix + "set_delta_" + key] = set.state_delta()(s, k);
    }
  }
  out[prefix + "set_first_empty_step"] = set.first_empty_step();
  out[prefix + "belief_first_empty_step"] = belief.first_empty_step();
}

/// The tube of Robust EPC and its baselines: the largest deltas applied (the fixed bound of
/// Fig. 5.11), the tube at the start of tracking (Fig. 5.12), and how often mu_0 was projected.
void AddTubeMetrics(const RobustEpc& r, std::map<std::string, double>* m) {
  const MpcProblem& p = r.epc().setup().problem;
  auto& out = *m;
  for (int s = 0; s < p.num_bounded_states(); ++s) {
    const std::string x = "x" + std::to_string(p.bounded_states[static_cast<std::size_t>(s)]);
    out["tube_max_delta_" + x] = r.max_state_delta()(s);
    out["tube_mean_delta_" + x] = r.mean_state_delta()(s);
    for (Eigen::Index k = 0; k < r.first_state_delta().cols(); ++k) {
      out["tube_start_delta_" + x + "_k" + std::to_string(k + 1)] = r.first_state_delta()(s, k);
    }
  }
  for (Eigen::Index j = 0; j < r.max_input_delta().size(); ++j) {
    out["tube_max_delta_u" + std::to_string(j)] = r.max_input_delta()(j);
  }
  out["tube_start_first_empty_step"] = r.first_empty_step();
  out["tube_chi_square"] = r.tube().chi_square();
  // Fig. 5.12: the belief tube and the set-propagation tube at the start of tracking (as the
  // thesis compares them) and at the run's most uncertain belief.
  AddTubeComparison(r, "start", r.start_covariance(), r.start_measurement_matrix(),
                    r.start_measurement_covariance(), m);
  AddTubeComparison(r, "peak", r.peak_covariance(), r.peak_measurement_matrix(),
                    r.peak_measurement_covariance(), m);
  out["tube_projected_steps"] = static_cast<double>(r.projected_steps());
  out["tube_outside_nominal_steps"] = static_cast<double>(r.outside_nominal_steps());
  out["tube_input_emptied_steps"] = static_cast<double>(r.input_emptied_steps());
  if (r.tube().settings().reuse_tolerance > 0.0) {  // tube.reuse_tolerance (beyond the thesis)
    out["tube_reused_updates"] = static_cast<double>(r.tube().reused_updates());
  }
}

/// The calibration of the chance constraints (beyond the thesis): over the loop's steps whose
/// law planned x_1 on a tightened bound (the `<loop>_tight` column), how often the true state one
/// loop period later was outside the nominal bound. (5.6) promises at most alpha.
void AddCalibrationMetrics(const RunLog& log, const ControlLoop& loop, const RobustEpc& r,
                           const std::vector<std::string>& state_names, double dt,
                           std::map<std::string, double>* m) {
  const MpcProblem& p = r.epc().setup().problem;
  const auto tight = log.Column(loop.name() + "_tight");
  const auto every = static_cast<std::size_t>(std::max(1L, std::lround(loop.period() / dt)));
  long active = 0, violated = 0;
  for (int s = 0; s < p.num_bounded_states() && s < 32; ++s) {
    const auto index = static_cast<std::size_t>(loop.state_offset() +
                                                p.bounded_states[static_cast<std::size_t>(s)]);
    if (index >= state_names.size()) continue;
    const auto x = log.Column(state_names[index]);
    for (int side = 0; side < 2; ++side) {
      long row_active = 0, row_violated = 0;
      for (std::size_t i = 0; i + every < tight.size(); ++i) {
        const auto bits = static_cast<std::uint64_t>(tight[i]);
        if ((bits >> (2 * s + side) & 1U) == 0) continue;
        ++row_active;
        const double next = x[i + every];
        if (side == 0 ? next > p.state_upper(s, 0) : next < p.state_lower(s, 0)) ++row_violated;
      }
      const std::string row = "_" + state_names[index] + (side == 0 ? "_upper" : "_lower");
      (*m)["calibration_active_steps" + row] = static_cast<double>(row_active);
      (*m)["calibration_violations" + row] = static_cast<double>(row_violated);
      active += row_active;
      violated += row_violated;
    }
  }
  auto& out = *m;
  out["calibration_active_steps"] = static_cast<double>(active);
  out["calibration_violations"] = static_cast<double>(violated);
  out["calibration_violation_rate"] =
      active > 0 ? static_cast<double>(violated) / static_cast<double>(active) : 0.0;
  out["calibration_alpha"] = r.tube().settings().alpha;
}

/// The explicit NMPC inside a controller, or null.
const ExplicitNmpc* FindExplicit(const Controller* c) {
  if (const auto* a = dynamic_cast<const AdaptiveEpc*>(c)) return a->explicit_nmpc();
  return dynamic_cast<const ExplicitNmpc*>(c);
}

/// Coverage, safety calls, query time and storage of an explicit database (Tables 6.2-6.6).
void AddExplicitMetrics(const ExplicitNmpc& e, RunReport* r) {
  const ExplicitTotals& t = e.totals();
  const double q = std::max<double>(1.0, static_cast<double>(t.queries));
  r->metrics["controllers_learned"] = static_cast<double>(e.database().size());
  r->metrics["explicit_queries"] = static_cast<double>(t.queries);
  r->metrics["explicit_coverage"] = static_cast<double>(t.hits) / q;
  r->metrics["explicit_safety_calls"] = static_cast<double>(t.safety_calls);
  r->metrics["explicit_budget_stops"] = static_cast<double>(t.budget_ended);
  r->metrics["explicit_candidates_mean"] = static_cast<double>(t.candidates) / q;
  r->metrics["explicit_query_mean_us"] = t.query_us / q;
  const ExplicitFootprint f = e.Footprint();
  r->metrics["explicit_successors_mean"] = f.successors_mean;
  r->metrics["explicit_database_bytes"] = static_cast<double>(f.bytes());
  r->metrics["explicit_database_cached_bytes"] = static_cast<double>(f.bytes_with_cache());
  const ExplicitBuildStats& b = e.database().stats();
  r->metrics["explicit_build_branches"] = static_cast<double>(b.branches);
  r->metrics["explicit_build_steps"] = static_cast<double>(b.steps);
  r->metrics["explicit_build_s"] = b.seconds;
  double mean_us = 0.0;
  for (double v : e.compute_times_us()) mean_us += v;
  if (!e.compute_times_us().empty()) mean_us /= static_cast<double>(e.compute_times_us().size());
  r->metrics["explicit_loop_mean_us"] = mean_us;
}

/// Transitions between the controllers a loop applied (Fig. 6.13), from its `<loop>_index`
/// column: `explicit_switches` changes of index and `explicit_controllers_used` distinct indices
/// (the safety controller, index < 0, counts as one).
void AddControllerSwitches(const RunLog& log, const std::string& loop,
                           std::map<std::string, double>* m) {
  const auto index = log.Column(loop + "_index");
  long switches = 0;
  std::set<long> used;
  for (std::size_t i = 0; i < index.size(); ++i) {
    const long k = index[i] < 0.0 ? -1 : std::lround(index[i]);
    used.insert(k);
    if (i > 0 && index[i] != index[i - 1]) ++switches;
  }
  (*m)["explicit_switches"] = static_cast<double>(switches);
  (*m)["explicit_controllers_used"] = static_cast<double>(used.size());
}

/// Compute times of the steps whose status equals `status`.
std::vector<double> TimesWithStatus(const std::vector<double>& times,
                                    const std::vector<double>& status_column,
                                    ControllerStatus status) {
  std::vector<double> out;
  for (std::size_t i = 0; i < times.size() && i < status_column.size(); ++i) {
    if (static_cast<int>(status_column[i]) == static_cast<int>(status)) out.push_back(times[i]);
  }
  return out;
}

void AddTiming(RunReport* r, const std::string& name, const std::vector<double>& us) {
  if (!us.empty()) r->timing_us[name] = Summarize(us);
}

/// Intervals [begin, end) without measurements (`estimator.dropouts`): the filter only predicts.
std::vector<std::pair<double, double>> SensorDropouts(const ConfigNode& root) {
  std::vector<std::pair<double, double>> out;
  if (!root.Has("estimator") || !root.Child("estimator").Has("dropouts")) return out;
  const ConfigNode d = root.Child("estimator").Child("dropouts");
  for (std::size_t i = 0; i < d.size(); ++i) {
    const ConfigNode e = d.Element(i);
    const double b = e.Get<double>("begin_s"), end = e.Get<double>("end_s");
    if (!(b >= 0.0) || !(end > b) || !std::isfinite(end)) e.Fail("expected 0 <= begin_s < end_s");
    out.emplace_back(b, end);
  }
  return out;
}

/// Creates `dir` and checks it takes files, so a bad --out fails before the run, not after it.
void RequireWritableDirectory(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (!std::filesystem::is_directory(dir)) {
    throw std::runtime_error("output directory '" + dir + "' cannot be created" +
                             (ec ? ": " + ec.message() : std::string(" (a file has that name)")));
  }
  if (::access(dir.c_str(), W_OK) != 0) {
    throw std::runtime_error("output directory '" + dir +
                             "' is not writable: " + std::strerror(errno));
  }
}

/// One plant step of `dt` under the step's input `u`. A delayed command that arrives inside the
/// step (compute delay, LoopStructure::InStepArrival) splits it: `u` until the arrival, then the
/// new input, for the plant and the estimator's prediction alike.
PlantStatus StepPlant(const LoopStructure& structure, long k, const Eigen::VectorXd& u, double dt,
                      Plant* plant, StateEstimator* estimator, Eigen::VectorXd* u_after) {
  double after = 0.0;
  if (structure.InStepArrival(k, &after, u_after) && after > 0.0 && after < dt) {
    const PlantStatus first = plant->Step(u, after);
    if (estimator) estimator->Predict(u, after);
    if (first != PlantStatus::kOk) return first;
    const PlantStatus second = plant->Step(*u_after, dt - after);
    if (estimator) estimator->Predict(*u_after, dt - after);
    return second;
  }
  const PlantStatus ps = plant->Step(u, dt);
  if (estimator) estimator->Predict(u, dt);
  return ps;
}

/// Says once, before a run, which loops have a delay that is measured on this machine (the run
/// cannot be reproduced exactly).
void NoteHostScaledDelays(const std::vector<ControlLoop*>& loops) {
  for (const ControlLoop* l : loops) {
    const ComputeDelay* d = l->compute_delay();
    if (d == nullptr || d->settings().deterministic()) continue;
    std::fprintf(stderr,
                 "epc: note: the %s loop's compute delay is host_scaled (this machine's step "
                 "times x %.4g): the run is not deterministic\n",
                 l->name().c_str(), d->settings().factor);
  }
}

/// What each loop's compute delay did: mean and largest modelled delay, the ticks it skipped
/// while still computing, the commands slower than its period, and whether it is deterministic.
void AddComputeDelayMetrics(const std::vector<ControlLoop*>& loops,
                            std::map<std::string, double>* m) {
  for (const ControlLoop* l : loops) {
    const ComputeDelay* d = l->compute_delay();
    if (d == nullptr) continue;
    const ComputeDelayStats& s = d->stats();
    const std::string p = l->name() + "_compute_delay_";
    (*m)[p + "mean_ms"] = s.computed > 0 ? 1e3 * s.sum_s / static_cast<double>(s.computed) : 0.0;
    (*m)[p + "max_ms"] = 1e3 * s.max_s;
    (*m)[p + "skipped_ticks"] = static_cast<double>(s.skipped_ticks);
    (*m)[p + "late_steps"] = static_cast<double>(s.late);
    (*m)[p + "deterministic"] = d->settings().deterministic() ? 1.0 : 0.0;
  }
}

/// Fixed log columns: time, lap, true state, reference, plant input, disturbance truth, and the
/// estimate the controllers saw (with an estimator).
struct Columns {
  int t = 0, lap = 0, state = 0, reference = 0, input = 0, disturbance = 0, estimate = -1;
};

// Builds what `section` configures; a check of the C++ settings it was read into
// (std::invalid_argument, "SkidSteerParameters.traction_linear must be in (0, 1]") is reported at
// the section, where ConfigNode::Fail names the key the setting was read from.
template <class Build>
auto ReadSection(const ConfigNode& section, const Build& build) -> decltype(build()) {
  try {
    return build();
  } catch (const ConfigError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    section.Fail(e.what());
  }
}

RunReport Run(const ConfigNode& root, const std::string& name, std::uint64_t seed,
              const RunOptions& options) {
  const ConfigNode metrics_cfg =
      root.Has("metrics") ? root.Child("metrics") : ConfigNode::LoadString("{}", "metrics");
  std::unique_ptr<ConfigNode> dist;
  if (root.Has("disturbances")) dist = std::make_unique<ConfigNode>(root.Child("disturbances"));
  PlantSetup plant = ReadSection(root.Child("plant"), [&] {
    return PlantRegistry::Instance().Create(
        PlantContext{root.Child("plant"), dist.get(), metrics_cfg, seed});
  });
  const ScenarioTrajectory traj = ReadSection(root.Child("trajectory"), [&] {
    return BuildScenarioTrajectory(root.Child("trajectory"), seed);
  });
  const double duration = root.Get<double>("duration_s", traj.trajectory->duration());
  if (!(duration > 0.0) || !(duration <= kMaxDurationS)) {
    const std::string msg = "expected a duration in (0, " + std::to_string(kMaxDurationS) +
                            "] s, got " + std::to_string(duration);
    if (root.Has("duration_s")) root.Child("duration_s").Fail(msg);
    root.Child("trajectory").Fail("the trajectory's duration: " + msg);
  }

  const ConfigNode control = root.Child("control");
  const std::string structure_name = control.Get<std::string>("structure", plant.default_structure);
  std::unique_ptr<LoopStructure> structure = ReadSection(control, [&] {
    return StructureRegistry::Instance().Create(structure_name,
                                                StructureContext{control, plant, *traj.trajectory});
  });
  const std::vector<ControlLoop*> loops = structure->loops();
  ControlLoop& primary = *loops.back();

  // The database of --db-in/--db-out belongs to the fastest loop's EPC or NPE, else a slower one.
  ControlLoop* db_loop = nullptr;
  Epc* db_epc = nullptr;
  Npe<Quadrotor>* npe = nullptr;
  const ExplicitNmpc* db_explicit = nullptr;
  for (auto it = loops.rbegin(); it != loops.rend() && db_loop == nullptr; ++it) {
    if ((npe = dynamic_cast<Npe<Quadrotor>*>(&(*it)->controller())) != nullptr ||
        (db_epc = FindEpc(&(*it)->controller())) != nullptr ||
        (db_explicit = FindExplicit(&(*it)->controller())) != nullptr) {
      db_loop = *it;
    }
  }
  if ((!options.db_in.empty() || !options.db_out.empty()) && db_loop == nullptr) {
    throw std::runtime_error(std::string(options.db_in.empty() ? "--db-out" : "--db-in") +
                             " needs an epc, npe or explicit_nmpc controller in a loop");
  }
  // An explicit database of --db-in was given to the controller as its `database` (RunScenario).
  if (!options.db_in.empty() && db_explicit == nullptr) {
    if (npe != nullptr) {
      npe->LoadTable(options.db_in);
    } else {
      db_epc->LoadDatabase(options.db_in);
    }
  }
  std::unique_ptr<StateEstimator> estimator = BuildScenarioEstimator(root, plant, seed);
  const std::vector<std::pair<double, double>> dropouts = SensorDropouts(root);

  RunLog log;
  Columns col;
  col.t = log.AddColumn("t");
  col.lap = log.AddColumn("lap");
  col.state = log.AddColumns(plant.state_names);
  col.reference = log.AddColumns(plant.state_names, "ref_");
  col.input = log.AddColumns(plant.input_names);
  col.disturbance = log.AddColumns(plant.disturbance_names, "dist_");
  col.estimate = estimator ? log.AddColumns(plant.state_names, "est_") : -1;
  structure->AddColumns(&log);

  RunMetricsSpec mspec = ParseRunMetricsSpec(metrics_cfg, plant, log);
  mspec.primary_loop = primary.name();
  for (std::size_t i = 0; i + 1 < loops.size(); ++i) mspec.other_loops.push_back(loops[i]->name());
  const double abort_error = metrics_cfg.Get<double>("abort_error_m", 5.0);
  if (!(abort_error > 0.0)) metrics_cfg.Child("abort_error_m").Fail("expected a positive error");
  root.CheckAllKeysUsed();
  RequireWritableDirectory(options.out_dir);

  const int n = plant.state_size(), m = plant.input_size();
  const double dt = primary.period();
  // Resources, estimated before anything runs: the log, the per-step timing series, the plant's
  // integration substeps.
  const double steps_d = std::round(duration * primary.rate_hz());
  if (!(steps_d >= 1.0)) {
    // Zero steps would "pass" with an empty log and an RMSE of 0.
    char msg[256];
    std::snprintf(msg, sizeof msg,
                  "the run of %g s is shorter than one control step (%g s at the primary loop's "
                  "rate_hz %g)",
                  duration, dt, primary.rate_hz());
    if (root.Has("duration_s")) root.Child("duration_s").Fail(msg);
    root.Child("trajectory").Fail(std::string("the trajectory's duration: ") + msg);
  }
  const double bytes = steps_d * 8.0 * static_cast<double>(log.cols() + loops.size() + 2);
  const double substeps = steps_d * std::ceil(dt / plant.integrator_step_s - 1e-9);
  if (!options.allow_large && (bytes > kMaxRunBytes || substeps > kMaxPlantSubsteps)) {
    char msg[256];
    std::snprintf(msg, sizeof msg,
                  "the run needs %.3g steps, about %.3g GB of memory and %.3g plant substeps "
                  "(limits %.3g GB, %.3g substeps); shorten it or pass --allow-large",
                  steps_d, bytes / 1e9, substeps, kMaxRunBytes / 1e9, kMaxPlantSubsteps);
    throw ConfigError(root.Where() + ": " + msg);
  }
  const long steps = static_cast<long>(steps_d);
  const FlatState f0 = traj.trajectory->Evaluate(0.0);
  const Eigen::VectorXd x0 = plant.initial_state(f0);
  plant.plant->Reset(x0, 0.0);
  if (plant.prepare) plant.prepare(*plant.plant);
  if (estimator) estimator->Reset(x0, Eigen::MatrixXd::Identity(n, n) * 1e-4);
  log.Reserve(static_cast<std::size_t>(std::max(0L, steps)));

  NoteHostScaledDelays(loops);
  Eigen::VectorXd u = plant.u_nominal, u_after = plant.u_nominal, x_ref(n), u_ref(m);
  std::vector<double> plant_us;
  plant_us.reserve(static_cast<std::size_t>(std::max(0L, steps)));
  LapCounter laps(traj);
  runner::ProgressBar progress(options.progress);
  bool aborted = false, stopped = false;
  std::string abort_reason;
  double estimation_sq = 0.0;
  for (long k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    const Eigen::VectorXd& x = plant.plant->state();  // the truth: logged and scored
    if (estimator) {
      bool measured = true;
      for (const auto& [b, e] : dropouts) measured = measured && !(t >= b && t < e);
      if (measured) estimator->Correct(x, t);
      for (int i : plant.tracked) {
        const double d = estimator->mean()(i) - x(i);
        estimation_sq += d * d;
      }
    }
    double* row = log.BeginRow();
    BeliefView belief;
    if (estimator) {
      belief.covariance = &estimator->covariance();
      belief.measurement_matrix = &estimator->measurement_matrix();
      belief.measurement_covariance = &estimator->measurement_covariance();
    }
    structure->Step(k, t, estimator ? estimator->mean() : x, belief, &u, row);
    const FlatState ref = traj.trajectory->Evaluate(t);
    plant.reference(ref, x_ref, u_ref);
    row[col.t] = t;
    row[col.lap] = laps.Update(t, ref);
    for (int i = 0; i < n; ++i) {
      row[col.state + i] = x(i);
      row[col.reference + i] = x_ref(i);
    }
    for (int i = 0; i < m; ++i) row[col.input + i] = u(i);
    for (int i = 0; col.estimate >= 0 && i < n; ++i) row[col.estimate + i] = estimator->mean()(i);
    if (plant.disturbance_values) plant.disturbance_values(row + col.disturbance);

    const auto tp = Clock::now();
    const PlantStatus ps =
        StepPlant(*structure, k, u, dt, plant.plant.get(), estimator.get(), &u_after);
    plant_us.push_back(MicrosSince(tp));
    progress.Update(static_cast<double>(k + 1) / static_cast<double>(steps));
    if (options.keep_going &&
        !options.keep_going(static_cast<double>(k + 1) / static_cast<double>(steps))) {
      if (!options.write_partial_on_stop) {
        throw RunCancelled(name + ": run stopped at t = " + std::to_string(t + dt) + " s");
      }
      aborted = stopped = true;
      char why[96];
      std::snprintf(why, sizeof why, "t = %.3f s: stopped on request (of %.3f s)", t + dt,
                    static_cast<double>(steps) * dt);
      abort_reason = why;
      break;
    }
    double err = 0.0;
    for (int i : plant.tracked) err += std::pow(plant.plant->state()(i) - x_ref(i), 2);
    if (ps != PlantStatus::kOk || std::sqrt(err) > abort_error) {
      aborted = true;
      char why[160];
      if (ps != PlantStatus::kOk) {
        std::snprintf(why, sizeof why, "t = %.3f s: the plant reports '%s'", t + dt, ToString(ps));
      } else {
        std::snprintf(why, sizeof why,
                      "t = %.3f s: tracking error %.3g %s exceeds abort_error_m %.3g", t + dt,
                      std::sqrt(err), plant.tracked_unit.c_str(), abort_error);
      }
      abort_reason = why;
      break;
    }
  }
  progress.Update(1.0);
  if (!options.db_out.empty()) {
    if (npe != nullptr) {
      npe->SaveTable(options.db_out);
    } else if (db_epc != nullptr) {
      db_epc->SaveDatabase(options.db_out);
    } else if (db_explicit != nullptr) {
      db_explicit->database().Save(options.db_out);
    }
  }

  // ---- metrics ----
  RunReport r;
  r.scenario = name;
  r.variant = options.variant;
  r.seed = seed;
  r.duration_s = static_cast<double>(log.rows()) * dt;
  r.out_dir = options.out_dir;
  r.abort_reason = abort_reason;
  r.stopped = stopped;
  const std::size_t T = log.rows();
  ComputeRunMetrics(log, mspec, &r.metrics);
  r.metrics["aborted"] = aborted ? 1.0 : 0.0;
  if (stopped) r.metrics["stopped"] = 1.0;
  if (estimator && T > 0) {
    r.metrics["estimation_" + plant.tracked_quantity + "_rmse_" + plant.tracked_unit] =
        std::sqrt(estimation_sq / static_cast<double>(T));
  }
  if (plant.extra_metrics) plant.extra_metrics(log, primary.name(), &r.metrics);
  const auto lap_d = log.Column("lap");
  const std::vector<int> lap(lap_d.begin(), lap_d.end());
  const auto usage_per_lap = [&](const std::string& loop) {
    const auto idx = log.Column(loop + "_index");
    std::vector<int> index(idx.begin(), idx.end());
    // Index 0 is the intermediate controller; database elements are 1-based in the usage table.
    for (auto& i : index) i = i < 0 ? 0 : i + 1;
    const auto usage = ControllerUsage(index, lap, dt);
    for (const auto& [l, use] : usage) {
      r.metrics["intermediate_time_s_lap" + std::to_string(l + 1)] = use.count(0) ? use.at(0) : 0.0;
    }
    // "ceases to be used past lap K" (Fig. 5.8): the intermediate time in every lap after K.
    double after = 0.0;
    for (auto it = usage.rbegin(); it != usage.rend(); ++it) {
      after += it->second.count(0) ? it->second.at(0) : 0.0;  // laps it->first + 1 ...
      r.metrics["intermediate_time_s_after_lap" + std::to_string(it->first)] = after;
    }
  };
  // EPC: database size, intermediate use per lap (Fig. 4.4), query and full-QP times (Sect. 4.2).
  if (db_epc != nullptr) {
    const bool is_primary = db_loop == &primary;
    r.metrics["controllers_learned"] = static_cast<double>(db_epc->database().size());
    r.metrics["epc_loop_is_inner"] = is_primary ? 1.0 : 0.0;
    // The search's cost (Alg. 4.1, in either search order): elements tested per query.
    r.metrics["epc_candidates_per_query"] = static_cast<double>(db_epc->candidates_evaluated()) /
                                            static_cast<double>(std::max(1L, db_epc->queries()));
    usage_per_lap(db_loop->name());
    const auto status = log.Column(db_loop->name() + "_status");
    std::vector<double> loop_status;
    const auto every =
        static_cast<std::size_t>(std::lround(primary.rate_hz() / db_loop->rate_hz()));
    for (std::size_t i = 0; i < T; i += every) loop_status.push_back(status[i]);
    const std::vector<double>& loop_us = db_epc->compute_times_us();
    AddTiming(&r, "epc_hit", TimesWithStatus(loop_us, loop_status, ControllerStatus::kOk));
    AddTiming(&r, "epc_intermediate",
              TimesWithStatus(loop_us, loop_status, ControllerStatus::kIntermediate));
    AddTiming(&r, "epc_full_qp", db_epc->qp_solve_times_us());
  }
  // NPE: table size, intermediate use per lap (Fig. 3.4) and the component times of Table 3.1.
  if (npe != nullptr) {
    r.metrics["controllers_learned"] = static_cast<double>(npe->table().size());
    r.metrics["npe_nlp_solves"] = static_cast<double>(npe->info().jobs_submitted);
    r.metrics["npe_failed_jobs"] = static_cast<double>(npe->info().jobs_failed);
    usage_per_lap(db_loop->name());
    const NpeTiming& nt = npe->timing();
    AddTiming(&r, "npe_query", nt.query);
    AddTiming(&r, "npe_intermediate", nt.intermediate);
    AddTiming(&r, "npe_nlp", nt.nlp);
    AddTiming(&r, "npe_local_qp", nt.local_qp);
    AddTiming(&r, "npe_add_element", nt.add_element);
  }
  if (db_explicit != nullptr) {
    AddExplicitMetrics(*db_explicit, &r);
    AddControllerSwitches(log, db_loop->name(), &r.metrics);
  }
  AddComputeDelayMetrics(loops, &r.metrics);
  for (ControlLoop* l : loops) {
    if (const RobustEpc* robust = l->robust()) {
      AddTubeMetrics(*robust, &r.metrics);
      AddCalibrationMetrics(log, *l, *robust, plant.state_names, dt, &r.metrics);
      if (robust->input_emptied_steps() > 0) {  // never silently: the tube left no command
        std::fprintf(stderr,
                     "epc: warning: the %s loop's robust tube consumed a whole input interval "
                     "in %ld of its steps (tube_input_emptied_steps): the optimizer's command was "
                     "pinned to the box's midpoint there; the belief covariance is too large for "
                     "the input box (see tube.input_margin)\n",
                     l->name().c_str(), robust->input_emptied_steps());
      }
    }
  }
  for (ControlLoop* l : loops) {
    AddTiming(&r, l->name() + "_controller", l->controller().compute_times_us());
    // Model adaptation cost: the whole adaptive step minus the EPC call inside it.
    const auto* a = dynamic_cast<const AdaptiveEpc*>(&l->controller());
    if (a == nullptr) continue;
    // LWPR's size, and whether its safety cap on receptive fields refused any (never silently).
    if (const auto* lwpr = dynamic_cast<const Lwpr*>(&a->estimator().learner())) {
      r.metrics[l->name() + "_lwpr_receptive_fields"] = lwpr->num_receptive_fields();
      r.metrics[l->name() + "_lwpr_trustworthy_fields"] = lwpr->num_trustworthy_fields();
      r.metrics[l->name() + "_lwpr_fields_refused"] =
          static_cast<double>(lwpr->num_fields_refused());
      if (lwpr->receptive_field_cap_reached()) {
        std::fprintf(stderr,
                     "epc: warning: the %s loop's LWPR reached its cap of receptive fields per "
                     "output (max_receptive_fields) and refused %lld new fields\n",
                     l->name().c_str(), static_cast<long long>(lwpr->num_fields_refused()));
      }
    }
    const std::vector<double>& total = a->compute_times_us();
    const std::vector<double>& query = a->inner().compute_times_us();
    std::vector<double> learning(std::min(total.size(), query.size()));
    for (std::size_t i = 0; i < learning.size(); ++i) learning[i] = total[i] - query[i];
    AddTiming(&r, l->name() + "_model_learning", learning);
  }
  AddTiming(&r, "plant_step", plant_us);

  runner::PlotInfo plot;
  plot.plant = plant.type;
  plot.states = plant.state_names;
  plot.inputs = plant.input_names;
  for (std::size_t i = 0; i < plant.state_units.size() && i < plant.state_names.size(); ++i) {
    plot.units[plant.state_names[i]] = plant.state_units[i];
  }
  for (std::size_t i = 0; i < plant.input_units.size() && i < plant.input_names.size(); ++i) {
    plot.units[plant.input_names[i]] = plant.input_units[i];
  }
  for (int i : plant.tracked) {
    const std::string& s = plant.state_names[static_cast<std::size_t>(i)];
    plot.tracked.emplace_back(s, "ref_" + s);
  }
  plot.rates = mspec.rates;
  plot.tracked_quantity = plant.tracked_quantity;
  plot.tracked_unit = plant.tracked_unit;
  plot.bounds = plant.plot_bounds;
  for (const ColumnLimit& l : mspec.limits) plot.bounds[l.column] = {l.lower, l.upper};
  if (mspec.velocity_limit > 0) {
    for (int a : mspec.velocity_axes) {
      plot.bounds[mspec.rates[static_cast<std::size_t>(a)]] = {-mspec.velocity_limit,
                                                               mspec.velocity_limit};
    }
  }
  for (ControlLoop* l : loops) plot.loops.push_back(l->name());
  WriteFileAtomically(options.out_dir + "/log.csv", [&](std::ostream& o) { log.Write(o); });
  if (options.log_out != nullptr) *options.log_out = log;
  runner::WriteSummary(r, plot, options.out_dir + "/summary.json");
  return r;
}

}  // namespace

ScenarioInfo ReadScenarioInfo(const std::string& path) {
  const ConfigNode root = ConfigNode::LoadFile(path);
  ScenarioInfo info;
  info.path = path;
  info.name = root.Get<std::string>("name");
  info.description = root.Get<std::string>("description", "");
  info.waiting_for = root.Get<std::string>("waiting_for", "");
  if (root.Has("variants")) info.variants = root.Child("variants").Keys();
  if (root.Has("quick")) {
    const ConfigNode q = root.Child("quick");
    if (!q.IsSequence()) q.Fail("expected a list of key=value overrides");
    for (std::size_t i = 0; i < q.size(); ++i) {
      info.quick_overrides.push_back(q.Element(i).As<std::string>());
    }
  }
  const std::string stem = std::filesystem::path(path).stem().string();
  if (stem != info.name) {
    root.Child("name").Fail("must match the file name '" + stem + "'");
  }
  return info;
}

ConfigNode LoadScenarioConfig(const std::string& path, const std::string& variant,
                              const std::vector<std::string>& overrides) {
  ConfigNode root = ConfigNode::LoadFile(path);
  if (!variant.empty()) {
    if (!root.Has("variants") || !root.Child("variants").Has(variant)) {
      std::string known;
      if (root.Has("variants")) {
        for (const std::string& k : root.Child("variants").Keys()) known += " " + k;
      }
      throw ConfigError(path + ": no variant '" + variant +
                        "' (variants:" + (known.empty() ? std::string(" none") : known) + ")");
    }
    const ConfigNode v = root.Child("variants").Child(variant);
    if (!v.IsMap()) v.Fail("expected a mapping of dotted keys to values ({} for none)");
    for (const std::string& key : v.Keys()) root.Override(key, v.Child(key));
  }
  for (const std::string& o : overrides) root.Override(o);
  return root;
}

RunReport RunScenario(const std::string& path, const RunOptions& options) {
  ConfigNode root = LoadScenarioConfig(path, options.variant, options.overrides);
  if (root.Has("variants")) root.Child("variants").MarkSubtreeUsed();
  const std::string name = root.Get<std::string>("name");
  root.Get<std::string>("description", "");
  if (root.Has("thesis")) root.Child("thesis").MarkSubtreeUsed();
  if (root.Has("quick")) root.Child("quick").MarkSubtreeUsed();
  if (root.Has("waiting_for")) {
    throw std::runtime_error(path + ": scenario '" + name + "' is waiting for " +
                             root.Get<std::string>("waiting_for") + " (not runnable yet)");
  }
  const std::uint64_t seed = ResolveScenarioSeed(&root, options.has_seed, options.seed);
  // --db-in for an explicit database replaces the one the controller would build or load.
  if (!options.db_in.empty()) {
    for (const std::string& settings : ExplicitLoopSettings(root)) {
      root.OverrideText(settings + ".database", options.db_in, "--db-in '" + options.db_in + "'");
      root.Override(settings + ".build=null");
    }
  }
  return Run(root, name, seed, options);
}

}  // namespace epc
