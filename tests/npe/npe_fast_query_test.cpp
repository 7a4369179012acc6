// The NPE query's fast path against the reference path, on random instances:
//  - NpeNonlinearTest (one recorded simulation, one reverse sweep) gives the residuals of (3.11)
//    that SqpSolver::EvaluateKkt gives (full linearization, adjoint recursion), and its early-exit
//    decision equals the decision from those residuals;
//  - the query (Compute) returns the element, status and command that the reference walk of the
//    table (CheckElement at every position, the first accepted element applied) gives.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "epc/controllers/npe/npe.hpp"
#include "epc/controllers/npe/npe_nonlinear_test.hpp"
#include "epc/nlp/quadrotor_nlp.hpp"

namespace epc {
namespace {

constexpr int kN = 10;
constexpr double kStep = 0.02;

// Relative to the larger magnitude (at least 1): the residuals are maxima of products of
// quantities of order 1 to 100.
double RelativeGap(double a, double b) {
  if (a == b) return 0.0;  // also both infinite
  return std::abs(a - b) / std::max({1.0, std::abs(a), std::abs(b)});
}

TEST(NpeNonlinearTest, ResidualsAndDecisionsEqualTheFullLinearization) {
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  const MpcProblem problem = MakeQuadrotorNlpProblem(params, kN, kStep);
  const Eigen::VectorXd u_hover = model.HoverInput();
  SqpSolver<Quadrotor> reference_solver(model, problem);
  NpeNonlinearTest<Quadrotor> fast(model, problem, 1, Eigen::VectorXd::Zero(12), u_hover);
  const int nb = problem.num_bounded_states(), m = 4;
  const Eigen::MatrixXd input_reference = u_hover.replicate(1, kN);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::bernoulli_distribution active(0.15);
  int accepted = 0, rejected_stationarity = 0, rejected_complementarity = 0, checked = 0;
  for (int trial = 0; trial < 10000; ++trial) {
    // A state and input sequence about hover at a spread that varies over the trials, and a few
    // active multipliers of either sign; the bounds of (3.11) from loose to tight.
    const double spread = 0.05 + 0.95 * (trial % 10) / 9.0;
    Eigen::VectorXd x0(12), u(m * kN), lam_state = Eigen::VectorXd::Zero(nb * kN),
                                       lam_input = Eigen::VectorXd::Zero(m * kN);
    for (int c = 0; c < 12; ++c) x0(c) = 0.3 * spread * unit(rng);
    for (int j = 0; j < kN; ++j) {
      u(j * m) = u_hover(0) * (1.0 + 0.2 * spread * unit(rng));
      for (int c = 1; c < m; ++c) u(j * m + c) = 0.05 * spread * unit(rng);
    }
    for (int i = 0; i < lam_state.size(); ++i) {
      if (active(rng)) lam_state(i) = 0.1 * unit(rng);
    }
    for (int i = 0; i < lam_input.size(); ++i) {
      if (active(rng)) lam_input(i) = 0.1 * unit(rng);
    }
    Eigen::MatrixXd reference = Eigen::MatrixXd::Zero(12, kN);
    for (int c = 0; c < 3; ++c) reference.row(c).setConstant(0.5 * unit(rng));
    const NlpKktResiduals want =
        reference_solver.EvaluateKkt(x0, reference, input_reference, u, lam_state, lam_input);
    NlpKktResiduals got;
    ASSERT_TRUE(fast.Residuals(x0, reference, input_reference, u, lam_state, lam_input, &got));
    ASSERT_TRUE(std::isfinite(want.stationarity)) << "trial " << trial;
    EXPECT_LE(RelativeGap(got.stationarity, want.stationarity), 1e-9) << "trial " << trial;
    EXPECT_LE(RelativeGap(got.primal, want.primal), 1e-9) << "trial " << trial;
    EXPECT_LE(RelativeGap(got.complementarity, want.complementarity), 1e-9) << "trial " << trial;
    // Bounds near the residuals, so that both outcomes of each bound occur.
    const double epsilon = want.stationarity * (0.5 + unit(rng) * 0.6 + 0.5);
    const double delta = want.complementarity * (0.5 + unit(rng) * 0.6 + 0.5) + 1e-12;
    const bool want_accept = want.stationarity <= epsilon && want.complementarity <= delta;
    const auto outcome =
        fast.Accepts(x0, reference, input_reference, u, lam_state, lam_input, epsilon, delta);
    ASSERT_NE(outcome, NpeNonlinearTest<Quadrotor>::Outcome::kTapeFull);
    EXPECT_EQ(outcome == NpeNonlinearTest<Quadrotor>::Outcome::kAccepted, want_accept)
        << "trial " << trial << ": stationarity " << want.stationarity << " vs " << epsilon
        << ", complementarity " << want.complementarity << " vs " << delta;
    ++checked;
    if (want_accept) {
      ++accepted;
    } else if (want.complementarity > delta) {
      ++rejected_complementarity;
    } else {
      ++rejected_stationarity;
    }
  }
  // Every branch of the decision was exercised.
  EXPECT_GT(accepted, 1000);
  EXPECT_GT(rejected_stationarity, 1000);
  EXPECT_GT(rejected_complementarity, 1000);
  EXPECT_EQ(checked, 10000);
}

TEST(NpeNonlinearTest, NonFiniteSimulationIsRejected) {
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  const MpcProblem problem = MakeQuadrotorNlpProblem(params, kN, kStep);
  NpeNonlinearTest<Quadrotor> fast(model, problem, 1, Eigen::VectorXd::Zero(12),
                                   model.HoverInput());
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(12);
  x0(7) = M_PI / 2;  // tan(theta) and 1/cos(theta) blow up
  const Eigen::VectorXd u = model.HoverInput().replicate(kN, 1);
  const Eigen::MatrixXd r = Eigen::MatrixXd::Zero(12, kN);
  const Eigen::MatrixXd ur = model.HoverInput().replicate(1, kN);
  const Eigen::VectorXd ls = Eigen::VectorXd::Zero(problem.num_state_rows());
  const Eigen::VectorXd li = Eigen::VectorXd::Zero(4 * kN);
  x0(7) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(fast.Accepts(x0, r, ur, u, ls, li, 1e9, 1e9),
            NpeNonlinearTest<Quadrotor>::Outcome::kRejected);
  NlpKktResiduals res;
  ASSERT_TRUE(fast.Residuals(x0, r, ur, u, ls, li, &res));
  EXPECT_TRUE(std::isinf(res.stationarity));
}

// A table of a few elements learned at random states about hover (deterministic worker).
std::unique_ptr<Npe<Quadrotor>> MakeLearnedNpe(int elements, std::mt19937* rng) {
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  NpeSettings settings;
  settings.worker.mode = WorkerMode::kDeterministic;
  settings.worker.latency_s = 0.05;
  settings.table_capacity = elements;
  settings.reserve_steps = 100;
  auto npe = std::make_unique<Npe<Quadrotor>>(model, MakeQuadrotorNlpProblem(params, kN, kStep),
                                              model.HoverInput(), Eigen::VectorXd::Zero(12),
                                              model.HoverInput(), settings);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  ControllerInput in;
  in.reference = Eigen::MatrixXd::Zero(12, kN);
  in.time = 0.0;
  for (int attempt = 0; attempt < 200 && npe->table().size() < elements; ++attempt) {
    in.x = Eigen::VectorXd::Zero(12);
    for (int c = 0; c < 12; ++c) in.x(c) = (c < 6 ? 0.4 : 0.15) * unit(*rng);
    for (int c = 0; c < 3; ++c) in.reference.row(c).setConstant(0.3 * unit(*rng));
    npe->Compute(in);
    in.time += 0.05;
    npe->Compute(in);
  }
  return npe;
}

TEST(NpeFastQuery, QueryEqualsTheReferenceWalkOnRandomInstances) {
  std::mt19937 rng(5);
  auto npe = MakeLearnedNpe(6, &rng);
  ASSERT_EQ(npe->table().size(), 6);
  const MpcProblem problem = MakeQuadrotorNlpProblem(QuadrotorParameters::Thesis790g(), kN, kStep);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::uniform_int_distribution<int> pick(0, 5);
  ControllerInput in;
  in.time = 10.0;  // fixed: the job a miss submits is never collected, so the table keeps 6
  int hits = 0, deep_hits = 0, misses = 0, nonlinear_rejections = 0;
  Eigen::VectorXd u_ref;
  for (int trial = 0; trial < 10000; ++trial) {
    // About a stored element's nominal state, at a spread from tiny to wide.
    const NpeElement& near = npe->table().at(pick(rng));
    const double spread = std::pow(10.0, -3.0 + 3.0 * (trial % 16) / 15.0);
    in.x = near.x_nominal;
    for (int c = 0; c < 12; ++c) in.x(c) += (c < 6 ? 0.4 : 0.15) * spread * unit(rng);
    // A zero reference, positions only, or every entry nonzero (the query skips zero entries).
    in.reference = Eigen::MatrixXd::Zero(12, kN);
    if (trial % 4 != 0) {
      for (int c = 0; c < 3; ++c) in.reference.row(c).setConstant(0.3 * unit(rng));
    }
    if (trial % 4 == 3) {
      for (int k = 0; k < kN; ++k) {
        for (int c = 0; c < 12; ++c) in.reference(c, k) += 0.02 * unit(rng);
      }
    }
    // Reference: the first element whose CheckElement accepts.
    int want_position = -1;
    for (int pos = 0; pos < npe->table().size() && want_position < 0; ++pos) {
      const auto c = npe->CheckElement(pos, in.x, in.reference, &u_ref);
      if (c.accepted) {
        want_position = pos;
      } else if (c.dual_ok && c.primal_ok) {
        ++nonlinear_rejections;
      }
    }
    const long want_id = want_position >= 0 ? npe->table().at(want_position).id : -1;
    const Eigen::VectorXd want_u = want_position >= 0
                                       ? Eigen::VectorXd(u_ref.head(4)
                                                             .cwiseMax(problem.input_lower.col(0))
                                                             .cwiseMin(problem.input_upper.col(0)))
                                       : Eigen::VectorXd();
    const ControllerOutput& out = npe->Compute(in);
    if (want_position < 0) {
      ++misses;
      EXPECT_EQ(out.status, ControllerStatus::kIntermediate) << "trial " << trial;
      continue;
    }
    ++hits;
    if (want_position > 0) ++deep_hits;
    ASSERT_EQ(out.status, ControllerStatus::kOk) << "trial " << trial;
    EXPECT_EQ(out.controller_index, want_id) << "trial " << trial;
    EXPECT_LE((out.u - want_u).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    EXPECT_EQ(npe->table().at(0).id, want_id);  // the hit moved to the front
  }
  // The instances cover hits at the front and deeper, misses, and (3.11) rejections.
  EXPECT_GT(hits, 1000);
  EXPECT_GT(deep_hits, 300);
  EXPECT_GT(misses, 1000);
  EXPECT_GT(nonlinear_rejections, 300);
}

}  // namespace
}  // namespace epc
