#include "epc/learning/issgpr.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "learning/cross_function.hpp"
#include "testing/matchers.hpp"

namespace epc {
namespace {

using testing::CrossSampler;
using testing::GridNmse;

void Samples(int n, std::uint64_t seed, Eigen::MatrixXd* Z, Eigen::MatrixXd* P) {
  CrossSampler sampler(seed);
  Z->resize(2, n);
  P->resize(1, n);
  Eigen::Vector2d x;
  for (int k = 0; k < n; ++k) {
    (*P)(0, k) = sampler.Next(&x);
    Z->col(k) = x;
  }
}

TEST(Issgpr, FittedModelLearnsCrossFunctionWithCalibratedNoise) {
  // Hyper-parameters from the marginal likelihood of a small batch, starting far off ...
  Eigen::MatrixXd Z, P;
  Samples(300, 1, &Z, &P);
  IssgprSettings initial;
  initial.num_frequencies = 200;
  initial.length_scales = Eigen::Vector2d(0.5, 0.5);
  initial.signal_std = 1.0;
  initial.noise_std = 0.2;
  IssgprFitSettings fit_settings;
  fit_settings.xtol_rel = 1e-3;
  const IssgprFitResult fit = FitIssgprHyperparameters(Z, P, initial, fit_settings);
  ASSERT_NE(fit.status, IssgprFitStatus::kFailed);
  EXPECT_GT(fit.log_marginal_likelihood, IssgprLogMarginalLikelihood(Z, P, initial));
  // The ridge exp(-50 x2^2) is much narrower than the one along x1.
  EXPECT_LT(fit.settings.length_scales(1), fit.settings.length_scales(0));

  // ... then 20,000 incremental updates.
  Issgpr model(2, 1, fit.settings);
  CrossSampler sampler(2);
  Eigen::Vector2d x;
  Eigen::VectorXd y(1);
  for (int k = 0; k < 20000; ++k) {
    y(0) = sampler.Next(&x);
    model.Update(x, y);
  }
  Eigen::VectorXd mean(1), stddev(1);
  double sum_std = 0.0;
  const double nmse = GridNmse([&](double x1, double x2) {
    model.Predict(Eigen::Vector2d(x1, x2), mean, stddev);
    sum_std += stddev(0);
    return mean(0);
  });
  const double mean_std = sum_std / (41 * 41);
  const double true_std = 0.05 / std::sqrt(3.0);  // uniform noise on [-0.05, 0.05]
  RecordProperty("nmse", std::to_string(nmse));
  RecordProperty("mean_std", std::to_string(mean_std));
  std::printf("[ ISSGPR D=200 ] nMSE %.4f, mean predicted std %.4f (noise std %.4f)\n", nmse,
              mean_std, true_std);
  EXPECT_LT(nmse, 0.01);
  EXPECT_NEAR(mean_std, true_std, 0.3 * true_std);
}

TEST(Issgpr, IncrementalMatchesBatchSolution) {
  IssgprSettings s;
  s.num_frequencies = 50;
  s.length_scales = Eigen::Vector2d(0.3, 0.15);
  s.signal_std = 0.8;
  s.noise_std = 0.05;
  s.norm_out = Eigen::Vector2d(1.0, 2.5);
  Issgpr model(2, 2, s);
  Eigen::MatrixXd Z, P1;
  Samples(2000, 3, &Z, &P1);
  Eigen::MatrixXd P(2, Z.cols());
  P.row(0) = P1.row(0);
  P.row(1) = 2.5 * (Z.row(0).array() * Z.row(1).array()).matrix();
  const int m = model.num_features();
  Eigen::MatrixXd Phi(Z.cols(), m);
  Eigen::VectorXd phi(m);
  for (Eigen::Index k = 0; k < Z.cols(); ++k) {
    model.Update(Z.col(k), P.col(k));
    model.Features(Z.col(k), phi);
    Phi.row(k) = phi.transpose();
  }
  const Eigen::MatrixXd A =
      s.noise_std * s.noise_std * Eigen::MatrixXd::Identity(m, m) + Phi.transpose() * Phi;
  const Eigen::MatrixXd Y = (s.norm_out.cwiseInverse().asDiagonal() * P).transpose();
  const Eigen::LLT<Eigen::MatrixXd> llt(A);
  const Eigen::MatrixXd w_batch = llt.solve(Phi.transpose() * Y);
  EXPECT_TRUE(testing::MatrixNear(model.weights(), w_batch, 1e-9, 1e-9));

  // Predictive mean and variance against the batch formulas.
  const Eigen::Vector2d q(0.1, -0.2);
  model.Features(q, phi);
  const LearnerPrediction p = model.Predict(q);
  const double var = s.noise_std * s.noise_std * (1.0 + phi.dot(llt.solve(phi)));
  EXPECT_NEAR(p.mean(0), w_batch.col(0).dot(phi), 1e-9);
  EXPECT_NEAR(p.mean(1), 2.5 * w_batch.col(1).dot(phi), 1e-9);
  EXPECT_NEAR(p.stddev(0), std::sqrt(var), 1e-12);
  EXPECT_NEAR(p.stddev(1), 2.5 * std::sqrt(var), 1e-12);
}

// The online step as it was first written: the rank-1 update of R alone (dividing by c in the
// sweep), b += phi y^T, and at a prediction after an update the weights from two triangular
// solves per output, then R^{-T} phi for the variance.
class DivisionFormIssgpr {
 public:
  DivisionFormIssgpr(int m, int n_out, double noise_std)
      : R_(Eigen::MatrixXd::Identity(m, m) * noise_std),
        b_(Eigen::MatrixXd::Zero(m, n_out)),
        w_(m, n_out),
        noise_std_(noise_std) {}
  void Update(const Eigen::VectorXd& phi, const Eigen::VectorXd& y) {
    b_ += phi * y.transpose();
    Eigen::VectorXd x = phi;
    const Eigen::Index m = x.size();
    for (Eigen::Index k = 0; k < m; ++k) {
      const double rkk = R_(k, k);
      const double r = std::sqrt(rkk * rkk + x(k) * x(k));
      const double c = r / rkk;
      const double s = x(k) / rkk;
      R_(k, k) = r;
      const Eigen::Index len = m - k - 1;
      if (len > 0) {
        auto row = R_.row(k).tail(len);
        auto xt = x.tail(len);
        row = (row + s * xt.transpose()) / c;
        xt = c * xt - s * row.transpose();
      }
    }
  }
  void Predict(const Eigen::VectorXd& phi, Eigen::VectorXd* mean, double* stddev) {
    for (Eigen::Index o = 0; o < b_.cols(); ++o) {
      auto w = w_.col(o);
      w = b_.col(o);
      R_.triangularView<Eigen::Upper>().transpose().solveInPlace(w);
      R_.triangularView<Eigen::Upper>().solveInPlace(w);
    }
    *mean = w_.transpose() * phi;
    Eigen::VectorXd v = phi;
    R_.triangularView<Eigen::Upper>().transpose().solveInPlace(v);
    *stddev = noise_std_ * std::sqrt(1.0 + v.squaredNorm());
  }

