// The loop structures: reference windows at the prediction step, refusals of mismatched
// controllers and structures, successive linearization, the --seed option.
#include "epc/runner/loop_structure.hpp"

#include <gtest/gtest.h>

#include "epc/controllers/baselines/pd.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "epc/runner/scenario_trajectory.hpp"
#include "runner/testing_scenarios.hpp"

namespace epc {
namespace {

/// Records the reference window of one chosen call and returns the safe command.
class RecordingController final : public Controller {
 public:
  RecordingController(const ControlLoopSpec& spec, int horizon, long record_call)
      : Controller("test_recorder", static_cast<int>(spec.x_nominal.size()),
                   static_cast<int>(spec.u_nominal.size()), horizon, spec.u_nominal),
        record_call_(record_call) {}
  static inline Eigen::MatrixXd recorded;
  static inline double recorded_time = -1.0;

 private:
  void DoCompute(const ControllerInput& in, ControllerOutput* out) override {
    if (calls_++ == record_call_) {
      recorded = in.reference;
      recorded_time = in.time;
    }
    out->u = safe_command();
  }
  long record_call_;
  long calls_ = 0;
};

void RegisterTestControllers() {
  ControllerRegistry::Instance().Register("test_recorder", "records one reference window",
                                          [](const ControlLoopSpec& spec, const ConfigNode& s) {
                                            return std::make_unique<RecordingController>(
                                                spec, s.Get<int>("horizon"),
                                                s.Get<long>("record_call"));
                                          });
  // A pd built for a 3-state, 1-input model whatever loop it is put in.
  ControllerRegistry::Instance().Register("test_wrong_size", "a 3-state controller",
                                          [](const ControlLoopSpec&, const ConfigNode&) {
                                            PdSettings p;
                                            p.K = Eigen::MatrixXd::Ones(1, 3);
                                            p.u_nominal = Eigen::VectorXd::Zero(1);
                                            p.input_lower = Eigen::VectorXd::Constant(1, -1.0);
                                            p.input_upper = Eigen::VectorXd::Constant(1, 1.0);
                                            return std::make_unique<PdController>(p);
                                          });
}

RunOptions Quiet(const std::string& name) {
  RunOptions o;
  o.progress = false;
  o.out_dir = std::string(EPC_BINARY_DIR) + "/runner_tests/out_" + name;
  return o;
}

const char* kPendulumTrajectory =
    "trajectory: {type: random, duration_s: 4, max_speed_mps: 1.0, max_acceleration_mps2: 2.0, "
    "box_min: [-0.5, 0, 0], box_max: [0.5, 0, 0]}\n";

TEST(LoopStructure, TheReferenceWindowIsSampledAtThePredictionStep) {
  RegisterTestControllers();
  // 200 Hz control, 20 ms prediction steps (Sect. 3.2.1): column j is r(t + (j + 1) 20 ms).
  const std::string path = testing::WriteScenario(
      "reference_step",
      std::string("seed: 4\nplant: {type: pendulum}\n") + kPendulumTrajectory +
          "control:\n  structure: single\n  loop: {controller: test_recorder, rate_hz: 200, "
          "settings: {horizon: 6, record_call: 137, step_s: 0.02}}\n");
  RecordingController::recorded_time = -1.0;
  RunOptions o = Quiet("reference_step");
  o.overrides = {"duration_s=1"};
  RunScenario(path, o);
  const double t = RecordingController::recorded_time;
  ASSERT_NEAR(t, 137 * 0.005, 1e-12);
  const ScenarioTrajectory traj = BuildScenarioTrajectory(
      ConfigNode::LoadString("{type: random, duration_s: 4, max_speed_mps: 1.0, "
                             "max_acceleration_mps2: 2.0, box_min: [-0.5, 0, 0], "
                             "box_max: [0.5, 0, 0]}",
                             "test"),
      4);
  const Eigen::MatrixXd& R = RecordingController::recorded;
  ASSERT_EQ(R.cols(), 6);
  double moved = 0.0;
  for (int j = 0; j < 6; ++j) {
    const FlatState f = traj.trajectory->Evaluate(t + (j + 1) * 0.02);
    EXPECT_NEAR(R(0, j), f.position.x(), 1e-12) << "column " << j;
    EXPECT_NEAR(R(1, j), f.velocity.x(), 1e-12) << "column " << j;
    moved = std::max(moved, std::abs(R(0, j) - R(0, 0)));
  }
  EXPECT_GT(moved, 1e-4) << "the test needs a moving reference";
}

// A stiff PD attitude loop asks for more torque than the vehicle has: the applied torques stay in
// the box the PD clamps to, the logged pre-clamp torques show the excess.
TEST(LoopStructure, ThePreClampTorquesShowWhatTheClampRemoved) {
  const std::string path = testing::WriteScenario(
      "cascade_preclamp",
      "plant: {type: quadrotor}\n"
      "trajectory: {type: ellipse, speed_mps: 0.7, laps: 1}\n"
      "control:\n"
      "  outer: {controller: lqr, rate_hz: 100, settings: {horizon: 20, Q: [30, 30, 30, 4, 4, 4], "
      "R: [0.5, 0.5, 0.5]}}\n"
      "  inner: {controller: pd, rate_hz: 200, settings: {K: [[200, 0, 0, 20, 0, 0], "
      "[0, 200, 0, 0, 20, 0], [0, 0, 200, 0, 0, 20]]}}\n");
  RunOptions o = Quiet("cascade_preclamp");
  o.overrides = {"duration_s=1"};
  const RunReport r = RunScenario(path, o);
  EXPECT_EQ(r.metrics.at("input_violation_count"), 0.0);  // cannot fail: the PD clamps
  EXPECT_GT(r.metrics.at("preclamp_input_violation_count"), 0.0);
  EXPECT_GT(r.metrics.at("preclamp_max_violation_torque_nm"), 0.0);
  EXPECT_GT(r.metrics.at("clamp_fraction_torque"), 0.0);
  EXPECT_LE(r.metrics.at("clamp_fraction_torque"), 1.0);
}

TEST(LoopStructure, TheCascadesOuterWindowIsSampledAtItsPredictionStep) {
  RegisterTestControllers();
  const std::string path = testing::WriteScenario(
      "cascade_reference_step",
      "plant: {type: quadrotor}\n"
      "trajectory: {type: ellipse, speed_mps: 0.7, laps: 1}\n"
      "control:\n"
      "  outer: {controller: test_recorder, rate_hz: 100, settings: {horizon: 4, record_call: 50, "
      "step_s: 0.05}}\n"
      "  inner: {controller: lqr, rate_hz: 200, settings: {horizon: 5, Q: [1, 1, 1, 1, 1, 1], "
      "R: [1, 1, 1]}}\n");
  RunOptions o = Quiet("cascade_reference_step");
  o.overrides = {"duration_s=1"};
  RunScenario(path, o);
  const double t = RecordingController::recorded_time;
  ASSERT_NEAR(t, 0.5, 1e-12);
  const ScenarioTrajectory traj = BuildScenarioTrajectory(
      ConfigNode::LoadString("{type: ellipse, speed_mps: 0.7, laps: 1}", "test"), 0);
  const Eigen::MatrixXd& R = RecordingController::recorded;
  ASSERT_EQ(R.rows(), 6);
  for (int j = 0; j < 4; ++j) {
    const FlatState f = traj.trajectory->Evaluate(t + (j + 1) * 0.05);
    EXPECT_NEAR((R.col(j).head<3>() - f.position).norm(), 0.0, 1e-12) << "column " << j;
    EXPECT_NEAR((R.col(j).tail<3>() - f.velocity).norm(), 0.0, 1e-12) << "column " << j;
  }
}

TEST(LoopStructure, AControllerOfAnotherSizeIsRefusedNamingBothSizes) {
  RegisterTestControllers();
  const std::string path = testing::WriteScenario(
      "wrong_size", std::string("plant: {type: pendulum}\n") + kPendulumTrajectory +
                        "control: {loop: {controller: test_wrong_size, rate_hz: 100}}\n");
  try {
    RunScenario(path, Quiet("wrong_size"));
    FAIL() << "a 3-state controller on the 2-state pendulum must be refused";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("3 states"), std::string::npos) << what;
    EXPECT_NE(what.find("2 states"), std::string::npos) << what;
    EXPECT_NE(what.find("control.loop.controller"), std::string::npos) << what;
  }
}

TEST(LoopStructure, TheCascadeNeedsTheQuadrotor) {
  const std::string path = testing::WriteScenario(
      "cascade_pendulum",
      std::string("plant: {type: pendulum}\n") + kPendulumTrajectory +
          "control: {structure: cascade, outer: {controller: lqr, rate_hz: 100}, inner: "
          "{controller: lqr, rate_hz: 200}}\n");
  try {
    RunScenario(path, Quiet("cascade_pendulum"));
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("quadrotor"), std::string::npos) << e.what();
  }
  const std::string unknown = testing::WriteScenario(
      "unknown_structure", std::string("plant: {type: pendulum}\n") + kPendulumTrajectory +
                               "control: {structure: triple, loop: {controller: lqr}}\n");
  try {
    RunScenario(unknown, Quiet("unknown_structure"));
    FAIL();
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("single"), std::string::npos) << what;
    EXPECT_NE(what.find("cascade"), std::string::npos) << what;
  }
}

