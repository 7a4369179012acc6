// EPC query time (Alg. 4.1 lines 6-13) on the attitude (n=6, m=3) and Crazyflie hover (n=12, m=4)
// problems, N = 15, with databases of 10, 50 and 200 elements: a hit found at position 1, 3 or 10
// of the walk, and a full miss. Four per-step setups (arg `setup`):
//  - 0, fixed (A, B), condensed offsets: CondensedQpBuilder::UpdateOffsets +
//    KktQuery::SetOffsets; candidates use their precomputed laws;
//  - 1, changing (A, B): per step the QP is rebuilt and H refactorized (Build + SetStructure +
//    SetOffsets), candidates are evaluated on the setup path;
//  - 2, fixed (A, B), UnconstrainedOptimumMap (what Epc uses on set-point steps):
//    Evaluate + KktQuery::SetConstraintValues; precomputed laws;
//  - 3, fixed (A, B), per-step offsets (Epc::SetStepOffsets with differing columns, which the map
//    does not take): as 0 with MpcStepData::step_offsets c~_j = c~ (1 + 0.005 (j - N/2)) /
//    step_compensation, precomputed laws. Against 0: the cost of the per-step offsets in the
//    condensed offsets; against 2: what a set-point step pays when its offsets differ per step.
// Every timed sample is one step (per-step work + the walk), 100,000 per row (2,000 with changing
// (A, B)); counters give median / p99 / max in microseconds. BM_EpcStepSetup times the per-step
// work alone, so that the per-candidate cost is (query - setup) / candidates, reported as
// `candidate_us` (from the medians).
//
// The databases hold active sets of the QPs at random states; each timed query is a state whose
// optimal active set is stored, placed at the requested position of the walk order (the
// elements before it are other stored active sets, which miss), or a state whose active set is
// not stored (full miss).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "epc/controllers/epc/experience_database.hpp"
#include "epc/controllers/epc/kkt_query.hpp"
#include "epc/core/statistics.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/mpc/unconstrained_optimum_map.hpp"
#include "epc/qp/dense_qp_solver.hpp"

namespace epc {
namespace {

const std::vector<std::string> kEpcProblems = {"attitude", "crazyflie-hover"};

struct QuerySample {
  Eigen::VectorXd x0, c;
  Eigen::MatrixXd reference;
  std::vector<int> rows;  // optimal active set
};

// Random states around the operating point of each problem, with a reference window held
// constant and random offsets c~.
QuerySample Draw(const StandardMpc& mpc, std::mt19937* rng) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  const int n = mpc.problem.state_size;
  QuerySample s;
  s.x0 = mpc.x_nominal;
  Eigen::VectorXd r = mpc.x_nominal;
  s.c = Eigen::VectorXd::Zero(n);
  if (mpc.name == "attitude") {
    s.x0 += (Eigen::VectorXd(6) << 0.34 * U(*rng), 0.34 * U(*rng), 0.5 * U(*rng), 0.8 * U(*rng),
             0.8 * U(*rng), U(*rng))
                .finished();
    r.head(3) += Eigen::Vector3d(0.6 * U(*rng), 0.6 * U(*rng), 0.4 * U(*rng));
    s.c.tail(3) = 5e-3 * Eigen::Vector3d(U(*rng), U(*rng), U(*rng));
  } else {
    for (int i = 0; i < 3; ++i) s.x0[i] += 1.0 * U(*rng);
    for (int i = 3; i < 6; ++i) s.x0[i] += 0.4 * U(*rng);
    for (int i = 6; i < 8; ++i) s.x0[i] += 0.25 * U(*rng);
    s.x0[8] += 0.5 * U(*rng);
    for (int i = 9; i < 12; ++i) s.x0[i] += 1.0 * U(*rng);
    s.c.segment(3, 3) = 2e-3 * Eigen::Vector3d(U(*rng), U(*rng), U(*rng));
  }
  s.reference = r.replicate(1, mpc.problem.horizon);
  return s;
}

// The problem, its QP machinery and a pool of samples with distinct stored active sets.
struct Fixture {
  explicit Fixture(const std::string& name)
      : mpc(MakeStandardMpc(name, 15, true)),
        layout{mpc.problem.num_state_rows(), mpc.problem.num_variables()},
        builder(mpc.problem),
        query(layout),
        map(mpc.problem) {
    model = mpc.model;
    data.model = &model;
    data.x0 = mpc.x_nominal;
    data.x_nominal = mpc.x_nominal;
    data.u_nominal = mpc.u_nominal;
    data.reference = mpc.x_nominal.replicate(1, mpc.problem.horizon);
    data.u_compensation = Eigen::VectorXd::Zero(mpc.problem.input_size);
    builder.Build(data, &qp);
    DenseQpSolver solver(layout.num_variables, layout.num_state_rows);
    solver.SetHessian(qp.H);
    std::mt19937 rng(17);
    std::set<std::vector<int>> seen;
    for (int i = 0; i < 20000 && static_cast<int>(pool.size()) < 400; ++i) {
      QuerySample s = Draw(mpc, &rng);
      Apply(s);
      builder.UpdateOffsets(data, &qp);
      const QpResult& r =
          solver.Solve(qp.h, qp.SB, qp.state_lower, qp.state_upper, qp.input_lower, qp.input_upper);
      if (r.status != QpStatus::kSolved) continue;
      ToOneSidedRows(r.active_set, layout, &s.rows);
      if (!seen.insert(s.rows).second) continue;
      mean_active += static_cast<double>(s.rows.size());
      pool.push_back(std::move(s));
    }
    mean_active /= static_cast<double>(pool.size());
    builder.Build(data, &qp);
    query.SetStructure(qp);
    map.Build(&builder, qp, query.factorization(), data);
    UnconstrainedOptimumMap::Bounds(mpc.problem, mpc.x_nominal, mpc.u_nominal, &map_lower,
                                    &map_upper);
  }

