// robust_epc and robust_mpc from YAML (Ch. 5), and `Qf: dare` (Sect. 5.2.2's shared gain).

#include <gtest/gtest.h>

#include <limits>
#include <stdexcept>
#include <string>

#include "controllers/attitude_loop.hpp"
#include "epc/controllers/baselines/linear_mpc.hpp"
#include "epc/controllers/epc/adaptive_epc.hpp"
#include "epc/controllers/epc/robust/robust_epc.hpp"
#include "epc/controllers/registry.hpp"
#include "epc/mpc/standard_problems.hpp"

namespace epc {
namespace {

using testing::AttitudeLoop;

const char* kSettings = R"(
robust_epc:
  horizon: 15
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  Qf: dare
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  max_table_size: 50
  intermediate_horizon: 5
  worker: {mode: deterministic, latency_s: 0.02}
  alpha: 0.01
  chi_square_dof: 2
  input_margin: estimate
  process_noise_std: [1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3]
  split_groups: false
  learner: {type: luenberger, luenberger: {gain: 0.2}, filter: {cutoff_hz: 1.0}}
fixed:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  tube: fixed
  fixed_state_delta: [0.5]
  fixed_input_delta: [0.01, 0.01, 0.01]
robust_mpc:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  tube: set_propagation
robust_mpc_with_learner:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  learner: {type: luenberger}
bad_tube:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  tube: ellipsoid
bad_margin: {horizon: 10, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100], input_margin: tube}
margin_of_fixed: {horizon: 10, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100], tube: fixed,
                  fixed_state_delta: [], fixed_input_delta: [0, 0, 0], input_margin: estimate}
dare_10: {horizon: 10, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100], Qf: dare}
dare_25: {horizon: 25, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100], Qf: dare}
not_dare: {horizon: 10, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100], Qf: riccati}
)";

TEST(RobustRegistry, BuildsRobustEpcAndItsBaselinesFromYamlAndReadsEveryKey) {
  const ControlLoopSpec spec = AttitudeLoop();
  const ConfigNode root = ConfigNode::LoadString(kSettings, "robust.yaml");
  for (const char* name : {"robust_epc", "fixed", "robust_mpc"}) {
    const ConfigNode s = root.Child(name);
    const std::string type = std::string(name) == "fixed" ? "robust_epc" : name;
    auto c = ControllerRegistry::Instance().Create(type, spec, s);
    ASSERT_NE(c, nullptr) << name;
    s.CheckAllKeysUsed();
    ControllerInput in;
    in.x = Eigen::VectorXd::Zero(6);
    in.x(0) = 0.1;
    in.covariance = 1e-8 * Eigen::MatrixXd::Identity(6, 6);  // a tube narrower than the torque box
    in.reference = Eigen::MatrixXd::Zero(6, c->horizon());
    const ControllerOutput& out = c->Compute(in);
    EXPECT_TRUE(out.u.allFinite()) << name;
    EXPECT_LT(out.u(0), 0.0) << name << " should push roll back";
  }
  // The learner wraps the robust controller, whose tube keeps the settings given.
  auto c = ControllerRegistry::Instance().Create("robust_epc", spec, root.Child("robust_epc"));
  const auto* adaptive = dynamic_cast<const AdaptiveEpc*>(c.get());
  ASSERT_NE(adaptive, nullptr);
  const auto* robust = dynamic_cast<const RobustEpc*>(&adaptive->inner());
  ASSERT_NE(robust, nullptr);
  EXPECT_DOUBLE_EQ(robust->tube().settings().alpha, 0.01);
  EXPECT_EQ(robust->tube().settings().input_margin, InputMargin::kEstimate);
  EXPECT_FALSE(robust->tube().settings().split_groups);
  EXPECT_NEAR(robust->tube().chi_square(), -2.0 * std::log(0.01), 1e-9);  // d = 2
  auto m = ControllerRegistry::Instance().Create("robust_mpc", spec, root.Child("robust_mpc"));
  const auto* online = dynamic_cast<const RobustEpc*>(m.get());
  ASSERT_NE(online, nullptr);
  EXPECT_TRUE(online->settings().online);
  EXPECT_EQ(online->tube().settings().type, TubeType::kSetPropagation);
  EXPECT_TRUE(online->tube().settings().split_groups) << "the default";
  EXPECT_EQ(online->epc().settings().intermediate_horizon, 10);
}