TEST(LoopStructure, RelinearizationIsRefusedByAFixedModelController) {
  const std::string path = testing::WriteScenario(
      "relinearize_pd", std::string("plant: {type: pendulum}\n") + kPendulumTrajectory +
                            "control: {loop: {controller: pd, rate_hz: 100, relinearize: true, "
                            "settings: {K: [[2.0, 0.5]]}}}\n");
  try {
    RunScenario(path, Quiet("relinearize_pd"));
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("fixed model"), std::string::npos) << e.what();
  }
}

TEST(LoopStructure, RelinearizedLinearMpcTracksWhatTheFixedOneCannot) {
  // A fixed linearization at rest cannot steer the nonholonomic robot sideways (y is
  // uncontrollable there); linearizing each step about the estimate and last command can.
  const std::string base =
      "plant: {type: skid_steer, true_traction_linear: 1.0, true_traction_angular: 1.0, "
      "true_velocity_gain_scale: 1.0}\n"
      "trajectory: {type: waypoints, points: [[0, 0, 0], [1.0, 0, 0], [1.5, 1.0, 0], [0.5, 1.5, "
      "0]], "
      "max_speed_mps: 0.4, max_acceleration_mps2: 0.4}\n"
      "control: {loop: {controller: linear_mpc, rate_hz: 50, relinearize: RELIN, settings: "
      "{horizon: 10, step_s: 0.05, Q: [50, 1, 50, 1, 5, 1, 0.01, 0.01], R: [1, 1]}}}\n";
  const auto run = [&](const std::string& relin) {
    std::string yaml = base;
    yaml.replace(yaml.find("RELIN"), 5, relin);
    const std::string path = testing::WriteScenario("relinearize_" + relin, yaml);
    return RunScenario(path, Quiet("relinearize_" + relin)).metrics.at("position_rmse_m");
  };
  const double fixed = run("false"), relinearized = run("true");
  EXPECT_LT(relinearized, 0.15);         // measured 0.098 m
  EXPECT_LT(relinearized, 0.2 * fixed);  // measured 1.53 m
}

