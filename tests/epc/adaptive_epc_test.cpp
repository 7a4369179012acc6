// EPC with model adaptation (Sect. 4.1.1): the learned offset c~ = c + p_hat and the compensating
// input u_p remove the steady-state error a constant torque leaves, on the nonlinear attitude
// dynamics (RK4), while the stored laws keep hitting.
#include "epc/controllers/epc/adaptive_epc.hpp"

#include <gtest/gtest.h>

#include <Eigen/QR>
#include <memory>
#include <utility>
#include <vector>

#include "epc/core/integrators.hpp"
#include "epc/learning/learner_factory.hpp"
#include "epc/models/quadrotor.hpp"
#include "epc/mpc/standard_problems.hpp"

namespace epc {
namespace {

struct Result {
  Eigen::VectorXd final_error;
  Eigen::VectorXd final_estimate;
  bool within_bounds = true;
  bool final_step_hit = false;
  int database_size = 0;
};

std::unique_ptr<Epc> MakeAttitudeEpc(const StandardMpc& s) {
  EpcSettings e;
  e.worker.mode = WorkerMode::kDeterministic;
  return std::make_unique<Epc>(EpcSetup{s.name, s.problem, s.model, s.x_nominal, s.u_nominal}, e);
}

// Regulates the attitude to zero for `seconds` under a constant body torque `d`.
Result Regulate(Controller* controller, const StandardMpc& s, const Eigen::Vector3d& d,
                double seconds) {
  const QuadrotorAttitude plant;  // default parameters: the 790 g vehicle
  const double dt = s.problem.dt;
  QuadrotorAttitude::State x = QuadrotorAttitude::State::Zero();
  ControllerInput in;
  in.reference = s.x_nominal.replicate(1, s.problem.horizon);
  Result r;
  const Eigen::VectorXd lo = s.problem.input_lower.col(0), hi = s.problem.input_upper.col(0);
  const long steps = std::lround(seconds / dt);
  for (long k = 0; k < steps; ++k) {
    in.x = x;
    in.time = k * dt;
    const ControllerOutput& out = controller->Compute(in);
    r.within_bounds = r.within_bounds && (out.u.array() >= lo.array() - 1e-9).all() &&
                      (out.u.array() <= hi.array() + 1e-9).all();
    const QuadrotorAttitude::Input u = out.u + d;
    x = DiscreteStep<QuadrotorAttitude, double>(plant, x, u, dt);
    r.final_step_hit = out.status == ControllerStatus::kOk;
    r.final_estimate = out.disturbance_estimate;
  }
  r.final_error = x - s.x_nominal;
  return r;
}

TEST(AdaptiveEpc, LuenbergerRemovesMostOfTheSteadyStateErrorOfAConstantTorque) {
  const StandardMpc s = MakeStandardMpc("attitude", 15, true);
  const Eigen::Vector3d d = 0.3 * s.problem.input_upper.col(0);

  auto plain = MakeAttitudeEpc(s);
  const Result nominal = Regulate(plain.get(), s, d, 4.0);

  PerturbationLearnerSettings l;
  l.type = "luenberger";
  l.num_inputs = 9;
  l.num_outputs = 6;
  l.luenberger.gain = 0.3;
  AdaptiveEpc adaptive(MakeAttitudeEpc(s),
                       std::make_unique<PerturbationEstimator>(MakePerturbationLearner(l)));
  const Result adapted = Regulate(&adaptive, s, d, 4.0);

  ASSERT_GT(nominal.final_error.head<3>().norm(), 1e-3) << "the disturbance must leave an error";
  EXPECT_LE(adapted.final_error.head<3>().norm(), 0.1 * nominal.final_error.head<3>().norm());
  ASSERT_EQ(adapted.final_estimate.size(), 3);
  EXPECT_LE((adapted.final_estimate - d).norm(), 0.05 * d.norm())
      << "estimate " << adapted.final_estimate.transpose() << " true " << d.transpose();
  EXPECT_TRUE(adapted.within_bounds);
  EXPECT_TRUE(adapted.final_step_hit) << "the laws stay precomputed under adaptation";
  EXPECT_GE(adaptive.epc().database().size(), 1);
  EXPECT_TRUE(adaptive.epc().laws_current());
}

TEST(AdaptiveEpc, WithoutCompensationTheEstimateIsStillReported) {
  const StandardMpc s = MakeStandardMpc("attitude", 10, false);
  const Eigen::Vector3d d = 0.2 * s.problem.input_upper.col(0);
  PerturbationLearnerSettings l;
  l.type = "luenberger";
  l.num_inputs = 9;
  l.num_outputs = 6;
  AdaptiveEpcSettings a;
  a.compensate = false;
  AdaptiveEpc adaptive(MakeAttitudeEpc(s),
                       std::make_unique<PerturbationEstimator>(MakePerturbationLearner(l)), a);
  const Result r = Regulate(&adaptive, s, d, 3.0);
  EXPECT_TRUE(adaptive.compensation().isZero());
  EXPECT_LE((r.final_estimate - d).norm(), 0.05 * d.norm());
  EXPECT_TRUE(r.within_bounds);
}

TEST(AdaptiveEpc, MismatchedLearnerSizesAreRejected) {
  const StandardMpc s = MakeStandardMpc("attitude", 5, false);
  PerturbationLearnerSettings l;
  l.type = "luenberger";
  l.num_inputs = 6;  // should be n + m = 9
  l.num_outputs = 6;
  EXPECT_THROW(AdaptiveEpc(MakeAttitudeEpc(s),
                           std::make_unique<PerturbationEstimator>(MakePerturbationLearner(l))),
               std::invalid_argument);
  EXPECT_THROW(AdaptiveEpc(std::unique_ptr<Epc>(), nullptr), std::invalid_argument);
  EXPECT_THROW(AdaptiveEpc(std::unique_ptr<ExplicitNmpc>(), nullptr), std::invalid_argument);
}

// With a context the query is z = [x; u; context]: the learner must take it, and a step without
// it gets the safe command (never a crash or a stale query).
TEST(AdaptiveEpc, AContextWidensTheQueryAndMustBeGiven) {
  const StandardMpc s = MakeStandardMpc("attitude", 5, false);
  PerturbationLearnerSettings l;
  l.type = "luenberger";
  l.num_inputs = 9;  // n + m, without the context
  l.num_outputs = 6;
  AdaptiveEpcSettings a;
  a.context_size = 3;
  EXPECT_THROW(AdaptiveEpc(MakeAttitudeEpc(s),
                           std::make_unique<PerturbationEstimator>(MakePerturbationLearner(l)), a),
               std::invalid_argument);
  l.num_inputs = 12;
  AdaptiveEpc epc(MakeAttitudeEpc(s),
                  std::make_unique<PerturbationEstimator>(MakePerturbationLearner(l)), a);
  ControllerInput in;
  in.x = s.x_nominal;
  in.reference = s.x_nominal.replicate(1, s.problem.horizon);
  EXPECT_EQ(epc.Compute(in).status, ControllerStatus::kFallback);
  EXPECT_TRUE(epc.Compute(in).u.allFinite());
  in.context = Eigen::Vector3d(-1.0, 0.0, 1.0);
  EXPECT_NE(epc.Compute(in).status, ControllerStatus::kFallback);
}

// Records every sample; predicts zero with full confidence.
class RecordingLearner final : public PerturbationLearner {
 public:
  using Samples = std::vector<std::pair<Eigen::VectorXd, Eigen::VectorXd>>;
  RecordingLearner(int num_inputs, int num_outputs, Samples* samples)
      : PerturbationLearner("recording", num_inputs, num_outputs), samples_(samples) {}

