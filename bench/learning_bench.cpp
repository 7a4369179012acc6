// Update and prediction time per sample of the perturbation learners (learning/).
//  - LWPR on the 2-D cross function (settings of the LWPR paper's example), trained on 20,000
//    samples before timing, with a diagonal (arg 0) or full (arg 1) distance metric;
//  - LWPR on the same function embedded in 10 inputs (two redundant, six irrelevant), likewise;
//  - LWPR on a synthetic 9-input, 6-output perturbation (a quadrotor-sized z = [x; u]), capped at
//    100 receptive fields per output and trained until the fields have settled;
//  - LWPR with the EPC scenarios' settings (ch4_line_fans: init_D 1, init_alpha 100, w_gen 0.2,
//    their norm_in / norm_out) on a trajectory-like 9-input, 6-output stream;
//  - ISSGPR with D in {50, 100, 200} frequencies on the 9-input, 6-output data: update alone,
//    prediction alone, and update then prediction (the EPC loop's online step).
// Each iteration processes one sample from a pre-generated stream and is timed on its own;
// the counters median_us, p99_us and max_us are over those per-sample times.

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include "epc/core/statistics.hpp"
#include "epc/learning/issgpr.hpp"
#include "epc/learning/lwpr.hpp"

namespace epc {
namespace {

constexpr int kStream = 4096;

struct Stream {
  std::vector<Eigen::VectorXd> z;
  std::vector<Eigen::VectorXd> p;
};

double Cross(double x1, double x2) {
  return std::max({std::exp(-10.0 * x1 * x1), std::exp(-50.0 * x2 * x2),
                   1.25 * std::exp(-5.0 * (x1 * x1 + x2 * x2))});
}

Stream CrossStream(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Stream s;
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector2d x(u(rng), u(rng));
    s.z.emplace_back(x);
    s.p.emplace_back(Eigen::VectorXd::Constant(1, Cross(x(0), x(1)) + 0.05 * u(rng)));
  }
  return s;
}

// z = [x1, x2, (x1 + x2)/sqrt 2, (x1 - x2)/sqrt 2, six N(0, 0.05^2) inputs].
Stream Cross10dStream(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> irrelevant(0.0, 0.05);
  Stream s;
  for (int k = 0; k < n; ++k) {
    const double x1 = u(rng), x2 = u(rng);
    Eigen::VectorXd z(10);
    z << x1, x2, (x1 + x2) / std::numbers::sqrt2, (x1 - x2) / std::numbers::sqrt2, 0, 0, 0, 0, 0, 0;
    for (int i = 4; i < 10; ++i) z(i) = irrelevant(rng);
    s.z.push_back(z);
    s.p.emplace_back(Eigen::VectorXd::Constant(1, Cross(x1, x2) + 0.05 * u(rng)));
  }
  return s;
}

// p = smooth nonlinear perturbation of a 6-state translational model (drag- and wind-like terms)
// plus noise, at z(k).
Eigen::VectorXd Perturbation(const Eigen::VectorXd& z, std::mt19937_64& rng, double scale_slow,
                             double scale_fast) {
  std::normal_distribution<double> noise(0.0, 0.01);
  Eigen::VectorXd p(6);
  for (int i = 0; i < 3; ++i) {
    p(i) = scale_slow * (0.01 * z(3 + i) + noise(rng) * 0.1);
    p(3 + i) = scale_fast * (-0.3 * z(3 + i) * std::abs(z(3 + i)) + 0.2 * std::sin(2.0 * z(i)) +
                             0.1 * z(6 + i) * z((i + 1) % 3) + noise(rng));
  }
  return p;
}

// z = [position(3), velocity(3), attitude(3)]-like inputs, uniform on [-1, 1]^9.
Stream PerturbationStream(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Stream s;
  for (int k = 0; k < n; ++k) {
    Eigen::VectorXd z(9);
    for (int i = 0; i < 9; ++i) z(i) = u(rng);
    s.p.push_back(Perturbation(z, rng, 1.0, 1.0));
    s.z.push_back(z);
  }
  return s;
}

// A trajectory-like stream at 100 Hz: every input is a sum of three sinusoids of random
// frequency (0.05-1.05 Hz), phase and amplitude; outputs scaled like the scenarios' (1e-4, 0.02).
Stream TrajectoryStream(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double f[9][3], phase[9][3], amp[9][3];
  for (int i = 0; i < 9; ++i) {
    for (int j = 0; j < 3; ++j) {
      f[i][j] = 0.05 + 0.5 * (u(rng) + 1.0);
      phase[i][j] = 3.0 * u(rng);
      amp[i][j] = 0.5 * u(rng);
    }
  }
  Stream s;
  for (int k = 0; k < n; ++k) {
    const double t = 0.01 * k;
    Eigen::VectorXd z = Eigen::VectorXd::Zero(9);
    for (int i = 0; i < 9; ++i) {
      for (int j = 0; j < 3; ++j) {
        z(i) += amp[i][j] * std::sin(2.0 * std::numbers::pi * f[i][j] * t + phase[i][j]);
      }
    }
    z.tail(3) *= 2.0;
    s.p.push_back(Perturbation(z, rng, 1e-4, 0.02));
    s.z.push_back(z);
  }
  return s;
}

LwprSettings CrossSettings(bool full_metric) {
  LwprSettings s;
  s.init_D = 50.0;
  s.init_alpha = 250.0;
  s.w_gen = 0.2;
  s.diag_only = !full_metric;
  return s;
}

LwprSettings PerturbationLwprSettings() {
  LwprSettings s;
  s.init_D = 3.0;
  s.init_alpha = 50.0;
  s.max_receptive_fields = 100;
  s.norm_out = (Eigen::VectorXd(6) << 0.01, 0.01, 0.01, 0.3, 0.3, 0.3).finished();
  return s;
}

LwprSettings ScenarioLwprSettings() {
  LwprSettings s;
  s.init_D = 1.0;
  s.init_alpha = 100.0;
  s.w_gen = 0.2;
  s.norm_in = (Eigen::VectorXd(9) << 1, 1, 1, 1, 1, 1, 2, 2, 2).finished();
  s.norm_out = (Eigen::VectorXd(6) << 1e-4, 1e-4, 1e-4, 0.02, 0.02, 0.02).finished();
  return s;
}

template <class Learner>
void Train(Learner& learner, const Stream& s, int n) {
  for (int k = 0; k < n; ++k) {
    const std::size_t i = static_cast<std::size_t>(k) % s.z.size();
    learner.Update(s.z[i], s.p[i]);
  }
}

using Clock = std::chrono::steady_clock;

void Report(benchmark::State& state, const std::vector<double>& times_us) {
  const SampleSummary s = Summarize(times_us);
  state.counters["median_us"] = s.median;
  state.counters["p99_us"] = s.p99;
  state.counters["max_us"] = s.max;
}

template <class Learner>
void TimeUpdate(benchmark::State& state, Learner& learner, const Stream& s) {
  std::vector<double> times;
  times.reserve(1 << 16);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    learner.Update(s.z[i], s.p[i]);
    times.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    i = (i + 1) % s.z.size();
  }
  Report(state, times);
}

