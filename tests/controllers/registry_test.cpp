#include "epc/controllers/registry.hpp"

#include <gtest/gtest.h>

#include "controllers/attitude_loop.hpp"
#include "epc/mpc/standard_problems.hpp"

namespace epc {
namespace {

using testing::AttitudeLoop;

const char* kSettings = R"(
lqr:
  horizon: 15
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
linear_mpc:
  horizon: 15
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  state_bounds: [{index: 0, lower: -0.35, upper: 0.35}, {index: 1, lower: -0.35, upper: 0.35}]
l1_adaptive:
  cutoff_hz: 5
  nominal: {type: lqr, settings: {horizon: 10, Q: [1, 1, 1, 1, 1, 1], R: [1, 1, 1]}}
epc:
  horizon: 15
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  max_table_size: 50
  worker: {mode: deterministic, latency_s: 0.02}
pd:
  K: [[1, 0, 0, 0.1, 0, 0], [0, 1, 0, 0, 0.1, 0], [0, 0, 1, 0, 0, 0.1]]
bad_q:
  Q: [1, 2]
  R: [1, 1, 1]
)";

TEST(ControllerRegistry, BuildsEveryBuiltInFromYamlAndReadsEveryKey) {
  const ControlLoopSpec spec = AttitudeLoop();
  const ConfigNode root = ConfigNode::LoadString(kSettings, "controllers.yaml");
  for (const char* name : {"lqr", "linear_mpc", "l1_adaptive", "epc", "pd"}) {
    const ConfigNode s = root.Child(name);
    auto c = ControllerRegistry::Instance().Create(name, spec, s);
    ASSERT_NE(c, nullptr) << name;
    s.CheckAllKeysUsed();
    ControllerInput in;
    in.x = Eigen::VectorXd::Zero(6);
    in.x(0) = 0.1;
    in.reference = Eigen::MatrixXd::Zero(6, c->horizon());
    const ControllerOutput& out = c->Compute(in);
    EXPECT_TRUE(out.u.allFinite()) << name;
    EXPECT_LT(out.u(0), 0.0) << name << " should push roll back";
  }
}

TEST(ControllerRegistry, ErrorsNameTheProblem) {
  const ControlLoopSpec spec = AttitudeLoop();
  const ConfigNode root = ConfigNode::LoadString(kSettings, "controllers.yaml");
  try {
    ControllerRegistry::Instance().Create("mpc2", spec, root.Child("lqr"));
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown controller 'mpc2'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("linear_mpc"), std::string::npos);
  }
  try {
    ControllerRegistry::Instance().Create("lqr", spec, root.Child("bad_q"));
    FAIL();
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("controllers.yaml:"), std::string::npos) << msg;
    EXPECT_NE(msg.find("bad_q.Q"), std::string::npos) << msg;
    EXPECT_NE(msg.find("expected 6 numbers, got 2"), std::string::npos) << msg;
  }
}

// The learner block's query and along_horizon: read into the adaptive controller, and a bad value
// named as the user wrote it.
TEST(ControllerRegistry, LearnerQueryAndAlongHorizonAreReadAndChecked) {
  const ControlLoopSpec spec = AttitudeLoop();
  const char* yaml = R"(
good:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  worker: {mode: deterministic, latency_s: 0.02}
  learner: {type: luenberger, query: reference, along_horizon: true}
bad_query:
  horizon: 10
  Q: [400, 400, 100, 4, 4, 1]
  R: [10, 10, 100]
  learner: {type: luenberger, query: estimate}
)";
  const ConfigNode root = ConfigNode::LoadString(yaml, "learners.yaml");
  auto c = ControllerRegistry::Instance().Create("epc", spec, root.Child("good"));
  root.Child("good").CheckAllKeysUsed();
  ControllerInput in;
  in.x = Eigen::VectorXd::Zero(6);
  in.reference = Eigen::MatrixXd::Zero(6, c->horizon());
  EXPECT_NE(c->Compute(in).status, ControllerStatus::kFallback);
  try {
    ControllerRegistry::Instance().Create("epc", spec, root.Child("bad_query"));
    FAIL();
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad_query.learner.query"), std::string::npos) << msg;
    EXPECT_NE(msg.find("expected 'state' or 'reference', got 'estimate'"), std::string::npos)
        << msg;
  }
}

}  // namespace
}  // namespace epc
