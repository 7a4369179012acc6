// The machine's own timing noise: a fixed amount of arithmetic (no memory traffic beyond L1, no
// branches that depend on data) timed 100,000 times, at about 1, 3 and 11 us. Its p99 / median
// says how much of another benchmark's tail at that duration is the platform (interrupts,
// a virtual CPU's host) rather than the algorithm: a loop whose work never changes has no
// algorithmic tail at all.
#include <benchmark/benchmark.h>

#include <chrono>
#include <vector>

#include "epc/core/statistics.hpp"

namespace epc {
namespace {

void BM_NoiseFloor(benchmark::State& state) {
  const int repeats = static_cast<int>(state.range(0));
  double a[256];
  for (int i = 0; i < 256; ++i) a[i] = 1e-3 * i;
  std::vector<double> us;
  us.reserve(100000);
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    double acc = 0.0;
    for (int k = 0; k < repeats; ++k) {
      for (int i = 0; i < 256; ++i) acc += a[i] * a[(i + k) & 255];
    }
    benchmark::DoNotOptimize(acc);
    us.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  const SampleSummary s = Summarize(us);
  state.counters["median_us"] = s.median;
  state.counters["p99_us"] = s.p99;
  state.counters["max_us"] = s.max;
  state.counters["p99_over_median"] = s.p99 / s.median;
}
BENCHMARK(BM_NoiseFloor)
    ->Arg(8)
    ->Arg(20)
    ->Arg(80)
    ->Iterations(100000)
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace epc
