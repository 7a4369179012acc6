// The quadrotor's hand-written adjoint (quadrotor_adjoint.hpp) and the NPE test (3.11) on it:
//  - Evaluate is Quadrotor::Derivative<double>, bit for bit;
//  - Apply is the transposed Jacobian (forward-mode AutoDiff, LinearizeContinuous) times a;
//  - NpeNonlinearTest on the model's adjoint reaches the decisions of NpeNonlinearTest on the tape
//    (the previous path) on a recorded query set: the (x0, u, multipliers) of every (3.11) the
//    query evaluates while a table learns, and random instances about hover, at the thesis's
//    bounds and at bounds placed near the residuals (both outcomes of each bound occur).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "epc/controllers/npe/npe.hpp"
#include "epc/controllers/npe/npe_nonlinear_test.hpp"
#include "epc/core/linearize.hpp"
#include "epc/models/quadrotor_adjoint.hpp"
#include "epc/nlp/quadrotor_nlp.hpp"

namespace epc {
namespace {

constexpr int kN = 10;
constexpr double kStep = 0.02;
using Outcome = NpeNonlinearTest<Quadrotor>::Outcome;

double RelativeGap(double a, double b) {
  if (a == b) return 0.0;  // also both infinite
  return std::abs(a - b) / std::max({1.0, std::abs(a), std::abs(b)});
}

// A state with angles up to +-1.2 rad (theta away from +-pi/2) and rates up to +-5 rad/s.
Quadrotor::State RandomState(std::mt19937* rng) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  Quadrotor::State x;
  for (int c = 0; c < 6; ++c) x(c) = 3.0 * unit(*rng);
  for (int c = 6; c < 9; ++c) x(c) = 1.2 * unit(*rng);
  for (int c = 9; c < 12; ++c) x(c) = 5.0 * unit(*rng);
  return x;
}

TEST(QuadrotorDerivativeAdjoint, EvaluateIsTheModelsDerivativeBitForBit) {
  const Quadrotor model(QuadrotorParameters::Thesis790g());
  const QuadrotorDerivativeAdjoint adjoint(model);
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    const Quadrotor::State x = RandomState(&rng);
    const Quadrotor::Input u(model.HoverInput()(0) * (1.0 + unit(rng)), 0.1 * unit(rng),
                             0.1 * unit(rng), 0.05 * unit(rng));
    QuadrotorDerivativeAdjoint::Point point;
    const Quadrotor::State got = adjoint.Evaluate(x, u, &point);
    const Quadrotor::State want = model.Derivative<double>(x, u);
    for (int c = 0; c < 12; ++c) EXPECT_EQ(got(c), want(c)) << "trial " << trial << " entry " << c;
  }
}

TEST(QuadrotorDerivativeAdjoint, ApplyIsTheTransposedJacobianProduct) {
  const Quadrotor model(QuadrotorParameters::Thesis790g());
  const QuadrotorDerivativeAdjoint adjoint(model);
  std::mt19937 rng(22);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    const Quadrotor::State x = RandomState(&rng);
    const Quadrotor::Input u(model.HoverInput()(0) * (1.0 + unit(rng)), 0.1 * unit(rng),
                             0.1 * unit(rng), 0.05 * unit(rng));
    Quadrotor::State a;
    for (int c = 0; c < 12; ++c) a(c) = 10.0 * unit(rng);
    QuadrotorDerivativeAdjoint::Point point;
    adjoint.Evaluate(x, u, &point);
    Quadrotor::State x_bar;
    Quadrotor::Input u_bar;
    adjoint.Apply(point, a, &x_bar, &u_bar);
    const ContinuousJacobians<Quadrotor> jac = LinearizeContinuous(model, x, u);
    const Quadrotor::State want_x = jac.A.transpose() * a;
    const Quadrotor::Input want_u = jac.B.transpose() * a;
    for (int c = 0; c < 12; ++c) {
      EXPECT_LE(RelativeGap(x_bar(c), want_x(c)), 1e-12) << "trial " << trial << " x " << c;
    }
    for (int c = 0; c < 4; ++c) {
      EXPECT_LE(RelativeGap(u_bar(c), want_u(c)), 1e-12) << "trial " << trial << " u " << c;
    }
  }
}

