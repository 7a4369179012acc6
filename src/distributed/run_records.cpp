#include "epc/distributed/run_records.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "epc/distributed/bytes.hpp"
#include "epc/io/atomic_file.hpp"

namespace epc::distributed {
namespace {

constexpr char kRecordMagic[] = "epc-run-record-1";

std::uint64_t Fnv1a(const std::string& s) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {};
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

std::string EncodeRunReport(const RunReport& r) {
  ByteWriter w;
  w.PutString(r.scenario);
  w.PutString(r.variant);
  w.Put<std::uint64_t>(r.seed);
  w.Put<double>(r.duration_s);
  w.Put<std::uint64_t>(r.metrics.size());
  for (const auto& [k, v] : r.metrics) {
    w.PutString(k);
    w.Put<double>(v);
  }
  w.Put<std::uint64_t>(r.timing_us.size());
  for (const auto& [k, s] : r.timing_us) {
    w.PutString(k);
    w.Put<double>(s.median);
    w.Put<double>(s.p99);
    w.Put<double>(s.max);
    w.Put<double>(s.mean);
    w.Put<std::int64_t>(s.count);
  }
  w.PutString(r.out_dir);
  w.PutString(r.abort_reason);
  return w.Take();
}

RunReport DecodeRunReport(const std::string& bytes) {
  ByteReader in(bytes);
  RunReport r;
  r.scenario = in.GetString();
  r.variant = in.GetString();
  r.seed = static_cast<unsigned long>(in.Get<std::uint64_t>());
  r.duration_s = in.Get<double>();
  for (auto n = in.Get<std::uint64_t>(); n > 0; --n) {
    std::string k = in.GetString();
    r.metrics[k] = in.Get<double>();
  }
  for (auto n = in.Get<std::uint64_t>(); n > 0; --n) {
    std::string k = in.GetString();
    SampleSummary& s = r.timing_us[k];
    s.median = in.Get<double>();
    s.p99 = in.Get<double>();
    s.max = in.Get<double>();
    s.mean = in.Get<double>();
    s.count = static_cast<long>(in.Get<std::int64_t>());
  }
  r.out_dir = in.GetString();
  r.abort_reason = in.GetString();
  if (in.left() != 0) throw std::runtime_error("distributed: trailing bytes after a run report");
  return r;
}

std::string RunKey(const std::string& scenario_path, const RunOptions& o) {
  std::ostringstream k;
  k << "scenario " << std::hex << Fnv1a(ReadAll(scenario_path)) << std::dec << "\nvariant "
    << o.variant << "\nseed " << (o.has_seed ? std::to_string(o.seed) : "file") << "\ndb_in "
    << o.db_in << "\ndb_out " << o.db_out << "\n";
  for (const std::string& s : o.overrides) k << "set " << s << "\n";
  return k.str();
}

std::string RunRecordPath(const RunOptions& o) {
  return (std::filesystem::path(o.out_dir) / "reproduce_run.bin").string();
}

void WriteRunRecord(const std::string& key, const RunOptions& o, const RunReport& report) {
  ByteWriter w;
  w.PutString(kRecordMagic);
  w.PutString(key);
  w.PutString(EncodeRunReport(report));
  WriteFileAtomically(RunRecordPath(o), [&](std::ostream& out) { out << w.bytes(); });
}

std::optional<RunReport> ReadRunRecord(const std::string& key, const RunOptions& o) {
  const std::string bytes = ReadAll(RunRecordPath(o));
  if (bytes.empty()) return std::nullopt;
  try {
    ByteReader in(bytes);
    if (in.GetString() != kRecordMagic || in.GetString() != key) return std::nullopt;
    return DecodeRunReport(in.GetString());
  } catch (const std::runtime_error&) {
    return std::nullopt;  // a damaged record: the run is redone
  }
}

}  // namespace epc::distributed
