#include "epc/planning/cl_rrt_round.hpp"

#include <thread>

namespace epc {
namespace {

thread_local ClRrtRoundExecutor* t_executor = nullptr;

}  // namespace

std::vector<ClRrtBranch> ThreadRoundExecutor::RunRound(long /*round*/, int count,
                                                       const ClRrtBranchRun& run) {
  std::vector<ClRrtBranch> results(static_cast<std::size_t>(count));
  if (count == 1) {
    results[0] = run(0, 0);
    return results;
  }
  std::vector<std::thread> threads;
  for (int b = 0; b < count; ++b) {
    threads.emplace_back([&, b] { results[static_cast<std::size_t>(b)] = run(b, b); });
  }
  for (auto& t : threads) t.join();
  return results;
}

ScopedClRrtRoundExecutor::ScopedClRrtRoundExecutor(ClRrtRoundExecutor* executor)
    : previous_(t_executor) {
  t_executor = executor;
}

ScopedClRrtRoundExecutor::~ScopedClRrtRoundExecutor() { t_executor = previous_; }

ClRrtRoundExecutor* CurrentClRrtRoundExecutor() { return t_executor; }

}  // namespace epc
