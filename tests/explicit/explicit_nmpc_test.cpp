// Alg. 6.1 and 6.2 on the pendulum (Sect. 6.2.1): the database's laws are the QP's solutions, the
// orderings change only the search's cost, the budget bounds the search, builds are reproducible.
#include "epc/controllers/explicit/explicit_nmpc.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "epc/controllers/baselines/linear_mpc.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/planning/cl_rrt.hpp"
#include "epc/planning/flat_segment.hpp"
#include "epc/qp/dense_qp_solver.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc/traj/shapes.hpp"

namespace epc {
namespace {

const char* kSettings =
    "{horizon: 10, step_s: 0.02, Q: [200, 2], R: [0.2], input_bounds: {lower: [-2.0], upper: "
    "[2.0]}, state_bounds: [{index: 1, lower: -1.0, upper: 1.0}]}";

/// The pendulum loop of ch6_pendulum: 200 Hz, 20 ms prediction steps, relinearized each step.
struct PendulumLoop {
  ControlLoopSpec spec;
  MpcProblem problem;
  PendulumLoop() {
    const ConfigNode plant = ConfigNode::LoadString("{type: pendulum}", "test");
    const ConfigNode metrics = ConfigNode::LoadString("{}", "test");
    const PlantSetup setup =
        PlantRegistry::Instance().Create(PlantContext{plant, nullptr, metrics, 1});
    spec = setup.loop_spec(0.02);
    spec.period = 0.005;
    spec.relinearize = true;
    spec.linearize = setup.linearize;
    spec.flat_reference = setup.reference;
    spec.flat_channels = {0};
    problem = ParseMpcProblem(ConfigNode::LoadString(kSettings, "test"), spec);
  }
  ClRrtProblem Problem() const {
    ClRrtProblem p;
    p.model_name = spec.model_name;
    p.spec = spec;
    p.period = spec.period;
    p.relinearize = true;
    p.problem = problem;
    return p;
  }
  static ClRrtSettings Build(long covered, int threads) {
    ClRrtSettings s;
    s.sample_lower = Eigen::Vector3d(-0.8, 0, 0);
    s.sample_upper = Eigen::Vector3d(0.8, 0, 0);
    s.max_speed = 1.2;
    s.max_acceleration = 4.0;
    s.segment_duration_s = 3.7;
    s.consecutive_covered = covered;
    s.threads = threads;
    return s;
  }
  EpcSetup Setup() const {
    return EpcSetup{spec.model_name, problem, spec.model, spec.x_nominal, spec.u_nominal};
  }
  std::unique_ptr<ExplicitNmpc> Controller(const ExplicitDatabase& db,
                                           ExplicitNmpcSettings settings = {}) const {
    auto safety = std::make_unique<FiniteHorizonLqr>(
        LinearMpcSetup{problem, spec.model, spec.x_nominal, spec.u_nominal});
    return std::make_unique<ExplicitNmpc>(Setup(), db, std::move(safety), settings);
  }
};

const ExplicitDatabase& SharedDatabase() {
  static const ExplicitDatabase db = [] {
    const PendulumLoop loop;
    return BuildExplicitDatabase(loop.Problem(), PendulumLoop::Build(3000, 2));
  }();
  return db;
}

TEST(ClRrt, ABuildDependsOnTheSeedAndThreadCountOnly) {
  const PendulumLoop loop;
  const ExplicitDatabase a = BuildExplicitDatabase(loop.Problem(), PendulumLoop::Build(1500, 2));
  const ExplicitDatabase b = BuildExplicitDatabase(loop.Problem(), PendulumLoop::Build(1500, 2));
  ASSERT_EQ(a.size(), b.size());
  EXPECT_GT(a.size(), 3);
  for (int i = 0; i < a.size(); ++i) EXPECT_EQ(a.active_set(i), b.active_set(i));
  for (int from = -1; from < a.size(); ++from) {
    EXPECT_EQ(a.Successors(from), b.Successors(from));
    EXPECT_EQ(a.outgoing(from), b.outgoing(from));
  }
  EXPECT_EQ(a.stats().steps, b.stats().steps);
  // The growth curve rises, and the build ended on M covered steps in a row.
  for (std::size_t i = 1; i < a.stats().growth.size(); ++i) {
    EXPECT_GT(a.stats().growth[i].second, a.stats().growth[i - 1].second);
    EXPECT_GT(a.stats().growth[i].first, a.stats().growth[i - 1].first);
  }
  EXPECT_GE(a.total_transitions(), 1500);
  const ExplicitDatabase one = BuildExplicitDatabase(loop.Problem(), PendulumLoop::Build(1500, 1));
  EXPECT_GT(one.size(), 3);
}

// Sect. 6.1.2 draws the references from X^N: segments faster than the rate bound end early; slower
// ones never do.
TEST(ClRrt, ABranchEndsWhereItsReferenceLeavesTheStateConstraints) {
  const PendulumLoop loop;
  ClRrtSettings slow = PendulumLoop::Build(1500, 2);
  slow.max_speed = 0.9;  // below the angular-rate bound of 1 rad/s
  const ExplicitDatabase inside = BuildExplicitDatabase(loop.Problem(), slow);
  EXPECT_EQ(inside.stats().truncated_branches, 0);
  const ExplicitDatabase fast = BuildExplicitDatabase(loop.Problem(), PendulumLoop::Build(1500, 2));
  EXPECT_GT(fast.stats().truncated_branches, 0);
  EXPECT_LT(fast.stats().truncated_branches, fast.stats().branches);
  // Held over the window (a cascade's inner loop), the reference has zero rate: the same fast
  // segments never leave the rate bound.
  ClRrtProblem held = loop.Problem();
  held.spec.reference_hold = true;
  const ExplicitDatabase setpoints = BuildExplicitDatabase(held, PendulumLoop::Build(1500, 2));
  EXPECT_EQ(setpoints.stats().truncated_branches, 0);
  EXPECT_GT(setpoints.size(), 0);
  const std::filesystem::path dir = std::filesystem::path(EPC_BINARY_DIR) / "explicit_tests";
  std::filesystem::create_directories(dir);
  fast.Save((dir / "truncated.json").string());
  const ExplicitDatabase back = ExplicitDatabase::Load((dir / "truncated.json").string());
  EXPECT_EQ(back.stats().truncated_branches, fast.stats().truncated_branches);
}

TEST(ExplicitNmpc, AHitIsTheQpSolutionAlongHeldOutTrajectories) {
  const PendulumLoop loop;
  auto c = loop.Controller(SharedDatabase());
  // A trajectory the build never saw, flown on the nominal model; each step's QP solved apart.
  RandomTrajectorySettings rs;
  rs.duration = 60.0;
  rs.max_speed = 1.2;
  rs.max_acceleration = 4.0;
  rs.box = Eigen::AlignedBox3d(Eigen::Vector3d(-0.8, 0, 0), Eigen::Vector3d(0.8, 0, 0));
  rs.min_spacing = 0.2;
  rs.max_spacing = 1.2;
  rs.seed = 99;
  const MinimumSnapSpline traj = MakeRandomSmoothTrajectory(rs);
  CondensedQpBuilder builder(loop.problem);
  DenseQpSolver solver(loop.problem.num_variables(), loop.problem.num_state_rows());
  AffineModel model;
  MpcStepData data;
  data.model = &model;
  data.x_nominal = loop.spec.x_nominal;
  data.u_nominal = loop.spec.u_nominal;
  data.u_compensation = Eigen::VectorXd::Zero(1);
  CondensedQp qp;
  ControllerInput in;
  in.x = Eigen::Vector2d(traj.Evaluate(0).position.x(), 0.0);
  in.reference = Eigen::MatrixXd::Zero(2, 10);
  Eigen::MatrixXd unused(1, 10);
  Eigen::VectorXd u = loop.spec.u_nominal, next(2);
  int hits = 0, steps = 10000;
  double worst = 0.0;
  for (int k = 0; k < steps; ++k) {
    const double t = k * loop.spec.period;
    for (int j = 0; j < 10; ++j) {
      loop.spec.flat_reference(traj.Evaluate(t + (j + 1) * 0.02), in.reference.col(j),
                               unused.col(j));
    }
    in.time = t;
    loop.spec.linearize(in.x, u, 0.02, &model);
    c->SetModel(model);
    const ControllerOutput& out = c->Compute(in);
    if (out.status == ControllerStatus::kOk) {
      ++hits;
      data.x0 = in.x;
      data.reference = in.reference;
      builder.Build(data, &qp);
      const QpResult& r = solver.Solve(qp.H, qp.h, qp.SB, qp.state_lower, qp.state_upper,
                                       qp.input_lower, qp.input_upper);
      ASSERT_EQ(r.status, QpStatus::kSolved);
      worst = std::max(worst, (r.z - c->last_solution()).lpNorm<Eigen::Infinity>() /
                                  (1.0 + r.z.lpNorm<Eigen::Infinity>()));
    }
    u = out.u;
    loop.spec.simulate(in.x, u, loop.spec.period, &next);
    in.x = next;
  }
  EXPECT_LT(worst, 1e-8);
  EXPECT_GT(hits, steps * 95 / 100) << "coverage of a held-out trajectory";
}

// Per-step offsets (as Epc::SetStepOffsets): with equal columns the same commands as SetOffset,
// bit for bit; with columns differing along the horizon a hit is the QP with those offsets.
TEST(ExplicitNmpc, StepOffsetsKeepTheLawsAndEqualColumnsAreSetOffset) {
  const PendulumLoop loop;
  auto one = loop.Controller(SharedDatabase());
  auto per_step = loop.Controller(SharedDatabase());
  auto varying = loop.Controller(SharedDatabase());
  CondensedQpBuilder builder(loop.problem);
  DenseQpSolver solver(loop.problem.num_variables(), loop.problem.num_state_rows());
  AffineModel model;
  MpcStepData data;
  data.model = &model;
  data.x_nominal = loop.spec.x_nominal;
  data.u_nominal = loop.spec.u_nominal;
  CondensedQp qp;
  ControllerInput in;
  in.x = Eigen::Vector2d::Zero();
  in.reference = Eigen::MatrixXd::Zero(2, 10);
  Eigen::VectorXd u = loop.spec.u_nominal, next(2);
  Eigen::MatrixXd C(2, 10), U(1, 10);
  int hits = 0;
  double worst = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const double t = k * 0.005;
    for (int j = 0; j < 10; ++j) {
      const double tj = t + (j + 1) * 0.02;
      in.reference.col(j) << 0.7 * std::sin(1.3 * tj), 0.7 * 1.3 * std::cos(1.3 * tj);
    }
    in.time = t;
    loop.spec.linearize(in.x, u, 0.02, &model);
    const Eigen::VectorXd c = model.c + Eigen::Vector2d(0.0, 1e-3 * std::sin(0.01 * k));
    const Eigen::VectorXd u_p = Eigen::VectorXd::Constant(1, 0.01 * std::cos(0.02 * k));
    for (int j = 0; j < 10; ++j) {
      C.col(j) = c + Eigen::Vector2d(0.0, 2e-4 * (j - 5));
      U(0, j) = u_p(0) * (1.0 - 0.05 * j);
    }
    for (auto* ctrl : {one.get(), per_step.get(), varying.get()}) ctrl->SetModel(model);
    one->SetOffset(c, u_p);
    per_step->SetStepOffsets(c.replicate(1, 10), u_p.replicate(1, 10));
    varying->SetStepOffsets(C, U);
    const ControllerOutput a = one->Compute(in);
    const ControllerOutput b = per_step->Compute(in);
    const ControllerOutput v = varying->Compute(in);
    ASSERT_EQ(a.status, b.status) << "step " << k;
    ASSERT_EQ(a.controller_index, b.controller_index) << "step " << k;
    ASSERT_EQ(a.u, b.u) << "step " << k;
    if (v.status == ControllerStatus::kOk) {
      ++hits;
      data.x0 = in.x;
      data.reference = in.reference;
      data.step_offsets = C;
      data.step_compensation = U;
      builder.Build(data, &qp);
      const QpResult& r = solver.Solve(qp.H, qp.h, qp.SB, qp.state_lower, qp.state_upper,
                                       qp.input_lower, qp.input_upper);
      ASSERT_EQ(r.status, QpStatus::kSolved);
      worst = std::max(worst, (r.z - varying->last_solution()).lpNorm<Eigen::Infinity>() /
                                  (1.0 + r.z.lpNorm<Eigen::Infinity>()));
    }
    u = a.u;
    loop.spec.simulate(in.x, u, 0.005, &next);
    in.x = next;
  }
  EXPECT_GT(hits, 1500);
  EXPECT_LT(worst, 1e-8);
  EXPECT_THROW(varying->SetStepOffsets(Eigen::MatrixXd::Zero(2, 9), U), std::invalid_argument);
  EXPECT_THROW(varying->SetStepOffsets(C, Eigen::MatrixXd::Zero(2, 10)), std::invalid_argument);
}

TEST(ExplicitNmpc, OrderingsChangeTheCostOfTheSearchNotTheLaw) {
  const PendulumLoop loop;
  ExplicitNmpcSettings simple, markov, simplified;
  simple.ordering = ExplicitOrdering::kSimple;
  markov.ordering = ExplicitOrdering::kMarkov;
  simplified.ordering = ExplicitOrdering::kMarkovSimplified;
  std::vector<std::unique_ptr<ExplicitNmpc>> c;
  for (const auto& s : {simple, markov, simplified})
    c.push_back(loop.Controller(SharedDatabase(), s));
  ControllerInput in;
  in.x = Eigen::Vector2d::Zero();
  in.reference = Eigen::MatrixXd::Zero(2, 10);
  AffineModel model;
  Eigen::VectorXd u = loop.spec.u_nominal, next(2);
  int both = 0;
  for (int k = 0; k < 4000; ++k) {
    const double t = k * 0.005;
    for (int j = 0; j < 10; ++j) {
      const double tj = t + (j + 1) * 0.02;
      in.reference.col(j) << 0.7 * std::sin(1.3 * tj), 0.7 * 1.3 * std::cos(1.3 * tj);
    }
    in.time = t;
    loop.spec.linearize(in.x, u, 0.02, &model);
    Eigen::VectorXd cmd[3];
    bool hit[3];
    for (int i = 0; i < 3; ++i) {
      c[i]->SetModel(model);
      const ControllerOutput& o = c[i]->Compute(in);
      cmd[i] = o.u;
      hit[i] = o.status == ControllerStatus::kOk;
    }
    for (int i = 1; i < 3; ++i) {
      if (hit[0] && hit[i]) {
        ++both;
        EXPECT_NEAR(cmd[i](0), cmd[0](0), 1e-9) << "step " << k;
      }
    }
    u = cmd[1];
    loop.spec.simulate(in.x, u, 0.005, &next);
    in.x = next;
  }
  EXPECT_GT(both, 4000);
  // Which order is cheaper depends on the trajectory (Table 6.2 is a scenario finding); both
  // start from the previous controller, so a smooth reference costs a few candidates per step.
  for (const auto& ci : c) {
    EXPECT_LT(ci->totals().candidates, 4 * ci->totals().queries)
        << ToString(ci->settings().ordering);
  }
}

TEST(ExplicitNmpc, TheBudgetBoundsTheSearchAndHandsOverToTheSafetyController) {
  const PendulumLoop loop;
  for (ExplicitOrdering ordering :
       {ExplicitOrdering::kMarkov, ExplicitOrdering::kMarkovSimplified}) {
    SCOPED_TRACE(ToString(ordering));
    ExplicitNmpcSettings s;
    s.ordering = ordering;
    s.max_candidates = 2;
    auto c = loop.Controller(SharedDatabase(), s);
    ControllerInput in;
    in.reference = Eigen::MatrixXd::Zero(2, 10);
    AffineModel model;
    int safety = 0;
    for (int k = 0; k < 400; ++k) {
      // States all over the box: the previous controller's successors rarely fit.
      in.x = Eigen::Vector2d(0.8 * std::sin(0.37 * k), 1.2 * std::cos(0.91 * k));
      in.reference.row(0).setConstant(0.6 * std::cos(0.23 * k));
      in.time = k * 0.005;
      loop.spec.linearize(in.x, loop.spec.u_nominal, 0.02, &model);
      c->SetModel(model);
      const ControllerOutput& o = c->Compute(in);
      EXPECT_LE(c->last_step().candidates, 2);
      EXPECT_EQ(o.candidates, c->last_step().candidates);
      if (o.status != ControllerStatus::kOk) {
        ++safety;
        EXPECT_EQ(o.controller_index, -1);
      }
      EXPECT_TRUE(o.u.allFinite());
      EXPECT_LE(std::abs(o.u(0)), 2.0 + 1e-12);
    }
    EXPECT_GT(safety, 0);
    EXPECT_EQ(c->totals().safety_calls, safety);
  }
}

// States all over the box with a jumping reference: the previous controller's successors
// rarely fit (step k of a deterministic sequence).
void ScatteredQuery(const PendulumLoop& loop, int k, ControllerInput* in, AffineModel* model) {
  in->x = Eigen::Vector2d(0.8 * std::sin(0.37 * k), 1.2 * std::cos(0.91 * k));
  in->reference = Eigen::MatrixXd::Zero(2, 10);
  in->reference.row(0).setConstant(0.6 * std::cos(0.23 * k));
  in->time = k * 0.005;
  loop.spec.linearize(in->x, loop.spec.u_nominal, 0.02, model);
}

// The baseline of Sect. 6.1.4 (controller utility): every query walks the build's usage order
// from its start, so a hit costs its rank there, also when it is the previous controller.
TEST(ExplicitNmpc, TheUsageOrderTriesEntriesByImportanceNotThePreviousFirst) {
  const PendulumLoop loop;
  ExplicitNmpcSettings usage, simple;
  usage.ordering = ExplicitOrdering::kUsage;
  simple.ordering = ExplicitOrdering::kSimple;
  auto c = loop.Controller(SharedDatabase(), usage);
  auto recent = loop.Controller(SharedDatabase(), simple);
  const std::vector<int> order = SharedDatabase().usage_order();
  std::vector<int> rank(order.size());
  for (std::size_t i = 0; i < order.size(); ++i) rank[order[i]] = static_cast<int>(i);
  EXPECT_EQ(c->Footprint().successor_bytes, 0);
  ControllerInput in;
  AffineModel model;
  int repeats_beyond_first = 0;
  for (int k = 0; k < 600; ++k) {
    ScatteredQuery(loop, k / 3, &in, &model);  // each query three times in a row
    c->SetModel(model);
    recent->SetModel(model);
    const ControllerOutput& o = c->Compute(in);
    const ControllerOutput& r = recent->Compute(in);
    if (o.status != ControllerStatus::kOk) {
      EXPECT_EQ(c->last_step().candidates, SharedDatabase().size());  // the whole order, no hit
      continue;
    }
    const int hit = c->last_step().hit;
    EXPECT_EQ(c->last_step().candidates, rank[hit] + 1) << "step " << k;
    if (hit == c->last_step().previous && rank[hit] > 0) {
      ++repeats_beyond_first;
      // The recency order finds the same repeated law first.
      ASSERT_EQ(r.status, ControllerStatus::kOk);
      EXPECT_EQ(recent->last_step().candidates, 1) << "step " << k;
    }
  }
  EXPECT_GT(repeats_beyond_first, 50);
}

// Alg. 6.2 on the simplified chain as Sect. 6.2.2 defines it: only Omega_{j*} (the successors
// covering rho), then the safety controller, even where another stored law fits.
TEST(ExplicitNmpc, TheSimplifiedChainWithoutBudgetGoesToSafetyOutsideTheKeptSuccessors) {
  const PendulumLoop loop;
  ExplicitNmpcSettings chain, full;
  chain.ordering = ExplicitOrdering::kMarkovSimplified;
  chain.max_candidates = 0;
  full.ordering = ExplicitOrdering::kUsage;  // any full search: does some stored law fit?
  auto c = loop.Controller(SharedDatabase(), chain);
  auto any = loop.Controller(SharedDatabase(), full);
  ControllerInput in;
  AffineModel model;
  int stored_law_skipped = 0;
  for (int k = 0; k < 400; ++k) {
    ScatteredQuery(loop, k, &in, &model);
    c->SetModel(model);
    any->SetModel(model);
    const ControllerOutput& o = c->Compute(in);
    const bool fits = any->Compute(in).status == ControllerStatus::kOk;
    const int j = c->last_step().previous;
    if (j < 0 || c->successors(j).empty()) continue;
    const std::vector<int>& kept = c->successors(j);
    ASSERT_EQ(kept, SharedDatabase().SuccessorsCovering(j, chain.rho));
    if (o.status == ControllerStatus::kOk) {
      EXPECT_NE(std::find(kept.begin(), kept.end(), c->last_step().hit), kept.end());
      continue;
    }
    EXPECT_EQ(o.controller_index, -1);
    EXPECT_EQ(c->last_step().candidates, static_cast<int>(kept.size()));
    EXPECT_FALSE(c->last_step().budget_ended);
    EXPECT_TRUE(o.u.allFinite());
    if (fits) {
      ++stored_law_skipped;
      const int law = any->last_step().hit;
      EXPECT_EQ(std::find(kept.begin(), kept.end(), law), kept.end()) << "step " << k;
    }
  }
  EXPECT_GT(stored_law_skipped, 0);
}

TEST(ExplicitNmpc, ADatabaseOfAnotherProblemIsRefusedNamingTheDifference) {
  const PendulumLoop loop;
  MpcProblem other = loop.problem;
  other.Q[0] *= 2.0;
  EpcSetup setup = loop.Setup();
  setup.problem = other;
  try {
    ExplicitNmpc c(setup, SharedDatabase(),
                   std::make_unique<FiniteHorizonLqr>(LinearMpcSetup{
                       other, loop.spec.model, loop.spec.x_nominal, loop.spec.u_nominal}));
    FAIL() << "accepted a database of another problem";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("weights"), std::string::npos) << e.what();
  }
}

