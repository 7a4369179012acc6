#include "epc/distributed/session.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <thread>

#ifdef EPC_WITH_MPI
#define OMPI_SKIP_MPICXX 1  // the C API only (OpenMPI's C++ bindings need their own library)
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace epc::distributed {
namespace {

std::atomic<bool> g_open{false};

[[maybe_unused]] int LauncherSize() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "PMI_SIZE"}) {
    if (const char* v = std::getenv(name)) return std::atoi(v);
  }
  return 1;
}

#ifdef EPC_WITH_MPI
int Count(std::size_t bytes) {
  if (bytes > static_cast<std::size_t>(INT_MAX)) {
    throw std::runtime_error("distributed: a message of " + std::to_string(bytes) +
                             " bytes exceeds MPI's 2 GiB count");
  }
  return static_cast<int>(bytes);
}
#endif

#ifdef EPC_WITH_MPI
// How long to wait before testing a pending collective or message again. For the first 100 us
// not at all (the common case, balanced ranks, completes within it at the lowest latency); then
// half the time waited so far, between 20 us and 1 ms: a rank that waits for the slowest one
// gives its core away instead of spinning in the MPI library (on a shared or oversubscribed
// machine the spinning rank takes the CPU the slow rank needs), a wait ends at most half its
// length late, and the number of wake-ups grows with the logarithm of the wait. (A fixed 50 us
// pause cost the two ranks of a ch6_pendulum build 1.7 s of CPU in 14 s of waiting.)
class Backoff {
 public:
  void Pause() {
    const auto waited = std::chrono::steady_clock::now() - start_;
    if (waited < std::chrono::microseconds(100)) return;
    const auto half = std::chrono::duration_cast<std::chrono::microseconds>(waited / 2);
    std::this_thread::sleep_for(
        std::clamp(half, std::chrono::microseconds(20), std::chrono::microseconds(1000)));
  }

 private:
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

// How a wait tests its request.
enum class Waiting {
  kPaused,    // between Backoff pauses: where a rank may wait for a slower one
  kSpinning,  // again at once (yielding): every rank is known to be in the collective already
};

// Waits for a non-blocking collective. The exchanges below are a size (small) and then the
// payload: once the sizes are all-gathered every rank has entered the exchange, so the payload's
// transfer (several protocol steps for messages above the eager limit, each needing both ranks to
// test) is spun for; pausing there made every step wait for the peer's next wake-up.
void Wait(MPI_Request* request, Waiting how) {
  Backoff backoff;
  for (int done = 0;;) {
    MPI_Test(request, &done, MPI_STATUS_IGNORE);
    if (done) return;
    if (how == Waiting::kPaused) {
      backoff.Pause();
    } else {
      std::this_thread::yield();  // free on an idle core; on a busy one the others run
    }
  }
}
#endif

}  // namespace

bool LaunchedByMpiLauncher() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_SIZE", "PMI_RANK"}) {
    if (std::getenv(name) != nullptr) return true;
  }
  return false;
}

Session::Session() {
  if (g_open.exchange(true)) throw std::runtime_error("distributed: a session is already open");
  if (!LaunchedByMpiLauncher()) return;
#ifdef EPC_WITH_MPI
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  initialized_ = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
#else
  if (LauncherSize() > 1) {
    g_open = false;
    throw std::runtime_error(
        "this epc was built without MPI (EPC_WITH_MPI=OFF): run it without mpirun, or rebuild "
        "with libopenmpi-dev installed (scripts/install_deps.sh)");
  }
#endif
}

Session::~Session() {
#ifdef EPC_WITH_MPI
  if (initialized_) MPI_Finalize();
#endif
  g_open = false;
}

