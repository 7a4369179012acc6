// An NPE hit allocates nothing: the whole Compute call (the Controller seam, the affine laws, the
// local QP tests and the nonlinear KKT test (3.11) with its linearization) is wrapped in an
// allocation counter (tests/testing/allocation_counter.hpp).
#include <gtest/gtest.h>

#include "epc/controllers/npe/npe.hpp"
#include "epc/controllers/npe/npe_nonlinear_test.hpp"
#include "epc/nlp/quadrotor_nlp.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

TEST(NpeNoMalloc, HitStepsDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  NpeSettings settings;
  settings.worker.mode = WorkerMode::kDeterministic;
  settings.worker.latency_s = 0.05;
  settings.reserve_steps = 1000;
  Npe<Quadrotor> npe(model, MakeQuadrotorNlpProblem(params, 10, 0.02), model.HoverInput(),
                     Eigen::VectorXd::Zero(12), model.HoverInput(), settings);
  ControllerInput in;
  in.x = Eigen::VectorXd::Zero(12);
  in.reference = Eigen::MatrixXd::Zero(12, 10);
  in.reference.row(2).setConstant(0.3);
  // Learn two elements (a climb and hover), so that a hit may come from either position.
  npe.Compute(in);
  in.time = 0.1;
  ASSERT_EQ(npe.Compute(in).status, ControllerStatus::kOk);
  in.reference.row(2).setConstant(1.5);
  in.time = 0.2;
  while (npe.table().size() < 2 && in.time < 1.0) {
    npe.Compute(in);
    in.time += 0.05;
  }
  ASSERT_EQ(npe.table().size(), 2);
  // Warm-up hits at both references (sizes settle), then count.
  Eigen::MatrixXd climb = in.reference, hover = Eigen::MatrixXd::Zero(12, 10);
  hover.row(2).setConstant(0.3);
  for (int i = 0; i < 2; ++i) {
    in.reference = i == 0 ? hover : climb;
    ASSERT_EQ(npe.Compute(in).status, ControllerStatus::kOk);
  }
  long allocations = 0;
  int hits = 0;
  {
    testing::AllocationCounter counter;
    for (int i = 0; i < 20; ++i) {
      in.reference = (i % 2 == 0) ? hover : climb;  // same size: a copy, no allocation
      in.x(0) = 0.001 * i;
      in.time += 0.01;
      if (npe.Compute(in).status == ControllerStatus::kOk) ++hits;
    }
    allocations = counter.Stop();
  }
  EXPECT_EQ(hits, 20);
  EXPECT_EQ(allocations, 0);
}

// The query's test (3.11): recording, sweep and both early-exit outcomes.
TEST(NpeNoMalloc, NonlinearTestDoesNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  const MpcProblem problem = MakeQuadrotorNlpProblem(params, 10, 0.02);
  NpeNonlinearTest<Quadrotor> test(model, problem, 1, Eigen::VectorXd::Zero(12),
                                   model.HoverInput());
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(12);
  x0(3) = 0.2;
  const Eigen::VectorXd u = model.HoverInput().replicate(10, 1);
  const Eigen::MatrixXd r = Eigen::MatrixXd::Zero(12, 10);
  const Eigen::MatrixXd ur = model.HoverInput().replicate(1, 10);
  Eigen::VectorXd ls = Eigen::VectorXd::Zero(problem.num_state_rows());
  ls(0) = 0.01;
  const Eigen::VectorXd li = Eigen::VectorXd::Zero(40);
  NlpKktResiduals res;
  using Outcome = NpeNonlinearTest<Quadrotor>::Outcome;
  Outcome loose = Outcome::kTapeFull, tight_stationarity = Outcome::kTapeFull,
          tight_complementarity = Outcome::kTapeFull;
  bool residuals_ok = false;
  long allocations = 0;
  {
    testing::AllocationCounter counter;
    loose = test.Accepts(x0, r, ur, u, ls, li, 1e9, 1e9);
    tight_stationarity = test.Accepts(x0, r, ur, u, ls, li, 1e-9, 1e9);
    tight_complementarity = test.Accepts(x0, r, ur, u, ls, li, 1e9, 1e-12);
    residuals_ok = test.Residuals(x0, r, ur, u, ls, li, &res);
    allocations = counter.Stop();
  }
  EXPECT_EQ(loose, Outcome::kAccepted);
  EXPECT_EQ(tight_stationarity, Outcome::kRejected);
  EXPECT_EQ(tight_complementarity, Outcome::kRejected);
  EXPECT_TRUE(residuals_ok);
  EXPECT_EQ(allocations, 0);
}

}  // namespace
}  // namespace epc
