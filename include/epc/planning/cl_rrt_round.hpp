#pragma once
/// @file
/// Where the branches of a round of Alg. 6.1 run (planning/cl_rrt.hpp). A round draws its
/// targets and parents in sample order, simulates its branches against the database and tree as
/// they were at the round's start, then merges the results in sample order. Only the simulation
/// is handed to a ClRrtRoundExecutor: threads of this process (the default), or the ranks of an
/// MPI job (distributed/round_executor.hpp), each process then merging the same results the same
/// way. Whatever the executor, the database depends on the seed and the round size only.

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "epc/controllers/epc/experience_database.hpp"
#include "epc/traj/trajectory.hpp"

namespace epc {

/// A tree node: the state and reference at the end of its branch and the last controller.
struct ClRrtNode {
  Eigen::VectorXd x;
  Eigen::VectorXd u;  ///< last command
  FlatState flat;     ///< the reference's flat state (flat sampling)
  Eigen::VectorXd r;  ///< the reference held at the branch's end (state-box sampling)
  int controller = -1;
};

/// One simulated step: the entry used (index in the worker's replica; -1 infeasible QP, -2 a
/// solved QP whose active set is dependent and cannot be stored) and whether it was created.
struct ClRrtStepEvent {
  int entry = -1;
  bool created = false;
};

/// What one branch's simulation gives the merge.
struct ClRrtBranch {
  bool valid = false;
  int start_controller = -1;
  std::vector<ExperienceElement> created;  ///< new entries with their laws, in creation order
  std::vector<ClRrtStepEvent> events;
  ClRrtNode end;
  long qp_solves = 0;
  bool truncated = false;  ///< the reference left the state constraints before T
};

/// Simulates branch `branch` of the round on local worker `worker`.
using ClRrtBranchRun = std::function<ClRrtBranch(int branch, int worker)>;

/// Runs the branches of each round.
class ClRrtRoundExecutor {
 public:
  virtual ~ClRrtRoundExecutor() = default;
  /// Branch simulators (each with its replica of the laws) this process needs for rounds of
  /// `round_size` branches.
  virtual int Workers(int round_size) const = 0;
  /// Runs branches 0..count-1 of round `round` (1, 2, ...), each by `run(b, w)` with a local
  /// worker w < Workers(); returns every branch's result, in sample order, on every process.
  virtual std::vector<ClRrtBranch> RunRound(long round, int count, const ClRrtBranchRun& run) = 0;
};

/// The default: the round's branches on as many threads of this process, the first on the
/// calling thread (where a stop check of planning/cl_rrt_stop.hpp is asked).
class ThreadRoundExecutor final : public ClRrtRoundExecutor {
 public:
  int Workers(int round_size) const override { return round_size; }
  std::vector<ClRrtBranch> RunRound(long round, int count, const ClRrtBranchRun& run) override;
};

/// The executor of this thread's BuildExplicitDatabase calls while alive (the scenario path
/// builds the database inside the controller factory, out of the caller's reach). Nests.
class ScopedClRrtRoundExecutor {
 public:
  explicit ScopedClRrtRoundExecutor(ClRrtRoundExecutor* executor);
  ~ScopedClRrtRoundExecutor();
  ScopedClRrtRoundExecutor(const ScopedClRrtRoundExecutor&) = delete;
  ScopedClRrtRoundExecutor& operator=(const ScopedClRrtRoundExecutor&) = delete;

 private:
  ClRrtRoundExecutor* previous_;
};

/// The executor installed on this thread, or nullptr (then the threads of ThreadRoundExecutor).
ClRrtRoundExecutor* CurrentClRrtRoundExecutor();

}  // namespace epc