template <class Learner>
void TimePredict(benchmark::State& state, const Learner& learner, const Stream& s) {
  Eigen::VectorXd mean(learner.num_outputs()), stddev(learner.num_outputs());
  std::vector<double> times;
  times.reserve(1 << 16);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    learner.Predict(s.z[i], mean, stddev);
    benchmark::DoNotOptimize(mean.data());
    benchmark::DoNotOptimize(stddev.data());
    times.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    i = (i + 1) % s.z.size();
  }
  Report(state, times);
}

// Trained models, built once per process (repetitions continue from the same model).
enum class LwprCase { kCross2d, kCross10d, kPerturbation9x6, kScenario9x6 };

Lwpr& TrainedLwpr(LwprCase c, bool full_metric) {
  static std::map<std::pair<int, bool>, std::unique_ptr<Lwpr>> cache;
  auto& model = cache[{static_cast<int>(c), full_metric}];
  if (model) return *model;
  switch (c) {
    case LwprCase::kCross2d:
      model = std::make_unique<Lwpr>(2, 1, CrossSettings(full_metric));
      Train(*model, CrossStream(20000, 1), 20000);
      break;
    case LwprCase::kCross10d:
      model = std::make_unique<Lwpr>(10, 1, CrossSettings(full_metric));
      Train(*model, Cross10dStream(20000, 4), 20000);
      break;
    case LwprCase::kPerturbation9x6:
      model = std::make_unique<Lwpr>(9, 6, PerturbationLwprSettings());
      Train(*model, PerturbationStream(20000, 3), 20000);
      break;
    case LwprCase::kScenario9x6:
      model = std::make_unique<Lwpr>(9, 6, ScenarioLwprSettings());
      Train(*model, TrajectoryStream(30000, 3), 30000);
      break;
  }
  return *model;
}

void BM_LwprUpdateCross2d(benchmark::State& state) {
  Lwpr& model = TrainedLwpr(LwprCase::kCross2d, state.range(0) != 0);
  TimeUpdate(state, model, CrossStream(kStream, 2));
  state.counters["receptive_fields"] = model.num_receptive_fields();
}
BENCHMARK(BM_LwprUpdateCross2d)->ArgName("full")->Arg(0)->Arg(1);