 private:
  void DoUpdate(const Eigen::Ref<const Eigen::VectorXd>& z,
                const Eigen::Ref<const Eigen::VectorXd>& p) override {
    samples_->emplace_back(z, p);
  }
  void DoPredict(const Eigen::Ref<const Eigen::VectorXd>& /*z*/, Eigen::Ref<Eigen::VectorXd> mean,
                 Eigen::Ref<Eigen::VectorXd> stddev) const override {
    mean.setZero();
    stddev.setZero();
  }
  Samples* samples_;
};

// The nominal one-step prediction x* + A (x - x*) + B (u - u*) + c of a standard problem.
Eigen::VectorXd NominalNext(const StandardMpc& s, const Eigen::VectorXd& x,
                            const Eigen::VectorXd& u) {
  return s.x_nominal + s.model.A * (x - s.x_nominal) + s.model.B * (u - s.u_nominal) + s.model.c;
}

// Sect. 4.1.1's sample of step k: p = x_{k+1} - x_{k+1}^nom at z = [x_k; u_k], with u_k the command
// the plant received over step k (ControllerInput::applied_input of step k + 1, else the
// controller's own command of step k), learned when x_{k+1} arrives.
TEST(AdaptiveEpc, TheSampleOfStepKUsesXkPlusOneAndTheInputAppliedAtK) {
  const StandardMpc s = MakeStandardMpc("attitude", 5, false);
  RecordingLearner::Samples samples;
  AdaptiveEpc epc(MakeAttitudeEpc(s), std::make_unique<PerturbationEstimator>(
                                          std::make_unique<RecordingLearner>(9, 6, &samples)));
  ControllerInput in;
  in.reference = s.x_nominal.replicate(1, s.problem.horizon);
  Eigen::VectorXd x0(6), x1(6), x2(6);
  x0 << 0.05, -0.02, 0.01, 0.1, 0.0, -0.1;
  x1 << 0.04, -0.01, 0.01, 0.05, 0.02, -0.05;
  x2 << 0.03, 0.0, 0.0, 0.02, 0.01, -0.02;
  in.x = x0;
  const Eigen::VectorXd u0 = epc.Compute(in).u;
  EXPECT_TRUE(samples.empty());  // nothing to learn before x_1
  // The plant received a saturated u_0: the sample of step 0 uses it, not the command.
  const Eigen::Vector3d applied(0.01, -0.02, 0.0);
  ASSERT_GT((applied - u0).norm(), 1e-3);
  in.x = x1;
  in.applied_input = applied;
  const Eigen::VectorXd u1 = epc.Compute(in).u;
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_TRUE(samples[0].first.isApprox((Eigen::VectorXd(9) << x0, applied).finished(), 1e-15));
  EXPECT_TRUE(samples[0].second.isApprox(x1 - NominalNext(s, x0, applied), 1e-12));
  // Without applied_input, the controller's own command of step 1.
  in.x = x2;
  in.applied_input.resize(0);
  epc.Compute(in);
  ASSERT_EQ(samples.size(), 2u);
  EXPECT_TRUE(samples[1].first.isApprox((Eigen::VectorXd(9) << x1, u1).finished(), 1e-15));
  EXPECT_TRUE(samples[1].second.isApprox(x2 - NominalNext(s, x1, u1), 1e-12));
  // A wrongly sized applied input is the caller's error: the safe command, no sample.
  in.applied_input = Eigen::VectorXd::Zero(2);
  EXPECT_EQ(epc.Compute(in).status, ControllerStatus::kFallback);
  EXPECT_EQ(samples.size(), 2u);
}

// LearnerQuery::kReference: the sample of step k is learned at the query of step k, the reference
// window's first column and its nominal input, with the same target p.
TEST(AdaptiveEpc, TheReferenceQueryLearnsAtTheStepsReference) {
  const StandardMpc s = MakeStandardMpc("attitude", 5, false);
  RecordingLearner::Samples samples;
  AdaptiveEpcSettings a;
  a.query = LearnerQuery::kReference;
  AdaptiveEpc epc(
      MakeAttitudeEpc(s),
      std::make_unique<PerturbationEstimator>(std::make_unique<RecordingLearner>(9, 6, &samples)),
      a);
  ControllerInput in;
  Eigen::VectorXd r0 = s.x_nominal, x0 = s.x_nominal, x1 = s.x_nominal;
  r0(0) = 0.1;
  x0(0) = 0.08;
  x1(0) = 0.09;
  in.reference = r0.replicate(1, s.problem.horizon);
  in.reference_input = Eigen::Vector3d(0.001, 0.0, -0.002).replicate(1, s.problem.horizon);
  in.x = x0;
  const Eigen::VectorXd u0 = epc.Compute(in).u;
  const Eigen::VectorXd z0 = (Eigen::VectorXd(9) << r0, in.reference_input.col(0)).finished();
  in.x = x1;
  in.reference.col(0)(0) = 0.2;  // the next step's reference must not enter step 0's sample
  epc.Compute(in);
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_TRUE(samples[0].first.isApprox(z0, 1e-15));
  EXPECT_TRUE(samples[0].second.isApprox(x1 - NominalNext(s, x0, u0), 1e-12));
}

// Predicts p = (z_0, 0, ...) with full confidence: a perturbation that varies along the window.
class FirstEntryLearner final : public PerturbationLearner {
 public:
  FirstEntryLearner() : PerturbationLearner("first_entry", 9, 6) {}

