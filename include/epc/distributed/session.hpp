#pragma once
/// @file
/// The process's place in an MPI job (Debian's OpenMPI): rank, size and the few collectives the
/// distributed jobs use (work_queue.hpp, round_executor.hpp). One binary: MPI is initialized only
/// when the process was started by an MPI launcher (mpirun, or srun with PMI), so `epc` run by
/// hand never touches MPI and behaves as a single process, a job of one rank. Built without MPI
/// (EPC_WITH_MPI=OFF) every session is that job of one rank, and a launch by mpirun with more
/// than one process is refused (each process would otherwise do the whole job).
///
/// Messages are byte strings (MPI_BYTE); the session counts what this rank sends and receives
/// (the communication volume measured in the README).

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace epc::distributed {

/// True when an MPI launcher started this process (OMPI_COMM_WORLD_SIZE, PMIX_RANK, PMI_SIZE).
bool LaunchedByMpiLauncher();

/// An error every rank of the job knows (agreed by a collective): each rank ends with it,
/// without aborting the others.
class JobError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The MPI job of this process. At most one per process, alive while MPI is used: construction
/// initializes MPI (MPI_THREAD_FUNNELED: only the constructing thread calls MPI) when launched by
/// a launcher, destruction finalizes it.
class Session {
 public:
  /// @throws std::runtime_error when launched by mpirun with several processes but built
  ///   without MPI, or when a second session is opened.
  Session();
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool root() const { return rank_ == 0; }
  /// More than one rank.
  bool distributed() const { return size_ > 1; }

  /// Every rank's `mine`, in rank order (collective).
  std::vector<std::string> AllGather(const std::string& mine);
  /// The root's `bytes` on every rank (collective; ignored on the other ranks).
  std::string Broadcast(const std::string& bytes);
  /// True on every rank when `mine` is true on every rank (collective).
  bool AllTrue(bool mine);

  /// Point to point: sends `bytes` to `to` with `tag` (blocking).
  void Send(int to, int tag, const std::string& bytes);
  /// Receives the next message from any rank (blocking); sets `from` and `tag`.
  std::string Receive(int* from, int* tag);
  /// True when a message waits (non-blocking).
  bool MessageWaiting();

  /// Ends the whole job after printing "epc: error (rank r of K): message" (MPI_Abort), for an
  /// error the other ranks do not share; with one rank, throws std::runtime_error(message).
  [[noreturn]] void Abort(const std::string& message);

  /// Bytes this rank has sent and received so far.
  std::int64_t bytes_sent() const { return sent_; }
  std::int64_t bytes_received() const { return received_; }

 private:
  int rank_ = 0;
  int size_ = 1;
  bool initialized_ = false;  // this session called MPI_Init_thread
  std::int64_t sent_ = 0;
  std::int64_t received_ = 0;
};

}  // namespace epc::distributed
