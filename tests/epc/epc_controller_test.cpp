// The EPC controller (Alg. 4.1) in closed loop with its own linear model as the plant: equality
// with online MPC when the database holds every needed element, the intermediate controller on
// misses, learning through the worker, model changes, and database files.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

#include "epc/controllers/epc/epc.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/qp/dense_qp_solver.hpp"
#include "testing/matchers.hpp"

namespace epc {
namespace {

EpcSetup AttitudeSetup(int horizon = 15, bool state_bounds = true) {
  const StandardMpc s = MakeStandardMpc("attitude", horizon, state_bounds);
  return EpcSetup{s.name, s.problem, s.model, s.x_nominal, s.u_nominal};
}

EpcSettings Deterministic(double latency_s = 0.0) {
  EpcSettings s;
  s.worker.mode = WorkerMode::kDeterministic;
  s.worker.latency_s = latency_s;
  return s;
}

// Online MPC with DenseQpSolver on the same model: the reference every EPC step is compared to.
class OnlineMpc {
 public:
  explicit OnlineMpc(const EpcSetup& s)
      : setup_(s),
        builder_(s.problem),
        solver_(s.problem.num_variables(), s.problem.num_state_rows()) {
    model_ = s.model;
    data_.model = &model_;
    data_.x0 = s.x_nominal;
    data_.x_nominal = s.x_nominal;
    data_.u_nominal = s.u_nominal;
    data_.reference = s.x_nominal.replicate(1, s.problem.horizon);
    data_.u_compensation = Eigen::VectorXd::Zero(s.problem.input_size);
    builder_.Build(data_, &qp_);
    solver_.SetHessian(qp_.H);
  }
  void SetModel(const AffineModel& m) {
    model_ = m;
    builder_.Build(data_, &qp_);
    solver_.SetHessian(qp_.H);
  }
  void SetOffset(const Eigen::VectorXd& c, const Eigen::VectorXd& u_p) {
    model_.c = c;
    data_.u_compensation = u_p;
  }
  const QpResult& Solve(const Eigen::VectorXd& x, const Eigen::MatrixXd& reference) {
    data_.x0 = x;
    data_.reference = reference;
    builder_.UpdateOffsets(data_, &qp_);
    return solver_.Solve(qp_.h, qp_.SB, qp_.state_lower, qp_.state_upper, qp_.input_lower,
                         qp_.input_upper);
  }
  Eigen::VectorXd Command(const QpResult& r) const {
    return setup_.u_nominal + r.z.head(setup_.problem.input_size);
  }
  std::vector<int> Rows(const QpResult& r) const {
    std::vector<int> rows;
    ToOneSidedRows(r.active_set, {setup_.problem.num_state_rows(), setup_.problem.num_variables()},
                   &rows);
    return rows;
  }

