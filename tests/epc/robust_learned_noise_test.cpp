// The learner's uncertainty as process noise of Robust EPC (thesis Sect. 7.2): W_k = W +
// diag(sigma_learn^2) in the belief propagation (5.3) (with the ancillary gains (5.16)), the
// tightening (5.7)-(5.8) that follows, the cap / +inf rule, the argument checks, and
// allocation-free hits.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "epc/controllers/epc/robust/chance_constraint_tube.hpp"
#include "epc/controllers/epc/robust/robust_epc.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Plant {
  MpcProblem problem;
  AffineModel model;
};

// [position, velocity] at 0.1 s with a force input (mass 1), the velocity bounded to [-1, 1].
Plant DoubleIntegrator1d(int horizon) {
  const double dt = 0.1;
  Plant p;
  p.model.A = Eigen::Matrix2d{{1.0, dt}, {0.0, 1.0}};
  p.model.B = Eigen::Vector2d(0.5 * dt * dt, dt);
  p.model.c = Eigen::VectorXd::Zero(2);
  const Eigen::MatrixXd Q = Eigen::Vector2d(10.0, 1.0).asDiagonal().toDenseMatrix();
  p.problem = MpcProblem::Uniform(horizon, dt, Q, 0.1 * Eigen::MatrixXd::Identity(1, 1), Q);
  p.problem.state_size = 2;
  p.problem.input_size = 1;
  p.problem.SetStateBounds({1}, Eigen::VectorXd::Constant(1, -1.0),
                           Eigen::VectorXd::Constant(1, 1.0));
  p.problem.SetInputBounds(Eigen::VectorXd::Constant(1, -2.0), Eigen::VectorXd::Constant(1, 2.0));
  return p;
}

struct Options {
  bool learned = true;
  double process_std = 1e-3;
  double cap = kInf;
  Eigen::VectorXd caps;
  bool learn = true;
};

std::unique_ptr<RobustEpc> MakeRobust(const Plant& p, const Options& o) {
  EpcSetup setup;
  setup.model_name = "double_integrator_1d";
  setup.problem = p.problem;
  setup.model = p.model;
  setup.x_nominal = Eigen::VectorXd::Zero(2);
  setup.u_nominal = Eigen::VectorXd::Zero(1);
  EpcSettings e;
  e.learn = o.learn;
  e.worker.mode = WorkerMode::kDeterministic;
  e.max_table_size = 400;
  e.intermediate_horizon = 3;
  RobustEpcSettings r;
  r.tube.process_noise_std = Eigen::Vector2d::Constant(o.process_std);
  r.learned_process_noise = o.learned;
  r.learned_noise_max_std = o.cap;
  r.learned_noise_max_stds = o.caps;
  return std::make_unique<RobustEpc>(std::make_unique<Epc>(setup, e), r);
}

ControllerInput Input(int horizon) {
  ControllerInput in;
  in.x = Eigen::Vector2d(0.0, 0.2);
  in.reference = Eigen::Vector2d(1.0, 0.0).replicate(1, horizon);
  in.covariance = Eigen::Matrix2d{{2e-4, 3e-5}, {3e-5, 1e-3}};
  return in;
}