std::vector<std::string> Session::AllGather(const std::string& mine) {
  if (size_ == 1) return {mine};
#ifdef EPC_WITH_MPI
  const int n = Count(mine.size());
  std::vector<int> counts(static_cast<std::size_t>(size_)), offsets(counts.size());
  MPI_Request request;
  MPI_Iallgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD, &request);
  Wait(&request, Waiting::kPaused);
  std::size_t total = 0;
  for (std::size_t r = 0; r < counts.size(); ++r) {
    offsets[r] = Count(total);
    total += static_cast<std::size_t>(counts[r]);
  }
  std::string all(total, '\0');
  MPI_Iallgatherv(mine.data(), n, MPI_BYTE, all.data(), counts.data(), offsets.data(), MPI_BYTE,
                  MPI_COMM_WORLD, &request);
  Wait(&request, Waiting::kSpinning);
  sent_ += static_cast<std::int64_t>(n) * (size_ - 1);
  received_ += static_cast<std::int64_t>(total) - n;
  std::vector<std::string> out;
  for (std::size_t r = 0; r < counts.size(); ++r) {
    out.push_back(
        all.substr(static_cast<std::size_t>(offsets[r]), static_cast<std::size_t>(counts[r])));
  }
  return out;
#else
  return {mine};
#endif
}

std::string Session::Broadcast(const std::string& bytes) {
  if (size_ == 1) return bytes;
#ifdef EPC_WITH_MPI
  int n = root() ? Count(bytes.size()) : 0;
  MPI_Request request;
  MPI_Ibcast(&n, 1, MPI_INT, 0, MPI_COMM_WORLD, &request);
  Wait(&request, Waiting::kPaused);
  std::string out = root() ? bytes : std::string(static_cast<std::size_t>(n), '\0');
  MPI_Ibcast(out.data(), n, MPI_BYTE, 0, MPI_COMM_WORLD, &request);
  Wait(&request, Waiting::kSpinning);
  if (root()) {
    sent_ += static_cast<std::int64_t>(n) * (size_ - 1);
  } else {
    received_ += n;
  }
  return out;
#else
  return bytes;
#endif
}

bool Session::AllTrue(bool mine) {
  if (size_ == 1) return mine;
#ifdef EPC_WITH_MPI
  int in = mine ? 1 : 0, out = 0;
  MPI_Allreduce(&in, &out, 1, MPI_INT, MPI_LAND, MPI_COMM_WORLD);
  return out != 0;
#else
  return mine;
#endif
}

void Session::Send(int to, int tag, const std::string& bytes) {
#ifdef EPC_WITH_MPI
  MPI_Send(bytes.data(), Count(bytes.size()), MPI_BYTE, to, tag, MPI_COMM_WORLD);
  sent_ += static_cast<std::int64_t>(bytes.size());
#else
  (void)to, (void)tag, (void)bytes;
  throw std::logic_error("distributed: Send without MPI");
#endif
}

std::string Session::Receive(int* from, int* tag) {
#ifdef EPC_WITH_MPI
  MPI_Status status;
  Backoff backoff;
  for (int waiting = 0; !waiting;) {  // polled, as Wait above
    MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &waiting, &status);
    if (!waiting) backoff.Pause();
  }
  int n = 0;
  MPI_Get_count(&status, MPI_BYTE, &n);
  std::string out(static_cast<std::size_t>(n), '\0');
  MPI_Recv(out.data(), n, MPI_BYTE, status.MPI_SOURCE, status.MPI_TAG, MPI_COMM_WORLD,
           MPI_STATUS_IGNORE);
  *from = status.MPI_SOURCE;
  *tag = status.MPI_TAG;
  received_ += n;
  return out;
#else
  (void)from, (void)tag;
  throw std::logic_error("distributed: Receive without MPI");
#endif
}

bool Session::MessageWaiting() {
#ifdef EPC_WITH_MPI
  if (size_ == 1) return false;
  int flag = 0;
  MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, MPI_STATUS_IGNORE);
  return flag != 0;
#else
  return false;
#endif
}

void Session::Abort(const std::string& message) {
#ifdef EPC_WITH_MPI
  if (size_ > 1) {
    std::fprintf(stderr, "epc: error (rank %d of %d): %s\n", rank_, size_, message.c_str());
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
#endif
  throw std::runtime_error(message);
}

}  // namespace epc::distributed
