#include "epc/distributed/work_queue.hpp"

#include <chrono>
#include <deque>
#include <exception>
#include <future>
#include <stdexcept>
#include <thread>

#include "epc/distributed/bytes.hpp"

namespace epc::distributed {
namespace {

// Messages between rank 0 and the others.
constexpr int kTagReady = 1;   // worker -> root: idle (first request), empty
constexpr int kTagResult = 2;  // worker -> root: an outcome, and a request for the next job
constexpr int kTagJob = 3;     // root -> worker: a job index
constexpr int kTagStop = 4;    // root -> worker: no more jobs

JobOutcome RunOne(const JobList& jobs, int j, int rank) {
  JobOutcome o;
  o.rank = rank;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    o.result = jobs.run(j);
    o.ok = true;
  } catch (const std::exception& e) {
    o.error = e.what();
  } catch (...) {
    o.error = "unknown exception";
  }
  o.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return o;
}

std::string Encode(int j, const JobOutcome& o) {
  ByteWriter w;
  w.Put<std::int32_t>(j);
  w.Put<std::uint8_t>(o.ok ? 1 : 0);
  w.PutString(o.result);
  w.PutString(o.error);
  w.Put<double>(o.seconds);
  return w.Take();
}

JobOutcome Decode(const std::string& bytes, int rank, int* j) {
  ByteReader r(bytes);
  JobOutcome o;
  *j = r.Get<std::int32_t>();
  o.ok = r.Get<std::uint8_t>() != 0;
  o.result = r.GetString();
  o.error = r.GetString();
  o.seconds = r.Get<double>();
  o.rank = rank;
  return o;
}

// Rank 0's bookkeeping: which jobs are waiting, running, finished.
class Dispatcher {
 public:
  explicit Dispatcher(const JobList& jobs)
      : jobs_(jobs),
        outcomes_(static_cast<std::size_t>(jobs.count)),
        finished_(static_cast<std::size_t>(jobs.count), 0) {
    for (int j = 0; j < jobs.count; ++j) waiting_.push_back(j);
  }
  // The first waiting job whose dependency has finished, or -1.
  int Next() {
    for (auto it = waiting_.begin(); it != waiting_.end(); ++it) {
      const int d = Dependency(*it);
      if (d < 0 || finished_[static_cast<std::size_t>(d)]) {
        const int j = *it;
        waiting_.erase(it);
        return j;
      }
    }
    return -1;
  }
  void Start(int j, int rank) {
    ++running_;
    if (jobs_.on_start) jobs_.on_start(j, rank);
  }
  void Finish(int j, JobOutcome o) {
    --running_;
    finished_[static_cast<std::size_t>(j)] = 1;
    if (jobs_.on_done) jobs_.on_done(j, o);
    outcomes_[static_cast<std::size_t>(j)] = std::move(o);
  }
  bool AllDone() const { return waiting_.empty() && running_ == 0; }
  std::vector<JobOutcome> Take() { return std::move(outcomes_); }

 private:
  int Dependency(int j) const {
    return jobs_.depends_on.empty() ? -1 : jobs_.depends_on[static_cast<std::size_t>(j)];
  }
  const JobList& jobs_;
  std::vector<JobOutcome> outcomes_;
  std::vector<char> finished_;
  std::deque<int> waiting_;
  int running_ = 0;
};

std::vector<JobOutcome> RunOnRoot(Session& session, const JobList& jobs) {
  Dispatcher d(jobs);
  std::vector<int> idle;  // worker ranks waiting for a job
  int stopped = 0;
  int local_job = -1;
  std::future<JobOutcome> local;
  const auto hand_out = [&] {
    if (local_job < 0) {
      if (const int j = d.Next(); j >= 0) {
        local_job = j;
        d.Start(j, 0);
        local = std::async(std::launch::async, [&jobs, j] { return RunOne(jobs, j, 0); });
      }
    }
    while (!idle.empty()) {
      const int j = d.Next();
      if (j < 0) break;
      const int rank = idle.back();
      idle.pop_back();
      d.Start(j, rank);
      ByteWriter w;
      w.Put<std::int32_t>(j);
      session.Send(rank, kTagJob, w.bytes());
    }
  };
  while (!d.AllDone() || stopped < session.size() - 1) {
    bool progressed = false;
    if (local_job >= 0 && local.wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
      const int j = local_job;
      local_job = -1;
      d.Finish(j, local.get());
      progressed = true;
    }
    while (session.MessageWaiting()) {
      int from = 0, tag = 0;
      const std::string bytes = session.Receive(&from, &tag);
      if (tag == kTagResult) {
        int j = -1;
        JobOutcome o = Decode(bytes, from, &j);
        d.Finish(j, std::move(o));
      }
      idle.push_back(from);
      progressed = true;
    }
    hand_out();
    if (d.AllDone()) {
      for (const int rank : idle) session.Send(rank, kTagStop, {});
      stopped += static_cast<int>(idle.size());
      idle.clear();
    }
    if (!progressed) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return d.Take();
}

void RunOnWorker(Session& session, const JobList& jobs) {
  session.Send(0, kTagReady, {});
  while (true) {
    int from = 0, tag = 0;
    const std::string bytes = session.Receive(&from, &tag);
    if (tag == kTagStop) return;
    ByteReader r(bytes);
    const int j = r.Get<std::int32_t>();
    session.Send(0, kTagResult, Encode(j, RunOne(jobs, j, session.rank())));
  }
}

}  // namespace

std::vector<JobOutcome> RunJobs(Session& session, const JobList& jobs) {
  for (int j = 0; j < static_cast<int>(jobs.depends_on.size()); ++j) {
    const int d = jobs.depends_on[static_cast<std::size_t>(j)];
    if (d >= j) {
      throw std::invalid_argument("RunJobs: job " + std::to_string(j) + " depends on a later job " +
                                  std::to_string(d));
    }
  }
  if (!jobs.depends_on.empty() && static_cast<int>(jobs.depends_on.size()) != jobs.count) {
    throw std::invalid_argument("RunJobs: depends_on must list every job");
  }
  if (!session.distributed()) {
    Dispatcher d(jobs);
    for (int j = d.Next(); j >= 0; j = d.Next()) {
      d.Start(j, 0);
      d.Finish(j, RunOne(jobs, j, 0));
    }
    return d.Take();
  }
  if (session.root()) return RunOnRoot(session, jobs);
  RunOnWorker(session, jobs);
  return {};
}

}  // namespace epc::distributed
