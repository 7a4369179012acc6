#include "epc/learning/lwpr.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <utility>

#include "learning/cross_function.hpp"
#include "testing/matchers.hpp"

namespace epc {
namespace {

using testing::CrossSampler;
using testing::GridNmse;

LwprSettings CrossSettings() {
  LwprSettings s;
  s.init_D = 50.0;
  s.init_alpha = 250.0;
  s.w_gen = 0.2;
  return s;
}

Lwpr TrainCross2d(int num_samples, std::uint64_t seed) {
  Lwpr model(2, 1, CrossSettings());
  CrossSampler sampler(seed);
  Eigen::Vector2d x;
  Eigen::Matrix<double, 1, 1> y;
  for (int k = 0; k < num_samples; ++k) {
    y(0) = sampler.Next(&x);
    model.Update(x, y);
  }
  return model;
}

double Nmse2d(const Lwpr& model) {
  Eigen::VectorXd mean(1), stddev(1);
  return GridNmse([&](double x1, double x2) {
    model.Predict(Eigen::Vector2d(x1, x2), mean, stddev);
    return mean(0);
  });
}

// Bounds on field counts and nMSE below come from the authors' C library (LWPR 1.2) run on the
// same sample streams with the same settings (its default build, the inputs of these tests fed
// through lwpr_update, its predictions on the same grid): 2-D cross 53 fields at nMSE 0.02314,
// full metric (seed 8) 55 at 0.02164, meta-learning (seed 9) 61 at 0.02022; 10-D 401 fields at
// nMSE 0.01375 with 3 never trustworthy; the 9-input trajectory stream 75 fields. The tests
// allow 5% more fields and no worse nMSE (to the 4th digit).

TEST(Lwpr, LearnsCrossFunction2d) {
  const Lwpr model = TrainCross2d(20000, 1);
  const double nmse = Nmse2d(model);
  const int num_rfs = model.num_receptive_fields();
  RecordProperty("nmse", std::to_string(nmse));
  RecordProperty("receptive_fields", num_rfs);
  std::printf("[ LWPR 2-D ] nMSE %.4f with %d receptive fields\n", nmse, num_rfs);
  EXPECT_LE(nmse, 0.0232);
  EXPECT_GE(num_rfs, 40);
  EXPECT_LE(num_rfs, 55);  // reference: 53
  EXPECT_EQ(model.num_trustworthy_fields(), num_rfs);
  EXPECT_FALSE(model.receptive_field_cap_reached());
  EXPECT_EQ(model.num_fields_refused(), 0);
}

TEST(Lwpr, ConfidenceFiniteInsideInfiniteFarOutside) {
  const Lwpr model = TrainCross2d(5000, 2);
  const LearnerPrediction inside = model.Predict(Eigen::Vector2d(0.3, -0.4));
  EXPECT_TRUE(std::isfinite(inside.stddev(0)));
  EXPECT_GT(inside.stddev(0), 0.0);
  const LearnerPrediction outside = model.Predict(Eigen::Vector2d(6.0, 6.0));
  EXPECT_TRUE(std::isinf(outside.stddev(0)));
  EXPECT_EQ(outside.mean(0), 0.0);
}

TEST(Lwpr, ConstantFunctionNeedsOneField) {
  LwprSettings s;
  s.init_D = 0.5;  // one field covers the whole input range
  Lwpr model(2, 1, s);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix<double, 1, 1> y(1.7);
  for (int k = 0; k < 2000; ++k) model.Update(Eigen::Vector2d(u(rng), u(rng)), y);
  EXPECT_EQ(model.num_receptive_fields(), 1);
  const LearnerPrediction p = model.Predict(Eigen::Vector2d(0.2, 0.1));
  EXPECT_NEAR(p.mean(0), 1.7, 1e-9);
  EXPECT_LT(p.stddev(0), 1e-6);
}

Eigen::VectorXd Embed10d(double x1, double x2, const Eigen::VectorXd& irrelevant) {
  Eigen::VectorXd z(10);
  z << x1, x2, (x1 + x2) / std::sqrt(2.0), (x1 - x2) / std::sqrt(2.0), irrelevant;
  return z;
}

TEST(Lwpr, LearnsCrossFunctionWithRedundantAndIrrelevantInputs10d) {
  Lwpr model(10, 1, CrossSettings());
  CrossSampler sampler(4);
  std::normal_distribution<double> irrelevant(0.0, 0.05);
  Eigen::Vector2d x;
  Eigen::VectorXd noise(6);
  Eigen::Matrix<double, 1, 1> y;
  for (int k = 0; k < 20000; ++k) {
    y(0) = sampler.Next(&x);
    for (int i = 0; i < 6; ++i) noise(i) = irrelevant(sampler.rng());
    model.Update(Embed10d(x(0), x(1), noise), y);
  }
  Eigen::VectorXd mean(1), stddev(1);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(6);
  const double nmse = GridNmse([&](double x1, double x2) {
    model.Predict(Embed10d(x1, x2, zero), mean, stddev);
    return mean(0);
  });
  const int num_rfs = model.num_receptive_fields();
  RecordProperty("nmse", std::to_string(nmse));
  std::printf("[ LWPR 10-D ] nMSE %.4f with %d receptive fields, %d trustworthy\n", nmse, num_rfs,
              model.num_trustworthy_fields());
  EXPECT_LE(nmse, 0.0138);  // reference: 0.01375
  EXPECT_LE(num_rfs, 421);  // reference: 401
  EXPECT_GE(num_rfs, 300);
  // Fields become trustworthy by their number of updates: nearly all do (reference: 3 of 401
  // never do; counting summed activation instead left 13% of the fields untrusted here).
  EXPECT_GE(model.num_trustworthy_fields(), num_rfs - static_cast<int>(0.01 * num_rfs));
}

TEST(Lwpr, OutputsLearnIndependently) {
  // Each output has its own receptive fields: a two-output model predicts exactly what two
  // single-output models trained on the same inputs predict.
  Lwpr both(1, 2, LwprSettings{});
  Lwpr first(1, 1, LwprSettings{});
  Lwpr second(1, 1, LwprSettings{});
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 3000; ++k) {
    const Eigen::VectorXd x = Eigen::VectorXd::Constant(1, u(rng));
    const Eigen::Vector2d y(2.0 * x(0), std::sin(3.0 * x(0)));
    both.Update(x, y);
    first.Update(x, y.head<1>());
    second.Update(x, y.tail<1>());
  }
  EXPECT_EQ(both.num_receptive_fields(0), first.num_receptive_fields());
  EXPECT_EQ(both.num_receptive_fields(1), second.num_receptive_fields());
  for (const double x : {-0.7, 0.0, 0.3}) {
    const Eigen::VectorXd q = Eigen::VectorXd::Constant(1, x);
    const LearnerPrediction p = both.Predict(q);
    EXPECT_EQ(p.mean(0), first.Predict(q).mean(0));
    EXPECT_EQ(p.mean(1), second.Predict(q).mean(0));
    EXPECT_EQ(p.stddev(1), second.Predict(q).stddev(0));
    EXPECT_NEAR(p.mean(0), 2.0 * x, 0.02);
    EXPECT_NEAR(p.mean(1), std::sin(3.0 * x), 0.1);
  }
}

TEST(Lwpr, NormalizationMakesScaledProblemsEquivalent) {
  const double kScaleIn = 10.0, kScaleOut = 3.0;
  LwprSettings scaled = CrossSettings();
  scaled.norm_in = Eigen::Vector2d::Constant(kScaleIn);
  scaled.norm_out = Eigen::VectorXd::Constant(1, kScaleOut);
  Lwpr a(2, 1, CrossSettings());
  Lwpr b(2, 1, scaled);
  CrossSampler sampler(6);
  Eigen::Vector2d x;
  for (int k = 0; k < 3000; ++k) {
    const double y = sampler.Next(&x);
    a.Update(x, Eigen::VectorXd::Constant(1, y));
    b.Update(kScaleIn * x, Eigen::VectorXd::Constant(1, kScaleOut * y));
  }
  const Eigen::Vector2d q(0.2, -0.3);
  EXPECT_EQ(a.num_receptive_fields(), b.num_receptive_fields());
  EXPECT_NEAR(kScaleOut * a.Predict(q).mean(0), b.Predict(kScaleIn * q).mean(0), 1e-9);
  EXPECT_NEAR(kScaleOut * a.Predict(q).stddev(0), b.Predict(kScaleIn * q).stddev(0), 1e-9);
}

TEST(Lwpr, JacobianMatchesFiniteDifferences) {
  for (const bool diag_only : {true, false}) {
    LwprSettings s = CrossSettings();
    s.diag_only = diag_only;
    s.norm_in = Eigen::Vector2d(1.0, 2.0);
    s.norm_out = Eigen::VectorXd::Constant(1, 0.5);
    Lwpr model(2, 1, s);
    CrossSampler sampler(7);
    Eigen::Vector2d x;
    for (int k = 0; k < 4000; ++k) {
      const double y = sampler.Next(&x);
      model.Update(x, Eigen::VectorXd::Constant(1, y));
    }
    Eigen::VectorXd mean(1), stddev(1), mp(1), mm(1), sd(1);
    Eigen::MatrixXd J(1, 2), Jfd(1, 2);
    for (const Eigen::Vector2d& q : {Eigen::Vector2d(0.1, 0.2), Eigen::Vector2d(-0.5, 0.35)}) {
      model.PredictWithJacobian(q, mean, stddev, J);
      EXPECT_NEAR(mean(0), model.Predict(q).mean(0), 1e-14);
      const double h = 1e-6;
      for (int i = 0; i < 2; ++i) {
        Eigen::Vector2d qp = q, qm = q;
        qp(i) += h;
        qm(i) -= h;
        model.Predict(qp, mp, sd);
        model.Predict(qm, mm, sd);
        Jfd(0, i) = (mp(0) - mm(0)) / (2 * h);
      }
      EXPECT_TRUE(testing::MatrixNear(J, Jfd, 1e-5, 1e-5)) << "diag_only " << diag_only;
    }
  }
}

TEST(Lwpr, FullMetricLearnsCrossFunction) {
  LwprSettings s = CrossSettings();
  s.diag_only = false;
  Lwpr model(2, 1, s);
  CrossSampler sampler(8);
  Eigen::Vector2d x;
  for (int k = 0; k < 20000; ++k) {
    const double y = sampler.Next(&x);
    model.Update(x, Eigen::VectorXd::Constant(1, y));
  }
  EXPECT_LE(Nmse2d(model), 0.0217);             // reference: 0.02164
  EXPECT_LE(model.num_receptive_fields(), 57);  // reference: 55
}

TEST(Lwpr, MetaLearningLearnsCrossFunction) {
  LwprSettings s = CrossSettings();
  s.meta = true;
  Lwpr model(2, 1, s);
  CrossSampler sampler(9);
  Eigen::Vector2d x;
  for (int k = 0; k < 20000; ++k) {
    const double y = sampler.Next(&x);
    model.Update(x, Eigen::VectorXd::Constant(1, y));
  }
  EXPECT_LE(Nmse2d(model), 0.0203);             // reference: 0.02022
  EXPECT_LE(model.num_receptive_fields(), 64);  // reference: 61
}

TEST(Lwpr, AddsProjectionsWhenTheyPayOff) {
  // Inputs of very different spread make the PLS directions differ from the gradient of y, so
  // two projections cannot fit y; three can. One wide field with a fixed metric isolates the
  // projection logic.
  auto train = [](double add_threshold) {
    LwprSettings s;
    s.init_D = 0.05;
    s.update_D = false;
    s.add_threshold = add_threshold;
    Lwpr model(3, 1, s);
    std::mt19937_64 rng(10);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Eigen::Vector3d z;
    for (int k = 0; k < 8000; ++k) {
      z << u(rng), 0.5 * u(rng), 0.25 * u(rng);
      model.Update(z, Eigen::VectorXd::Constant(1, z(0) + 2.0 * z(1) + 4.0 * z(2)));
    }
    double sse = 0.0;
    for (int k = 0; k < 200; ++k) {
      z << u(rng), 0.5 * u(rng), 0.25 * u(rng);
      const double e = model.Predict(z).mean(0) - (z(0) + 2.0 * z(1) + 4.0 * z(2));
      sse += e * e;
    }
    return std::make_pair(model.receptive_field(0, 0).num_projections, std::sqrt(sse / 200));
  };
  const auto [projections, rms] = train(0.5);
  const auto [projections_fixed, rms_fixed] = train(1e-9);  // never adds
  EXPECT_EQ(projections, 3);
  EXPECT_EQ(projections_fixed, 2);
  EXPECT_LT(rms, 0.1 * rms_fixed);
}

TEST(Lwpr, ReachingTheReceptiveFieldCapIsReported) {
  LwprSettings s = CrossSettings();
  s.max_receptive_fields = 10;
  Lwpr model(2, 1, s);
  CrossSampler sampler(11);
  Eigen::Vector2d x;
  for (int k = 0; k < 2000; ++k) {
    const double y = sampler.Next(&x);
    model.Update(x, Eigen::VectorXd::Constant(1, y));
    if (model.num_receptive_fields() < 10) {
      EXPECT_FALSE(model.receptive_field_cap_reached());
      EXPECT_EQ(model.num_fields_refused(), 0);
    }
  }
  EXPECT_EQ(model.num_receptive_fields(), 10);
  EXPECT_TRUE(model.receptive_field_cap_reached());
  // The cross needs about 50 fields: many samples found none above w_gen.
  EXPECT_GT(model.num_fields_refused(0), 100);
  EXPECT_EQ(model.num_fields_refused(), model.num_fields_refused(0));
  const Lwpr loaded = Lwpr::FromJson(model.ToJson());
  EXPECT_EQ(loaded.num_fields_refused(0), model.num_fields_refused(0));
  EXPECT_TRUE(loaded.receptive_field_cap_reached());
}

// A stream like the EPC scenarios' learner sees: 9 inputs along a smooth random path (sums of
// three sinusoids per input, 100 Hz), 6 outputs scaled 1e-4 and 0.02, with the scenarios'
// settings (ch4_line_fans: init_D 1, init_alpha 100, w_gen 0.2, norm_in, norm_out).
TEST(Lwpr, TrajectoryStreamNeedsNoMoreFieldsThanTheReference) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.01);
  double f[9][3], phase[9][3], amp[9][3];
  for (int i = 0; i < 9; ++i) {
    for (int j = 0; j < 3; ++j) {
      f[i][j] = 0.05 + 0.5 * (u(rng) + 1);
      phase[i][j] = 3 * u(rng);
      amp[i][j] = 0.5 * u(rng);
    }
  }
  LwprSettings s;
  s.init_D = 1.0;
  s.init_alpha = 100.0;
  s.w_gen = 0.2;
  s.norm_in = (Eigen::VectorXd(9) << 1, 1, 1, 1, 1, 1, 2, 2, 2).finished();
  s.norm_out = (Eigen::VectorXd(6) << 1e-4, 1e-4, 1e-4, 0.02, 0.02, 0.02).finished();
  Lwpr model(9, 6, s);
  Eigen::VectorXd z(9), p(6);
  for (int k = 0; k < 60000; ++k) {
    const double t = k * 0.01;
    for (int i = 0; i < 9; ++i) {
      z(i) = 0;
      for (int j = 0; j < 3; ++j) {
        z(i) += amp[i][j] * std::sin(2 * M_PI * f[i][j] * t + phase[i][j]);
      }
    }
    z.tail(3) *= 2.0;
    for (int i = 0; i < 3; ++i) {
      p(i) = 1e-4 * (z(3 + i) + noise(rng));
      p(3 + i) = 0.02 * (-0.3 * z(3 + i) * std::abs(z(3 + i)) + 0.2 * std::sin(2.0 * z(i)) +
                         0.1 * z(6 + i) * z((i + 1) % 3) + noise(rng));
    }
    model.Update(z, p);
  }
  // The metrics stay near init_D, as the reference's do (geometric mean of D_jj 1.237 there;
  // 2.10 here, with 187 fields, when the metric followed the summed per-projection cost).
  double log_sum = 0.0;
  int count = 0;
  for (int o = 0; o < 6; ++o) {
    for (int i = 0; i < model.num_receptive_fields(o); ++i) {
      const Eigen::MatrixXd D = model.receptive_field(o, i).D;
      for (int j = 0; j < 9; ++j) {
        log_sum += std::log(D(j, j));
        ++count;
      }
    }
  }
  const double geometric_mean_D = std::exp(log_sum / count);
  std::printf("[ LWPR 9x6 ] %d receptive fields, geometric mean of D_jj %.3f\n",
              model.num_receptive_fields(), geometric_mean_D);
  EXPECT_LE(model.num_receptive_fields(), 78);  // reference: 75
  EXPECT_LT(geometric_mean_D, 1.3);             // reference: 1.237
}