  // The per-step work of `setup` (see the file comment).
  void StepSetup(int setup) {
    if (setup == 1) {
      builder.Build(data, &qp);
      query.SetStructure(qp);
      map_bounds_set = false;
    } else if (setup == 0 || setup == 3) {
      builder.UpdateOffsets(data, &qp);
    }
    if (setup == 2) {
      if (!map_bounds_set) query.SetConstraintBounds(map_lower, map_upper);
      map_bounds_set = true;
      query.SetConstraintValues(map.Evaluate(data));
    } else {
      map_bounds_set = false;
      query.SetOffsets(qp);
    }
  }

  // `per_step`: the offsets as step offsets varying along the horizon (setup 3); else one c~.
  void Apply(const QuerySample& s, bool per_step = false) {
    data.x0 = s.x0;
    data.reference = s.reference;
    model.c = s.c;
    const int N = mpc.problem.horizon;
    if (!per_step) {
      if (data.step_offsets.size() != 0) data.step_offsets.resize(0, 0);
      if (data.step_compensation.size() != 0) data.step_compensation.resize(0, 0);
      return;
    }
    data.step_offsets.resize(mpc.problem.state_size, N);
    data.step_compensation.resize(mpc.problem.input_size, N);
    for (int j = 0; j < N; ++j) {
      data.step_offsets.col(j) = (1.0 + 0.005 * (j - 0.5 * N)) * s.c;
      data.step_compensation.col(j).setConstant(1e-6 * j);
    }
  }

