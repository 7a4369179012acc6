// Robust EPC's cost over EPC on the same problem (Ch. 5, Sect. 5.2.1 reports +35% query time).
//
// BM_RobustControlStep: the whole control step (Controller::Compute) of EPC and of Robust EPC in
// one closed loop each: the Ch. 5 translational problem (a 3-axis double integrator at 10 ms,
// n = 6, m = 3, N = 25, velocity limits binding), the model itself as the plant with process
// noise, and an estimate with position noise whose covariance changes every step. Timed are the
// hit steps of a 20,000-step replay after a 6,000-step warm-up (misses grow the database).
// Arg: 0 EPC, 1 Robust EPC (the thesis's tube, recomputed every step), 2 Robust EPC keeping a
// dominating tube with tube.reuse_tolerance = 0.02 (deltas at most 2% wider), 3 as 1 with an
// estimate whose covariance correlates the axes' positions (one state group of six).
// BM_BeliefPropagation: ChanceConstraintTube::Update alone (5.3), (5.7), (5.8) for n = 6, N = 25
// and for the ground robot's n = 8, N = 10, with a sensor (C, V). Both models' axes are
// independent, so the tube runs split into its state groups (tube.state_groups in the counters);
// the third argument 1 correlates the axes' positions in Sigma_0 (as an estimator with a coupled
// measurement reports them), which leaves one group of all six states.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "epc/controllers/epc/robust/robust_epc.hpp"
#include "epc/core/statistics.hpp"