// One evaluation of (3.11): the query's arguments.
struct RecordedQuery {
  Eigen::VectorXd x0, u, lam_state, lam_input;
  Eigen::MatrixXd reference;
};

// Random instances about hover, as in npe_fast_query_test.cpp.
std::vector<RecordedQuery> RandomQueries(const MpcProblem& problem, const Eigen::VectorXd& u_hover,
                                         int count) {
  const int nb = problem.num_bounded_states(), m = 4;
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::bernoulli_distribution active(0.15);
  std::vector<RecordedQuery> out;
  for (int trial = 0; trial < count; ++trial) {
    const double spread = 0.05 + 0.95 * (trial % 10) / 9.0;
    RecordedQuery q;
    q.x0.resize(12);
    q.u.resize(m * kN);
    q.lam_state = Eigen::VectorXd::Zero(nb * kN);
    q.lam_input = Eigen::VectorXd::Zero(m * kN);
    for (int c = 0; c < 12; ++c) q.x0(c) = 0.3 * spread * unit(rng);
    for (int j = 0; j < kN; ++j) {
      q.u(j * m) = u_hover(0) * (1.0 + 0.2 * spread * unit(rng));
      for (int c = 1; c < m; ++c) q.u(j * m + c) = 0.05 * spread * unit(rng);
    }
    for (int i = 0; i < q.lam_state.size(); ++i) {
      if (active(rng)) q.lam_state(i) = 0.1 * unit(rng);
    }
    for (int i = 0; i < q.lam_input.size(); ++i) {
      if (active(rng)) q.lam_input(i) = 0.1 * unit(rng);
    }
    q.reference = Eigen::MatrixXd::Zero(12, kN);
    for (int c = 0; c < 3; ++c) q.reference.row(c).setConstant(0.5 * unit(rng));
    out.push_back(q);
  }
  return out;
}

// The arguments of every (3.11) the query evaluates while a table learns (deterministic worker)
// along random walks about hover: every element passing (3.4) and (3.5) at each step's (x0, r),
// found by the reference path (CheckElement gives u; the multipliers are the element's there).
std::vector<RecordedQuery> LearningQueries(int steps) {
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  NpeSettings settings;
  settings.worker.mode = WorkerMode::kDeterministic;
  settings.worker.latency_s = 0.05;
  settings.table_capacity = 12;
  settings.reserve_steps = 100;
  const MpcProblem problem = MakeQuadrotorNlpProblem(params, kN, kStep);
  Npe<Quadrotor> npe(model, problem, model.HoverInput(), Eigen::VectorXd::Zero(12),
                     model.HoverInput(), settings);
  std::mt19937 rng(24);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<RecordedQuery> out;
  ControllerInput in;
  in.time = 0.0;
  Eigen::VectorXd u;
  for (int step = 0; step < steps; ++step) {
    // A random walk of states about hover and targets that change every 25 steps.
    if (step % 25 == 0) {
      in.x = Eigen::VectorXd::Zero(12);
      for (int c = 0; c < 12; ++c) in.x(c) = (c < 6 ? 0.4 : 0.15) * unit(rng);
      in.reference = Eigen::MatrixXd::Zero(12, kN);
      for (int c = 0; c < 3; ++c) in.reference.row(c).setConstant(0.3 * unit(rng));
    } else {
      for (int c = 0; c < 12; ++c) in.x(c) += 0.01 * unit(rng);
    }
    for (int pos = 0; pos < npe.table().size(); ++pos) {
      const auto check = npe.CheckElement(pos, in.x, in.reference, &u);
      if (!check.dual_ok || !check.primal_ok) continue;
      const NpeElement& e = npe.table().at(pos);
      RecordedQuery q;
      q.x0 = in.x;
      q.u = u;
      q.reference = in.reference;
      Eigen::VectorXd lambda_a(e.size());
      Eigen::VectorXd u_again(problem.num_variables());
      e.Evaluate(in.x, Eigen::Map<const Eigen::VectorXd>(in.reference.data(), 12 * kN), &u_again,
                 &lambda_a);
      e.SignedMultipliers(lambda_a, &q.lam_state, &q.lam_input);
      out.push_back(q);
    }
    in.time += 0.01;
    npe.Compute(in);
  }
  EXPECT_GE(npe.table().size(), 4);
  return out;
}