TEST(Lwpr, FieldIsTrustworthyAfterMoreThanTwoNUpdates) {
  // One wide field; samples far from its centre (w ~ 0.55) each count as one update. With
  // n = 2 the field predicts once its forgetting-weighted count n_1 exceeds 2n = 4 at an
  // update: the creating sample does not train it, updates 1-5 leave n_1 at 4.99, the 6th
  // finds n_1 > 4. (Counting summed activation, W > 2(n + 1) = 6, took 10 such updates.)
  LwprSettings s;
  s.init_D = 1.0;
  Lwpr model(2, 1, s);
  const Eigen::Matrix<double, 1, 1> y(0.5);
  model.Update(Eigen::Vector2d(0.0, 0.0), y);
  for (int k = 1; k <= 6; ++k) {
    EXPECT_FALSE(model.receptive_field(0, 0).trustworthy) << "after " << k - 1 << " updates";
    EXPECT_TRUE(std::isinf(model.Predict(Eigen::Vector2d(0.0, 0.0)).stddev(0)));
    const double a = 0.3 * k;
    model.Update(Eigen::Vector2d(1.1 * std::cos(a), 1.1 * std::sin(a)), y);
  }
  ASSERT_EQ(model.num_receptive_fields(), 1);
  EXPECT_TRUE(model.receptive_field(0, 0).trustworthy);
  EXPECT_NEAR(model.Predict(Eigen::Vector2d(0.0, 0.0)).mean(0), 0.5, 1e-9);
}

