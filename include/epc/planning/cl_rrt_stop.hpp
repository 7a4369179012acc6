#pragma once
/// @file
/// Stopping a build of Alg. 6.1 early (Ctrl-C in Python). The scenario and Python paths build
/// the database inside the controller factory, out of the caller's reach, so, as with
/// ScopedClRrtRoundExecutor, the caller installs a check on its thread for the builds it starts.
///
/// The check is called only on the thread that installed it, the one that called
/// BuildExplicitDatabase (Python acts on a signal there only: PyErr_CheckSignals does nothing on
/// other threads): before each round, and every kClRrtStopPollSteps simulated steps of the branch
/// that thread simulates itself (ThreadRoundExecutor runs a round's first branch on the calling
/// thread). Once it has returned false, every other branch of the round ends within
/// kClRrtStopPollSteps steps and BuildExplicitDatabase throws ClRrtStopped: no database is
/// returned, so nothing of a stopped build can be saved.

#include <atomic>
#include <functional>
#include <stdexcept>
#include <thread>

namespace epc {

/// Simulated steps of a branch between two looks at the stop request: at most a few ms of
/// simulation on the shipped problems (a step is a KKT search and, rarely, a QP solve).
inline constexpr long kClRrtStopPollSteps = 32;

/// Thrown by BuildExplicitDatabase when the installed check asked it to stop.
class ClRrtStopped : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Installs `keep_going` for the builds started on this thread while alive (nests).
class ScopedClRrtStopCheck {
 public:
  explicit ScopedClRrtStopCheck(std::function<bool()> keep_going);
  ~ScopedClRrtStopCheck();
  ScopedClRrtStopCheck(const ScopedClRrtStopCheck&) = delete;
  ScopedClRrtStopCheck& operator=(const ScopedClRrtStopCheck&) = delete;

 private:
  std::function<bool()> keep_going_;
  const std::function<bool()>* previous_;
};

/// The stop state of one build, shared by the threads simulating its branches.
class ClRrtStopRequest {
 public:
  /// Takes the check installed on the calling thread (none: never stops).
  ClRrtStopRequest();
  /// False once a stop was asked. On the thread that created this object the installed check
  /// is asked first; on the others only the flag it set is read (a relaxed atomic load).
  bool KeepGoing();
  /// True once a stop was asked.
  bool stopped() const { return stopped_.load(std::memory_order_relaxed); }

 private:
  const std::function<bool()>* check_;
  std::thread::id owner_;
  std::atomic<bool> stopped_{false};
};

}  // namespace epc