 private:
  void DoUpdate(const Eigen::Ref<const Eigen::VectorXd>& /*z*/,
                const Eigen::Ref<const Eigen::VectorXd>& /*p*/) override {}
  void DoPredict(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> mean,
                 Eigen::Ref<Eigen::VectorXd> stddev) const override {
    mean.setZero();
    mean(0) = z(0);
    stddev.setZero();
  }
};

// along_horizon: c~_j = c + p_hat + (mu(r_j, u_r,j) - mu(r_0, u_r,0)) and u_p,j = -B^+ (c~_j - c).
TEST(AdaptiveEpc, AlongTheHorizonEachStepGetsTheLearnersChangeOverTheWindow) {
  const StandardMpc s = MakeStandardMpc("attitude", 5, false);
  AdaptiveEpcSettings a;
  a.query = LearnerQuery::kReference;
  a.along_horizon = true;
  AdaptiveEpc epc(MakeAttitudeEpc(s),
                  std::make_unique<PerturbationEstimator>(std::make_unique<FirstEntryLearner>()),
                  a);
  ControllerInput in;
  in.x = s.x_nominal;
  in.reference = s.x_nominal.replicate(1, s.problem.horizon);
  for (int j = 0; j < s.problem.horizon; ++j) in.reference(0, j) = 0.01 * (j + 1);
  ASSERT_NE(epc.Compute(in).status, ControllerStatus::kFallback);
  const Eigen::MatrixXd& C = epc.epc().step_offsets();
  const Eigen::MatrixXd& U = epc.epc().step_compensation();
  const Eigen::MatrixXd B_pinv = s.model.B.completeOrthogonalDecomposition().pseudoInverse();
  const Eigen::VectorXd& p_hat = epc.perturbation_estimate();
  EXPECT_NEAR(p_hat(0), 0.01, 1e-15);  // the step's own estimate at r_0 (no filter)
  for (int j = 0; j < s.problem.horizon; ++j) {
    Eigen::VectorXd expected = s.model.c + p_hat;
    expected(0) += 0.01 * j;
    EXPECT_TRUE(C.col(j).isApprox(expected, 1e-12)) << "step " << j;
    EXPECT_TRUE(U.col(j).isApprox(-B_pinv * (expected - s.model.c), 1e-12)) << "step " << j;
  }
}

}  // namespace
}  // namespace epc