// require_noise_estimate: a trustworthy field predicts only once its leave-one-out statistics have
// begun (n_1 (1 - lambda_1) > 0.1, about 100 updates at lambda = 0.999); before, its noise estimate
// and a lone field's bound would be 0.
TEST(Lwpr, RequireNoiseEstimateWaitsForTheLeaveOneOutStatistics) {
  LwprSettings s;
  s.init_D = 1.0;
  s.require_noise_estimate = true;
  Lwpr model(2, 1, s);
  const Eigen::Matrix<double, 1, 1> y(0.5);
  model.Update(Eigen::Vector2d(0.0, 0.0), y);
  int k = 0;
  while (std::isinf(model.Predict(Eigen::Vector2d(0.0, 0.0)).stddev(0)) && k < 300) {
    const double a = 0.3 * ++k;
    model.Update(Eigen::Vector2d(1.1 * std::cos(a), 1.1 * std::sin(a)), y);
  }
  ASSERT_EQ(model.num_receptive_fields(), 1);
  EXPECT_GT(k, 90);  // trustworthy from the 6th update on, as in the test above
  EXPECT_LT(k, 120);
  EXPECT_NEAR(model.Predict(Eigen::Vector2d(0.0, 0.0)).mean(0), 0.5, 1e-9);
  // The setting survives a round trip; a file without it reads as the library's rule.
  EXPECT_TRUE(Lwpr::FromJson(model.ToJson()).settings().require_noise_estimate);
}

