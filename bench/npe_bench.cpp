// NPE on the 790 g quadrotor (Sect. 3.2.1, N = 10, 20 ms prediction step): the per-step query
// when the first element hits, a miss (every element rejected, intermediate LinearMpc applied),
// the background NLP and the local QP + law of Alg. 3.2, and a Table 3.1-like closed loop
// (QuadrotorPlant, repeated 1.5 m altitude steps, deterministic worker) whose per-component
// medians are reported as counters (microseconds); and the query against a table of 36 elements
// (Table 3.1's count) hitting at the first position, hitting deeper and missing, with the median,
// p99 and max of the query's own timer over 100,000 queries.
#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "epc/controllers/npe/npe.hpp"
#include "epc/core/statistics.hpp"
#include "epc/nlp/quadrotor_nlp.hpp"
#include "epc/sim/quadrotor_plant.hpp"

namespace epc {
namespace {

constexpr int kN = 10;
constexpr double kModelStep = 0.02;
constexpr double kControlStep = 0.01;

std::unique_ptr<Npe<Quadrotor>> MakeNpe(double latency_s) {
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  NpeSettings settings;
  settings.worker.mode = WorkerMode::kDeterministic;
  settings.worker.latency_s = latency_s;
  settings.reserve_steps = 100000;
  return std::make_unique<Npe<Quadrotor>>(model, MakeQuadrotorNlpProblem(params, kN, kModelStep),
                                          model.HoverInput(), Eigen::VectorXd::Zero(12),
                                          model.HoverInput(), settings);
}

Eigen::MatrixXd ReferenceWindow(double t) {
  Eigen::MatrixXd r = Eigen::MatrixXd::Zero(12, kN);
  for (int k = 0; k < kN; ++k) {
    const double phase = std::fmod(t + (k + 1) * kModelStep, 5.0);
    r(2, k) = phase >= 0.5 && phase < 3.0 ? 1.5 : 0.0;
  }
  return r;
}

// Flies `duration` seconds of take-off and landing steps.
void Fly(Npe<Quadrotor>* npe, double duration, double t_start = 0.0) {
  QuadrotorPlant plant(QuadrotorPlantSettings::Thesis790g());
  plant.Reset(Eigen::VectorXd::Zero(12), t_start);
  ControllerInput in;
  const int steps = static_cast<int>(std::lround(duration / kControlStep));
  for (int i = 0; i < steps; ++i) {
    in.time = t_start + i * kControlStep;
    in.x = plant.state();
    in.reference = ReferenceWindow(in.time);
    plant.Step(npe->Compute(in).u, kControlStep);
  }
}

// A learned table, then a query at hover where the first element hits (it stays first).
void BM_NpeQueryHitFirst(benchmark::State& state) {
  auto npe = MakeNpe(0.1);
  Fly(npe.get(), 10.0);
  ControllerInput in;
  in.x = Eigen::VectorXd::Zero(12);
  in.reference = Eigen::MatrixXd::Zero(12, kN);
  in.time = 100.0;
  if (npe->Compute(in).status != ControllerStatus::kOk) state.SkipWithError("hover is no hit");
  for (auto _ : state) {
    in.time += kControlStep;
    const ControllerOutput& out = npe->Compute(in);
    benchmark::DoNotOptimize(out.u.data());
  }
  state.counters["table_size"] = npe->table().size();
}
BENCHMARK(BM_NpeQueryHitFirst)->Unit(benchmark::kMicrosecond);

// Every element rejected: the whole table is checked, then the intermediate LinearMpc runs. The
// worker's latency is never reached, so no element is added during the benchmark.
void BM_NpeMiss(benchmark::State& state) {
  auto npe = MakeNpe(0.1);
  Fly(npe.get(), 10.0);
  ControllerInput in;
  in.x = Eigen::VectorXd::Zero(12);
  in.x(5) = -0.9;  // descending fast, tilted, rotating: outside every learned region
  in.x(6) = 0.3;
  in.x(10) = 1.0;
  in.reference = Eigen::MatrixXd::Zero(12, kN);
  in.reference.row(2).setConstant(1.5);
  in.time = 100.0;
  for (auto _ : state) {
    const ControllerOutput& out = npe->Compute(in);
    if (out.status != ControllerStatus::kIntermediate) {
      state.SkipWithError("expected a miss");
      break;
    }
    benchmark::DoNotOptimize(out.u.data());
  }
  state.counters["table_size"] = npe->table().size();
}
BENCHMARK(BM_NpeMiss)->Unit(benchmark::kMicrosecond);

// The local QP's law of Alg. 3.2 line 3 (linearization along u_NL, condensing, KKT inverse).
void BM_NpeMakeElement(benchmark::State& state) {
  auto npe = MakeNpe(0.1);
  Fly(npe.get(), 4.0);
  const NpeElement e = npe->table().at(0);
  NpeElement out;
  for (auto _ : state) {
    benchmark::DoNotOptimize(npe->MakeElement(e.x_nominal, e.u_nominal, e.rows, &out));
  }
}
BENCHMARK(BM_NpeMakeElement)->Unit(benchmark::kMicrosecond);

// Table 3.1: 20 s of take-off and landing from an empty table; medians per component (us).
void BM_NpeClosedLoopTable31(benchmark::State& state) {
  SampleSummary query, intermediate, nlp, local_qp, add;
  long hits = 0, misses = 0, added = 0;
  for (auto _ : state) {
    auto npe = MakeNpe(0.1);
    Fly(npe.get(), 20.0);
    query = Summarize(npe->timing().query);
    intermediate = Summarize(npe->timing().intermediate);
    nlp = Summarize(npe->timing().nlp);
    local_qp = Summarize(npe->timing().local_qp);
    add = Summarize(npe->timing().add_element);
    hits = npe->info().hits;
    misses = npe->info().misses;
    added = npe->info().elements_added;
  }
  state.counters["query_med_us"] = query.median;
  state.counters["query_p99_us"] = query.p99;
  state.counters["interm_med_us"] = intermediate.median;
  state.counters["nlp_med_us"] = nlp.median;
  state.counters["nlp_max_us"] = nlp.max;
  state.counters["localqp_med_us"] = local_qp.median;
  state.counters["add_med_us"] = add.median;
  state.counters["hits"] = hits;
  state.counters["misses"] = misses;
  state.counters["elements"] = added;
}
BENCHMARK(BM_NpeClosedLoopTable31)->Unit(benchmark::kMillisecond)->Iterations(1);

// ---- The query against a table of 36 elements (Table 3.1's count).

constexpr int kTableSize = 36;
constexpr int kQueries = 100000;

struct QueryInstance {
  Eigen::VectorXd x;
  Eigen::MatrixXd reference;
};

// A state about hover and a constant target near it, drawn with spread `scale`.
QueryInstance RandomInstance(std::mt19937* rng, double scale) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  QueryInstance q;
  q.x = Eigen::VectorXd::Zero(12);
  for (int i = 0; i < 3; ++i) q.x(i) = 0.5 * scale * unit(*rng);
  for (int i = 3; i < 6; ++i) q.x(i) = 0.4 * scale * unit(*rng);
  for (int i = 6; i < 9; ++i) q.x(i) = 0.15 * scale * unit(*rng);
  for (int i = 9; i < 12; ++i) q.x(i) = 0.4 * scale * unit(*rng);
  q.reference = Eigen::MatrixXd::Zero(12, kN);
  for (int i = 0; i < 3; ++i) q.reference.row(i).setConstant(0.5 * unit(*rng));
  return q;
}

// The (x, r) of each element's creation; latency 0.05 s of the deterministic worker.
struct Table36 {
  std::unique_ptr<Npe<Quadrotor>> npe;
  std::vector<QueryInstance> own;  // own[i]: an instance whose query hit the i-th added element
  double time = 0.0;
};

// Fills the table with kTableSize elements learned at distinct random states: each miss submits
// Alg. 3.2, whose element is collected 0.05 s later at the same (x, r), where it then hits.
Table36 MakeTable36() {
  Table36 t;
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  NpeSettings settings;
  settings.worker.mode = WorkerMode::kDeterministic;
  settings.worker.latency_s = 0.05;
  settings.table_capacity = kTableSize;
  settings.reserve_steps = kQueries + 20000;
  t.npe = std::make_unique<Npe<Quadrotor>>(model, MakeQuadrotorNlpProblem(params, kN, kModelStep),
                                           model.HoverInput(), Eigen::VectorXd::Zero(12),
                                           model.HoverInput(), settings);
  std::mt19937 rng(7);
  ControllerInput in;
  for (int attempt = 0; attempt < 2000 && t.npe->table().size() < kTableSize; ++attempt) {
    const QueryInstance q = RandomInstance(&rng, 1.0);
    in.x = q.x;
    in.reference = q.reference;
    in.time = t.time;
    if (t.npe->Compute(in).status != ControllerStatus::kIntermediate) continue;
    const long before = t.npe->info().elements_added;
    t.time += 0.05;
    in.time = t.time;
    const ControllerOutput& out = t.npe->Compute(in);
    if (t.npe->info().elements_added == before) continue;
    if (out.status == ControllerStatus::kOk && out.controller_index == t.npe->table().at(0).id) {
      t.own.push_back(q);
    }
  }
  return t;
}

// Thread CPU time in microseconds: unlike the wall clock of the query timer, it does not count the
// time the thread is preempted by other processes.
double ThreadCpuMicroseconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e6 * static_cast<double>(t.tv_sec) + 1e-3 * static_cast<double>(t.tv_nsec);
}