TEST(ScenarioRunner, TheSeedOptionReplacesTheFilesSeed) {
  const std::string path = testing::WriteScenario(
      "seed_option", std::string("seed: 1\nplant: {type: pendulum}\n") + kPendulumTrajectory +
                         "control: {loop: {controller: pd, rate_hz: 100, settings: {K: [[2.0, "
                         "0.5]]}}}\n");
  RunOptions o = Quiet("seed_option");
  o.overrides = {"duration_s=0.5"};
  o.has_seed = true;
  o.seed = 3;
  EXPECT_EQ(RunScenario(path, o).seed, 3u);
  o.has_seed = false;
  EXPECT_EQ(RunScenario(path, o).seed, 1u);
  o.overrides = {"duration_s=0.5", "seed=-2"};
  EXPECT_THROW(RunScenario(path, o), ConfigError);
}

TEST(ScenarioRunner, AnUnknownSensorListsThePlantsSensors) {
  const std::string path = testing::WriteScenario(
      "unknown_sensor", std::string("plant: {type: skid_steer}\n") +
                            "trajectory: {type: hover, position: [0, 0, 0]}\n"
                            "estimator: {type: ukf, measurement: gps}\n"
                            "control: {loop: {controller: lqr, rate_hz: 100, settings: {Q: [1, 1, "
                            "1, 1, 1, 1, 1, 1], R: [1, 1]}}}\n");
  try {
    RunScenario(path, Quiet("unknown_sensor"));
    FAIL();
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("gps"), std::string::npos) << what;
    EXPECT_NE(what.find("laser"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

TEST(LoopBelief, ALoopSeesOnlyTheChannelsThatObserveItsStates) {
  // A 12-state plant whose sensor measures the position (states 0-2) and the attitude (6-8):
  // the translational loop [0, 6) gets the position channels, the attitude loop [6, 12) the
  // attitude ones, each with its block of P and its rows and columns of V.
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(12, 12);
  for (int i = 0; i < 12; ++i) P(i, i) = i + 1;
  P(0, 7) = P(7, 0) = 0.5;
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(6, 12);
  for (int i = 0; i < 3; ++i) {
    C(i, i) = 1.0;
    C(3 + i, 6 + i) = 1.0;
  }
  Eigen::MatrixXd V = Eigen::MatrixXd::Zero(6, 6);
  for (int i = 0; i < 6; ++i) V(i, i) = 0.1 * (i + 1);
  V(0, 3) = V(3, 0) = 0.01;  // a cross term between the loops' channels is dropped
  const BeliefView belief{&P, &C, &V};
  ControllerInput outer, inner;
  SetLoopBelief(belief, 0, 6, &outer);
  SetLoopBelief(belief, 6, 6, &inner);
  EXPECT_EQ(outer.covariance, P.topLeftCorner(6, 6));
  EXPECT_EQ(inner.covariance, P.bottomRightCorner(6, 6));
  ASSERT_EQ(outer.measurement_matrix.rows(), 3);
  ASSERT_EQ(inner.measurement_matrix.rows(), 3);
  EXPECT_EQ(outer.measurement_matrix, C.topLeftCorner(3, 6));
  EXPECT_EQ(inner.measurement_matrix, C.bottomRightCorner(3, 6));
  EXPECT_EQ(outer.measurement_covariance, V.topLeftCorner(3, 3));
  EXPECT_EQ(inner.measurement_covariance, V.bottomRightCorner(3, 3));
  // Without an estimator the belief is empty.
  SetLoopBelief(BeliefView{}, 0, 6, &outer);
  EXPECT_EQ(outer.covariance.size(), 0);
  EXPECT_EQ(outer.measurement_matrix.size(), 0);
}

}  // namespace
}  // namespace epc