 private:
  EpcSetup setup_;
  CondensedQpBuilder builder_;
  DenseQpSolver solver_;
  AffineModel model_;
  MpcStepData data_;
  CondensedQp qp_;
};

// The plant is the prediction model itself: x+ = x* + A (x - x*) + B (u - u*) + c~.
Eigen::VectorXd Plant(const EpcSetup& s, const AffineModel& m, const Eigen::VectorXd& x,
                      const Eigen::VectorXd& u) {
  return s.x_nominal + m.A * (x - s.x_nominal) + m.B * (u - s.u_nominal) + m.c;
}

// A reference sweeping roll and pitch beyond their 0.35 rad bounds (so the loop rides them) at
// rates the 75 ms horizon can still stop from: a window r(t + k dt), k = 1..N. Period 360 steps.
Eigen::MatrixXd Reference(const EpcSetup& s, int step) {
  const int N = s.problem.horizon;
  const double dt = s.problem.dt;
  const double pi = 3.141592653589793;
  Eigen::MatrixXd r = Eigen::MatrixXd::Zero(s.problem.state_size, N);
  for (int k = 0; k < N; ++k) {
    const double t = ((step % 360) + k + 1) * dt;
    r(0, k) = 0.6 * std::sin(2.0 * pi * t / 3.0);
    r(1, k) = -0.5 * std::sin(2.0 * pi * t / 2.4);
    r(2, k) = 0.3 * std::sin(2.0 * pi * t / 4.0);
  }
  return r;
}

Eigen::VectorXd Start() { return Eigen::VectorXd::Zero(6); }

ControllerInput Input(const Eigen::VectorXd& x, const Eigen::MatrixXd& r, double t) {
  ControllerInput in;
  in.x = x;
  in.reference = r;
  in.time = t;
  return in;
}

bool WithinInputBounds(const EpcSetup& s, const Eigen::VectorXd& u) {
  return u.allFinite() && (u.array() >= s.problem.input_lower.col(0).array()).all() &&
         (u.array() <= s.problem.input_upper.col(0).array()).all();
}

TEST(EpcTest, ClosedLoopEqualsOnlineMpcWithEveryElementPresent) {
  const EpcSetup setup = AttitudeSetup();
  AffineModel model = setup.model;
  model.c << 0, 0, 0, 0.002, -0.001, 0.0005;  // a learned offset c~
  const Eigen::Vector3d u_p(0.003, -0.002, 0.0);
  const double dt = setup.problem.dt;
  const int steps = 360;

  // Online MPC run: trajectory and active sets.
  OnlineMpc mpc(setup);
  mpc.SetOffset(model.c, u_p);
  std::vector<Eigen::VectorXd> x_mpc{Start()};
  std::vector<std::vector<int>> active;
  int with_state_rows = 0;
  for (int k = 0; k < steps; ++k) {
    const QpResult& r = mpc.Solve(x_mpc.back(), Reference(setup, k));
    ASSERT_EQ(r.status, QpStatus::kSolved) << "step " << k;
    active.push_back(mpc.Rows(r));
    with_state_rows += !active.back().empty() && active.back().front() < 60;
    x_mpc.push_back(Plant(setup, model, x_mpc.back(), mpc.Command(r)));
  }
  ASSERT_GT(with_state_rows, 5) << "the loop should meet the roll/pitch bounds";

  EpcSettings settings = Deterministic();
  settings.max_table_size = steps;
  settings.learn = false;
  Epc epc(setup, settings);
  epc.SetOffset(model.c, u_p);
  for (const auto& rows : active) ASSERT_TRUE(epc.InsertActiveSet(rows, 0.0).rejected.empty());
  EXPECT_TRUE(epc.laws_current());

  Eigen::VectorXd x = x_mpc.front();
  for (int k = 0; k < steps; ++k) {
    const Eigen::MatrixXd r = Reference(setup, k);
    const ControllerOutput out = epc.Compute(Input(x, r, k * dt));
    ASSERT_EQ(out.status, ControllerStatus::kOk) << "step " << k << ": every element is present";
    const QpResult& qp = mpc.Solve(x, r);
    ASSERT_EQ(qp.status, QpStatus::kSolved);
    EXPECT_TRUE(testing::MatrixNear(epc.last_solution(), qp.z, 1e-8)) << "step " << k;
    EXPECT_TRUE(testing::MatrixNear(out.u, mpc.Command(qp), 1e-8)) << "step " << k;
    x = Plant(setup, model, x, out.u);
    EXPECT_TRUE(testing::MatrixNear(x, x_mpc[k + 1], 1e-8)) << "state after step " << k;
  }
}

// The per-step setup by UnconstrainedOptimumMap changes no decision: two controllers, the map on
// and off, learn and fly the same set-point loop (with a tightening, a change of (A, B) halfway
// and a stretch of moving reference, where the map does not apply) and command the same inputs.
TEST(EpcTest, SetPointStepsOnTheOptimumMapDecideAsTheCondensedOffsets) {
  const StandardMpc s = MakeStandardMpc("crazyflie-hover", 15, true);
  const EpcSetup setup{s.name, s.problem, s.model, s.x_nominal, s.u_nominal};
  EpcSettings on = Deterministic();
  EpcSettings off = on;
  off.optimum_map = false;
  Epc with_map(setup, on), without(setup, off);
  const Eigen::MatrixXd tight_x = Eigen::MatrixXd::Constant(5, 15, 0.02);
  const Eigen::MatrixXd tight_u = Eigen::MatrixXd::Zero(4, 15);
  AffineModel model = s.model;
  Eigen::VectorXd x = s.initial_state;
  int map_steps = 0, hits = 0, builds = 0;
  for (int k = 0; k < 400; ++k) {
    if (k == 200) {
      model.B *= 1.05;  // a new (A, B): laws stale, the map rebuilt on the new structure
      with_map.SetModel(model);
      without.SetModel(model);
    }
    if (k == 300) {
      with_map.PrecomputeLaws();
      without.PrecomputeLaws();
    }
    if (k == 100) {
      with_map.SetTightening(tight_x, tight_u);
      without.SetTightening(tight_x, tight_u);
    }
    Eigen::MatrixXd r = s.target_state.replicate(1, 15);
    if (k >= 120 && k < 160) {
      for (int j = 0; j < 15; ++j) r(0, j) += 0.01 * (k + j - 120);  // a moving reference
    }
    const Eigen::VectorXd c = Eigen::VectorXd::Constant(12, 1e-4 * (k % 5));
    with_map.SetOffset(c, Eigen::VectorXd());
    without.SetOffset(c, Eigen::VectorXd());
    const ControllerOutput a = with_map.Compute(Input(x, r, 0.01 * k));
    const ControllerOutput b = without.Compute(Input(x, r, 0.01 * k));
    ASSERT_EQ(a.status, b.status) << "step " << k;
    ASSERT_EQ(a.controller_index, b.controller_index) << "step " << k;
    ASSERT_TRUE(testing::MatrixNear(a.u, b.u, 1e-9)) << "step " << k;
    EXPECT_FALSE(without.last_step().optimum_map);
    map_steps += with_map.last_step().optimum_map;
    builds += with_map.last_step().map_built;
    hits += with_map.last_step().hit;
    if (k >= 120 && k < 160) {
      EXPECT_FALSE(with_map.last_step().optimum_map) << "step " << k;
    }
    with_map.WaitForWorker();
    without.WaitForWorker();
    x = s.model.A * (x - s.x_nominal) + s.model.B * (a.u - s.u_nominal) + s.x_nominal + c;
  }
  EXPECT_EQ(builds, 2) << "one map per structure";
  EXPECT_GT(map_steps, 300);
  EXPECT_GT(hits, 200);
  EXPECT_EQ(with_map.database().size(), without.database().size());
}

TEST(EpcTest, IntermediateControllerRespectsInputBoundsAndIsFinite) {
  const EpcSetup setup = AttitudeSetup();
  EpcSettings settings = Deterministic();
  settings.learn = false;
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int trial = 0; trial < 6; ++trial) {
    Epc epc(setup, settings);
    Eigen::VectorXd x(6);
    // Some start outside the state bounds (roll/pitch 0.35): the hard QP is infeasible there.
    x << 0.45 * U(rng), 0.45 * U(rng), 0.5 * U(rng), 4.0 * U(rng), 4.0 * U(rng), 2.0 * U(rng);
    for (int k = 0; k < 150; ++k) {
      const Eigen::MatrixXd r = Reference(setup, 3 * k);
      const ControllerOutput out = epc.Compute(Input(x, r, k * setup.problem.dt));
      EXPECT_EQ(out.status, ControllerStatus::kIntermediate) << "trial " << trial << " step " << k;
      EXPECT_TRUE(WithinInputBounds(setup, out.u)) << out.u.transpose();
      x = Plant(setup, setup.model, x, out.u);
    }
  }
}

TEST(EpcTest, LearnsThroughTheWorkerAndHitsMatchTheQp) {
  const EpcSetup setup = AttitudeSetup();
  Epc epc(setup, Deterministic(0.01));
  OnlineMpc mpc(setup);
  int hits_first_pass = 0, hits_last_pass = 0, absorbed = 0, intermediate = 0;
  const int passes = 4;
  for (int pass = 0; pass < passes; ++pass) {
    Eigen::VectorXd x = Start();
    for (int k = 0; k < 360; ++k) {
      const Eigen::MatrixXd r = Reference(setup, k);
      const ControllerOutput out = epc.Compute(Input(x, r, (pass * 360 + k) * setup.problem.dt));
      absorbed += epc.last_step().absorbed;
      EXPECT_TRUE(WithinInputBounds(setup, out.u));
      if (out.status == ControllerStatus::kOk) {
        hits_first_pass += pass == 0;
        hits_last_pass += pass == passes - 1;
        const QpResult& qp = mpc.Solve(x, r);
        ASSERT_EQ(qp.status, QpStatus::kSolved);
        EXPECT_TRUE(testing::MatrixNear(epc.last_solution(), qp.z, 1e-8)) << "step " << k;
      } else {
        EXPECT_EQ(out.status, ControllerStatus::kIntermediate);
        ++intermediate;
      }
      x = Plant(setup, setup.model, x, out.u);
    }
  }
  EXPECT_GT(absorbed, 0);
  EXPECT_GT(intermediate, 0);
  EXPECT_GT(epc.database().size(), 0);
  EXPECT_GT(hits_last_pass, 60);
  EXPECT_GT(hits_last_pass, hits_first_pass) << "experience should replace the intermediate";
}

TEST(EpcTest, ThreadWorkerLearns) {
  const EpcSetup setup = AttitudeSetup();
  EpcSettings settings;  // kThread
  Epc epc(setup, settings);
  int hits = 0;
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::VectorXd x = Start();
    for (int k = 0; k < 360; ++k) {
      const ControllerOutput out =
          epc.Compute(Input(x, Reference(setup, k), (pass * 360 + k) * setup.problem.dt));
      hits += out.status == ControllerStatus::kOk;
      EXPECT_TRUE(WithinInputBounds(setup, out.u));
      if (epc.last_step().submitted) epc.WaitForWorker();
      x = Plant(setup, setup.model, x, out.u);
    }
  }
  EXPECT_GT(epc.database().size(), 0);
  EXPECT_GT(hits, 100);
}