// The predictive bound in the library's form, sqrt(sum w sigma_j^2 (1 + w lev) + spread) / W: a
// lone field's bound grows as 1/sqrt(w) when the query leaves it (the old weighted-mean form
// stayed near the field's noise, about 1.2 times it at w = 0.1 here), so the gate sees a new
// region.
TEST(Lwpr, ThePredictiveBoundGrowsAsTheQueryLeavesTheField) {
  LwprSettings s;
  s.init_D = 1.0;
  s.update_D = false;
  Lwpr model(1, 1, s);
  for (int k = 0; k < 400; ++k) {
    const double x = 0.3 * std::sin(0.7 * k);
    model.Update(Eigen::VectorXd::Constant(1, x),
                 Eigen::VectorXd::Constant(1, 0.1 * std::sin(37.0 * k)));
  }
  ASSERT_EQ(model.num_receptive_fields(), 1);
  const double centre = model.Predict(Eigen::VectorXd::Constant(1, 0.0)).stddev(0);
  const double far = model.Predict(Eigen::VectorXd::Constant(1, std::sqrt(2.0 * std::log(10.0))))
                         .stddev(0);  // w = 0.1
  ASSERT_TRUE(std::isfinite(centre) && centre > 0.0);
  EXPECT_GT(far / centre, 2.5);
  EXPECT_LT(far / centre, 4.0);
}