// Context switches and page faults of the calling thread so far.
struct Interference {
  long switches = 0, faults = 0;
  static Interference Now() {
    rusage r{};
    getrusage(RUSAGE_THREAD, &r);
    return {r.ru_nvcsw + r.ru_nivcsw, r.ru_minflt + r.ru_majflt};
  }
};

// Where the tail of `times` comes from: per sample, whether the thread was switched out or
// faulted during it (`disturbed`) and how many (3.11) tests it ran (`tests`). Reports the share
// of disturbed samples overall and in the slowest 1 %, the p99 of the undisturbed samples, and
// the mean tests per sample overall and in the slowest 1 % (more work or interference).
void ReportTail(benchmark::State& state, const std::vector<double>& times, double p99,
                const std::vector<char>& disturbed, const std::vector<long>& tests) {
  std::vector<double> quiet;
  long slow = 0, slow_disturbed = 0, all_disturbed = 0;
  double slow_tests = 0.0, all_tests = 0.0;
  for (std::size_t i = 0; i < times.size() && i < disturbed.size() && i < tests.size(); ++i) {
    all_disturbed += disturbed[i];
    all_tests += static_cast<double>(tests[i]);
    if (!disturbed[i]) quiet.push_back(times[i]);
    if (times[i] >= p99) {
      ++slow;
      slow_disturbed += disturbed[i];
      slow_tests += static_cast<double>(tests[i]);
    }
  }
  const double n = static_cast<double>(std::max<std::size_t>(1, times.size()));
  state.counters["disturbed_share"] = static_cast<double>(all_disturbed) / n;
  state.counters["slowest1pct_disturbed_share"] =
      slow > 0 ? static_cast<double>(slow_disturbed) / static_cast<double>(slow) : 0.0;
  state.counters["undisturbed_p99_us"] = Summarize(quiet).p99;
  state.counters["tests_per_query"] = all_tests / n;
  state.counters["slowest1pct_tests_per_query"] =
      slow > 0 ? slow_tests / static_cast<double>(slow) : 0.0;
}

