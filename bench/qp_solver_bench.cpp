// DenseQpSolver on random condensed MPC QPs replayed along a closed loop: n = 30, 45, 60 inputs
// stacked over N = 15 steps, input boxes (2n one-sided rows, as n two-sided simple bounds) and
// optionally a state box (as two-sided rows); and on the library's own Crazyflie and attitude
// closed loops (BM_DenseQpClosedLoopSequence). Per-solve median / p99 / max are counters.
#include <benchmark/benchmark.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <random>
#include <tuple>
#include <vector>

#include "epc/core/statistics.hpp"
#include "epc/mpc/closed_loop_qps.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/qp/dense_qp_solver.hpp"

namespace epc {
namespace {

struct QpLoop {
  Eigen::MatrixXd H, A;
  Eigen::VectorXd l, u, lb, ub;
  struct Step {
    Eigen::VectorXd h, l, u;  // linear term and row bounds (these depend on x0)
  };
  std::vector<Step> steps;
};

Eigen::MatrixXd Gaussian(int rows, int cols, std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd M(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) M(i, j) = g(rng);
  return M;
}

// x = S u + T x0 for a random stable (Ad, Bd); cost sum |x_k|_Q^2 + |u_k|_R^2; the loop applies
// u_0 of each solution and adds a disturbance, starting far from the origin so the input
// bounds saturate first and then relax, as in a recovery manoeuvre.
QpLoop MakeLoop(int nu, int N, bool state_rows, int steps) {
  std::mt19937 rng(1234 + nu * 100 + N + (state_rows ? 7 : 0));
  const int nx = 3 * nu;
  Eigen::MatrixXd Ad = Gaussian(nx, nx, rng);
  Ad *= 0.98 / Ad.eigenvalues().cwiseAbs().maxCoeff();
  const Eigen::MatrixXd Bd = 0.3 * Gaussian(nx, nu, rng);
  const int n = nu * N;
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(nx * N, n), T(nx * N, nx);
  Eigen::MatrixXd P = Eigen::MatrixXd::Identity(nx, nx);
  for (int k = 0; k < N; ++k) {
    T.middleRows(k * nx, nx) = Ad * P;
    P = Ad * P;
    for (int j = 0; j <= k; ++j) {
      Eigen::MatrixXd G = Bd;
      for (int i = j; i < k; ++i) G = Ad * G;
      S.block(k * nx, j * nu, nx, nu) = G;
    }
  }
  QpLoop loop;
  loop.H = S.transpose() * S + 0.05 * Eigen::MatrixXd::Identity(n, n);
  loop.H = 0.5 * (loop.H + loop.H.transpose());
  loop.lb = Eigen::VectorXd::Constant(n, -0.5);
  loop.ub = Eigen::VectorXd::Constant(n, 0.5);
  if (state_rows) {
    loop.A = S;
    loop.l = Eigen::VectorXd::Constant(nx * N, -3.0);
    loop.u = Eigen::VectorXd::Constant(nx * N, 3.0);
  } else {
    loop.A.resize(0, n);
  }
  DenseQpSolver solver(n, static_cast<int>(loop.A.rows()));
  solver.SetHessian(loop.H);
  Eigen::VectorXd x = 2.0 * Gaussian(nx, 1, rng).cwiseMax(-1.0).cwiseMin(1.0);
  std::normal_distribution<double> noise(0.0, 0.05);
  Eigen::VectorXd l(loop.l.size()), u(loop.u.size());
  for (int k = 0; k < steps; ++k) {
    const Eigen::VectorXd c = T * x;
    Eigen::VectorXd h = S.transpose() * c;
    if (state_rows) {
      l = loop.l - c;
      u = loop.u - c;
    }
    const QpResult& r = solver.Solve(h, loop.A, l, u, loop.lb, loop.ub);
    Eigen::VectorXd u0 = Eigen::VectorXd::Zero(nu);
    if (r.status == QpStatus::kSolved) {  // else the state box is out of reach: coast
      loop.steps.push_back({h, l, u});
      u0 = r.z.head(nu);
    }
    x = Ad * x + Bd * u0;
    for (int i = 0; i < nx; ++i) x[i] += noise(rng);
    if (k % 50 == 25) x += Gaussian(nx, 1, rng).cwiseMax(-1.0).cwiseMin(1.0);  // kicks
  }
  return loop;
}

const QpLoop& Loop(int n, bool state_rows) {
  static std::map<std::pair<int, bool>, QpLoop> cache;
  auto it = cache.find({n, state_rows});
  if (it == cache.end()) {
    it = cache.emplace(std::make_pair(n, state_rows), MakeLoop(n / 15, 15, state_rows, 300)).first;
  }
  return it->second;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::ptrdiff_t>(std::floor(p * static_cast<double>(v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

void BM_DenseQpClosedLoop(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const bool warm = state.range(1) != 0;
  const bool state_rows = state.range(2) != 0;
  const bool factorize = state.range(3) != 0;
  const QpLoop& loop = Loop(n, state_rows);
  const int m = static_cast<int>(loop.A.rows());
  DenseQpSolver solver(n, m);
  solver.SetHessian(loop.H);
  std::vector<ActiveConstraint> previous;
  previous.reserve(n + m);
  std::vector<double> times_us;
  times_us.reserve(loop.steps.size() * 16);
  long iterations = 0, failures = 0, active = 0;
  for (auto _ : state) {
    previous.clear();
    for (const QpLoop::Step& step : loop.steps) {
      const auto t0 = std::chrono::steady_clock::now();
      const std::span<const ActiveConstraint> start =
          warm ? std::span<const ActiveConstraint>(previous) : std::span<const ActiveConstraint>();
      const QpResult& r =
          factorize ? solver.Solve(loop.H, step.h, loop.A, step.l, step.u, loop.lb, loop.ub, start)
                    : solver.Solve(step.h, loop.A, step.l, step.u, loop.lb, loop.ub, start);
      const auto t1 = std::chrono::steady_clock::now();
      times_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      iterations += r.iterations;
      active += static_cast<long>(r.active_set.size());
      failures += r.status != QpStatus::kSolved;
      if (warm) previous.assign(r.active_set.begin(), r.active_set.end());
    }
  }
  const double count = static_cast<double>(times_us.size());
  state.counters["median_us"] = Percentile(times_us, 0.5);
  state.counters["p99_us"] = Percentile(times_us, 0.99);
  state.counters["max_us"] = *std::max_element(times_us.begin(), times_us.end());
  state.counters["mean_iters"] = static_cast<double>(iterations) / count;
  state.counters["mean_active"] = static_cast<double>(active) / count;
  state.counters["failures"] = static_cast<double>(failures);
  state.SetItemsProcessed(static_cast<int64_t>(times_us.size()));
}
BENCHMARK(BM_DenseQpClosedLoop)
    ->ArgsProduct({{30, 45, 60}, {0, 1}, {0, 1}, {0}})
    ->Args({60, 1, 0, 1})
    ->ArgNames({"n", "warm", "state_rows", "factorize"})
    ->Iterations(10)
    ->Unit(benchmark::kMillisecond);

// The library's own closed loops (RecordClosedLoopQps, the sequences `epc qp-export` writes):
// Crazyflie hover N = 10/15/25 with and without state bounds, attitude N = 15; 400 steps. H and
// A are set once (SetHessian, SetConstraints), as in an MPC whose model is fixed; each step's
// solve is timed, warm-started from the previous step's active set (the kept factorisation) or
// cold. Counters: median / p99 / max per solve over all steps and over the constrained steps
// (those whose solution has an active constraint), in microseconds.
const QpSequence& ClosedLoop(int problem, int horizon, bool state_bounds) {
  static std::map<std::tuple<int, int, bool>, QpSequence> cache;
  const auto key = std::make_tuple(problem, horizon, state_bounds);
  auto it = cache.find(key);
  if (it == cache.end()) {
    const StandardMpc mpc =
        MakeStandardMpc(problem == 0 ? "crazyflie-hover" : "attitude", horizon, state_bounds);
    it = cache.emplace(key, RecordClosedLoopQps(mpc, 400)).first;
  }
  return it->second;
}

void BM_DenseQpClosedLoopSequence(benchmark::State& state) {
  const QpSequence& seq = ClosedLoop(static_cast<int>(state.range(0)),
                                     static_cast<int>(state.range(1)), state.range(2) != 0);
  const bool warm = state.range(3) != 0;
  const int n = static_cast<int>(seq.H.rows());
  const int m = static_cast<int>(seq.A.rows());
  DenseQpSolver solver(n, m);
  solver.SetHessian(seq.H);
  solver.SetConstraints(seq.A);
  std::vector<ActiveConstraint> previous;
  previous.reserve(n + m);
  std::vector<double> all_us;
  std::vector<double> constrained_us;
  all_us.reserve(seq.steps.size() * 64);
  constrained_us.reserve(seq.steps.size() * 64);
  long failures = 0, iterations = 0, refinements = 0, refactorizations = 0;
  for (auto _ : state) {
    previous.clear();
    for (const RecordedQp& s : seq.steps) {
      const auto start =
          warm ? std::span<const ActiveConstraint>(previous) : std::span<const ActiveConstraint>();
      const auto t0 = std::chrono::steady_clock::now();
      const QpResult& r = solver.Solve(s.h, s.lower, s.upper, s.lower_bound, s.upper_bound, start);
      const auto t1 = std::chrono::steady_clock::now();
      const double us = std::chrono::duration<double, std::micro>(t1 - t0).count();
      all_us.push_back(us);
      if (!r.active_set.empty()) constrained_us.push_back(us);
      failures += r.status != QpStatus::kSolved;
      iterations += r.iterations;
      refinements += r.refinements;
      refactorizations += r.refactorizations;
      if (warm) previous.assign(r.active_set.begin(), r.active_set.end());
    }
  }
  const SampleSummary all = Summarize(all_us);
  const SampleSummary con = Summarize(constrained_us);
  state.counters["median_us"] = all.median;
  state.counters["p99_us"] = all.p99;
  state.counters["max_us"] = all.max;
  state.counters["con_median_us"] = con.median;
  state.counters["con_p99_us"] = con.p99;
  state.counters["con_max_us"] = con.max;
  state.counters["con_steps"] = static_cast<double>(con.count) / state.iterations();
  state.counters["failures"] = static_cast<double>(failures);
  // Per solve: the work behind the times (QpResult's counts).
  const double solves = static_cast<double>(std::max<std::size_t>(1, all_us.size()));
  state.counters["mean_iters"] = static_cast<double>(iterations) / solves;
  state.counters["refinements_per_solve"] = static_cast<double>(refinements) / solves;
  state.counters["refactorizations_per_solve"] = static_cast<double>(refactorizations) / solves;
  state.SetLabel(seq.problem);
  state.SetItemsProcessed(static_cast<int64_t>(all_us.size()));
}
BENCHMARK(BM_DenseQpClosedLoopSequence)
    ->ArgsProduct({{0}, {10, 15, 25}, {0, 1}, {0, 1}})
    ->ArgsProduct({{1}, {15}, {1}, {0, 1}})
    ->ArgNames({"problem", "N", "state_bounds", "warm"})
    ->Iterations(20)
    ->Unit(benchmark::kMillisecond);

// The Cholesky factorisation and L^-T alone (once per change of H); two Hessians alternate so
// that the unchanged-H shortcut does not apply.
void BM_DenseQpSetHessian(benchmark::State& state) {
  const QpLoop& loop = Loop(static_cast<int>(state.range(0)), false);
  const Eigen::MatrixXd H2 = 1.5 * loop.H;
  DenseQpSolver solver(static_cast<int>(loop.H.rows()), 0);
  bool first = true;
  for (auto _ : state) {
    benchmark::DoNotOptimize(solver.SetHessian(first ? loop.H : H2));
    first = !first;
  }
}
BENCHMARK(BM_DenseQpSetHessian)->Arg(30)->Arg(45)->Arg(60)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace epc