  StandardMpc mpc;
  ConstraintLayout layout;
  CondensedQpBuilder builder;
  KktQuery query;
  AffineModel model;
  MpcStepData data;
  CondensedQp qp;
  std::vector<QuerySample> pool;
  double mean_active = 0.0;
  UnconstrainedOptimumMap map;
  Eigen::VectorXd map_lower, map_upper;
  bool map_bounds_set = false;  // the query holds map_lower / map_upper (Epc keeps them too)
};

Fixture& GetFixture(int problem) {
  static std::map<int, std::unique_ptr<Fixture>> cache;
  auto& f = cache[problem];
  if (!f) f = std::make_unique<Fixture>(kEpcProblems[problem]);
  return *f;
}

void Report(benchmark::State& state, std::vector<double>* times, const Fixture& f,
            double candidates_per_query, long hits, long queries) {
  const SampleSummary s = Summarize(*times);
  state.counters["median_us"] = s.median;
  state.counters["p99_us"] = s.p99;
  state.counters["max_us"] = s.max;
  state.counters["candidates"] = candidates_per_query;
  state.counters["hit_rate"] = static_cast<double>(hits) / static_cast<double>(queries);
  state.counters["mean_active"] = f.mean_active;
  state.SetLabel(f.mpc.name);
}

// args: problem, database size, hit position (1-based; 0 = full miss), setup (file comment).
void BM_EpcQuery(benchmark::State& state) {
  Fixture& f = GetFixture(static_cast<int>(state.range(0)));
  const int size = static_cast<int>(state.range(1));
  const int position = static_cast<int>(state.range(2));
  const int setup = static_cast<int>(state.range(3));
  const bool changing = setup == 1;
  const int num_queries = 200;
  if (static_cast<int>(f.pool.size()) < size + num_queries) {
    state.SkipWithError("not enough distinct active sets");
    return;
  }
  // Database: the first `size` pool entries; queries: pool entries `size..` (misses) or the
  // stored entries themselves (hits), placed at `position`.
  ExperienceDatabase db(f.layout, size);
  std::vector<int> slots;
  for (int i = 0; i < size; ++i) slots.push_back(db.Insert(f.pool[i].rows, 0.0).slot);
  f.builder.Build(f.data, &f.qp);
  f.query.SetStructure(f.qp);
  f.map_bounds_set = false;
  for (int slot : slots) f.query.ComputeLaw(&db.mutable_element(slot));
  std::vector<std::vector<int>> orders;
  std::vector<const QuerySample*> queries;
  std::mt19937 rng(5);
  for (int q = 0; q < num_queries; ++q) {
    std::vector<int> order = slots;
    if (position == 0) {
      queries.push_back(&f.pool[size + q]);
      std::shuffle(order.begin(), order.end(), rng);
    } else {
      const int target = q % size;
      queries.push_back(&f.pool[target]);
      std::vector<int> others;
      for (int i = 0; i < size; ++i) {
        if (i != target) others.push_back(slots[i]);
      }
      std::shuffle(others.begin(), others.end(), rng);
      order.assign(others.begin(), others.end());
      order.insert(order.begin() + std::min(position - 1, size - 1), slots[target]);
    }
    orders.push_back(std::move(order));
  }
  // Changing (A, B): alternate between two slightly different models each step.
  AffineModel models[2] = {f.mpc.model, f.mpc.model};
  models[1].B *= 1.001;
  std::vector<double> times;
  times.reserve(static_cast<std::size_t>(num_queries) * 64);
  long hits = 0, total = 0, candidates = 0;
  int step = 0;
  for (auto _ : state) {
    for (int q = 0; q < num_queries; ++q) {
      f.Apply(*queries[q], setup == 3);
      if (changing) f.model.B = models[++step % 2].B;
      KktQueryInfo info;
      const auto t0 = std::chrono::steady_clock::now();
      f.StepSetup(setup);
      const int pos = f.query.FindFirst(&db, orders[q], true, &info);
      const auto t1 = std::chrono::steady_clock::now();
      benchmark::DoNotOptimize(pos);
      times.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      hits += pos >= 0;
      candidates += info.candidates;
      ++total;
    }
  }
  f.model.B = f.mpc.model.B;
  f.Apply(f.pool[0]);
  Report(state, &times, f, static_cast<double>(candidates) / static_cast<double>(total), hits,
         total);
}
BENCHMARK(BM_EpcQuery)
    ->ArgsProduct({{0, 1}, {10, 50, 200}, {1, 3, 10, 0}, {0, 2, 3}})
    ->ArgNames({"problem", "size", "position", "setup"})
    ->Iterations(500)
    ->Unit(benchmark::kMillisecond);
// Changing (A, B) costs a refactorization per step: 2,000 steps per row.
BENCHMARK(BM_EpcQuery)
    ->ArgsProduct({{0, 1}, {10, 50, 200}, {1, 3, 10, 0}, {1}})
    ->ArgNames({"problem", "size", "position", "setup"})
    ->Iterations(10)
    ->Unit(benchmark::kMillisecond);

// The per-step work alone, for each setup of the file comment.
void BM_EpcStepSetup(benchmark::State& state) {
  Fixture& f = GetFixture(static_cast<int>(state.range(0)));
  const int setup = static_cast<int>(state.range(1));
  const bool changing = setup == 1;
  AffineModel models[2] = {f.mpc.model, f.mpc.model};
  models[1].B *= 1.001;
  f.builder.Build(f.data, &f.qp);
  f.query.SetStructure(f.qp);
  f.map_bounds_set = false;
  std::vector<double> times;
  int step = 0;
  for (auto _ : state) {
    for (int q = 0; q < 200; ++q) {
      f.Apply(f.pool[q], setup == 3);
      if (changing) f.model.B = models[++step % 2].B;
      const auto t0 = std::chrono::steady_clock::now();
      f.StepSetup(setup);
      const auto t1 = std::chrono::steady_clock::now();
      times.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
  }
  f.model.B = f.mpc.model.B;
  f.Apply(f.pool[0]);
  Report(state, &times, f, 0.0, 0, 1);
}
BENCHMARK(BM_EpcStepSetup)
    ->ArgsProduct({{0, 1}, {0, 1, 2, 3}})
    ->ArgNames({"problem", "setup"})
    ->Iterations(20)
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace epc