namespace epc {
namespace {

struct Translational {
  MpcProblem problem;
  AffineModel model;
};

Translational MakeTranslational(int n_axes, int horizon) {
  const double dt = 0.01;
  const int n = 2 * n_axes;
  Translational t;
  t.model.A = Eigen::MatrixXd::Identity(n, n);
  t.model.B = Eigen::MatrixXd::Zero(n, n_axes);
  for (int a = 0; a < n_axes; ++a) {
    t.model.A(a, n_axes + a) = dt;
    t.model.B(a, a) = 0.5 * dt * dt;
    t.model.B(n_axes + a, a) = dt;
  }
  t.model.c = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd q(n);
  q << Eigen::VectorXd::Constant(n_axes, 30.0), Eigen::VectorXd::Constant(n_axes, 4.0);
  t.problem = MpcProblem::Uniform(horizon, dt, q.asDiagonal().toDenseMatrix(),
                                  0.5 * Eigen::MatrixXd::Identity(n_axes, n_axes),
                                  q.asDiagonal().toDenseMatrix());
  t.problem.state_size = n;
  t.problem.input_size = n_axes;
  t.problem.SetStateBounds({n_axes + 1}, Eigen::VectorXd::Constant(1, -1.0),
                           Eigen::VectorXd::Constant(1, 1.0));
  t.problem.SetInputBounds(Eigen::VectorXd::Constant(n_axes, -8.0),
                           Eigen::VectorXd::Constant(n_axes, 8.0));
  return t;
}

std::unique_ptr<Controller> MakeController(const Translational& t, bool robust,
                                           double reuse_tolerance) {
  const int n = t.problem.state_size;
  EpcSetup setup{"translational", t.problem, t.model, Eigen::VectorXd::Zero(n),
                 Eigen::VectorXd::Zero(t.problem.input_size)};
  EpcSettings e;
  e.worker.mode = WorkerMode::kDeterministic;
  e.worker.latency_s = 0.02;
  e.max_table_size = 100;
  e.intermediate_horizon = 10;
  auto epc = std::make_unique<Epc>(setup, e);
  if (!robust) return epc;
  RobustEpcSettings r;
  r.tube.process_noise_std = Eigen::VectorXd::Constant(n, 1e-3);
  r.tube.reuse_tolerance = reuse_tolerance;
  return std::make_unique<RobustEpc>(std::move(epc), r);
}

void BM_RobustControlStep(benchmark::State& state) {
  const bool robust = state.range(0) != 0;
  const bool coupled = state.range(0) == 3;
  const double reuse_tolerance = state.range(0) == 2 ? 0.02 : 0.0;
  const Translational t = MakeTranslational(3, 25);
  const int n = 6;
  auto controller = MakeController(t, robust, reuse_tolerance);
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  ControllerInput in;
  in.reference = Eigen::MatrixXd::Zero(n, 25);
  in.measurement_matrix = Eigen::MatrixXd::Zero(3, n);
  for (int i = 0; i < 3; ++i) in.measurement_matrix(i, i) = 1.0;
  in.measurement_covariance = 1e-4 * Eigen::MatrixXd::Identity(3, 3);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd r = Eigen::VectorXd::Zero(n);
  const auto* epc = robust ? &static_cast<RobustEpc*>(controller.get())->epc()
                           : static_cast<Epc*>(controller.get());
  std::vector<double> times;
  times.reserve(20000);
  long step = 0;
  const auto one_step = [&](bool timed) {
    // A back-and-forth target along y every 3 s: the velocity limit binds on every leg.
    r(1) = ((step / 300) % 2 == 0) ? 3.0 : -3.0;
    in.reference.colwise() = r;
    const double sigma = 0.01 * (1.5 + std::sin(0.01 * static_cast<double>(step)));
    in.covariance = 1e-5 * Eigen::MatrixXd::Identity(n, n);
    in.covariance.topLeftCorner(3, 3) *= 1.0 + sigma * 100.0;
    if (coupled) {
      for (int a = 0; a < 2; ++a) in.covariance(a, a + 1) = in.covariance(a + 1, a) = 2e-6;
    }
    in.x = x;
    for (int i = 0; i < 3; ++i) in.x(i) += sigma * 0.1 * g(rng);
    in.time = 0.01 * static_cast<double>(step);
    const auto t0 = std::chrono::steady_clock::now();
    const ControllerOutput& o = controller->Compute(in);
    const double us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    if (timed && epc->last_step().hit) times.push_back(us);
    x = t.model.A * x + t.model.B * o.u;
    for (int i = 3; i < n; ++i) x(i) += 1e-3 * g(rng);
    ++step;
  };
  for (auto _ : state) {
    times.clear();
    step = 0;
    x.setZero();
    for (int k = 0; k < 6000; ++k) one_step(false);
    for (int k = 0; k < 20000; ++k) one_step(true);
  }
  const SampleSummary s = Summarize(times);
  state.counters["median_us"] = s.median;
  state.counters["p99_us"] = s.p99;
  state.counters["max_us"] = s.max;
  state.counters["hits"] = static_cast<double>(times.size());
  state.counters["database"] = static_cast<double>(epc->database().size());
  if (robust) {
    const ChanceConstraintTube& tube = static_cast<RobustEpc*>(controller.get())->tube();
    state.counters["tube_reused"] = static_cast<double>(tube.reused_updates());
    state.counters["state_groups"] = tube.state_groups();
  }
  state.SetLabel(!robust                 ? "epc"
                 : reuse_tolerance > 0.0 ? "robust_epc_reuse_0.02"
                 : coupled               ? "robust_epc_coupled_estimate"
                                         : "robust_epc");
}
BENCHMARK(BM_RobustControlStep)
    ->Arg(0)
    ->Arg(1)
    ->Arg(2)
    ->Arg(3)
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

void BM_BeliefPropagation(benchmark::State& state) {
  const int n_axes = static_cast<int>(state.range(0));
  const int horizon = static_cast<int>(state.range(1));
  const Translational t = MakeTranslational(n_axes, horizon);
  const int n = 2 * n_axes;
  TubeSettings ts;
  ts.process_noise_std = Eigen::VectorXd::Constant(n, 1e-3);
  ChanceConstraintTube tube(t.problem, ts);
  tube.SetModel(t.model.A, t.model.B);
  const int channels = n_axes == 4 ? 6 : n_axes;  // the ground robot measures 6 of its 8
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(channels, n);
  for (int i = 0; i < channels; ++i) C(i, i) = 1.0;
  const Eigen::MatrixXd V = 1e-4 * Eigen::MatrixXd::Identity(channels, channels);
  Eigen::MatrixXd Sigma = 1e-4 * Eigen::MatrixXd::Identity(n, n);
  if (state.range(2) != 0) {
    for (int a = 0; a + 1 < n_axes; ++a) Sigma(a, a + 1) = Sigma(a + 1, a) = 2e-5;
  }
  std::vector<double> times;
  times.reserve(100000);
  long k = 0;
  for (auto _ : state) {
    Sigma(0, 0) = 1e-4 * (1.5 + std::sin(0.001 * static_cast<double>(k++)));
    const auto t0 = std::chrono::steady_clock::now();
    tube.Update(Sigma, C, V);
    benchmark::DoNotOptimize(tube.state_delta().data());
    const double us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    if (times.size() == times.capacity()) times.clear();  // before the push: never left empty
    times.push_back(us);
  }
  const SampleSummary s = Summarize(times);
  state.counters["median_us"] = s.median;
  state.counters["p99_us"] = s.p99;
  state.counters["max_us"] = s.max;
  state.counters["state_groups"] = tube.state_groups();
  state.SetLabel("n=" + std::to_string(n) + " N=" + std::to_string(horizon));
}
// The translational loop (n = 6, N = 25) and an 8-state, N = 10 problem (the ground robot's size).
BENCHMARK(BM_BeliefPropagation)->Args({3, 25, 0})->Args({4, 10, 0})->Args({3, 25, 1});

}  // namespace
}  // namespace epc