TEST(FlatSegment, ContinuesItsStartAndEndsOnItsTargetWithinTheBounds) {
  FlatState start;
  start.position = Eigen::Vector3d(0.1, -0.2, 0.3);
  start.velocity = Eigen::Vector3d(0.4, 0.0, -0.1);
  start.acceleration = Eigen::Vector3d(-0.5, 0.2, 0.0);
  start.jerk = Eigen::Vector3d(0.3, 0.0, 0.1);
  FlatState target;
  target.position = Eigen::Vector3d(-0.6, 0.5, 0.0);
  target.velocity = Eigen::Vector3d(0.2, 0.1, 0.0);
  const FlatSegment s(start, target, {1.0, 2.0, 0.2});
  const FlatState a = s.Evaluate(0.0), b = s.Evaluate(s.duration());
  EXPECT_LT((a.position - start.position).norm(), 1e-12);
  EXPECT_LT((a.velocity - start.velocity).norm(), 1e-12);
  EXPECT_LT((a.acceleration - start.acceleration).norm(), 1e-12);
  EXPECT_LT((a.jerk - start.jerk).norm(), 1e-12);
  EXPECT_LT((b.position - target.position).norm(), 1e-12);
  EXPECT_LT((b.velocity - target.velocity).norm(), 1e-12);
  EXPECT_LT(b.acceleration.norm(), 1e-9);
  const Eigen::Vector2d peaks = s.Peaks(256);
  EXPECT_LE(peaks(0), 1.0 * 1.01);
  EXPECT_LE(peaks(1), 2.0 * 1.01);
  EXPECT_LT(s.Evaluate(s.duration() + 1.0).velocity.norm(), 1e-15);
}

}  // namespace
}  // namespace epc
