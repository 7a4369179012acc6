// The whole control step as a user's loop runs it (Controller::Compute: the seam's checks and
// timing, the per-step QP data, the query or the solve, the command), for EPC and for the online
// MPC it replaces, on the same closed-loop state sequence, so that their ratio comes from one run.
//
// The sequence is RecordClosedLoopQps's (the standard problem regulated from its initial state
// with the plant equal to the model, state bounds active). Rows, each over at least 100,000
// replayed steps:
//  - epc_hit: EPC after one learning pass over the sequence (deterministic worker, no latency),
//    default settings (`search_order: successors`, successor_order.hpp); only the steps that hit
//    are timed;
//  - epc_importance_hit: the same with Alg. 4.1's order (`search_order: importance`);
//  - epc_intermediate: EPC with an empty database that does not learn: every step is a miss
//    with no candidate, so it times the miss path (setup + the intermediate soft QP, N~ = 5);
//  - linear_mpc: the soft-constrained online MPC (the same QP as EPC's full problem), warm-started
//    from the previous step's active set.
// Counters: `<row>_median_us`, `_p99_us`, `_max_us`, and `_con_median_us`, `_con_p99_us` over
// the constrained steps (whose recorded QP solution has an active constraint); `epc_over_mpc`,
// the ratio of the medians of epc_hit and linear_mpc, `epc_over_mpc_con` and
// `epc_importance_over_mpc_con` the same on constrained steps; and `<row>_candidates`, the
// elements tested per query.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <vector>

#include "epc/controllers/baselines/linear_mpc.hpp"
#include "epc/controllers/epc/epc.hpp"
#include "epc/core/statistics.hpp"
#include "epc/mpc/closed_loop_qps.hpp"
#include "epc/mpc/standard_problems.hpp"

namespace epc {
namespace {

constexpr long kMinSamples = 100000;

// Replays `states` through `c` until `samples` holds kMinSamples timings of the steps `keep`
// accepts; those of them whose recorded QP had an active constraint (`constrained[k]`) are also
// put in `constrained_samples`. Returns the steps replayed.
template <class Keep>
long Replay(Controller* c, const std::vector<Eigen::VectorXd>& states,
            const std::vector<char>& constrained, ControllerInput* in, Keep keep,
            std::vector<double>* samples, std::vector<double>* constrained_samples) {
  samples->clear();
  samples->reserve(kMinSamples + states.size());
  constrained_samples->clear();
  constrained_samples->reserve(kMinSamples + states.size());
  double t = 0.0;
  long steps = 0;
  for (int pass = 0; static_cast<long>(samples->size()) < kMinSamples && pass < 1000; ++pass) {
    for (std::size_t k = 0; k < states.size(); ++k) {
      in->x = states[k];
      in->time = (t += 0.01);
      const auto t0 = std::chrono::steady_clock::now();
      c->Compute(*in);
      const double us =
          std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
      if (keep()) {
        samples->push_back(us);
        if (constrained[k]) constrained_samples->push_back(us);
      }
      ++steps;
    }
  }
  return steps;
}

void Report(benchmark::State& state, const std::string& row, const std::vector<double>& us,
            const std::vector<double>& constrained_us) {
  const SampleSummary s = Summarize(us);
  state.counters[row + "_median_us"] = s.median;
  state.counters[row + "_p99_us"] = s.p99;
  state.counters[row + "_max_us"] = s.max;
  const SampleSummary c = Summarize(constrained_us);
  state.counters[row + "_con_median_us"] = c.median;
  state.counters[row + "_con_p99_us"] = c.p99;
}

void BM_ControlStep(benchmark::State& state, const std::string& problem) {
  const int N = 15;
  const StandardMpc mpc = MakeStandardMpc(problem, N, true);
  const QpSequence seq = RecordClosedLoopQps(mpc, 300);
  std::vector<Eigen::VectorXd> states;
  std::vector<char> constrained;
  for (const RecordedQp& q : seq.steps) {
    states.push_back(q.x);
    constrained.push_back(!q.active_set.empty());
  }
  ControllerInput in;
  in.reference = mpc.target_state.replicate(1, N);

  const EpcSetup setup{mpc.name, mpc.problem, mpc.model, mpc.x_nominal, mpc.u_nominal};
  EpcSettings learning;
  learning.worker.mode = WorkerMode::kDeterministic;
  learning.worker.latency_s = 0.0;
  learning.max_table_size = 200;
  Epc epc(setup, learning);
  EpcSettings by_importance = learning;
  by_importance.search_order = SearchOrder::kImportance;
  Epc importance(setup, by_importance);
  EpcSettings frozen = learning;
  frozen.learn = false;
  Epc empty(setup, frozen);
  LinearMpc online(LinearMpcSetup{mpc.problem, mpc.model, mpc.x_nominal, mpc.u_nominal});

  std::vector<double> hit, importance_hit, miss, solve;
  std::vector<double> con_hit, con_importance_hit, con_miss, con_solve;
  long epc_steps = 0;
  // Elements tested per query over the timed replay of `e`.
  const auto candidates = [](const Epc& e, long queries_before, long candidates_before) {
    return static_cast<double>(e.candidates_evaluated() - candidates_before) /
           static_cast<double>(std::max(1L, e.queries() - queries_before));
  };
  double epc_candidates = 0.0, importance_candidates = 0.0;
  for (auto _ : state) {
    // Learning pass: each miss's active set is stored before the next step.
    for (Epc* e : {&epc, &importance}) {
      for (const Eigen::VectorXd& x : states) {
        in.x = x;
        in.time += 0.01;
        e->Compute(in);
        e->WaitForWorker();
      }
    }
    long q0 = epc.queries(), c0 = epc.candidates_evaluated();
    epc_steps = Replay(
        &epc, states, constrained, &in, [&] { return epc.last_step().hit; }, &hit, &con_hit);
    epc_candidates = candidates(epc, q0, c0);
    q0 = importance.queries();
    c0 = importance.candidates_evaluated();
    Replay(
        &importance, states, constrained, &in, [&] { return importance.last_step().hit; },
        &importance_hit, &con_importance_hit);
    importance_candidates = candidates(importance, q0, c0);
    Replay(
        &empty, states, constrained, &in, [] { return true; }, &miss, &con_miss);
    Replay(
        &online, states, constrained, &in, [] { return true; }, &solve, &con_solve);
  }
  Report(state, "epc_hit", hit, con_hit);
  Report(state, "epc_importance_hit", importance_hit, con_importance_hit);
  state.counters["epc_hit_candidates"] = epc_candidates;
  state.counters["epc_importance_hit_candidates"] = importance_candidates;
  Report(state, "epc_intermediate", miss, con_miss);
  Report(state, "linear_mpc", solve, con_solve);
  state.counters["epc_over_mpc"] = Summarize(hit).median / Summarize(solve).median;
  state.counters["epc_over_mpc_con"] = Summarize(con_hit).median / Summarize(con_solve).median;
  state.counters["epc_importance_over_mpc_con"] =
      Summarize(con_importance_hit).median / Summarize(con_solve).median;
  state.counters["hit_fraction"] =
      static_cast<double>(hit.size()) / static_cast<double>(std::max(1L, epc_steps));
  state.counters["database"] = static_cast<double>(epc.database().size());
}
BENCHMARK_CAPTURE(BM_ControlStep, crazyflie_hover, std::string("crazyflie-hover"))
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ControlStep, attitude, std::string("attitude"))
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace epc