// Runs one query per benchmark iteration over `instances` (cycled), from the queries' own timer:
// median / p99 / max in microseconds, the mean hit position and the (3.11) evaluations per query,
// and where the tail comes from (ReportTail). The cpu_* counters are the thread CPU time of the
// whole Compute call (a miss's includes the intermediate controller), for comparison on a loaded
// machine.
void RunQueries(benchmark::State& state, Table36* t, const std::vector<QueryInstance>& instances,
                ControllerStatus expected) {
  Npe<Quadrotor>& npe = *t->npe;
  if (npe.table().size() != kTableSize || instances.empty()) {
    state.SkipWithError("table or instances not built");
    return;
  }
  ControllerInput in;
  in.time = t->time;
  std::vector<long> order(kTableSize);
  const std::size_t first_sample = npe.timing().query.size();
  const long tests_before = npe.info().nonlinear_tests;
  double position_sum = 0.0;
  long count = 0;
  std::vector<double> cpu;
  std::vector<char> disturbed;
  std::vector<long> tests;
  cpu.reserve(static_cast<std::size_t>(kQueries));
  disturbed.reserve(static_cast<std::size_t>(kQueries));
  tests.reserve(static_cast<std::size_t>(kQueries));
  for (auto _ : state) {
    const QueryInstance& q = instances[static_cast<std::size_t>(count) % instances.size()];
    in.x = q.x;
    in.reference = q.reference;
    for (int p = 0; p < kTableSize; ++p) order[p] = npe.table().at(p).id;
    const long tests0 = npe.info().nonlinear_tests;
    const Interference before = Interference::Now();
    const double cpu0 = ThreadCpuMicroseconds();
    const ControllerOutput& out = npe.Compute(in);
    cpu.push_back(ThreadCpuMicroseconds() - cpu0);
    const Interference after = Interference::Now();
    disturbed.push_back(after.switches != before.switches || after.faults != before.faults);
    tests.push_back(npe.info().nonlinear_tests - tests0);
    if (out.status != expected) {
      state.SkipWithError("unexpected status");
      return;
    }
    if (expected == ControllerStatus::kOk) {
      position_sum += static_cast<double>(
          std::find(order.begin(), order.end(), out.controller_index) - order.begin());
    }
    benchmark::DoNotOptimize(out.u.data());
    ++count;
  }
  const std::vector<double>& all = npe.timing().query;
  const std::vector<double> times(all.begin() + static_cast<std::ptrdiff_t>(first_sample),
                                  all.end());
  const SampleSummary s = Summarize(times);
  ReportTail(state, times, s.p99, disturbed, tests);
  state.counters["query_med_us"] = s.median;
  state.counters["query_p99_us"] = s.p99;
  state.counters["query_max_us"] = s.max;
  const SampleSummary c = Summarize(cpu);
  state.counters["cpu_med_us"] = c.median;
  state.counters["cpu_p99_us"] = c.p99;
  state.counters["cpu_max_us"] = c.max;
  state.counters["samples"] = static_cast<double>(s.count);
  state.counters["table_size"] = npe.table().size();
  state.counters["mean_position"] = count > 0 ? position_sum / count : 0.0;
  state.counters["nonlinear_tests_per_query"] =
      count > 0 ? static_cast<double>(npe.info().nonlinear_tests - tests_before) / count : 0.0;
}

