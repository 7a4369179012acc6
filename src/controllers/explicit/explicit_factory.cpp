// The `explicit_nmpc` registry entry (Ch. 6):
//
// controller: explicit_nmpc
// settings:
//   horizon, Q, R, step_s, input_bounds, state_bounds, track_reference_input   # the QP (6.1)
//   ordering: markov_simplified      # simple | markov | markov_simplified (Alg. 6.2) | usage
//   rho: 0.99                        # successor share kept by markov_simplified
//   max_candidates: 0                # per-step budget (0: none)
//   max_query_us: 0                  # per-step budget in microseconds (0: none)
//   keep_most_used: 0                # keep only the K most used entries (0: all)
//   safety: {controller: linear_mpc, settings: {horizon: 5}}   # any registered controller; its
//                                    # settings default to this problem's weights and bounds
//                                    # over the same horizon N, overridden key by key
//   learner: {...}                   # model adaptation (learner_config.hpp), as for epc
//   database: FILE                   # load a database built by `epc explicit-build`, or
//   build: {sample_lower: [..3], sample_upper: [..3], max_speed, max_acceleration,
//           segment_s: 2.0, consecutive_covered: 50000, max_branches: 1000000,
//           threads: 2, seed: 1, progress: false,        # build it now (Alg. 6.1)
//           references_in_state_bounds: true}            # end branches whose r leaves X
//          # A loop without a flat-output map (a user's own model): sample_lower/sample_upper
//          # are the state box references are drawn from (n entries), max_speed and
//          # max_acceleration are not used, and a loop without a nonlinear model simulates its
//          # own affine model (planning/cl_rrt.hpp).
#include "explicit_factory.hpp"

#include <cstdio>
#include <filesystem>
#include <memory>

#include "epc/controllers/explicit/explicit_nmpc.hpp"
#include "epc/controllers/registry.hpp"
#include "epc/planning/cl_rrt.hpp"

