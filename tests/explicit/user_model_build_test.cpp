// Alg. 6.1 for a user's own problem: a linear (A, B) that simulates itself and a nonlinear model
// struct made a loop in one line (models/model_loop.hpp), both with references drawn in the state
// box. The stored laws are the QP's solutions, builds are reproducible, and wrong box sizes are
// refused naming the key.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "epc/controllers/baselines/linear_mpc.hpp"
#include "epc/controllers/explicit/explicit_nmpc.hpp"
#include "epc/controllers/registry.hpp"
#include "epc/io/config.hpp"
#include "epc/models/model_loop.hpp"
#include "epc/planning/cl_rrt.hpp"

namespace epc {
namespace {

/// The double integrator at 20 Hz: position and velocity, force input.
ControlLoopSpec DoubleIntegrator() {
  ControlLoopSpec spec;
  spec.model_name = "user_double_integrator";
  spec.dt = spec.period = 0.05;
  spec.model.A = (Eigen::Matrix2d() << 1.0, 0.05, 0.0, 1.0).finished();
  spec.model.B = Eigen::Vector2d(0.5 * 0.05 * 0.05, 0.05);
  spec.model.c = Eigen::Vector2d::Zero();
  spec.x_nominal = Eigen::Vector2d::Zero();
  spec.u_nominal = Eigen::VectorXd::Zero(1);
  spec.input_lower = Eigen::VectorXd::Constant(1, -1.0);
  spec.input_upper = Eigen::VectorXd::Constant(1, 1.0);
  return spec;
}

constexpr const char* kMpc =
    "horizon: 10, Q: [10, 1], R: [0.1], input_bounds: {lower: [-1], upper: [1]}, state_bounds: "
    "[{index: 1, lower: -1, upper: 1}]";

std::string Settings(const std::string& build) {
  return std::string("{") + kMpc + ", ordering: markov, build: " + build + "}";
}

const char* kBuild =
    "{sample_lower: [-2, -1], sample_upper: [2, 1], segment_s: 3.0, consecutive_covered: 6000, "
    "max_branches: 20000, threads: 1, seed: 3}";

std::unique_ptr<Controller> Build(const ControlLoopSpec& spec, const std::string& settings) {
  return ControllerRegistry::Instance().Create("explicit_nmpc", spec,
                                               ConfigNode::LoadString(settings, "user.yaml"));
}

TEST(UserModelBuild, LinearModelSimulatesItselfAndItsHitsEqualTheQp) {
  const ControlLoopSpec spec = DoubleIntegrator();
  auto c = Build(spec, Settings(kBuild));
  auto* nmpc = dynamic_cast<ExplicitNmpc*>(c.get());
  ASSERT_NE(nmpc, nullptr);
  const ExplicitDatabase& db = nmpc->database();
  // Constrained laws were found: more than the unconstrained entry alone.
  EXPECT_GT(db.size(), 3);
  EXPECT_GT(db.stats().steps, 1500);
  EXPECT_EQ(db.stats().infeasible_steps, 0);

  // The same QP solved online.
  const MpcProblem problem =
      ParseMpcProblem(ConfigNode::LoadString(std::string("{") + kMpc + "}", "t"), spec);
  LinearMpc mpc(LinearMpcSetup{problem, spec.model, spec.x_nominal, spec.u_nominal});
  // Closed-loop flights to held setpoints in the box, as the tree was grown: almost every step
  // is a hit, and every hit is the QP's solution.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> pos(-2.0, 2.0), vel(-0.9, 0.9);
  const auto simulate = AffineSimulator(spec);
  ControllerInput in;
  int steps = 0, hits = 0, constrained_hits = 0;
  for (int flight = 0; flight < 20; ++flight) {
    Eigen::VectorXd x = Eigen::Vector2d(pos(rng), vel(rng)), next;
    in.reference = Eigen::Vector2d(pos(rng), 0.0).replicate(1, 10);
    for (int k = 0; k < 60; ++k, ++steps) {
      in.x = x;
      const Eigen::VectorXd u = nmpc->Compute(in).u;
      const ControllerOutput& q = mpc.Compute(in);
      if (nmpc->last_step().hit >= 0) {
        ++hits;
        EXPECT_NEAR(u(0), q.u(0), 1e-6) << "state " << in.x.transpose();
        if (std::abs(q.u(0)) >= 1.0 - 1e-9) ++constrained_hits;
      }
      simulate(x, u, spec.period, &next);
      x = next;
    }
  }
  EXPECT_GT(hits, 0.95 * steps) << db.size() << " entries, " << hits << " hits of " << steps;
  EXPECT_GT(constrained_hits, 50);
}

TEST(UserModelBuild, StateBoxBuildIsReproducible) {
  const ControlLoopSpec spec = DoubleIntegrator();
  const std::string small =
      "{sample_lower: [-2, -1], sample_upper: [2, 1], consecutive_covered: 300, seed: 5, "
      "threads: 2}";
  auto a = Build(spec, Settings(small));
  auto b = Build(spec, Settings(small));
  const ExplicitDatabase& da = dynamic_cast<ExplicitNmpc&>(*a).database();
  const ExplicitDatabase& dbb = dynamic_cast<ExplicitNmpc&>(*b).database();
  ASSERT_EQ(da.size(), dbb.size());
  for (int i = 0; i < da.size(); ++i) EXPECT_EQ(da.active_set(i), dbb.active_set(i));
  EXPECT_EQ(da.stats().steps, dbb.stats().steps);
}

TEST(UserModelBuild, WrongBoxSizeAndFlatKeysAreRefusedByName) {
  const ControlLoopSpec spec = DoubleIntegrator();
  try {
    Build(spec, Settings("{sample_lower: [-1, -1, -1], sample_upper: [1, 1, 1]}"));
    FAIL() << "a 3-entry box for a 2-state loop was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("sample_lower"), std::string::npos) << e.what();
  }
  try {
    Build(spec, Settings("{sample_lower: [-1, -1], sample_upper: [1, 1], max_speed: 1}"));
    FAIL() << "max_speed was accepted for state-box sampling";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("max_speed"), std::string::npos) << e.what();
  }
  try {
    Build(spec, Settings("{sample_lower: [1, -1], sample_upper: [-1, 1]}"));
    FAIL() << "an inverted box was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("sample_upper"), std::string::npos) << e.what();
  }
}

TEST(UserModelBuild, AffineSimulatorStepsTheModelAndRefusesPartialSteps) {
  const ControlLoopSpec spec = DoubleIntegrator();
  const auto simulate = AffineSimulator(spec);
  Eigen::VectorXd next;
  simulate(Eigen::Vector2d(0.0, 1.0), Eigen::VectorXd::Constant(1, 1.0), 0.1, &next);
  // Two steps of x+ = A x + B u from (0, 1) with u = 1: exact kinematics.
  EXPECT_NEAR(next(0), 0.1 + 0.5 * 0.01, 1e-12);
  EXPECT_NEAR(next(1), 1.1, 1e-12);
  EXPECT_THROW(simulate(Eigen::Vector2d::Zero(), Eigen::VectorXd::Zero(1), 0.07, &next),
               std::invalid_argument);
}

/// A user's nonlinear model: a cart with quadratic drag and a stiffening spring (not the
/// controller's affine model, which is its linearization at rest).
struct DragCart {
  static constexpr int kStateSize = 2;
  static constexpr int kInputSize = 1;
  static constexpr const char* kName = "drag_cart";
  using State = Eigen::Matrix<double, 2, 1>;
  using Input = Eigen::Matrix<double, 1, 1>;
  template <class T>
  Eigen::Matrix<T, 2, 1> Derivative(const Eigen::Matrix<T, 2, 1>& x,
                                    const Eigen::Matrix<T, 1, 1>& u) const {
    using std::abs;
    Eigen::Matrix<T, 2, 1> dx;
    dx(0) = x(1);
    dx(1) = u(0) - T(0.4) * x(1) * abs(x(1)) - T(0.5) * x(0) * x(0) * x(0);
    return dx;
  }
};

TEST(UserModelBuild, NonlinearModelStructInOneLine) {
  ControlLoopSpec spec =
      ModelLoopSpec(DragCart{}, Eigen::Vector2d::Zero(), Eigen::VectorXd::Zero(1), 0.05,
                    Eigen::VectorXd::Constant(1, -1.0), Eigen::VectorXd::Constant(1, 1.0));
  spec.period = 0.05;
  // The loop simulates the nonlinear model: from rest at x = 1 the spring pulls with 0.5,
  // which the linearization at the origin does not have.
  Eigen::VectorXd next;
  spec.simulate(Eigen::Vector2d(1.0, 0.0), Eigen::VectorXd::Zero(1), 0.05, &next);
  EXPECT_LT(next(1), -0.02);
  auto c = Build(spec, Settings("{sample_lower: [-1.5, -1], sample_upper: [1.5, 1], "
                                "consecutive_covered: 800, max_branches: 3000, seed: 2}"));
  const auto& nmpc = dynamic_cast<ExplicitNmpc&>(*c);
  EXPECT_GT(nmpc.database().size(), 3);
  EXPECT_EQ(nmpc.database().signature().model_name, "drag_cart");
}

}  // namespace
}  // namespace epc