// Small perturbations (1 mm, 1 mrad scale) of one instance: the element found first moves to the
// front on its first hit and is then found at position 0.
void BM_NpeQuery36HitFirst(benchmark::State& state) {
  Table36 t = MakeTable36();
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 1e-3);
  std::vector<QueryInstance> instances;
  for (int i = 0; i < 64 && !t.own.empty(); ++i) {
    QueryInstance q = t.own.front();
    for (int c = 0; c < 12; ++c) q.x(c) += noise(rng);
    instances.push_back(q);
  }
  RunQueries(state, &t, instances, ControllerStatus::kOk);
}
BENCHMARK(BM_NpeQuery36HitFirst)->Unit(benchmark::kMicrosecond)->Iterations(kQueries);

// The creation states of all elements, cycled in creation order: each query's element was used
// least recently, so the hit lies deep in the importance order (mean_position says how deep).
void BM_NpeQuery36HitDeeper(benchmark::State& state) {
  Table36 t = MakeTable36();
  RunQueries(state, &t, t.own, ControllerStatus::kOk);
}
BENCHMARK(BM_NpeQuery36HitDeeper)->Unit(benchmark::kMicrosecond)->Iterations(kQueries);

// Near misses: the creation states perturbed until no element accepts. Every element is checked,
// several of them up to the nonlinear test (3.11); the intermediate controller is not timed here.
void BM_NpeQuery36Miss(benchmark::State& state) {
  Table36 t = MakeTable36();
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<QueryInstance> instances;
  ControllerInput in;
  in.time = t.time;
  for (int attempt = 0; attempt < 20000 && instances.size() < 64 && !t.own.empty(); ++attempt) {
    QueryInstance q = t.own[static_cast<std::size_t>(attempt) % t.own.size()];
    const double scale = 0.02 * (1 + attempt % 8);
    for (int c = 0; c < 12; ++c) q.x(c) += scale * unit(rng);
    in.x = q.x;
    in.reference = q.reference;
    // The time stays fixed, so the job submitted by the first miss is never collected.
    if (t.npe->Compute(in).status == ControllerStatus::kIntermediate) instances.push_back(q);
  }
  RunQueries(state, &t, instances, ControllerStatus::kIntermediate);
}
BENCHMARK(BM_NpeQuery36Miss)->Unit(benchmark::kMicrosecond)->Iterations(kQueries);

