// Every registered plant runs through `structure: single` with `pd` and `linear_mpc`: the state
// stays finite, the commands stay inside the actuator box, the summary follows the contract.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "epc/io/config.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "runner/testing_scenarios.hpp"

namespace epc {
namespace {

std::vector<std::string> PlantNames() {
  std::vector<std::string> names;
  for (const auto& [name, description] : PlantRegistry::Instance().List()) names.push_back(name);
  return names;
}

PlantSetup Build(const std::string& type) {
  const ConfigNode plant = ConfigNode::LoadString("{type: " + type + "}", "test");
  const ConfigNode metrics = ConfigNode::LoadString("{}", "test");
  return PlantRegistry::Instance().Create(PlantContext{plant, nullptr, metrics, 1});
}

/// The infinite-horizon LQR gain of (A, B) with Q = I, R = I by Riccati iteration: a stabilizing
/// static gain for the pd baseline on any plant.
Eigen::MatrixXd LqrGain(const AffineModel& m) {
  const Eigen::Index n = m.A.rows(), k = m.B.cols();
  Eigen::MatrixXd P = Eigen::MatrixXd::Identity(n, n), K(k, n);
  for (int it = 0; it < 20000; ++it) {
    const Eigen::MatrixXd S = Eigen::MatrixXd::Identity(k, k) + m.B.transpose() * P * m.B;
    K = S.ldlt().solve(m.B.transpose() * P * m.A);
    const Eigen::MatrixXd next =
        Eigen::MatrixXd::Identity(n, n) + m.A.transpose() * P * (m.A - m.B * K);
    const double change = (next - P).cwiseAbs().maxCoeff();
    P = 0.5 * (next + next.transpose());
    if (change < 1e-10 * (1.0 + P.cwiseAbs().maxCoeff())) break;
  }
  return K;
}

std::string Rows(const Eigen::MatrixXd& K) {
  std::ostringstream o;
  o.precision(17);
  o << "[";
  for (Eigen::Index r = 0; r < K.rows(); ++r) {
    o << (r ? ", " : "") << "[";
    for (Eigen::Index c = 0; c < K.cols(); ++c) o << (c ? ", " : "") << K(r, c);
    o << "]";
  }
  return o.str() + "]";
}

std::string Ones(Eigen::Index n, double v) {
  std::ostringstream o;
  o << "[";
  for (Eigen::Index i = 0; i < n; ++i) o << (i ? ", " : "") << v;
  return o.str() + "]";
}

class EveryPlant : public ::testing::TestWithParam<std::tuple<std::string, std::string>> {};

TEST_P(EveryPlant, RunsThroughTheSingleStructure) {
  const auto& [type, controller] = GetParam();
  const PlantSetup plant = Build(type);
  const double rate = 100.0;
  const ControlLoopSpec spec = plant.loop_spec(1.0 / rate);
  const Eigen::Index n = plant.state_size(), m = plant.input_size();
  std::string settings;
  if (controller == "pd") {
    settings = "{K: " + Rows(LqrGain(spec.model)) + "}";
  } else {
    settings = "{horizon: 10, Q: " + Ones(n, 1.0) + ", R: " + Ones(m, 1.0) + "}";
  }
  // Hold a point slightly off the start: every plant's flat outputs map it to a reference.
  const std::string name = "plant_" + type + "_" + controller;
  const std::string path = testing::WriteScenario(
      name, "seed: 3\nplant: {type: " + type +
                "}\ntrajectory: {type: hover, position: [0.1, 0.0, 1.0], duration_s: 2}\n"
                "control:\n  structure: single\n  loop: {controller: " +
                controller + ", rate_hz: 100, settings: " + settings + "}\n");
  RunOptions o;
  o.progress = false;
  o.out_dir = std::string(EPC_BINARY_DIR) + "/runner_tests/out_" + name;
  const RunReport r = RunScenario(path, o);
  EXPECT_NEAR(r.duration_s, 2.0, 1e-9);
  EXPECT_EQ(r.metrics.at("aborted"), 0.0);
  EXPECT_EQ(r.metrics.at("fallback_fraction"), 0.0);

  const auto log = testing::ReadLog(o.out_dir + "/log.csv");
  for (const std::string& s : plant.state_names) {
    ASSERT_EQ(log.at(s).size(), 200u) << s;
    for (double v : log.at(s)) ASSERT_TRUE(std::isfinite(v)) << s;
  }
  for (int i = 0; i < m; ++i) {
    const std::string& u = plant.input_names[static_cast<std::size_t>(i)];
    for (double v : log.at(u)) {
      ASSERT_GE(v, plant.input_lower(i) - 1e-12) << u;
      ASSERT_LE(v, plant.input_upper(i) + 1e-12) << u;
    }
  }
  std::ifstream in(o.out_dir + "/summary.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("scenario"), name);
  EXPECT_TRUE(j.at("metrics").contains(plant.tracked_quantity + "_rmse_" + plant.tracked_unit));
  for (const auto& [k, v] : j.at("metrics").items()) EXPECT_TRUE(v.is_number()) << k;
  EXPECT_TRUE(j.at("timing_us").contains("loop_controller"));
  EXPECT_EQ(j.at("plot").at("plant"), type);
}

INSTANTIATE_TEST_SUITE_P(
    Runner, EveryPlant,
    ::testing::Combine(::testing::ValuesIn(PlantNames()), ::testing::Values("pd", "linear_mpc")),
    [](const auto& info) { return std::get<0>(info.param) + "_" + std::get<1>(info.param); });

TEST(PlantRegistry, ListsTheThreeShippedPlants) {
  const auto names = PlantNames();
  for (const char* p : {"pendulum", "quadrotor", "skid_steer"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), p), names.end()) << p;
  }
}

TEST(PlantRegistry, AnUnknownPlantListsTheKnownOnes) {
  try {
    Build("hovercraft");
    FAIL() << "an unknown plant must be an error";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("hovercraft"), std::string::npos) << what;
    for (const char* p : {"pendulum", "quadrotor", "skid_steer"}) {
      EXPECT_NE(what.find(p), std::string::npos) << what;
    }
  }
}

