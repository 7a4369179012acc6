#include "epc/distributed/round_executor.hpp"

#include <time.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <fstream>
#include <sstream>
#include <thread>

#include "epc/io/atomic_file.hpp"

namespace epc::distributed {
namespace {

constexpr char kJournalMagic[] = "epc-cl-rrt-journal-1";

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// CPU seconds of this process (all its threads).
double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

void PutFlat(const FlatState& f, ByteWriter* w) {
  for (const Eigen::Vector3d* v : {&f.position, &f.velocity, &f.acceleration, &f.jerk, &f.snap}) {
    for (int i = 0; i < 3; ++i) w->Put<double>((*v)(i));
  }
  w->Put<double>(f.yaw);
  w->Put<double>(f.yaw_rate);
  w->Put<double>(f.yaw_acceleration);
}

FlatState GetFlat(ByteReader* r) {
  FlatState f;
  for (Eigen::Vector3d* v : {&f.position, &f.velocity, &f.acceleration, &f.jerk, &f.snap}) {
    for (int i = 0; i < 3; ++i) (*v)(i) = r->Get<double>();
  }
  f.yaw = r->Get<double>();
  f.yaw_rate = r->Get<double>();
  f.yaw_acceleration = r->Get<double>();
  return f;
}

void PutElement(const ExperienceElement& e, ByteWriter* w) {
  w->PutVector(e.rows);
  w->Put<double>(e.importance);
  w->Put<double>(e.created);
  w->Put<std::int64_t>(e.hits);
  w->Put<double>(e.last_hit);
  w->PutVector(e.pair);
  w->PutVectorXd(e.sign);
  w->Put<std::int64_t>(e.law_version);
  w->PutMatrix(e.Minv);
  w->PutVector(e.inactive);
  w->PutMatrix(e.R);
  w->Put<std::int32_t>(e.last_violated);
  w->Put<std::int32_t>(e.last_dual);
  w->Put<std::int32_t>(e.last_violated_pair);
}

ExperienceElement GetElement(ByteReader* r) {
  ExperienceElement e;
  e.rows = r->GetVector<int>();
  e.importance = r->Get<double>();
  e.created = r->Get<double>();
  e.hits = static_cast<long>(r->Get<std::int64_t>());
  e.last_hit = r->Get<double>();
  e.pair = r->GetVector<int>();
  e.sign = r->GetVectorXd();
  e.law_version = static_cast<long>(r->Get<std::int64_t>());
  e.Minv = r->GetMatrix();
  e.inactive = r->GetVector<int>();
  e.R = r->GetMatrix();
  e.last_violated = r->Get<std::int32_t>();
  e.last_dual = r->Get<std::int32_t>();
  e.last_violated_pair = r->Get<std::int32_t>();
  return e;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read the checkpoint " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

void EncodeBranch(const ClRrtBranch& b, ByteWriter* w) {
  w->Put<std::uint8_t>(b.valid ? 1 : 0);
  w->Put<std::int32_t>(b.start_controller);
  w->Put<std::uint64_t>(b.created.size());
  for (const ExperienceElement& e : b.created) PutElement(e, w);
  w->Put<std::uint64_t>(b.events.size());
  for (const ClRrtStepEvent& e : b.events) {
    w->Put<std::int32_t>(e.entry);
    w->Put<std::uint8_t>(e.created ? 1 : 0);
  }
  w->PutVectorXd(b.end.x);
  w->PutVectorXd(b.end.u);
  PutFlat(b.end.flat, w);
  w->PutVectorXd(b.end.r);
  w->Put<std::int32_t>(b.end.controller);
  w->Put<std::int64_t>(b.qp_solves);
  w->Put<std::uint8_t>(b.truncated ? 1 : 0);
}

ClRrtBranch DecodeBranch(ByteReader* r) {
  ClRrtBranch b;
  b.valid = r->Get<std::uint8_t>() != 0;
  b.start_controller = r->Get<std::int32_t>();
  const auto created = r->Get<std::uint64_t>();
  if (created > r->left()) throw std::runtime_error("distributed: truncated branch");
  for (std::uint64_t i = 0; i < created; ++i) b.created.push_back(GetElement(r));
  const auto events = r->Get<std::uint64_t>();
  if (events > r->left() / 5) throw std::runtime_error("distributed: truncated branch");
  b.events.resize(static_cast<std::size_t>(events));
  for (ClRrtStepEvent& e : b.events) {
    e.entry = r->Get<std::int32_t>();
    e.created = r->Get<std::uint8_t>() != 0;
  }
  b.end.x = r->GetVectorXd();
  b.end.u = r->GetVectorXd();
  b.end.flat = GetFlat(r);
  b.end.r = r->GetVectorXd();
  b.end.controller = r->Get<std::int32_t>();
  b.qp_solves = static_cast<long>(r->Get<std::int64_t>());
  b.truncated = r->Get<std::uint8_t>() != 0;
  return b;
}

MpiRoundExecutor::MpiRoundExecutor(Session& session, RoundJournalSettings journal)
    : session_(session), settings_(std::move(journal)) {
  if (settings_.checkpoint_rounds < 1) {
    throw std::invalid_argument("checkpoint rounds must be >= 1");
  }
  if (settings_.threads_per_rank < 1) {
    throw std::invalid_argument("threads per rank must be >= 1");
  }
  if (settings_.resume.empty()) return;
  // Rank 0 reads the checkpoint and every rank receives it (no shared folder needed).
  std::string bytes, error;
  if (session_.root()) {
    try {
      bytes = ReadAll(settings_.resume);
    } catch (const std::exception& e) {
      error = e.what();
    }
  }
  error = session_.Broadcast(error);
  if (!error.empty()) throw JobError(error);
  bytes = session_.Broadcast(bytes);
  ByteReader r(bytes);
  try {
    if (r.GetString() != kJournalMagic) {
      throw std::runtime_error("not a checkpoint of epc explicit-build");
    }
    if (r.GetString() != settings_.identity) {
      throw std::runtime_error(
          "it is the checkpoint of another build (scenario, variant, settings or round size "
          "differ)");
    }
    for (auto n = r.Get<std::uint64_t>(); n > 0; --n) replay_.push_back(r.GetString());
  } catch (const std::runtime_error& e) {
    throw JobError("--resume " + settings_.resume + ": " + e.what());
  }
  if (session_.root()) journal_ = replay_;
}

int MpiRoundExecutor::Workers(int round_size) const {
  const int share = (round_size + session_.size() - 1) / session_.size();
  return std::max(1, std::min(share, settings_.threads_per_rank));
}

std::vector<ClRrtBranch> MpiRoundExecutor::Replay(long round, int count) {
  ByteReader r(replay_[static_cast<std::size_t>(round - 1)]);
  std::vector<ClRrtBranch> out;
  for (auto n = r.Get<std::uint64_t>(); n > 0; --n) out.push_back(DecodeBranch(&r));
  if (static_cast<int>(out.size()) != count) {
    throw JobError("--resume " + settings_.resume + ": round " + std::to_string(round) + " has " +
                   std::to_string(out.size()) + " branches, the build expects " +
                   std::to_string(count));
  }
  ++stats_.replayed_rounds;
  return out;
}

std::vector<ClRrtBranch> MpiRoundExecutor::RunRound(long round, int count,
                                                    const ClRrtBranchRun& run) {
  const auto start = std::chrono::steady_clock::now();
  const double start_cpu = ProcessCpuSeconds();
  RoundExecutorStats::Round stat;
  stat.branches = count;
  if (started_) {
    stat.merge_s = std::chrono::duration<double>(start - last_end_).count();
    stats_.merge_s += stat.merge_s;
    stats_.merge_cpu_s += start_cpu - last_end_cpu_;
  }
  started_ = true;
  ++stats_.rounds;
  if (round <= static_cast<long>(replay_.size())) {
    std::vector<ClRrtBranch> out = Replay(round, count);
    last_end_ = std::chrono::steady_clock::now();
    last_end_cpu_ = ProcessCpuSeconds();
    return out;
  }
  // This rank's share, on up to threads_per_rank threads.
  std::vector<int> mine;
  for (int b = session_.rank(); b < count; b += session_.size()) mine.push_back(b);
  std::vector<std::string> encoded(mine.size());
  std::vector<std::string> errors(mine.size());
  std::atomic<std::size_t> next{0};
  const auto work = [&](int worker) {
    for (std::size_t i = next++; i < mine.size(); i = next++) {
      try {
        ByteWriter w;
        EncodeBranch(run(mine[i], worker), &w);
        encoded[i] = w.Take();
      } catch (const std::exception& e) {
        errors[i] = "branch " + std::to_string(mine[i]) + ": " + e.what();
      }
    }
  };
  const int threads = std::min(Workers(count), static_cast<int>(mine.size()));
  if (threads <= 1) {
    work(0);
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) pool.emplace_back(work, t);
    for (auto& t : pool) t.join();
  }
  ByteWriter message;
  std::string error;
  for (const std::string& e : errors) {
    if (!e.empty() && error.empty()) error = e;
  }
  message.PutString(error);
  message.Put<std::uint64_t>(mine.size());
  for (std::size_t i = 0; i < mine.size(); ++i) {
    message.Put<std::int32_t>(mine[i]);
    message.PutString(error.empty() ? encoded[i] : std::string());
  }
  stat.simulate_s = Since(start);
  stats_.simulate_s += stat.simulate_s;
  const double exchange_cpu = ProcessCpuSeconds();
  stats_.simulate_cpu_s += exchange_cpu - start_cpu;
  const auto exchange = std::chrono::steady_clock::now();
  const std::vector<std::string> all = session_.AllGather(message.bytes());
  stat.exchange_s = Since(exchange);
  stats_.exchange_s += stat.exchange_s;
  stats_.exchange_cpu_s += ProcessCpuSeconds() - exchange_cpu;
  // Every rank sees every rank's error: all end with the first one's.
  std::vector<std::string> branch_bytes(static_cast<std::size_t>(count));
  for (std::size_t rank = 0; rank < all.size(); ++rank) {
    stat.bytes += static_cast<std::int64_t>(all[rank].size());
    ByteReader r(all[rank]);
    const std::string e = r.GetString();
    if (!e.empty()) {
      throw JobError("rank " + std::to_string(rank) + " of " + std::to_string(all.size()) +
                     ", round " + std::to_string(round) + ", " + e);
    }
    for (auto n = r.Get<std::uint64_t>(); n > 0; --n) {
      const int b = r.Get<std::int32_t>();
      branch_bytes.at(static_cast<std::size_t>(b)) = r.GetString();
    }
  }
  stats_.bytes_gathered += stat.bytes;
  std::vector<ClRrtBranch> out;
  for (const std::string& bytes : branch_bytes) {
    ByteReader r(bytes);
    out.push_back(DecodeBranch(&r));
    stat.branch_steps.push_back(static_cast<int>(out.back().events.size()));
  }
  if (session_.root()) {
    ByteWriter round_bytes;
    round_bytes.Put<std::uint64_t>(static_cast<std::uint64_t>(count));
    std::string joined = round_bytes.Take();
    for (const std::string& bytes : branch_bytes) joined += bytes;
    journal_.push_back(std::move(joined));
    if (!settings_.checkpoint.empty() && round % settings_.checkpoint_rounds == 0) {
      WriteCheckpoint();
    }
  }
  stats_.per_round.push_back(stat);
  last_end_ = std::chrono::steady_clock::now();
  last_end_cpu_ = ProcessCpuSeconds();
  return out;
}

void MpiRoundExecutor::WriteCheckpoint() const {
  if (!session_.root() || settings_.checkpoint.empty()) return;
  WriteFileAtomically(settings_.checkpoint, [&](std::ostream& o) {
    ByteWriter header;
    header.PutString(kJournalMagic);
    header.PutString(settings_.identity);
    header.Put<std::uint64_t>(journal_.size());
    o << header.bytes();
    for (const std::string& round : journal_) {
      ByteWriter w;
      w.Put<std::uint64_t>(round.size());
      o << w.bytes() << round;
    }
  });
}

}  // namespace epc::distributed