// The Table 3.1 loop at Table 3.1's table size: the QuadrotorPlant takes off to, hovers at and
// lands from eight altitudes in turn (2.5 s per waypoint) until the table holds 36 elements
// (capacity 36, or 600 s), then 100,000 more control steps (1000 s) are timed: hits at whatever
// position the closed loop produces, misses with new elements and evictions as they come.
void BM_NpeClosedLoop36(benchmark::State& state) {
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  NpeSettings settings;
  settings.worker.mode = WorkerMode::kDeterministic;
  settings.worker.latency_s = 0.1;
  settings.table_capacity = kTableSize;
  settings.reserve_steps = 3 * kQueries;
  // Table 3.1's manoeuvre, take-off, hover and landing, to sixteen altitudes (a fixed draw in
  // [0, 2.5] m, every other one the ground).
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> altitude(0.3, 2.5);
  double waypoints[16][3] = {};
  for (int w = 1; w < 16; w += 2) waypoints[w][2] = altitude(rng);
  auto window = [&](double t) {
    Eigen::MatrixXd r = Eigen::MatrixXd::Zero(12, kN);
    for (int k = 0; k < kN; ++k) {
      const int w = static_cast<int>(std::floor((t + (k + 1) * kModelStep) / 2.5)) % 16;
      for (int c = 0; c < 3; ++c) r(c, k) = waypoints[w][c];
    }
    return r;
  };
  SampleSummary query, hit_query, miss_query;
  long hits = 0, misses = 0, tests = 0, added = 0, slowest = 0, slowest_misses = 0,
       slowest_tests = 0;
  int size = 0;
  std::vector<long> kind;       // per timed step: (3.11) evaluations of a hit, -1 - those of a miss
  std::vector<char> disturbed;  // per timed step: switched out or faulted during Compute
  std::vector<long> step_tests_all;
  for (auto _ : state) {
    Npe<Quadrotor> npe(model, MakeQuadrotorNlpProblem(params, kN, kModelStep), model.HoverInput(),
                       Eigen::VectorXd::Zero(12), model.HoverInput(), settings);
    QuadrotorPlant plant(QuadrotorPlantSettings::Thesis790g());
    plant.Reset(Eigen::VectorXd::Zero(12), 0.0);
    ControllerInput in;
    long step = 0, measured = 0;
    std::size_t first_sample = 0;
    long hits0 = 0, misses0 = 0, tests0 = 0, added0 = 0;
    kind.clear();
    kind.reserve(static_cast<std::size_t>(kQueries));
    disturbed.clear();
    disturbed.reserve(static_cast<std::size_t>(kQueries));
    step_tests_all.clear();
    step_tests_all.reserve(static_cast<std::size_t>(kQueries));
    while (measured < kQueries) {
      in.time = step * kControlStep;
      in.x = plant.state();
      in.reference = window(in.time);
      const long tests_before = npe.info().nonlinear_tests;
      const Interference before = Interference::Now();
      const ControllerOutput& out = npe.Compute(in);
      const Interference after = Interference::Now();
      const bool hit = out.status == ControllerStatus::kOk;
      const long step_tests = npe.info().nonlinear_tests - tests_before;
      plant.Step(out.u, kControlStep);
      ++step;
      if (measured > 0 || (npe.table().size() == kTableSize) || step > 60000) {
        kind.push_back(hit ? step_tests : -1 - step_tests);
        disturbed.push_back(after.switches != before.switches || after.faults != before.faults);
        step_tests_all.push_back(step_tests);
        if (measured == 0) {
          first_sample = npe.timing().query.size() - 1;  // this step's query included
          hits0 = npe.info().hits;
          misses0 = npe.info().misses;
          tests0 = npe.info().nonlinear_tests;
          added0 = npe.info().elements_added;
        }
        ++measured;
      }
    }
    const std::vector<double>& all = npe.timing().query;
    const std::vector<double> samples(all.begin() + static_cast<std::ptrdiff_t>(first_sample),
                                      all.end());
    query = Summarize(samples);
    ReportTail(state, samples, query.p99, disturbed, step_tests_all);
    // Hits and misses apart, and what the slowest 1 % of the queries were.
    std::vector<double> hit_times, miss_times;
    for (std::size_t i = 0; i < samples.size() && i < kind.size(); ++i) {
      (kind[i] >= 0 ? hit_times : miss_times).push_back(samples[i]);
      if (samples[i] >= query.p99) {
        ++slowest;
        if (kind[i] < 0) ++slowest_misses;
        slowest_tests += kind[i] >= 0 ? kind[i] : -1 - kind[i];
      }
    }
    hit_query = Summarize(hit_times);
    miss_query = Summarize(miss_times);
    hits = npe.info().hits - hits0;
    misses = npe.info().misses - misses0;
    tests = npe.info().nonlinear_tests - tests0;
    added = npe.info().elements_added - added0;
    size = npe.table().size();
  }
  state.counters["query_med_us"] = query.median;
  state.counters["query_p99_us"] = query.p99;
  state.counters["query_max_us"] = query.max;
  state.counters["samples"] = static_cast<double>(query.count);
  state.counters["hits"] = static_cast<double>(hits);
  state.counters["misses"] = static_cast<double>(misses);
  state.counters["elements_added"] = static_cast<double>(added);
  state.counters["table_size"] = size;
  state.counters["nonlinear_tests_per_query"] = static_cast<double>(tests) / kQueries;
  state.counters["hit_med_us"] = hit_query.median;
  state.counters["hit_p99_us"] = hit_query.p99;
  state.counters["miss_med_us"] = miss_query.median;
  state.counters["miss_p99_us"] = miss_query.p99;
  state.counters["slowest1pct_miss_share"] =
      slowest > 0 ? static_cast<double>(slowest_misses) / slowest : 0.0;
  state.counters["slowest1pct_nonlinear_tests"] =
      slowest > 0 ? static_cast<double>(slowest_tests) / slowest : 0.0;
}
BENCHMARK(BM_NpeClosedLoop36)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace epc