 private:
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> R_;
  Eigen::MatrixXd b_, w_;
  double noise_std_;
};

TEST(Issgpr, OnlineStepEqualsDivisionFormWithTwoSolvesPerOutput) {
  // 9 inputs, 6 outputs, D = 100 (the EPC loop's learner): update, then predict at the next
  // query, 10,000 times, against the first implementation of the same algebra.
  IssgprSettings s;
  s.num_frequencies = 100;
  s.length_scales = Eigen::VectorXd::Constant(9, 0.8);
  s.noise_std = 0.05;
  s.norm_out = (Eigen::VectorXd(6) << 0.01, 0.01, 0.01, 0.3, 0.3, 0.3).finished();
  Issgpr model(9, 6, s);
  DivisionFormIssgpr reference(model.num_features(), 6, s.noise_std);
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd z(9), q(9), p(6), phi(model.num_features()), mean(6), stddev(6), ref_mean(6);
  double ref_std = 0.0, worst_mean = 0.0, worst_std = 0.0;
  for (int k = 0; k < 10000; ++k) {
    for (int i = 0; i < 9; ++i) z(i) = u(rng);
    for (int i = 0; i < 6; ++i)
      p(i) = s.norm_out(i) * (std::sin(2.0 * z(i)) * z(i + 3) + 0.1 * u(rng));
    for (int i = 0; i < 9; ++i) q(i) = u(rng);
    model.Update(z, p);
    model.Features(z, phi);
    reference.Update(phi, s.norm_out.cwiseInverse().cwiseProduct(p));
    model.Predict(q, mean, stddev);
    model.Features(q, phi);
    reference.Predict(phi, &ref_mean, &ref_std);
    for (int o = 0; o < 6; ++o) {
      worst_mean = std::max(worst_mean, std::abs(mean(o) / s.norm_out(o) - ref_mean(o)));
      worst_std = std::max(worst_std, std::abs(stddev(o) / s.norm_out(o) - ref_std));
    }
  }
  EXPECT_LE(worst_mean, 1e-9);
  EXPECT_LE(worst_std, 1e-9);
  // The lazily solved weights predict the same mean.
  model.Features(q, phi);
  for (int o = 0; o < 6; ++o) {
    EXPECT_NEAR(s.norm_out(o) * model.weights().col(o).dot(phi), mean(o), 1e-9 * s.norm_out(o));
  }
}

TEST(Issgpr, FitOnTheSearchBoxEdgeIsReportedOrWidened) {
  // Length scales starting 30x too long in a box of +-exp(0.5): the likelihood pulls them to
  // the lower edge.
  Eigen::MatrixXd Z, P;
  Samples(300, 6, &Z, &P);
  IssgprSettings initial;
  initial.num_frequencies = 30;
  initial.length_scales = Eigen::Vector2d(10.0, 10.0);
  IssgprFitSettings fit;
  fit.log_range = 0.5;
  fit.xtol_rel = 1e-3;
  fit.fit_signal_std = false;
  fit.fit_noise_std = false;
  fit.max_widenings = 0;
  const IssgprFitResult stuck = FitIssgprHyperparameters(Z, P, initial, fit);
  EXPECT_EQ(stuck.status, IssgprFitStatus::kAtBound);
  EXPECT_EQ(ToString(stuck.status), "at_bound");
  ASSERT_FALSE(stuck.at_bound.empty());
  EXPECT_EQ(stuck.at_bound[0], "length_scales[0]");
  EXPECT_NEAR(stuck.settings.length_scales(0), 10.0 * std::exp(-0.5), 1e-2);
  // Re-centred searches follow the likelihood down to length scales below 1.
  fit.max_widenings = 20;
  const IssgprFitResult widened = FitIssgprHyperparameters(Z, P, initial, fit);
  EXPECT_EQ(widened.status, IssgprFitStatus::kConverged) << ToString(widened.status);
  // A parameter may end on its box's edge without being limited by it: a step beyond the edge
  // does not raise the likelihood by min_widening_gain.
  for (const std::string& name : widened.at_bound) {
    ASSERT_EQ(name.rfind("length_scales[", 0), 0u) << name;
    const int i = name[14] - '0';
    for (const double step : {-0.5, 0.5}) {
      IssgprSettings beyond = widened.settings;
      beyond.length_scales(i) *= std::exp(step);
      EXPECT_LT(IssgprLogMarginalLikelihood(Z, P, beyond),
                widened.log_marginal_likelihood + fit.min_widening_gain)
          << name;
    }
  }
  EXPECT_GT(widened.widenings, 0);
  EXPECT_LT(widened.settings.length_scales.maxCoeff(), 1.0);
  EXPECT_GT(widened.log_marginal_likelihood, stuck.log_marginal_likelihood);
}

TEST(Issgpr, FitConvergesIn12dAndWidensToALengthScaleOutsideItsBox) {
  // 12 inputs on [-1, 1]; y is a draw from the squared-exponential prior (500 random
  // frequencies of their own) with length scales 0.3, 1 and 2 on the first three inputs, signal
  // std 1, noise std 0.1; the other nine are irrelevant. Initial length scales 3 in a box of
  // exp(+-1.5), [0.67, 13.4]: the true 0.3 lies outside it.
  constexpr int kInputs = 12, kSamples = 300, kTrueFrequencies = 500;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd Z(kInputs, kSamples), P(1, kSamples);
  for (int k = 0; k < kSamples; ++k) {
    for (int i = 0; i < kInputs; ++i) Z(i, k) = u(rng);
  }
  const double true_l[3] = {0.3, 1.0, 2.0};
  Eigen::MatrixXd W(kTrueFrequencies, 3);
  Eigen::VectorXd a(kTrueFrequencies), b(kTrueFrequencies);
  for (int j = 0; j < kTrueFrequencies; ++j) {
    for (int i = 0; i < 3; ++i) W(j, i) = g(rng) / true_l[i];
    a(j) = g(rng);
    b(j) = g(rng);
  }
  for (int k = 0; k < kSamples; ++k) {
    const Eigen::VectorXd t = W * Z.col(k).head(3);
    P(0, k) = (a.dot(t.array().cos().matrix()) + b.dot(t.array().sin().matrix())) /
                  std::sqrt(static_cast<double>(kTrueFrequencies)) +
              0.1 * g(rng);
  }
  IssgprSettings initial;
  initial.num_frequencies = 30;
  initial.length_scales = Eigen::VectorXd::Constant(kInputs, 3.0);
  initial.signal_std = 1.0;
  initial.noise_std = 0.3;
  IssgprFitSettings fit;
  fit.log_range = 1.5;
  const IssgprFitResult r = FitIssgprHyperparameters(Z, P, initial, fit);
  const int budget = fit.evaluations_per_parameter * (kInputs + 2);  // per search
  std::printf(
      "[ ISSGPR fit 12-D ] %s after %d evaluations (budget %d per search), %d widenings, "
      "log marginal likelihood %.2f, length scales %.3f %.3f %.3f\n",
      ToString(r.status).c_str(), r.evaluations, budget, r.widenings, r.log_marginal_likelihood,
      r.settings.length_scales(0), r.settings.length_scales(1), r.settings.length_scales(2));
  // A fixed 300 evaluations ran out here without widening (length scale 0 stuck at 0.67,
  // log marginal likelihood -101).
  EXPECT_EQ(r.status, IssgprFitStatus::kConverged) << ToString(r.status);
  EXPECT_LT(r.evaluations, budget);  // all searches together
  EXPECT_GE(r.widenings, 1);
  EXPECT_LE(r.widenings, fit.max_widenings);
  // The short length scale, below the initial box, is reached after widening.
  EXPECT_LT(r.settings.length_scales(0), 3.0 * std::exp(-fit.log_range));
  EXPECT_NEAR(r.settings.length_scales(0), 0.3, 0.1);
  EXPECT_NEAR(r.settings.noise_std, 0.1, 0.04);
  // The irrelevant inputs get far longer length scales than the relevant ones.
  EXPECT_GT(r.settings.length_scales.tail(9).minCoeff(), 5.0 * r.settings.length_scales(2));
  EXPECT_GT(r.log_marginal_likelihood, IssgprLogMarginalLikelihood(Z, P, initial) + 100.0);
}

TEST(Issgpr, FeaturesApproximateTheSquaredExponentialKernel) {
  IssgprSettings s;
  s.num_frequencies = 1000;
  s.length_scales = Eigen::Vector3d(0.5, 1.0, 2.0);
  Issgpr model(3, 1, s);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd pa(model.num_features()), pb(model.num_features());
  double sum_sq = 0.0;
  constexpr int kPairs = 20;
  for (int k = 0; k < kPairs; ++k) {
    const Eigen::Vector3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
    model.Features(a, pa);
    model.Features(b, pb);
    const Eigen::Vector3d d = (a - b).cwiseQuotient(s.length_scales);
    const double e = pa.dot(pb) - std::exp(-0.5 * d.squaredNorm());
    sum_sq += e * e;
    EXPECT_NEAR(pa.squaredNorm(), 1.0, 1e-12);
  }
  // Monte-Carlo error of D = 1000 random features: standard deviation <= 1/sqrt(2 D) = 0.022.
  EXPECT_LT(std::sqrt(sum_sq / kPairs), 0.045);
}

TEST(Issgpr, FrequenciesAreDeterministicPerSeed) {
  IssgprSettings s;
  s.num_frequencies = 20;
  const Issgpr a(3, 1, s), b(3, 1, s);
  EXPECT_EQ(a.frequencies(), b.frequencies());
  s.seed = 2;
  const Issgpr c(3, 1, s);
  EXPECT_NE(a.frequencies(), c.frequencies());
  // Sample moments of the standard normal draws (5000 of them).
  s.num_frequencies = 500;
  s.length_scales = Eigen::VectorXd::Ones(10);
  const Issgpr big(10, 1, s);
  EXPECT_NEAR(big.frequencies().mean(), 0.0, 0.05);
  EXPECT_NEAR(big.frequencies().array().square().mean(), 1.0, 0.06);
}

TEST(Issgpr, PriorBeforeAnySample) {
  IssgprSettings s;
  s.noise_std = 0.1;
  s.signal_std = 2.0;
  const Issgpr model(2, 1, s);
  const LearnerPrediction p = model.Predict(Eigen::Vector2d(0.3, 0.3));
  EXPECT_EQ(p.mean(0), 0.0);
  // sigma_n^2 (1 + phi^T phi / sigma_n^2) = sigma_n^2 + sigma_f^2.
  EXPECT_NEAR(p.stddev(0), std::sqrt(0.01 + 4.0), 1e-12);
}

TEST(Issgpr, SaveLoadRoundTripGivesIdenticalPredictions) {
  IssgprSettings s;
  s.num_frequencies = 30;
  s.length_scales = Eigen::Vector2d(0.3, 0.2);
  s.seed = 77;
  Issgpr model(2, 1, s);
  Eigen::MatrixXd Z, P;
  Samples(300, 4, &Z, &P);
  for (Eigen::Index k = 0; k < Z.cols(); ++k) model.Update(Z.col(k), P.col(k));
  const std::string path = std::string(EPC_BINARY_DIR) + "/issgpr_round_trip.json";
  model.Save(path);
  Issgpr loaded = Issgpr::Load(path);
  EXPECT_EQ(loaded.num_samples(), model.num_samples());
  for (Eigen::Index k = 0; k < 20; ++k) {
    const LearnerPrediction a = model.Predict(Z.col(k));
    const LearnerPrediction b = loaded.Predict(Z.col(k));
    EXPECT_EQ(a.mean(0), b.mean(0));
    EXPECT_EQ(a.stddev(0), b.stddev(0));
  }
  const std::string text = model.ToJson();
  EXPECT_THROW(Issgpr::FromJson(text.substr(0, text.size() - 10)), std::runtime_error);
  std::string flipped = text;
  const std::size_t pos = flipped.find("\"noise_std\":");
  ASSERT_NE(pos, std::string::npos);
  flipped[pos + 14] = flipped[pos + 14] == '1' ? '2' : '1';
  EXPECT_THROW(Issgpr::FromJson(flipped), std::runtime_error);
  std::remove(path.c_str());
}

TEST(Issgpr, RejectsBadSettings) {
  IssgprSettings s;
  s.noise_std = 0.0;
  try {
    Issgpr m(2, 1, s);
    ADD_FAILURE() << "invalid settings accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("noise_std"), std::string::npos);
  }
  s = IssgprSettings{};
  s.length_scales = Eigen::Vector3d::Ones();
  EXPECT_THROW(Issgpr(2, 1, s), std::invalid_argument);
  Issgpr model(2, 1, IssgprSettings{});
  EXPECT_THROW(model.Update(Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()),
               std::invalid_argument);
}

}  // namespace
}  // namespace epc