namespace epc {
namespace {

ClRrtSettings ParseBuild(const ConfigNode& b, const ControlLoopSpec& spec) {
  ClRrtSettings s;
  const bool flat = static_cast<bool>(spec.flat_reference);
  const int box = flat ? 3 : static_cast<int>(spec.model.A.rows());
  s.sample_lower = b.GetVector("sample_lower", box);
  s.sample_upper = b.GetVector("sample_upper", box);
  if (!(s.sample_lower.array() <= s.sample_upper.array()).all()) {
    b.Child("sample_upper").Fail("expected every entry >= the one of sample_lower");
  }
  if (flat) {
    s.max_speed = b.Get<double>("max_speed");
    s.max_acceleration = b.Get<double>("max_acceleration");
  } else {
    for (const char* key : {"max_speed", "max_acceleration"}) {
      if (b.Has(key)) {
        b.Child(key).Fail(std::string(key) + " bounds flat segments; the loop of model '" +
                          spec.model_name +
                          "' has no flat-output map and samples its references in the state box");
      }
    }
  }
  // Checked here, where the key is known: the settings' own check names segment_duration_s.
  s.segment_duration_s =
      b.GetNumberIn("segment_s", s.segment_duration_s,
                    NumberRange{0.0, ClRrtSettings::kMaxSegmentDurationS, false, true, "s"});
  s.consecutive_covered = b.Get<long>("consecutive_covered", s.consecutive_covered);
  s.max_branches = b.Get<long>("max_branches", s.max_branches);
  s.threads = b.Get<int>("threads", 2);
  s.references_in_state_bounds =
      b.Get<bool>("references_in_state_bounds", s.references_in_state_bounds);
  const long seed = b.Get<long>("seed", 1);
  if (seed < 0) b.Child("seed").Fail("expected a seed >= 0");
  s.seed = static_cast<std::uint64_t>(seed);
  try {
    s.Validate();
  } catch (const std::invalid_argument& e) {
    b.Fail(e.what());
  }
  return s;
}

// The default safety controller is the soft-constrained MPC of (3.12)-(3.13) with this
// problem's weights and bounds over the same horizon N: a shorter one recovers too slowly (on
// ch6_attitude at 200 Hz, 5 steps leave the flight outside the database for 8.8 s at a time,
// 98.5% coverage; 15 steps give 99.98%). For `linear_mpc`, `safety.settings`
// overrides those key by key; any other controller takes its settings as given.
std::unique_ptr<Controller> MakeSafety(const ControlLoopSpec& spec, const ConfigNode& s) {
  const std::string name = s.Has("safety")
                               ? s.Child("safety").Get<std::string>("controller", "linear_mpc")
                               : std::string("linear_mpc");
  const bool given = s.Has("safety") && s.Child("safety").Has("settings");
  if (name != "linear_mpc") {
    return ControllerRegistry::Instance().Create(
        name, spec,
        given ? s.Child("safety").Child("settings") : ConfigNode::LoadString("{}", s.Where()));
  }
  std::string text = "{horizon: " + std::to_string(s.Get<int>("horizon", 15)) + "}";
  ConfigNode merged = ConfigNode::LoadString(text, s.Where());
  for (const char* key :
       {"Q", "R", "Qf", "input_bounds", "state_bounds", "track_reference_input"}) {
    if (s.Has(key)) merged.Override(key, s.Child(key));
  }
  if (given) {
    const ConfigNode settings = s.Child("safety").Child("settings");
    for (const std::string& key : settings.Keys()) merged.Override(key, settings.Child(key));
  }
  return ControllerRegistry::Instance().Create(name, spec, merged);
}

}  // namespace

ClRrtProblem ExplicitBuildProblem(const ControlLoopSpec& spec, const MpcProblem& problem,
                                  const KktQuerySettings& kkt) {
  ClRrtProblem p;
  p.model_name = spec.model_name;
  p.spec = spec;
  p.period = spec.period > 0.0 ? spec.period : spec.dt;
  p.relinearize = spec.relinearize;
  if (!p.spec.simulate) p.spec.simulate = AffineSimulator(spec);  // the model simulates itself
  p.problem = problem;
  p.kkt = kkt;
  // The root: the nominal point's flat outputs, at rest.
  for (std::size_t d = 0; d < spec.flat_channels.size(); ++d) {
    p.root.position(spec.flat_channels[d]) = 0.0;
  }
  return p;
}

std::unique_ptr<Controller> MakeExplicitNmpc(const ControlLoopSpec& spec, const ConfigNode& s) {
  EpcSetup setup;
  setup.model_name = spec.model_name;
  setup.problem = ParseMpcProblem(s, spec);
  setup.model = spec.model;
  setup.x_nominal = spec.x_nominal;
  setup.u_nominal = spec.u_nominal;
  ExplicitNmpcSettings e;
  if (s.Has("ordering")) {
    try {
      e.ordering = ParseExplicitOrdering(s.Get<std::string>("ordering"));
    } catch (const std::invalid_argument& ex) {
      s.Child("ordering").Fail(ex.what());
    }
  }
  e.rho = s.Get<double>("rho", e.rho);
  e.max_candidates = s.Get<int>("max_candidates", e.max_candidates);
  e.max_query_us = s.Get<double>("max_query_us", e.max_query_us);
  e.kkt.primal_tolerance = s.Get<double>("primal_tolerance", e.kkt.primal_tolerance);
  e.kkt.dual_tolerance = s.Get<double>("dual_tolerance", e.kkt.dual_tolerance);
  const int keep = s.Get<int>("keep_most_used", 0);
  if (keep < 0) s.Child("keep_most_used").Fail("expected a count >= 0 (0: keep every entry)");
  if (s.Has("database") == s.Has("build")) {
    s.Fail("explicit_nmpc needs either database: FILE (from `epc explicit-build`) or build: {...}");
  }
  ExplicitDatabase db;
  if (s.Has("database")) {
    const std::string path = s.Get<std::string>("database");
    if (!std::filesystem::exists(path)) {
      s.Child("database")
          .Fail("no database file '" + path +
                "' (build one with `epc explicit-build SCENARIO --out FILE`)");
    }
    db = ExplicitDatabase::Load(path);
  } else {
    const ConfigNode b = s.Child("build");
    const ClRrtSettings build = ParseBuild(b, spec);
    const bool progress = b.Get<bool>("progress", false);
    ClRrtProblem problem;
    try {
      problem = ExplicitBuildProblem(spec, setup.problem, e.kkt);
      problem.Validate();
    } catch (const std::invalid_argument& ex) {
      b.Fail(ex.what());
    }
    db = BuildExplicitDatabase(problem, build, [progress, &build](const ClRrtProgress& p) {
      if (!progress) return;
      std::fprintf(stderr,
                   "\rexplicit-build: %ld branches, %ld steps, %d controllers, %ld/%ld covered "
                   "steps in a row, %.0f s   ",
                   p.branches, p.steps, p.size, p.covered, build.consecutive_covered, p.elapsed_s);
      std::fflush(stderr);
    });
    if (progress) std::fprintf(stderr, "\n");
  }
  if (keep > 0) db = db.KeepMostUsed(keep);
  auto c = std::make_unique<ExplicitNmpc>(setup, std::move(db), MakeSafety(spec, s), e);
  if (!s.Has("learner")) return c;
  // Adaptation of the stored laws through c~ (Sect. 6.2.2), as for EPC.
  AdaptiveEpcSettings a;
  auto estimator = ParseLearnerBlock(spec, s, &a);
  return std::make_unique<AdaptiveEpc>(std::move(c), std::move(estimator), a);
}

void RegisterExplicit(ControllerRegistry& registry) {
  registry.Register("explicit_nmpc",
                    "explicit adaptive NMPC (Alg. 6.2): a database from closed-loop RRT "
                    "experience (Alg. 6.1) queried in Markov order, with a safety controller",
                    MakeExplicitNmpc);
}

}  // namespace epc
