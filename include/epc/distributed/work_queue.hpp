#pragma once
/// @file
/// Dynamic scheduling of independent jobs over the ranks of a Session (`epc reproduce`'s runs,
/// which differ a hundredfold in length). Rank 0 hands out the next ready job, in index order,
/// to whichever rank finishes one; rank 0 works too, on a second thread (its main thread keeps
/// the MPI traffic, MPI_THREAD_FUNNELED). A job waits until the job it depends on has finished
/// (e.g. a row that starts from the database another row stored). With one rank the jobs run in
/// index order on the calling thread, as a plain loop would.
///
/// A job that throws fails alone: its outcome carries the message and the rest go on. A rank that
/// is lost ends the job (OpenMPI's default); the caller's records of finished jobs let a rerun do
/// only what is missing.

#include <functional>
#include <string>
#include <vector>

#include "epc/distributed/session.hpp"

namespace epc::distributed {

/// What became of one job.
struct JobOutcome {
  bool ok = false;
  std::string result;  ///< the job's bytes when ok
  std::string error;   ///< the exception's message otherwise
  int rank = 0;        ///< the rank that ran it
  double seconds = 0.0;
};

/// The jobs to run.
struct JobList {
  int count = 0;
  /// Per job, the job that must finish first (-1: none; must be a smaller index). Empty: none.
  std::vector<int> depends_on;
  /// Runs job j (on any rank) and returns its result bytes; may throw.
  std::function<std::string(int j)> run;
  /// On rank 0 only, from its main thread: a job was handed out / has finished.
  std::function<void(int j, int rank)> on_start;
  std::function<void(int j, const JobOutcome&)> on_done;
};

/// Runs every job of `jobs` over the ranks of `session` (collective). Returns, on rank 0, the
/// outcome of each job by index; on the other ranks an empty vector.
/// @throws std::invalid_argument for a dependency on a later or missing job.
std::vector<JobOutcome> RunJobs(Session& session, const JobList& jobs);

}  // namespace epc::distributed