TEST(EpcTest, TableSizeIsBounded) {
  const EpcSetup setup = AttitudeSetup();
  EpcSettings settings = Deterministic();
  settings.max_table_size = 3;
  Epc epc(setup, settings);
  Eigen::VectorXd x = Start();
  for (int k = 0; k < 400; ++k) {
    const ControllerOutput out = epc.Compute(Input(x, Reference(setup, k), k * setup.problem.dt));
    EXPECT_LE(epc.database().size(), 3);
    x = Plant(setup, setup.model, x, out.u);
  }
  EXPECT_EQ(epc.database().size(), 3);
}

TEST(EpcTest, ModelChangeUsesSetupPathUntilLawsArePrecomputed) {
  const EpcSetup setup = AttitudeSetup();
  EpcSettings settings = Deterministic();
  Epc epc(setup, settings);
  OnlineMpc mpc(setup);
  Eigen::VectorXd x = Start();
  const double dt = setup.problem.dt;
  // Learn with the nominal model.
  for (int k = 0; k < 300; ++k) {
    const ControllerOutput out = epc.Compute(Input(x, Reference(setup, k), k * dt));
    x = Plant(setup, setup.model, x, out.u);
  }
  ASSERT_GT(epc.database().size(), 0);
  // A changed (A, B) (e.g. a different inertia estimate).
  AffineModel changed = setup.model;
  changed.B *= 1.05;
  epc.SetModel(changed);
  mpc.SetModel(changed);
  int hits = 0, setup_hits = 0;
  for (int k = 300; k < 500; ++k) {
    const Eigen::MatrixXd r = Reference(setup, k);
    const ControllerOutput out = epc.Compute(Input(x, r, k * dt));
    if (k == 300) {
      EXPECT_TRUE(epc.last_step().structure_changed);
    }
    EXPECT_FALSE(epc.laws_current());
    if (out.status == ControllerStatus::kOk) {
      ++hits;
      setup_hits += epc.last_step().query.precomputed == 0;
      const QpResult& qp = mpc.Solve(x, r);
      ASSERT_EQ(qp.status, QpStatus::kSolved);
      EXPECT_TRUE(testing::MatrixNear(epc.last_solution(), qp.z, 1e-8)) << "step " << k;
    }
    x = Plant(setup, changed, x, out.u);
  }
  EXPECT_GT(hits, 0);
  EXPECT_EQ(setup_hits, hits);
  epc.PrecomputeLaws();
  EXPECT_TRUE(epc.laws_current());
  const ControllerOutput out = epc.Compute(Input(x, Reference(setup, 500), 500 * dt));
  if (out.status == ControllerStatus::kOk) {
    EXPECT_EQ(epc.last_step().query.precomputed, epc.last_step().query.candidates);
  }
  // The same (A, B) again is only an offset change.
  epc.SetModel(changed);
  epc.Compute(Input(x, Reference(setup, 501), 501 * dt));
  EXPECT_FALSE(epc.last_step().structure_changed);
  EXPECT_TRUE(epc.laws_current());
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("epc_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
           name))
      .string();
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