TEST(Lwpr, PrunesOverlappingFields) {
  LwprSettings s;
  s.init_D = 50.0;
  s.w_gen = 0.5;
  s.w_prune = 0.6;
  Lwpr model(1, 1, s);
  // Two fields created close together; a sample between them activates both above w_prune.
  model.Update(Eigen::VectorXd::Constant(1, 0.0), Eigen::VectorXd::Constant(1, 0.0));
  model.Update(Eigen::VectorXd::Constant(1, 0.25), Eigen::VectorXd::Constant(1, 0.0));
  ASSERT_EQ(model.num_receptive_fields(), 2);
  model.Update(Eigen::VectorXd::Constant(1, 0.125), Eigen::VectorXd::Constant(1, 0.0));
  EXPECT_EQ(model.num_receptive_fields(), 1);
}

TEST(Lwpr, NewFieldStartsFromTheLibrarysStatistics) {
  // The library's lwpr_aux_init_rf: a new field's storage is zeroed, so its input mean x_0
  // starts at 0, not at its centre; beta_0 is the creating sample's y, or, for a field made
  // from a template (the most activated field, trustworthy and activated in
  // (0.1 w_gen, w_gen]), the template's beta_0, copied with its metric and learning rates.
  LwprSettings s;
  s.init_D = 1.0;
  s.update_D = false;  // the template's metric stays init_D: activations known in advance
  Lwpr model(2, 1, s);
  const Eigen::Vector2d c(0.3, -0.2);
  model.Update(c, Eigen::VectorXd::Constant(1, 0.7));
  ASSERT_EQ(model.num_receptive_fields(), 1);
  LwprReceptiveFieldInfo first = model.receptive_field(0, 0);
  EXPECT_EQ(first.center, c);
  EXPECT_EQ(first.mean, Eigen::Vector2d::Zero());  // formerly the centre
  EXPECT_EQ(first.beta0, 0.7);
  EXPECT_FALSE(first.trustworthy);
  // The first update replaces the initial means: they carry the weight sum_w = 1e-10.
  const Eigen::Vector2d z1(0.5, -0.1);
  model.Update(z1, Eigen::VectorXd::Constant(1, 0.9));
  first = model.receptive_field(0, 0);
  EXPECT_TRUE(testing::MatrixNear(first.mean, z1, 1e-9, 0.0));
  EXPECT_NEAR(first.beta0, 0.9, 1e-9);
  // Made trustworthy (n_1 > 2n) by samples around c with outputs 0.9 and 1.1.
  for (int k = 0; k < 10; ++k) {
    const double a = 0.6 * k;
    model.Update(c + 0.3 * Eigen::Vector2d(std::cos(a), std::sin(a)),
                 Eigen::VectorXd::Constant(1, k % 2 == 0 ? 0.9 : 1.1));
  }
  ASSERT_EQ(model.num_receptive_fields(), 1);
  ASSERT_TRUE(model.receptive_field(0, 0).trustworthy);
  // A sample 2.4 away activates it with w = exp(-0.5 * 2.4^2) = 0.056, in (0.01, 0.1]: it
  // updates the template (above w_cutoff), then the new field copies the template's state.
  const Eigen::Vector2d far = c + Eigen::Vector2d(2.4, 0.0);
  model.Update(far, Eigen::VectorXd::Constant(1, -3.0));
  ASSERT_EQ(model.num_receptive_fields(), 2);
  const LwprReceptiveFieldInfo t = model.receptive_field(0, 0);
  const LwprReceptiveFieldInfo made = model.receptive_field(0, 1);
  EXPECT_EQ(made.center, far);
  EXPECT_EQ(made.mean, Eigen::Vector2d::Zero());
  EXPECT_EQ(made.beta0, t.beta0);  // formerly y = -3
  EXPECT_NE(made.beta0, -3.0);
  EXPECT_EQ(made.D, t.D);
  EXPECT_EQ(made.alpha, t.alpha);
  EXPECT_EQ(made.num_projections, t.num_projections);
  EXPECT_FALSE(made.trustworthy);
}