TEST(RobustRegistry, ErrorsNameTheKey) {
  const ControlLoopSpec spec = AttitudeLoop();
  const ConfigNode root = ConfigNode::LoadString(kSettings, "robust.yaml");
  const auto fails_with = [&](const char* type, const char* block, const char* text) {
    try {
      ControllerRegistry::Instance().Create(type, spec, root.Child(block));
      ADD_FAILURE() << block << " was accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
  };
  fails_with("robust_mpc", "robust_mpc_with_learner", "robust_mpc solves its QP online");
  fails_with("robust_epc", "bad_tube", "'belief', 'fixed' or 'set_propagation', got 'ellipsoid'");
  fails_with("robust_epc", "bad_tube", "bad_tube.tube");
  fails_with("robust_epc", "bad_margin", "bad_margin.input_margin");
  fails_with("robust_epc", "bad_margin", "'belief' or 'estimate', got 'tube'");
  fails_with("robust_epc", "margin_of_fixed", "margin_of_fixed.input_margin");
  fails_with("lqr", "not_dare", "expected a matrix, a list of diagonal entries or 'dare'");
}

TEST(RobustRegistry, DareMakesEveryHorizonGiveTheSameLqrGain) {
  // Sect. 5.2.2: the N = 25 law and the N = 10 intermediate controller share one gain.
  const ControlLoopSpec spec = AttitudeLoop();
  const ConfigNode root = ConfigNode::LoadString(kSettings, "robust.yaml");
  const Eigen::MatrixXd K10 =
      FirstStepLqrGain(ParseMpcProblem(root.Child("dare_10"), spec), spec.model);
  const Eigen::MatrixXd K25 =
      FirstStepLqrGain(ParseMpcProblem(root.Child("dare_25"), spec), spec.model);
  EXPECT_LT((K10 - K25).cwiseAbs().maxCoeff(), 1e-8 * (1.0 + K25.cwiseAbs().maxCoeff()));
  // Without it the two horizons differ.
  ConfigNode q = ConfigNode::LoadString(
      "{horizon: 2, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100]}", "q.yaml");
  const Eigen::MatrixXd K2 = FirstStepLqrGain(ParseMpcProblem(q, spec), spec.model);
  EXPECT_GT((K2 - K25).cwiseAbs().maxCoeff(), 1e-3 * K25.cwiseAbs().maxCoeff());
}

const char* kLearnedNoise = R"(
off:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  learner: {type: luenberger}
gate_default:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  learned_process_noise: true
  learner: {type: luenberger, gate_threshold: 0.05}
per_element_gate:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  learned_process_noise: true
  learner: {type: luenberger, gate_thresholds: [1, 2, 3, 4, 5, .inf]}
scalar_cap:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  learned_process_noise: true
  learned_noise_max_std: 0.02
  learner: {type: luenberger, gate_threshold: 0.05}
vector_cap:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  learned_process_noise: true
  learned_noise_max_std: [0.1, 0.1, 0.1, 0.2, 0.2, .inf]
  learner: {type: luenberger}
no_learner:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  learned_process_noise: true
cap_without_flag:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  learned_noise_max_std: 0.02
  learner: {type: luenberger}
negative_cap:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  learned_process_noise: true
  learned_noise_max_std: -0.1
  learner: {type: luenberger}
short_cap:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  learned_process_noise: true
  learned_noise_max_std: [0.1, 0.1]
  learner: {type: luenberger}
not_a_bool:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 3, lower: -2, upper: 2}]
  learned_process_noise: maybe
  learner: {type: luenberger}
)";

const RobustEpc& Robust(const Controller& c) {
  const RobustEpc* r = FindRobustEpc(c);
  if (r == nullptr) throw std::logic_error("not a robust EPC");
  return *r;
}

TEST(RobustRegistry, LearnedProcessNoiseIsOffByDefaultAndItsCapDefaultsToTheGate) {
  const ControlLoopSpec spec = AttitudeLoop();
  const ConfigNode root = ConfigNode::LoadString(kLearnedNoise, "learned.yaml");
  const auto make = [&](const char* block) {
    const ConfigNode s = root.Child(block);
    auto c = ControllerRegistry::Instance().Create("robust_epc", spec, s);
    s.CheckAllKeysUsed();
    return c;
  };
  const double inf = std::numeric_limits<double>::infinity();
  {
    auto c = make("off");
    EXPECT_FALSE(Robust(*c).learned_process_noise());
    EXPECT_EQ(Robust(*c).settings().learned_noise_max_std, inf);
  }
  {
    auto c = make("gate_default");
    EXPECT_TRUE(Robust(*c).learned_process_noise());
    EXPECT_DOUBLE_EQ(Robust(*c).settings().learned_noise_max_std, 0.05);
    EXPECT_EQ(Robust(*c).settings().learned_noise_max_stds.size(), 0);
  }
  {
    auto c = make("per_element_gate");
    Eigen::VectorXd gates(6);
    gates << 1, 2, 3, 4, 5, inf;
    EXPECT_EQ(Robust(*c).settings().learned_noise_max_stds, gates);
  }
  {
    auto c = make("scalar_cap");
    EXPECT_DOUBLE_EQ(Robust(*c).settings().learned_noise_max_std, 0.02);
  }
  {
    auto c = make("vector_cap");
    Eigen::VectorXd caps(6);
    caps << 0.1, 0.1, 0.1, 0.2, 0.2, inf;
    EXPECT_EQ(Robust(*c).settings().learned_noise_max_stds, caps);
  }
}

TEST(RobustRegistry, LearnedProcessNoiseErrorsNameTheKey) {
  const ControlLoopSpec spec = AttitudeLoop();
  const ConfigNode root = ConfigNode::LoadString(kLearnedNoise, "learned.yaml");
  const auto fails_with = [&](const char* block, const char* text) {
    try {
      ControllerRegistry::Instance().Create("robust_epc", spec, root.Child(block));
      ADD_FAILURE() << block << " was accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
  };
  fails_with("no_learner", "no_learner.learned_process_noise");
  fails_with("no_learner", "needs a 'learner' block");
  fails_with("cap_without_flag", "cap_without_flag.learned_noise_max_std");
  fails_with("cap_without_flag", "only with 'learned_process_noise: true'");
  fails_with("negative_cap", "negative_cap.learned_noise_max_std");
  fails_with("negative_cap", "must be >= 0");
  fails_with("short_cap", "short_cap.learned_noise_max_std");
  fails_with("short_cap", "expected 6 numbers, got 2");
  fails_with("not_a_bool", "not_a_bool.learned_process_noise");
}

}  // namespace
}  // namespace epc