// Message of the std::invalid_argument `f` throws ("" if it throws none).
template <class F>
std::string InvalidArgument(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(RobustLearnedNoise, AZeroLearnedStdIsTheFixedNoiseTubeAndANonzeroOneWidensIt) {
  const int N = 10;
  const Plant p = DoubleIntegrator1d(N);
  const ControllerInput in = Input(N);
  Options fixed;
  fixed.learned = false;
  auto thesis = MakeRobust(p, fixed);
  thesis->Compute(in);

  auto robust = MakeRobust(p, {});
  EXPECT_TRUE(robust->learned_process_noise());
  EXPECT_FALSE(robust->SetLearnedProcessNoise(Eigen::Vector2d::Zero()));
  robust->Compute(in);
  // Zero learned std: bit for bit the fixed-W tube of the thesis.
  EXPECT_EQ(robust->tube().state_delta(), thesis->tube().state_delta());
  EXPECT_EQ(robust->tube().input_delta(), thesis->tube().input_delta());
  for (int k = 0; k <= N; ++k) {
    EXPECT_EQ(robust->tube().covariances()[k], thesis->tube().covariances()[k]) << "step " << k;
  }
  EXPECT_EQ(robust->last_step().learned_std, Eigen::Vector2d::Zero());
  // An empty stddev is "none" as well.
  EXPECT_FALSE(robust->SetLearnedProcessNoise(Eigen::VectorXd()));
  robust->Compute(in);
  EXPECT_EQ(robust->tube().state_delta(), thesis->tube().state_delta());

  // A nonzero learned std: every state delta of the bounded velocity grows, and so does every
  // input delta after the first (delta^u_0 depends on Sigma_0 only, (5.8)).
  const Eigen::Vector2d sigma(2e-3, 1e-2);
  EXPECT_TRUE(robust->SetLearnedProcessNoise(sigma));
  const ControllerOutput& out = robust->Compute(in);
  EXPECT_EQ(out.status, thesis->Compute(in).status);
  EXPECT_EQ(robust->last_step().learned_std, sigma);
  EXPECT_EQ(robust->last_step().learned_noise_capped, 0);
  EXPECT_EQ(robust->last_step().learned_noise_ignored, 0);
  for (int k = 0; k < N; ++k) {
    EXPECT_GT(robust->tube().state_delta()(0, k), thesis->tube().state_delta()(0, k) + 1e-6)
        << "step " << k + 1;
    if (k > 0) {
      EXPECT_GT(robust->tube().input_delta()(0, k), thesis->tube().input_delta()(0, k))
          << "step " << k;
    }
  }
  EXPECT_EQ(robust->tube().input_delta()(0, 0), thesis->tube().input_delta()(0, 0));
  // The laws' parameterization is untouched: the ancillary gains do not depend on W.
  for (int k = 0; k < N; ++k) EXPECT_EQ(robust->tube().gains()[k], thesis->tube().gains()[k]);

  // The term holds until replaced; zero removes it again.
  robust->Compute(in);
  EXPECT_EQ(robust->last_step().learned_std, sigma);
  robust->SetLearnedProcessNoise(Eigen::Vector2d::Zero());
  robust->Compute(in);
  EXPECT_EQ(robust->tube().state_delta(), thesis->tube().state_delta());
}

TEST(RobustLearnedNoise, ThePropagationAddsExactlyTheLearnedVariancePerStep) {
  // Hand-computed (5.3) on the 2-state model without a sensor: with Acl_k = A + B S_k,
  // Sigma_{k+1} = Acl_k Sigma_k Acl_k' + diag(q^2 + s^2), written out entry by entry.
  const int N = 6;
  const Plant p = DoubleIntegrator1d(N);
  const double q = 1e-3;
  Options o;
  o.process_std = q;
  auto robust = MakeRobust(p, o);
  const Eigen::Vector2d s(4e-3, 2.5e-2);
  robust->SetLearnedProcessNoise(s);
  const ControllerInput in = Input(N);
  robust->Compute(in);
  const ChanceConstraintTube& tube = robust->tube();
  EXPECT_EQ(tube.learned_process_variance(), Eigen::Vector2d(s(0) * s(0), s(1) * s(1)));
  double s00 = in.covariance(0, 0), s01 = in.covariance(0, 1), s11 = in.covariance(1, 1);
  const double w0 = q * q + s(0) * s(0), w1 = q * q + s(1) * s(1);
  const auto near = [](double a, double b) { return std::abs(a - b) <= 1e-12 * std::abs(b); };
  // An off-diagonal entry relative to its scale sqrt(Sigma_00 Sigma_11) (it may cross zero).
  const auto near_off = [](double a, double b, double scale) {
    return std::abs(a - b) <= 1e-12 * scale;
  };
  for (int k = 0; k < N; ++k) {
    const Eigen::MatrixXd& S = tube.gains()[k];
    const double a = p.model.A(0, 0) + p.model.B(0) * S(0, 0);
    const double b = p.model.A(0, 1) + p.model.B(0) * S(0, 1);
    const double c = p.model.A(1, 0) + p.model.B(1) * S(0, 0);
    const double d = p.model.A(1, 1) + p.model.B(1) * S(0, 1);
    const double n00 = a * a * s00 + 2.0 * a * b * s01 + b * b * s11 + w0;
    const double n01 = a * c * s00 + (a * d + b * c) * s01 + b * d * s11;
    const double n11 = c * c * s00 + 2.0 * c * d * s01 + d * d * s11 + w1;
    s00 = n00, s01 = n01, s11 = n11;
    const Eigen::MatrixXd& Sigma = tube.covariances()[k + 1];
    EXPECT_TRUE(near(Sigma(0, 0), s00)) << "step " << k + 1 << ": " << Sigma(0, 0) << " vs " << s00;
    const double scale = std::sqrt(s00 * s11);
    EXPECT_TRUE(near_off(Sigma(0, 1), s01, scale))
        << "step " << k + 1 << ": " << Sigma(0, 1) << " vs " << s01;
    EXPECT_TRUE(near_off(Sigma(1, 0), s01, scale)) << "step " << k + 1;
    EXPECT_TRUE(near(Sigma(1, 1), s11)) << "step " << k + 1 << ": " << Sigma(1, 1) << " vs " << s11;
    // (5.7) on the bounded velocity.
    EXPECT_TRUE(near(tube.state_delta()(0, k), std::sqrt(tube.chi_square() * s11))) << k + 1;
  }

  // The first step's difference to the fixed-W tube is exactly diag(s^2).
  Options fixed = o;
  fixed.learned = false;
  auto thesis = MakeRobust(p, fixed);
  thesis->Compute(in);
  const Eigen::MatrixXd diff = tube.covariances()[1] - thesis->tube().covariances()[1];
  EXPECT_TRUE(near(diff(0, 0), s(0) * s(0))) << diff(0, 0);
  EXPECT_TRUE(near(diff(1, 1), s(1) * s(1))) << diff(1, 1);
  EXPECT_EQ(diff(0, 1), 0.0);
  EXPECT_EQ(diff(1, 0), 0.0);
}

TEST(RobustLearnedNoise, WithASensorTheLearnedNoiseEntersThePrediction) {
  // With a sensor, Sigma_{k+1} = (P^-1 + C' V^-1 C)^-1 with P = Acl Sigma Acl' + W + diag(s^2).
  const int N = 5;
  const Plant p = DoubleIntegrator1d(N);
  auto robust = MakeRobust(p, {});
  const Eigen::Vector2d s(3e-3, 1e-2);
  robust->SetLearnedProcessNoise(s);
  ControllerInput in = Input(N);
  in.measurement_matrix = Eigen::RowVector2d(1.0, 0.0);
  in.measurement_covariance = Eigen::MatrixXd::Constant(1, 1, 1e-4);
  robust->Compute(in);
  const ChanceConstraintTube& tube = robust->tube();
  const Eigen::Matrix2d W = Eigen::Vector2d(1e-6 + s(0) * s(0), 1e-6 + s(1) * s(1)).asDiagonal();
  const Eigen::RowVector2d C = in.measurement_matrix;
  Eigen::Matrix2d Sigma = in.covariance;
  for (int k = 0; k < N; ++k) {
    const Eigen::Matrix2d Acl = p.model.A + p.model.B * tube.gains()[k];
    const Eigen::Matrix2d P = Acl * Sigma * Acl.transpose() + W;
    Sigma = (P.inverse() + C.transpose() * C / 1e-4).inverse();
    EXPECT_LT((Sigma - tube.covariances()[k + 1]).cwiseAbs().maxCoeff(), 1e-9 * Sigma.norm())
        << "step " << k + 1;
  }
}

TEST(RobustLearnedNoise, InvalidArgumentsThrowNamingTheArgumentAndChangeNothing) {
  const int N = 4;
  const Plant p = DoubleIntegrator1d(N);
  auto robust = MakeRobust(p, {});
  const Eigen::Vector2d good(1e-3, 2e-3);
  robust->SetLearnedProcessNoise(good);
  for (const Eigen::VectorXd& bad :
       {Eigen::VectorXd(Eigen::Vector2d(1e-3, std::nan(""))),
        Eigen::VectorXd(Eigen::Vector2d(-1e-3, 0.0)), Eigen::VectorXd(Eigen::Vector2d(-kInf, 0.0)),
        Eigen::VectorXd(Eigen::Vector3d(1e-3, 1e-3, 1e-3)),
        Eigen::VectorXd(Eigen::VectorXd::Zero(1))}) {
    const std::string what = InvalidArgument([&] { robust->SetLearnedProcessNoise(bad); });
    EXPECT_NE(what.find("SetLearnedProcessNoise: stddev"), std::string::npos)
        << bad.transpose() << ": '" << what << "'";
    EXPECT_EQ(robust->learned_std(), good) << "a rejected stddev must leave the term as it was";
  }
  EXPECT_NE(InvalidArgument([&] {
              robust->SetLearnedProcessNoise(Eigen::Vector3d::Zero());
            }).find("must be empty or have 2 entries, got 3"),
            std::string::npos);
  EXPECT_NE(InvalidArgument([&] {
              robust->SetLearnedProcessNoise(Eigen::Vector2d(0.0, std::nan("")));
            }).find("stddev(1)"),
            std::string::npos);

  // The tube's own setter names its argument.
  ChanceConstraintTube tube(p.problem, {});
  EXPECT_NE(InvalidArgument([&] {
              tube.SetLearnedProcessVariance(Eigen::Vector2d(kInf, 0.0));
            }).find("variance(0) must be finite"),
            std::string::npos);
  EXPECT_NE(InvalidArgument([&] {
              tube.SetLearnedProcessVariance(Eigen::Vector3d::Zero());
            }).find("variance must be empty or have 2 entries"),
            std::string::npos);

  // The settings: the cap must be >= 0 and not NaN, one per state when given per element.
  Options nan_cap;
  nan_cap.cap = std::nan("");
  EXPECT_NE(InvalidArgument([&] { MakeRobust(p, nan_cap); }).find("learned_noise_max_std "),
            std::string::npos);
  Options short_caps;
  short_caps.caps = Eigen::VectorXd::Constant(1, 0.1);
  EXPECT_NE(InvalidArgument([&] {
              MakeRobust(p, short_caps);
            }).find("learned_noise_max_stds must be empty or have 2 entries, got 1"),
            std::string::npos);
  Options negative_caps;
  negative_caps.caps = Eigen::Vector2d(0.1, -0.1);
  EXPECT_NE(InvalidArgument([&] { MakeRobust(p, negative_caps); }).find("learned_noise_max_stds"),
            std::string::npos);
}

TEST(RobustLearnedNoise, InfinityIsIgnoredWithoutACapAndCappedWithOne) {
  const int N = 6;
  const Plant p = DoubleIntegrator1d(N);
  const ControllerInput in = Input(N);

  // No cap: +inf (an untrained learner) carries no information and adds nothing.
  auto uncapped = MakeRobust(p, {});
  auto reference = MakeRobust(p, {});
  EXPECT_TRUE(uncapped->SetLearnedProcessNoise(Eigen::Vector2d(kInf, 1e-2)));
  reference->SetLearnedProcessNoise(Eigen::Vector2d(0.0, 1e-2));
  uncapped->Compute(in);
  reference->Compute(in);
  EXPECT_EQ(uncapped->learned_std(), Eigen::Vector2d(0.0, 1e-2));
  EXPECT_EQ(uncapped->last_step().learned_std, Eigen::Vector2d(0.0, 1e-2));
  EXPECT_EQ(uncapped->last_step().learned_noise_ignored, 1);
  EXPECT_EQ(uncapped->last_step().learned_noise_capped, 0);
  EXPECT_EQ(uncapped->tube().state_delta(), reference->tube().state_delta());
  EXPECT_TRUE(uncapped->tube().state_delta().allFinite());
  // All +inf: no learned term at all, the tightened set is that of the fixed W.
  EXPECT_FALSE(uncapped->SetLearnedProcessNoise(Eigen::Vector2d::Constant(kInf)));
  uncapped->Compute(in);
  EXPECT_EQ(uncapped->last_step().learned_noise_ignored, 2);
  EXPECT_EQ(uncapped->tube().saturated_rows(), 0);

  // A scalar cap: +inf and anything above it are clamped to it.
  Options scalar;
  scalar.cap = 0.02;
  auto capped = MakeRobust(p, scalar);
  EXPECT_TRUE(capped->SetLearnedProcessNoise(Eigen::Vector2d(kInf, 0.5)));
  capped->Compute(in);
  EXPECT_EQ(capped->last_step().learned_std, Eigen::Vector2d(0.02, 0.02));
  EXPECT_EQ(capped->last_step().learned_noise_capped, 2);
  EXPECT_EQ(capped->last_step().learned_noise_ignored, 0);
  reference->SetLearnedProcessNoise(Eigen::Vector2d(0.02, 0.02));
  reference->Compute(in);
  EXPECT_EQ(capped->tube().state_delta(), reference->tube().state_delta());
  capped->SetLearnedProcessNoise(Eigen::Vector2d(0.01, 0.02));  // at or below the cap: as is
  capped->Compute(in);
  EXPECT_EQ(capped->last_step().learned_std, Eigen::Vector2d(0.01, 0.02));
  EXPECT_EQ(capped->last_step().learned_noise_capped, 0);

  // Per-element caps, one of them +inf (that element then ignores +inf).
  Options per_element;
  per_element.caps = Eigen::Vector2d(kInf, 0.03);
  auto mixed = MakeRobust(p, per_element);
  mixed->SetLearnedProcessNoise(Eigen::Vector2d(kInf, kInf));
  mixed->Compute(in);
  EXPECT_EQ(mixed->last_step().learned_std, Eigen::Vector2d(0.0, 0.03));
  EXPECT_EQ(mixed->last_step().learned_noise_capped, 1);
  EXPECT_EQ(mixed->last_step().learned_noise_ignored, 1);
  mixed->SetLearnedProcessNoise(Eigen::Vector2d(0.5, 0.01));  // a finite value is never ignored
  EXPECT_EQ(mixed->learned_std(), Eigen::Vector2d(0.5, 0.01));
}

TEST(RobustLearnedNoise, OffTheCallIsIgnored) {
  const int N = 4;
  const Plant p = DoubleIntegrator1d(N);
  Options off;
  off.learned = false;
  auto robust = MakeRobust(p, off);
  EXPECT_FALSE(robust->learned_process_noise());
  EXPECT_FALSE(robust->SetLearnedProcessNoise(Eigen::Vector2d(0.1, 0.1)));
  EXPECT_FALSE(robust->SetLearnedProcessNoise(Eigen::Vector2d(std::nan(""), 0.1)));  // no throw
  EXPECT_FALSE(robust->SetLearnedProcessNoise(Eigen::Vector3d(0.1, 0.1, 0.1)));
  robust->Compute(Input(N));
  EXPECT_EQ(robust->last_step().learned_std, Eigen::Vector2d::Zero());
  EXPECT_EQ(robust->tube().learned_process_variance(), Eigen::Vector2d::Zero());
}

TEST(RobustLearnedNoiseNoMalloc, HitStepsWithALearnedNoiseDoNotAllocate) {
  // As RobustEpcNoMalloc.HitStepsDoNotAllocate, with SetLearnedProcessNoise every step (a
  // changing std, an +inf entry now and then) inside the counter.
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  const int N = 10;
  const Plant p = DoubleIntegrator1d(N);
  Options o;
  o.caps = Eigen::Vector2d(kInf, 0.05);
  auto robust = MakeRobust(p, o);
  ControllerInput in;
  in.x = Eigen::Vector2d::Zero();
  in.reference = Eigen::Vector2d(3.0, 0.0).replicate(1, N);
  in.covariance = 1e-3 * Eigen::MatrixXd::Identity(2, 2);
  in.measurement_matrix = Eigen::RowVector2d(1.0, 0.0);
  in.measurement_covariance = Eigen::MatrixXd::Constant(1, 1, 1e-4);
  Eigen::Vector2d sigma;
  const auto learned = [&](int k) {
    sigma(0) = k % 5 == 0 ? kInf : 1e-3 * (1.0 + 0.5 * std::sin(0.2 * k));
    sigma(1) = k % 7 == 0 ? kInf : 1e-2 * (1.0 + 0.5 * std::cos(0.1 * k));
  };
  const auto step = [&](const ControllerOutput& out) {
    in.x = p.model.A * in.x + p.model.B * out.u;
  };
  for (int pass = 0; pass < 3; ++pass) {  // learn the loop
    in.x.setZero();
    for (int k = 0; k < 150; ++k) {
      in.time = pass * 150 + k;
      learned(k);
      robust->SetLearnedProcessNoise(sigma);
      step(robust->Compute(in));
      robust->epc().WaitForWorker();
    }
  }
  in.x.setZero();
  long hits = 0, allocating = 0, capped = 0, ignored = 0;
  for (int k = 0; k < 150; ++k) {
    in.time = 450 + k;
    learned(k);
    long count = 0;
    bool hit = false;
    {
      testing::AllocationCounter counter;
      robust->SetLearnedProcessNoise(sigma);
      const ControllerOutput& out = robust->Compute(in);
      hit = robust->epc().last_step().hit;
      count = counter.Stop();
      step(out);
    }
    robust->epc().WaitForWorker();
    capped += robust->last_step().learned_noise_capped;
    ignored += robust->last_step().learned_noise_ignored;
    if (hit) {
      ++hits;
      if (count != 0) ++allocating;
    }
  }
  EXPECT_GT(hits, 100);
  EXPECT_EQ(allocating, 0) << "of " << hits << " hit steps";
  EXPECT_EQ(ignored, 30) << "sigma(0) = +inf every 5th step, no cap on it";
  EXPECT_EQ(capped, 22) << "sigma(1) = +inf every 7th step, capped";
}

}  // namespace
}  // namespace epc