void BM_LwprPredictCross2d(benchmark::State& state) {
  const Lwpr& model = TrainedLwpr(LwprCase::kCross2d, state.range(0) != 0);
  TimePredict(state, model, CrossStream(kStream, 2));
  state.counters["receptive_fields"] = model.num_receptive_fields();
}
BENCHMARK(BM_LwprPredictCross2d)->ArgName("full")->Arg(0)->Arg(1);

void BM_LwprUpdateCross10d(benchmark::State& state) {
  Lwpr& model = TrainedLwpr(LwprCase::kCross10d, state.range(0) != 0);
  TimeUpdate(state, model, Cross10dStream(kStream, 5));
  state.counters["receptive_fields"] = model.num_receptive_fields();
}
BENCHMARK(BM_LwprUpdateCross10d)->ArgName("full")->Arg(0)->Arg(1);

void BM_LwprPredictCross10d(benchmark::State& state) {
  const Lwpr& model = TrainedLwpr(LwprCase::kCross10d, state.range(0) != 0);
  TimePredict(state, model, Cross10dStream(kStream, 5));
  state.counters["receptive_fields"] = model.num_receptive_fields();
}
BENCHMARK(BM_LwprPredictCross10d)->ArgName("full")->Arg(0)->Arg(1);

void BM_LwprUpdatePerturbation9x6(benchmark::State& state) {
  Lwpr& model = TrainedLwpr(LwprCase::kPerturbation9x6, false);
  TimeUpdate(state, model, PerturbationStream(kStream, 4));
  state.counters["receptive_fields"] = model.num_receptive_fields();
}
BENCHMARK(BM_LwprUpdatePerturbation9x6);

void BM_LwprPredictPerturbation9x6(benchmark::State& state) {
  const Lwpr& model = TrainedLwpr(LwprCase::kPerturbation9x6, false);
  TimePredict(state, model, PerturbationStream(kStream, 4));
  state.counters["receptive_fields"] = model.num_receptive_fields();
}
BENCHMARK(BM_LwprPredictPerturbation9x6);

void BM_LwprUpdateScenario9x6(benchmark::State& state) {
  Lwpr& model = TrainedLwpr(LwprCase::kScenario9x6, false);
  TimeUpdate(state, model, TrajectoryStream(kStream, 4));
  state.counters["receptive_fields"] = model.num_receptive_fields();
}
BENCHMARK(BM_LwprUpdateScenario9x6);

void BM_LwprPredictScenario9x6(benchmark::State& state) {
  const Lwpr& model = TrainedLwpr(LwprCase::kScenario9x6, false);
  TimePredict(state, model, TrajectoryStream(kStream, 4));
  state.counters["receptive_fields"] = model.num_receptive_fields();
}
BENCHMARK(BM_LwprPredictScenario9x6);

IssgprSettings PerturbationIssgprSettings(int D) {
  IssgprSettings s;
  s.num_frequencies = D;
  s.length_scales = Eigen::VectorXd::Constant(9, 1.0);
  s.noise_std = 0.05;
  s.norm_out = (Eigen::VectorXd(6) << 0.01, 0.01, 0.01, 0.3, 0.3, 0.3).finished();
  return s;
}

void BM_IssgprUpdate9x6(benchmark::State& state) {
  Issgpr model(9, 6, PerturbationIssgprSettings(static_cast<int>(state.range(0))));
  const Stream s = PerturbationStream(kStream, 5);
  Train(model, s, 1000);
  TimeUpdate(state, model, s);
}
BENCHMARK(BM_IssgprUpdate9x6)->Arg(50)->Arg(100)->Arg(200);

// Update, then a prediction at the next query (the EPC loop's online step): the prediction
// includes whatever an update leaves to be solved.
void BM_IssgprUpdatePredict9x6(benchmark::State& state) {
  Issgpr model(9, 6, PerturbationIssgprSettings(static_cast<int>(state.range(0))));
  const Stream s = PerturbationStream(kStream, 5);
  Train(model, s, 1000);
  Eigen::VectorXd mean(6), stddev(6);
  std::vector<double> times;
  times.reserve(1 << 16);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    model.Update(s.z[i], s.p[i]);
    model.Predict(s.z[(i + 1) % s.z.size()], mean, stddev);
    benchmark::DoNotOptimize(mean.data());
    times.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    i = (i + 1) % s.z.size();
  }
  Report(state, times);
}
BENCHMARK(BM_IssgprUpdatePredict9x6)->Arg(50)->Arg(100)->Arg(200);

void BM_IssgprPredict9x6(benchmark::State& state) {
  Issgpr model(9, 6, PerturbationIssgprSettings(static_cast<int>(state.range(0))));
  const Stream s = PerturbationStream(kStream, 5);
  Train(model, s, 1000);
  TimePredict(state, model, s);
}
BENCHMARK(BM_IssgprPredict9x6)->Arg(50)->Arg(100)->Arg(200);

}  // namespace
}  // namespace epc