TEST(Lwpr, LeverageNearOneLeavesTheMetricBounded) {
  // A field sees 300 samples exactly at its centre with outputs of tiny variance (so its
  // input mean is its centre and its score statistics a_ss,r only hold their initial 1e-10),
  // then samples around it. The first of those carries nearly all of a_ss,r: its leverage h
  // reaches 1 and beyond (up to 2.4 on this stream). The former clamp 1 - h >= 1e-4 then
  // added it to the metric's memory traces 1e4-fold, and the traces' next gradients narrowed
  // the field's D 2199-fold (maximum of diag D over the stream); the library's own division
  // by 1 - h narrows it 1.09-fold here, and leaving samples of h >= 0.9 out of the traces
  // 2.57-fold (the curvature along x2 makes some narrowing the cost's optimum; the stream is
  // chaotic enough that whether the one sample of h in [0.95, 0.99) enters decides between
  // the two).
  LwprSettings s;
  s.init_D = 1.0;
  s.init_alpha = 250.0;
  Lwpr model(2, 1, s);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> tiny(0.0, 1e-6);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Vector2d c(0.0, 0.0);
  for (int k = 0; k <= 300; ++k) model.Update(c, Eigen::VectorXd::Constant(1, 1.0 + tiny(rng)));
  ASSERT_EQ(model.num_receptive_fields(), 1);
  ASSERT_TRUE(model.receptive_field(0, 0).trustworthy);
  const double D0 = model.receptive_field(0, 0).D.diagonal().maxCoeff();
  double max_D = 0.0;
  bool finite = true;
  for (int k = 0; k < 5000; ++k) {
    const Eigen::Vector2d x(0.5 * u(rng), 0.5 * u(rng));
    const double y = 1.0 + 0.5 * x(0) - x(1) * x(1) + 0.01 * u(rng);
    model.Update(x, Eigen::VectorXd::Constant(1, y));
    for (int i = 0; i < model.num_receptive_fields(); ++i) {
      max_D = std::max(max_D, model.receptive_field(0, i).D.diagonal().maxCoeff());
    }
    finite = finite && std::isfinite(model.Predict(Eigen::Vector2d(0.1, 0.1)).mean(0));
  }
  std::printf("[ LWPR h -> 1 ] diag D grew at most %.3f-fold, %d receptive fields\n", max_D / D0,
              model.num_receptive_fields());
  EXPECT_TRUE(finite);
  EXPECT_LE(max_D, 4.0 * D0);
  // The field keeps covering the samples' square; its linear model misses the curvature
  // -x2^2 by about its mean -1/12 over the square.
  for (const Eigen::Vector2d& q : {Eigen::Vector2d(0.2, -0.1), Eigen::Vector2d(-0.3, 0.3)}) {
    const LearnerPrediction p = model.Predict(q);
    ASSERT_TRUE(std::isfinite(p.stddev(0)));
    EXPECT_NEAR(p.mean(0), 1.0 + 0.5 * q(0) - q(1) * q(1), 0.12);
  }
}

