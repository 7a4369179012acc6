#include "epc/planning/cl_rrt_round.hpp"

#include <exception>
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
  // A model that throws (a user's Python callable) ends the build with its error, raised here
  // after every branch of the round has stopped (an exception leaving a thread would terminate).
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(count));
  const auto run_one = [&](int b) {
    try {
      results[static_cast<std::size_t>(b)] = run(b, b);
    } catch (...) {
      errors[static_cast<std::size_t>(b)] = std::current_exception();
    }
  };
  std::vector<std::thread> threads;
  for (int b = 1; b < count; ++b) threads.emplace_back(run_one, b);
  // The first branch on this thread, the one a stop check (planning/cl_rrt_stop.hpp) may be
  // asked from.
  run_one(0);
  for (auto& t : threads) t.join();
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  return results;
}

ScopedClRrtRoundExecutor::ScopedClRrtRoundExecutor(ClRrtRoundExecutor* executor)
    : previous_(t_executor) {
  t_executor = executor;
}

ScopedClRrtRoundExecutor::~ScopedClRrtRoundExecutor() { t_executor = previous_; }

ClRrtRoundExecutor* CurrentClRrtRoundExecutor() { return t_executor; }

}  // namespace epc