TEST(PlantRegistry, EveryPlantsNominalPointIsAnEquilibriumOfItsModel) {
  for (const std::string& type : PlantNames()) {
    SCOPED_TRACE(type);
    const PlantSetup p = Build(type);
    const ControlLoopSpec spec = p.loop_spec(0.01);
    EXPECT_LT(spec.model.c.cwiseAbs().maxCoeff(), 1e-9) << "x*, u* must be a rest point";
    // Successive linearization at the nominal point gives the nominal model.
    AffineModel at;
    p.linearize(p.x_nominal, p.u_nominal, 0.01, &at);
    EXPECT_LT((at.A - spec.model.A).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((at.c - spec.model.c).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(PlantRegistry, SuccessiveLinearizationPredictsTheModelsStep) {
  // About (x*, u*), the affine model at (x, u) must reproduce F(x, u) - x* exactly at (x, u).
  const PlantSetup p = Build("skid_steer");
  Eigen::VectorXd x = p.x_nominal, u = p.u_nominal;
  x << 1.0, 0.3, 2.0, 0.2, 0.6, 0.1, 3.0, 4.0;
  u << 0.4, 0.2;
  AffineModel at;
  p.linearize(x, u, 0.01, &at);
  const ControlLoopSpec spec = p.loop_spec(0.01);
  const SkidSteer model = std::any_cast<SkidSteer>(spec.nonlinear_model);
  SkidSteer::State next = x;
  // One RK4 step of 0.01 s, as LinearizeDiscrete discretizes.
  const auto f = [&](const SkidSteer::State& s) {
    return model.Derivative<double>(s, SkidSteer::Input(u));
  };
  const SkidSteer::State k1 = f(next), k2 = f(next + 0.005 * k1), k3 = f(next + 0.005 * k2),
                         k4 = f(next + 0.01 * k3);
  next += 0.01 / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
  const Eigen::VectorXd predicted = at.A * (x - p.x_nominal) + at.B * (u - p.u_nominal) + at.c;
  EXPECT_LT((predicted - (next - p.x_nominal)).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
}  // namespace epc