// Seals a model file as the writer does: FNV-1a 64 of payload.dump() in 16 hex digits.
std::string Sealed(nlohmann::json file) {
  std::uint64_t hash = 1469598103934665603ull;
  for (const unsigned char ch : file["payload"].dump()) {
    hash ^= ch;
    hash *= 1099511628211ull;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%016" PRIx64, hash);
  file["checksum"] = buf;
  return file.dump();
}

TEST(Lwpr, PruningRemovesTheNarrowerField) {
  // Two fields 0.25 apart, the second made four times narrower in the model file; a sample
  // between them activates both above w_prune. The paper removes the narrower one (the C
  // library the wider one).
  LwprSettings s;
  s.init_D = 4.0;
  s.w_gen = 0.5;
  s.w_prune = 0.6;
  s.update_D = false;
  Lwpr model(1, 1, s);
  model.Update(Eigen::VectorXd::Constant(1, 0.0), Eigen::VectorXd::Constant(1, 0.0));
  nlohmann::json file = nlohmann::json::parse(model.ToJson());
  nlohmann::json second = file["payload"]["outputs"][0][0];
  second["c"]["data"][0] = 0.25;
  second["x0"]["data"][0] = 0.25;
  second["M"]["data"][0] = 4.0;  // D = 16
  file["payload"]["outputs"][0].push_back(second);
  Lwpr two = Lwpr::FromJson(Sealed(file));
  ASSERT_EQ(two.num_receptive_fields(), 2);
  // Activations at 0.2: exp(-0.5 * 4 * 0.04) = 0.92 (wide), exp(-0.5 * 16 * 0.0025) = 0.98.
  two.Update(Eigen::VectorXd::Constant(1, 0.2), Eigen::VectorXd::Constant(1, 0.0));
  ASSERT_EQ(two.num_receptive_fields(), 1);
  EXPECT_DOUBLE_EQ(two.receptive_field(0, 0).D(0, 0), 4.0);
  EXPECT_DOUBLE_EQ(two.receptive_field(0, 0).center(0), 0.0);
}

TEST(Lwpr, SaveLoadRoundTripGivesIdenticalPredictions) {
  LwprSettings s = CrossSettings();
  s.meta = true;
  s.norm_in = Eigen::Vector2d(1.5, 0.7);
  Lwpr model(2, 1, s);
  CrossSampler sampler(12);
  Eigen::Vector2d x;
  for (int k = 0; k < 3000; ++k) {
    const double y = sampler.Next(&x);
    model.Update(x, Eigen::VectorXd::Constant(1, y));
  }
  const std::string path = std::string(EPC_BINARY_DIR) + "/lwpr_round_trip.json";
  model.Save(path);
  Lwpr loaded = Lwpr::Load(path);
  EXPECT_EQ(loaded.num_receptive_fields(), model.num_receptive_fields());
  EXPECT_EQ(loaded.num_samples(), model.num_samples());
  Eigen::MatrixXd J1(1, 2), J2(1, 2);
  Eigen::VectorXd m1(1), s1(1), m2(1), s2(1);
  for (int k = 0; k < 50; ++k) {
    sampler.Next(&x);
    model.PredictWithJacobian(x, m1, s1, J1);
    loaded.PredictWithJacobian(x, m2, s2, J2);
    EXPECT_EQ(m1(0), m2(0));
    EXPECT_EQ(s1(0), s2(0));
    EXPECT_EQ(J1, J2);
  }
  // Training continues identically after loading.
  for (int k = 0; k < 500; ++k) {
    const double y = sampler.Next(&x);
    model.Update(x, Eigen::VectorXd::Constant(1, y));
    loaded.Update(x, Eigen::VectorXd::Constant(1, y));
  }
  EXPECT_EQ(model.Predict(x).mean(0), loaded.Predict(x).mean(0));
  std::remove(path.c_str());
}

TEST(Lwpr, RefusesTruncatedOrCorruptedFiles) {
  const Lwpr model = TrainCross2d(500, 13);
  const std::string text = model.ToJson();
  EXPECT_THROW(Lwpr::FromJson(text.substr(0, text.size() / 2)), std::runtime_error);
  std::string flipped = text;
  const std::size_t pos = flipped.find("\"beta0\":");
  ASSERT_NE(pos, std::string::npos);
  const std::size_t digit = flipped.find_first_of("123456789", pos + 8);
  flipped[digit] = flipped[digit] == '9' ? '8' : static_cast<char>(flipped[digit] + 1);
  try {
    Lwpr::FromJson(flipped);
    ADD_FAILURE() << "corrupted model accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("checksum"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Lwpr::FromJson("{\"format\": \"epc.issgpr\"}"), std::runtime_error);
  EXPECT_THROW(Lwpr::Load(std::string(EPC_BINARY_DIR) + "/does_not_exist.json"),
               std::runtime_error);
}

TEST(Lwpr, RejectsBadInput) {
  Lwpr model(2, 1, LwprSettings{});
  EXPECT_THROW(model.Update(Eigen::Vector3d::Zero(), Eigen::VectorXd::Zero(1)),
               std::invalid_argument);
  EXPECT_THROW(model.Update(Eigen::Vector2d(NAN, 0.0), Eigen::VectorXd::Zero(1)),
               std::invalid_argument);
  Eigen::VectorXd mean(2), stddev(1);
  EXPECT_THROW(model.Predict(Eigen::Vector2d::Zero(), mean, stddev), std::invalid_argument);
  LwprSettings bad;
  bad.w_gen = 1.5;
  try {
    Lwpr m(2, 1, bad);
    ADD_FAILURE() << "invalid settings accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("w_gen"), std::string::npos);
  }
  bad = LwprSettings{};
  bad.init_D_matrix = Eigen::Matrix2d::Identity() * -1.0;
  EXPECT_THROW(Lwpr(2, 1, bad), std::invalid_argument);
}

}  // namespace
}  // namespace epc
