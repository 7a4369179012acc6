#include "epc/io/replay_file.hpp"

#include <cstring>
#include <stdexcept>

#include "epc/io/read_file.hpp"

namespace epc {
namespace {

constexpr std::size_t kHostHeaderBytes = 4 * sizeof(std::uint32_t);
constexpr std::size_t kFirmwareHeaderBytes = 8 * sizeof(std::uint32_t);
constexpr std::size_t kFirmwareTrailerBytes = 4 * sizeof(std::uint32_t);

[[noreturn]] void Fail(const std::string& name, const std::string& reason) {
  throw std::runtime_error(name + " " + reason);
}

/// Sequential little-endian fields of a byte string; a read past the end is "truncated".
class Fields {
 public:
  Fields(const std::string& bytes, const std::string& name) : bytes_(bytes), name_(name) {}
  template <class T>
  T Get() {
    if (bytes_.size() - at_ < sizeof(T)) Fail(name_, "is truncated");
    T v;
    std::memcpy(&v, bytes_.data() + at_, sizeof v);
    at_ += sizeof v;
    return v;
  }
  std::size_t remaining() const { return bytes_.size() - at_; }

 private:
  const std::string& bytes_;
  const std::string& name_;
  std::size_t at_ = 0;
};

void CheckMagic(Fields* f, std::uint32_t magic, const std::string& name, const char* what) {
  if (f->Get<std::uint32_t>() != magic) Fail(name, std::string("is not ") + what);
  const auto version = f->Get<std::uint32_t>();
  if (version != kReplayVersion) {
    Fail(name,
         "has version " + std::to_string(version) + ", expected " + std::to_string(kReplayVersion));
  }
}

void CheckInputSize(std::uint32_t m, const std::string& name) {
  if (m < 1 || m > kReplayMaxInputs) {
    Fail(name, "declares " + std::to_string(m) + " inputs (expected 1.." +
                   std::to_string(kReplayMaxInputs) + ")");
  }
}

// The records the header declares must be exactly what the file holds: checked by division, so
// no product of declared sizes can overflow, and before anything is allocated for them.
void CheckRecords(std::size_t remaining, std::size_t records, std::size_t record_bytes,
                  std::size_t tail_bytes, const std::string& name) {
  const bool fits = remaining >= tail_bytes && (remaining - tail_bytes) % record_bytes == 0 &&
                    (remaining - tail_bytes) / record_bytes == records;
  if (!fits) {
    Fail(name, "declares " + std::to_string(records) + " queries of " +
                   std::to_string(record_bytes) + " bytes but holds " + std::to_string(remaining) +
                   " bytes after its header (truncated or corrupt)");
  }
}

std::string ReadReplayBytes(const std::string& path) {
  try {
    return ReadFileBounded(path, kReplayMaxFileBytes, "replay file");
  } catch (const FileTooLargeError& e) {
    Fail(path, e.what());
  }
}

}  // namespace

HostReplay ParseHostReplay(const std::string& bytes, const std::string& name) {
  Fields f(bytes, name);
  CheckMagic(&f, kReplayHostMagic, name, "a host replay file");
  const auto m = f.Get<std::uint32_t>();
  CheckInputSize(m, name);
  const auto count = f.Get<std::uint32_t>();
  const std::size_t record = 2 * sizeof(std::int32_t) + m * sizeof(double);
  const std::size_t bounds = 2 * std::size_t{m} * sizeof(double);
  if (f.remaining() < bounds) Fail(name, "is truncated");
  CheckRecords(f.remaining() - bounds, count, record, 0, name);
  HostReplay r;
  r.input_lower.resize(m);
  r.input_upper.resize(m);
  for (double& v : r.input_lower) v = f.Get<double>();
  for (double& v : r.input_upper) v = f.Get<double>();
  r.queries.resize(count);
  for (HostReplayQuery& q : r.queries) {
    q.index = f.Get<std::int32_t>();
    q.candidates = f.Get<std::int32_t>();
    q.u.resize(m);
    for (double& v : q.u) v = f.Get<double>();
  }
  static_assert(kHostHeaderBytes == 16, "the host header is four u32");
  return r;
}

FirmwareReplay ParseFirmwareReplay(const std::string& bytes, const std::string& name,
                                   int input_size, std::size_t expected_queries) {
  Fields f(bytes, name);
  CheckMagic(&f, kReplayOutMagic, name, "a firmware replay output");
  FirmwareReplay r;
  r.init_status = f.Get<std::uint32_t>();
  const auto m = f.Get<std::uint32_t>();
  r.calibration_ticks = f.Get<std::uint32_t>();
  r.calibration_instructions = f.Get<std::uint32_t>();
  r.init_ticks = f.Get<std::uint32_t>();
  r.cached = f.Get<std::uint32_t>() != 0;
  static_assert(kFirmwareHeaderBytes == 32, "the firmware header is eight u32");
  if (r.init_status != 0) return r;  // the firmware stops after a failed epc_init
  CheckInputSize(m, name);
  if (static_cast<int>(m) != input_size) {
    Fail(name,
         "has " + std::to_string(m) + " inputs, the host replay " + std::to_string(input_size));
  }
  r.input_size = input_size;
  const std::size_t record = 4 * sizeof(std::int32_t) + m * sizeof(float);
  CheckRecords(f.remaining(), expected_queries, record, kFirmwareTrailerBytes, name);
  r.queries.resize(expected_queries);
  for (FirmwareReplayQuery& q : r.queries) {
    q.status = f.Get<std::int32_t>();
    q.index = f.Get<std::int32_t>();
    q.candidates = f.Get<std::int32_t>();
    q.ticks = f.Get<std::uint32_t>();
    q.u.resize(m);
    for (float& v : q.u) v = f.Get<float>();
  }
  if (f.Get<std::uint32_t>() != kReplayEndMagic) Fail(name, "has no trailer");
  r.trailer_queries = f.Get<std::uint32_t>();
  r.stack_bytes = f.Get<std::uint32_t>();
  r.workspace_bytes = f.Get<std::uint32_t>();
  if (r.trailer_queries != expected_queries) {
    Fail(name, "states " + std::to_string(r.trailer_queries) +
                   " queries in its trailer, the host " + std::to_string(expected_queries));
  }
  return r;
}

HostReplay ReadHostReplay(const std::string& path) {
  return ParseHostReplay(ReadReplayBytes(path), path);
}

FirmwareReplay ReadFirmwareReplay(const std::string& path, int input_size,
                                  std::size_t expected_queries) {
  return ParseFirmwareReplay(ReadReplayBytes(path), path, input_size, expected_queries);
}

}  // namespace epc
