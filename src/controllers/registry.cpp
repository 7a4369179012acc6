#include "epc/controllers/registry.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "epc/controllers/baselines/l1_adaptive.hpp"
#include "epc/controllers/baselines/linear_mpc.hpp"
#include "epc/controllers/baselines/online_nmpc.hpp"
#include "epc/controllers/baselines/pd.hpp"
#include "epc/controllers/epc/adaptive_epc.hpp"
#include "epc/controllers/epc/epc.hpp"
#include "epc/controllers/npe/npe.hpp"
#include "epc/learning/learner_config.hpp"
#include "epc/mpc/riccati.hpp"
#include "explicit/explicit_factory.hpp"

namespace epc {
namespace {

/// The stabilizing solution of the discrete algebraic Riccati equation of (A, B, Q, R), by the
/// Riccati recursion iterated to its fixed point. @throws ConfigError (at `where`) if it does
/// not converge (an unstabilizable model).
Eigen::MatrixXd DareCostToGo(const AffineModel& model, const Eigen::MatrixXd& Q,
                             const Eigen::MatrixXd& R, const ConfigNode& where) {
  Eigen::MatrixXd P = Q, previous, K;
  RiccatiWorkspace ws;
  for (int it = 0; it < 100000; ++it) {
    previous = P;
    if (!RiccatiStep(model.A, model.B, Q, R, &P, &K, &ws) || !P.allFinite()) break;
    const double change = (P - previous).cwiseAbs().maxCoeff();
    if (change <= 1e-12 * std::max(1.0, P.cwiseAbs().maxCoeff())) return P;
  }
  where.Fail("the Riccati recursion did not converge: is (A, B) stabilizable?");
}

LinearMpcSetup MakeSetup(const ConfigNode& s, const ControlLoopSpec& spec) {
  return LinearMpcSetup{ParseMpcProblem(s, spec), spec.model, spec.x_nominal, spec.u_nominal};
}

QpSettings ParseQpSettings(const ConfigNode& s) {
  QpSettings q;
  if (!s.Has("qp")) return q;
  const ConfigNode n = s.Child("qp");
  q.max_iterations = n.Get<int>("max_iterations", q.max_iterations);
  q.time_limit_s = n.Get<double>("time_limit_s", q.time_limit_s);
  return q;
}

std::unique_ptr<Controller> MakePd(const ControlLoopSpec& spec, const ConfigNode& s) {
  PdSettings p;
  if (s.Has("K") == s.Has("gains")) {
    s.Fail("pd needs either K: [...] (m x n) or gains: lqr (with horizon, Q, R)");
  }
  if (s.Has("K")) {
    p.K = s.Child("K").AsMatrix(static_cast<int>(spec.u_nominal.size()),
                                static_cast<int>(spec.x_nominal.size()));
  } else {
    const std::string g = s.Get<std::string>("gains");
    if (g != "lqr") s.Child("gains").Fail("expected 'lqr', got '" + g + "'");
    // Static gains of the finite-horizon LQR's first step (Sect. 3.2.1).
    p.K = FirstStepLqrGain(ParseMpcProblem(s, spec), spec.model);
  }
  p.u_nominal = spec.u_nominal;
  p.input_lower = spec.input_lower;
  p.input_upper = spec.input_upper;
  return std::make_unique<PdController>(p);
}

std::unique_ptr<Controller> MakeLqr(const ControlLoopSpec& spec, const ConfigNode& s) {
  return std::make_unique<FiniteHorizonLqr>(MakeSetup(s, spec));
}

std::unique_ptr<Controller> MakeLinearMpc(const ControlLoopSpec& spec, const ConfigNode& s) {
  LinearMpcSettings m;
  m.slack_quadratic_weight = s.Get<double>("slack_quadratic_weight", m.slack_quadratic_weight);
  m.slack_linear_weight = s.Get<double>("slack_linear_weight", m.slack_linear_weight);
  m.qp = ParseQpSettings(s);
  return std::make_unique<LinearMpc>(MakeSetup(s, spec), m);
}

/// Observers and learners step once per call: their model must be the one-period model.
void RequirePeriodSteps(const ControlLoopSpec& spec, const ConfigNode& s, const char* who) {
  if (spec.period > 0.0 && std::abs(spec.period - spec.dt) > 1e-12) {
    s.Child("step_s").Fail(std::string(who) +
                           " steps once per control period: step_s must equal the period");
  }
}

std::unique_ptr<Controller> MakeL1(const ControlLoopSpec& spec, const ConfigNode& s) {
  RequirePeriodSteps(spec, s, "l1_adaptive");
  const ConfigNode nominal = s.Child("nominal");
  auto inner = ControllerRegistry::Instance().Create(nominal.Get<std::string>("type"), spec,
                                                     nominal.Child("settings"));
  L1AdaptiveSettings l;
  l.model = spec.model;
  l.x_nominal = spec.x_nominal;
  l.u_nominal = spec.u_nominal;
  l.dt = spec.dt;
  l.predictor_pole = s.Get<double>("predictor_pole", l.predictor_pole);
  l.cutoff_hz = s.Get<double>("cutoff_hz", l.cutoff_hz);
  l.observer_gain = s.Get<double>("observer_gain", l.observer_gain);
  if (!(l.observer_gain >= 0.0 && l.observer_gain < 2.0)) {
    s.Child("observer_gain").Fail("expected a gain in [0, 2) (0: the piecewise-constant law)");
  }
  l.input_lower = spec.input_lower;
  l.input_upper = spec.input_upper;
  return std::make_unique<L1AdaptiveAugmentation>(std::move(inner), l);
}

BackgroundWorkerSettings ParseWorker(const ConfigNode& s) {
  BackgroundWorkerSettings w;
  w.mode = WorkerMode::kDeterministic;  // reproducible runs by default
  if (!s.Has("worker")) return w;
  const ConfigNode n = s.Child("worker");
  const std::string mode = n.Get<std::string>("mode", "deterministic");
  if (mode == "thread") {
    w.mode = WorkerMode::kThread;
  } else if (mode != "deterministic") {
    n.Child("mode").Fail("expected 'thread' or 'deterministic', got '" + mode + "'");
  }
  w.latency_s = n.Get<double>("latency_s", w.latency_s);
  return w;
}

/// The loop's nonlinear 12-state quadrotor model, which NLP-based controllers need.
const Quadrotor& FullQuadrotorModel(const ControlLoopSpec& spec, const ConfigNode& s,
                                    const char* who) {
  const auto* model = std::any_cast<Quadrotor>(&spec.nonlinear_model);
  if (model == nullptr) {
    s.Fail(std::string(who) +
           " needs the 12-state quadrotor loop (control.structure: single), got model '" +
           spec.model_name + "'");
  }
  return *model;
}

std::unique_ptr<Controller> MakeNpe(const ControlLoopSpec& spec, const ConfigNode& s) {
  const Quadrotor& model = FullQuadrotorModel(spec, s, "npe");
  NpeSettings n;
  n.epsilon = s.Get<double>("epsilon", n.epsilon);
  n.delta = s.Get<double>("delta", n.delta);
  n.dual_tolerance = s.Get<double>("dual_tolerance", n.dual_tolerance);
  n.primal_tolerance = s.Get<double>("primal_tolerance", n.primal_tolerance);
  n.table_capacity = s.Get<int>("table_capacity", n.table_capacity);
  n.intermediate_horizon = s.Get<int>("intermediate_horizon", n.intermediate_horizon);
  n.intermediate.slack_quadratic_weight =
      s.Get<double>("slack_quadratic_weight", n.intermediate.slack_quadratic_weight);
  n.intermediate.slack_linear_weight =
      s.Get<double>("slack_linear_weight", n.intermediate.slack_linear_weight);
  if (s.Has("nlp")) {
    const ConfigNode nlp = s.Child("nlp");
    n.nlp.max_iterations = nlp.Get<int>("max_iterations", n.nlp.max_iterations);
    n.nlp.stationarity_tolerance =
        nlp.Get<double>("stationarity_tolerance", n.nlp.stationarity_tolerance);
  }
  n.worker = ParseWorker(s);
  return std::make_unique<Npe<Quadrotor>>(model, ParseMpcProblem(s, spec), spec.u_nominal,
                                          spec.x_nominal, spec.u_nominal, n);
}

std::unique_ptr<Controller> MakeOnlineNmpc(const ControlLoopSpec& spec, const ConfigNode& s) {
  const Quadrotor& model = FullQuadrotorModel(spec, s, "online_nmpc");
  NlpSettings n;
  n.max_iterations = s.Get<int>("max_iterations", n.max_iterations);
  n.stationarity_tolerance = s.Get<double>("stationarity_tolerance", n.stationarity_tolerance);
  return std::make_unique<OnlineNmpc<Quadrotor>>(model, ParseMpcProblem(s, spec), spec.u_nominal,
                                                 n);
}

/// An EPC from its settings; `online` (R-MPC) has no database: every step solves the soft QP
/// over the whole horizon, so the database keys are refused.
std::unique_ptr<Epc> MakePlainEpc(const ControlLoopSpec& spec, const ConfigNode& s,
                                  bool online = false) {
  EpcSetup setup;
  setup.model_name = spec.model_name;
  setup.problem = ParseMpcProblem(s, spec);
  setup.model = spec.model;
  setup.x_nominal = spec.x_nominal;
  setup.u_nominal = spec.u_nominal;
  EpcSettings e;
  e.max_table_size = s.Get<int>("max_table_size", e.max_table_size);
  e.intermediate_horizon = s.Get<int>("intermediate_horizon", e.intermediate_horizon);
  e.slack_quadratic_weight = s.Get<double>("slack_quadratic_weight", e.slack_quadratic_weight);
  e.slack_linear_weight = s.Get<double>("slack_linear_weight", e.slack_linear_weight);
  e.learn = s.Get<bool>("learn", e.learn);
  e.shifted_candidate = s.Get<bool>("shifted_candidate", e.shifted_candidate);
  if (s.Has("search_order")) {
    const ConfigNode order = s.Child("search_order");
    try {
      e.search_order = ParseSearchOrder(order.As<std::string>());
    } catch (const std::invalid_argument& err) {
      order.Fail(err.what());
    }
  }
  e.optimum_map = s.Get<bool>("optimum_map", e.optimum_map);
  e.kkt.primal_tolerance = s.Get<double>("primal_tolerance", e.kkt.primal_tolerance);
  e.kkt.dual_tolerance = s.Get<double>("dual_tolerance", e.kkt.dual_tolerance);
  e.worker = ParseWorker(s);
  e.qp = ParseQpSettings(s);
  if (online) {
    for (const char* key : {"intermediate_horizon", "learn", "max_table_size", "learner"}) {
      if (s.Has(key)) {
        s.Child(key).Fail("robust_mpc solves its QP online: it takes no " + std::string(key));
      }
    }
    e.intermediate_horizon = setup.problem.horizon;
    e.learn = false;
    e.max_table_size = 1;
  }
  return std::make_unique<Epc>(setup, e);
}

std::unique_ptr<Controller> MakeEpc(const ControlLoopSpec& spec, const ConfigNode& s) {
  auto epc = MakePlainEpc(spec, s);
  if (!s.Has("learner")) return epc;
  AdaptiveEpcSettings a;
  auto estimator = ParseLearnerBlock(spec, s, &a);
  return std::make_unique<AdaptiveEpc>(std::move(epc), std::move(estimator), a);
}

/// The tube of Robust EPC (Sect. 5.1.2) and its baselines (Figs. 5.11, 5.12).
TubeSettings ParseTube(const ControlLoopSpec& spec, const ConfigNode& s, const MpcProblem& p) {
  TubeSettings t;
  const int n = static_cast<int>(spec.x_nominal.size());
  const int m = static_cast<int>(spec.u_nominal.size());
  const std::string type = s.Get<std::string>("tube", ToString(t.type));
  try {
    t.type = ParseTubeType(type);
  } catch (const std::invalid_argument& e) {
    s.Child("tube").Fail(e.what());
  }
  t.alpha = s.Get<double>("alpha", t.alpha);
  t.chi_square_dof = s.Get<int>("chi_square_dof", t.chi_square_dof);
  t.reuse_tolerance = s.Get<double>("reuse_tolerance", t.reuse_tolerance);
  t.split_groups = s.Get<bool>("split_groups", t.split_groups);
  if (s.Has("input_margin")) {
    const ConfigNode margin = s.Child("input_margin");
    if (t.type != TubeType::kBelief)
      margin.Fail("applies only to the belief tube ('tube: belief')");
    try {
      t.input_margin = ParseInputMargin(margin.As<std::string>());
    } catch (const std::invalid_argument& e) {
      margin.Fail(e.what());
    }
  }
  if (s.Has("process_noise_std")) t.process_noise_std = s.GetVector("process_noise_std", n);
  if (t.type == TubeType::kFixed) {
    t.fixed_state_delta = s.GetVector("fixed_state_delta", p.num_bounded_states());
    t.fixed_input_delta = s.GetVector("fixed_input_delta", m);
  }
  try {
    t.Validate(n, m, p.num_bounded_states());
  } catch (const std::invalid_argument& e) {
    s.Fail(e.what());
  }
  return t;
}

/// The learner's uncertainty in the process noise (Sect. 7.2): `learned_process_noise: true`
/// (default false, the thesis's fixed W) needs the `learner` block that feeds it, and
/// `learned_noise_max_std` (a number, or one per state; .inf: no cap) defaults to the learner's
/// gate thresholds (an element above its threshold is gated upstream).
void ParseLearnedNoise(const ControlLoopSpec& spec, const ConfigNode& s,
                       const PerturbationEstimator* estimator, RobustEpcSettings* r) {
  const int n = static_cast<int>(spec.x_nominal.size());
  r->learned_process_noise = s.Get<bool>("learned_process_noise", false);
  if (r->learned_process_noise && estimator == nullptr) {
    s.Child("learned_process_noise")
        .Fail("the learned process noise needs a 'learner' block to feed it");
  }
  if (s.Has("learned_noise_max_std")) {
    const ConfigNode cap = s.Child("learned_noise_max_std");
    if (!r->learned_process_noise) {
      cap.Fail("applies only with 'learned_process_noise: true'");
    }
    if (cap.IsScalar()) {
      r->learned_noise_max_std = cap.As<double>();
    } else {
      r->learned_noise_max_stds = cap.AsVector(n);
    }
    try {
      r->Validate(n);
    } catch (const std::invalid_argument& e) {
      cap.Fail(e.what());
    }
  } else if (r->learned_process_noise) {
    const PerturbationEstimatorSettings& g = estimator->settings();
    if (g.gate_thresholds.size() == n) {
      r->learned_noise_max_stds = g.gate_thresholds;
    } else {
      r->learned_noise_max_std = g.gate_threshold;
    }
  }
}

std::unique_ptr<Controller> MakeRobust(const ControlLoopSpec& spec, const ConfigNode& s,
                                       bool online) {
  auto epc = MakePlainEpc(spec, s, online);
  RobustEpcSettings r;
  r.online = online;
  r.tube = ParseTube(spec, s, epc->setup().problem);
  const bool learner = s.Has("learner");
  std::unique_ptr<PerturbationEstimator> estimator;
  AdaptiveEpcSettings a;
  if (learner) estimator = ParseLearnerBlock(spec, s, &a);
  ParseLearnedNoise(spec, s, estimator.get(), &r);
  auto robust = std::make_unique<RobustEpc>(std::move(epc), r);
  if (!learner) return robust;
  return std::make_unique<AdaptiveEpc>(std::move(robust), std::move(estimator), a);
}

std::unique_ptr<Controller> MakeRobustEpc(const ControlLoopSpec& spec, const ConfigNode& s) {
  return MakeRobust(spec, s, false);
}

/// R-MPC (Sect. 5.2.2): the soft-constrained robust QP solved online every step, on the same
/// tube; the database machinery is off (its intermediate horizon is the whole horizon).
std::unique_ptr<Controller> MakeRobustMpc(const ControlLoopSpec& spec, const ConfigNode& s) {
  return MakeRobust(spec, s, true);
}

}  // namespace

std::unique_ptr<PerturbationEstimator> ParseLearnerBlock(const ControlLoopSpec& spec,
                                                         const ConfigNode& s,
                                                         AdaptiveEpcSettings* adaptive) {
  RequirePeriodSteps(spec, s, "the model learner");
  // Model adaptation (Sect. 4.1.1): EPC-LWPR, EPC-ISSGPR or EPC-Luenberger.
  const ConfigNode learner = s.Child("learner");
  const bool context = learner.Get<bool>("context", false);
  if (context && spec.context_names.empty()) {
    learner.Child("context").Fail("this loop passes no context to its controller");
  }
  const int context_size = context ? static_cast<int>(spec.context_names.size()) : 0;
  const LearnerConfig learning =
      ParseLearnerConfig(learner, static_cast<int>(spec.x_nominal.size()),
                         static_cast<int>(spec.u_nominal.size()), spec.dt, context_size);
  adaptive->compensate = learning.compensate;
  adaptive->query = learning.query;
  adaptive->along_horizon = learning.along_horizon;
  adaptive->context_size = context_size;
  return MakePerturbationEstimator(learning);
}

MpcProblem ParseMpcProblem(const ConfigNode& s, const ControlLoopSpec& spec) {
  const int n = static_cast<int>(spec.x_nominal.size());
  const int m = static_cast<int>(spec.u_nominal.size());
  const int horizon = s.Get<int>("horizon", 15);
  if (horizon < 1 || horizon > kMaxHorizon) {
    s.Child("horizon").Fail("expected a horizon in [1, " + std::to_string(kMaxHorizon) + "], got " +
                            std::to_string(horizon));
  }
  const Eigen::MatrixXd Q = s.Child("Q").AsMatrix(n, n);
  const Eigen::MatrixXd R = s.Child("R").AsMatrix(m, m);
  // `Qf: dare`: the infinite-horizon cost-to-go, so that every horizon gives the same LQR gain
  // (Sect. 5.2.2: the N = 25 Robust EPC and its N = 10 intermediate controller share one gain).
  const bool dare = s.Has("Qf") && s.Child("Qf").IsScalar();
  if (dare && s.Get<std::string>("Qf") != "dare") {
    s.Child("Qf").Fail("expected a matrix, a list of diagonal entries or 'dare'");
  }
  const Eigen::MatrixXd Qf = dare          ? DareCostToGo(spec.model, Q, R, s.Child("Qf"))
                             : s.Has("Qf") ? s.Child("Qf").AsMatrix(n, n)
                                           : Q;
  MpcProblem p = MpcProblem::Uniform(horizon, spec.dt, Q, R, Qf);
  p.state_size = n;
  p.input_size = m;
  p.track_input_reference = s.Get<bool>("track_reference_input", false);
  Eigen::VectorXd lo = spec.input_lower, hi = spec.input_upper;
  if (s.Has("input_bounds")) {
    const ConfigNode b = s.Child("input_bounds");
    lo = b.GetVector("lower", m);
    hi = b.GetVector("upper", m);
    // Bounds wider than the actuators would let the MPC plan with commands the plant clips.
    for (int i = 0; i < m; ++i) {
      if (lo(i) < spec.input_lower(i) - 1e-12 || hi(i) > spec.input_upper(i) + 1e-12) {
        std::ostringstream msg;
        msg << "input " << i << " bounds [" << lo(i) << ", " << hi(i)
            << "] are wider than the actuators' [" << spec.input_lower(i) << ", "
            << spec.input_upper(i) << "]";
        b.Fail(msg.str());
      }
    }
  }
  p.SetInputBounds(lo, hi);
  if (s.Has("state_bounds")) {
    const ConfigNode b = s.Child("state_bounds");
    std::vector<int> idx;
    Eigen::VectorXd sl(static_cast<Eigen::Index>(b.size())),
        su(static_cast<Eigen::Index>(b.size()));
    for (std::size_t i = 0; i < b.size(); ++i) {
      const ConfigNode e = b.Element(i);
      const int index = e.Get<int>("index");
      if (index < 0 || index >= n) {
        e.Child("index").Fail("expected a state index in [0, " + std::to_string(n) + ")");
      }
      idx.push_back(index);
      sl(static_cast<Eigen::Index>(i)) =
          e.Get<double>("lower", -std::numeric_limits<double>::infinity());
      su(static_cast<Eigen::Index>(i)) =
          e.Get<double>("upper", std::numeric_limits<double>::infinity());
    }
    p.SetStateBounds(idx, sl, su);
  }
  try {
    p.Validate();
  } catch (const std::invalid_argument& e) {
    s.Fail(e.what());
  }
  return p;
}

ControllerRegistry::ControllerRegistry() {
  Register("pd",
           "static gain u = u* + K (r_1 - x), saturated; K given or the finite-horizon LQR's "
           "first-step gain (gains: lqr)",
           MakePd);
  Register("lqr", "finite-horizon LQR (unconstrained MPC) about the nominal point", MakeLqr);
  Register("linear_mpc", "linear MPC: soft state, hard input constraints (3.12)-(3.13)",
           MakeLinearMpc);
  Register("l1_adaptive", "L1 adaptive augmentation of a nominal controller", MakeL1);
  Register("epc",
           "experience-driven predictive control (Alg. 4.1); `learner:` adds model adaptation",
           MakeEpc);
  Register("robust_epc",
           "Robust EPC (Alg. 5.1): chance-constrained tube from the estimator's covariance "
           "(tube: belief | fixed | set_propagation)",
           MakeRobustEpc);
  Register("robust_mpc",
           "R-MPC (Sect. 5.2.2): the soft-constrained robust QP on the same tube, solved online",
           MakeRobustMpc);
  Register("online_nmpc", "NMPC: the NLP (3.1) by SQP every step (12-state quadrotor)",
           MakeOnlineNmpc);
  Register("npe", "nonlinear partial enumeration (Alg. 3.1/3.2) on the 12-state quadrotor",
           MakeNpe);
  RegisterExplicit(*this);
}

ControllerRegistry& ControllerRegistry::Instance() {
  static ControllerRegistry registry;
  return registry;
}

void ControllerRegistry::Register(const std::string& name, const std::string& description,
                                  ControllerFactory factory) {
  for (auto& [n, e] : entries_) {
    if (n == name) {
      e = Entry{description, std::move(factory)};
      return;
    }
  }
  entries_.emplace_back(name, Entry{description, std::move(factory)});
}

std::unique_ptr<Controller> ControllerRegistry::Create(const std::string& name,
                                                       const ControlLoopSpec& spec,
                                                       const ConfigNode& settings) const {
  for (const auto& [n, e] : entries_) {
    if (n != name) continue;
    try {
      return e.factory(spec, settings);
    } catch (const ConfigError&) {
      throw;
    } catch (const std::invalid_argument& ex) {
      settings.Fail(ex.what());
    }
  }
  std::string known;
  for (const auto& [n, e] : List()) known += (known.empty() ? "" : ", ") + n;
  settings.Fail("unknown controller '" + name + "' (known: " + known + ")");
}

std::vector<std::pair<std::string, std::string>> ControllerRegistry::List() const {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [n, e] : entries_) out.emplace_back(n, e.description);
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace epc