// Runs `epc` closed loop from `x` for `steps` steps starting at step `k0`; returns the commands.
std::vector<Eigen::VectorXd> RunLoop(Epc* epc, const EpcSetup& setup, Eigen::VectorXd* x, int k0,
                                     int steps) {
  std::vector<Eigen::VectorXd> u;
  for (int k = k0; k < k0 + steps; ++k) {
    const ControllerOutput out = epc->Compute(Input(*x, Reference(setup, k), k * setup.problem.dt));
    u.push_back(out.u);
    *x = Plant(setup, setup.model, *x, out.u);
  }
  return u;
}

TEST(EpcTest, SaveLoadAndContinueGivesTheSameCommands) {
  const EpcSetup setup = AttitudeSetup();
  const EpcSettings settings = Deterministic();
  Epc a(setup, settings);
  Eigen::VectorXd x = Start();
  RunLoop(&a, setup, &x, 0, 200);
  // Stop at a step that left no job in flight (a hit).
  int k = 200;
  while (!(a.last_step().hit && !a.last_step().submitted)) {
    RunLoop(&a, setup, &x, k++, 1);
    ASSERT_LT(k, 400);
  }
  const std::string path = TempPath("continue.json");
  a.SaveDatabase(path);
  Epc b(setup, settings);
  b.LoadDatabase(path);
  ASSERT_EQ(b.database().size(), a.database().size());
  for (int i = 0; i < a.database().size(); ++i) {
    const ExperienceElement& ea = a.database().element(a.database().order()[i]);
    const ExperienceElement& eb = b.database().element(b.database().order()[i]);
    EXPECT_EQ(ea.rows, eb.rows);
    EXPECT_EQ(ea.importance, eb.importance);
    EXPECT_EQ(ea.hits, eb.hits);
  }
  Eigen::VectorXd xa = x, xb = x;
  const auto ua = RunLoop(&a, setup, &xa, k, 300);
  const auto ub = RunLoop(&b, setup, &xb, k, 300);
  for (std::size_t i = 0; i < ua.size(); ++i) {
    EXPECT_TRUE(testing::MatrixNear(ua[i], ub[i], 1e-10)) << "step " << k + i;
  }
  std::filesystem::remove(path);
}