TEST(NpeNonlinearTest, ModelAdjointReachesTheTapesDecisionsOnARecordedQuerySet) {
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  const MpcProblem problem = MakeQuadrotorNlpProblem(params, kN, kStep);
  const Eigen::VectorXd u_hover = model.HoverInput();
  NpeNonlinearTest<Quadrotor> tape(model, problem, 1, Eigen::VectorXd::Zero(12), u_hover,
                                   NpeDifferentiation::kTape);
  NpeNonlinearTest<Quadrotor> adjoint(model, problem, 1, Eigen::VectorXd::Zero(12), u_hover);
  ASSERT_FALSE(tape.uses_model_adjoint());
  ASSERT_TRUE(adjoint.uses_model_adjoint());
  std::vector<RecordedQuery> queries = LearningQueries(600);
  const std::size_t learning = queries.size();
  const std::vector<RecordedQuery> random = RandomQueries(problem, u_hover, 4000);
  queries.insert(queries.end(), random.begin(), random.end());
  const Eigen::MatrixXd input_reference = u_hover.replicate(1, kN);
  std::mt19937 rng(25);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int accepted = 0, rejected = 0, learning_accepted = 0;
  for (std::size_t i = 0; i < queries.size(); ++i) {
    const RecordedQuery& q = queries[i];
    NlpKktResiduals want, got;
    ASSERT_TRUE(
        tape.Residuals(q.x0, q.reference, input_reference, q.u, q.lam_state, q.lam_input, &want));
    ASSERT_TRUE(
        adjoint.Residuals(q.x0, q.reference, input_reference, q.u, q.lam_state, q.lam_input, &got));
    EXPECT_LE(RelativeGap(got.stationarity, want.stationarity), 1e-12) << "query " << i;
    EXPECT_EQ(got.primal, want.primal) << "query " << i;  // the same simulation
    EXPECT_EQ(got.complementarity, want.complementarity) << "query " << i;
    // The thesis's bounds, then bounds near the residuals (both sides of each).
    const double bounds[3][2] = {
        {0.05, 0.05},
        {want.stationarity * (0.5 + unit(rng)), want.complementarity * (0.5 + unit(rng)) + 1e-12},
        {want.stationarity * (0.9 + 0.2 * unit(rng)), 1e9}};
    for (const auto& b : bounds) {
      const Outcome o_tape = tape.Accepts(q.x0, q.reference, input_reference, q.u, q.lam_state,
                                          q.lam_input, b[0], b[1]);
      const Outcome o_adjoint = adjoint.Accepts(q.x0, q.reference, input_reference, q.u,
                                                q.lam_state, q.lam_input, b[0], b[1]);
      ASSERT_NE(o_tape, Outcome::kTapeFull);
      EXPECT_EQ(o_adjoint, o_tape) << "query " << i << " epsilon " << b[0] << " delta " << b[1];
      if (o_tape == Outcome::kAccepted) {
        ++accepted;
        if (i < learning && b[0] == 0.05) ++learning_accepted;
      } else {
        ++rejected;
      }
    }
  }
  // The set covers the learning table's own tests (hits among them) and both outcomes.
  EXPECT_GT(learning, 300u);
  EXPECT_GT(learning_accepted, 100);
  EXPECT_GT(accepted, 3000);
  EXPECT_GT(rejected, 3000);
}

}  // namespace
}  // namespace epc