void ExpectRefused(Epc* epc, const std::string& path, const std::string& needle) {
  const int before = epc->database().size();
  try {
    epc->LoadDatabase(path);
    ADD_FAILURE() << "expected the file to be refused (" << needle << ")";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
  EXPECT_EQ(epc->database().size(), before) << "a refused file must not change the database";
}

TEST(EpcTest, BadDatabaseFilesAreRefused) {
  const EpcSetup setup = AttitudeSetup();
  const EpcSettings settings = Deterministic();
  Epc a(setup, settings);
  Eigen::VectorXd x = Start();
  RunLoop(&a, setup, &x, 0, 300);
  ASSERT_GT(a.database().size(), 2);
  const std::string good = TempPath("good.json");
  a.SaveDatabase(good);
  const std::string text = ReadFile(good);

  Epc target(setup, settings);
  target.InsertActiveSet(std::vector<int>{}, 0.0);
  ASSERT_EQ(target.database().size(), 1);

  const std::string bad = TempPath("bad.json");
  WriteFile(bad, text.substr(0, text.size() / 2));
  ExpectRefused(&target, bad, "truncated");

  // Flip one digit inside the payload.
  std::string corrupted = text;
  const std::size_t at = corrupted.find("\"rows\": [");
  ASSERT_NE(at, std::string::npos);
  std::size_t digit = corrupted.find_first_of("0123456789", at + 9);
  corrupted[digit] = corrupted[digit] == '9' ? '8' : static_cast<char>(corrupted[digit] + 1);
  WriteFile(bad, corrupted);
  ExpectRefused(&target, bad, "checksum");

  Epc other_horizon(AttitudeSetup(10), settings);
  ExpectRefused(&other_horizon, good, "horizon");

  EpcSetup renamed = setup;
  renamed.model_name = "attitude-heavy";
  Epc other_model(renamed, settings);
  ExpectRefused(&other_model, good, "model mismatch");

  EpcSetup roll_only = setup;
  roll_only.problem.SetStateBounds({0}, Eigen::VectorXd::Constant(1, -0.35),
                                   Eigen::VectorXd::Constant(1, 0.35));
  Epc other_layout(roll_only, settings);
  ExpectRefused(&other_layout, good, "bounded states");

  WriteFile(bad, "{\"format\": \"something else\"}");
  ExpectRefused(&target, bad, "format");

  EpcSettings small = settings;
  small.max_table_size = 1;
  Epc tiny(setup, small);
  ExpectRefused(&tiny, good, "max_table_size");

  EXPECT_THROW(target.LoadDatabase(TempPath("missing.json")), std::runtime_error);
  target.LoadDatabase(good);
  EXPECT_EQ(target.database().size(), a.database().size());
  std::filesystem::remove(good);
  std::filesystem::remove(bad);
}

TEST(EpcTest, SettingsAndSetupAreValidated) {
  const EpcSetup setup = AttitudeSetup();
  const auto expect_field = [&](EpcSettings s, const std::string& field) {
    try {
      Epc epc(setup, s);
      ADD_FAILURE() << "expected std::invalid_argument naming " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  EpcSettings s;
  s.max_table_size = 0;
  expect_field(s, "max_table_size");
  s = EpcSettings{};
  s.intermediate_horizon = 16;
  expect_field(s, "intermediate_horizon");
  s = EpcSettings{};
  s.slack_quadratic_weight = -1.0;
  expect_field(s, "slack_quadratic_weight");
  s = EpcSettings{};
  s.kkt.dual_tolerance = 0.0;
  expect_field(s, "dual_tolerance");

  EpcSetup wrong = setup;
  wrong.x_nominal.resize(5);
  EXPECT_THROW(Epc(wrong, EpcSettings{}), std::invalid_argument);
  Epc epc(setup, Deterministic());
  EXPECT_THROW(epc.SetOffset(Eigen::VectorXd::Zero(5), Eigen::VectorXd()), std::invalid_argument);
  AffineModel bad = setup.model;
  bad.A(0, 0) = std::nan("");
  EXPECT_THROW(epc.SetModel(bad), std::invalid_argument);
}

}  // namespace
}  // namespace epc
