#include "epc/io/qp_sequence_json.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "bounded_json.hpp"
#include "epc/io/atomic_file.hpp"
#include "epc/io/read_file.hpp"

namespace epc {
namespace {

using nlohmann::json;

// A file nests 4 levels (file, steps, step, active_set entry); a file of millions of tiny values
// would take many times its size in memory.
constexpr int kMaxDepth = 8;
constexpr std::size_t kMaxValues = 32'000'000;

double Finite(double v) {
  if (std::isinf(v)) return v > 0 ? kQpExportInfinity : -kQpExportInfinity;
  return v;
}

double FromFile(double v) {
  if (v >= kQpExportInfinity) return std::numeric_limits<double>::infinity();
  if (v <= -kQpExportInfinity) return -std::numeric_limits<double>::infinity();
  return v;
}

json VectorToJson(const Eigen::VectorXd& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(Finite(v(i)));
  return a;
}

json MatrixToJson(const Eigen::MatrixXd& M) {
  json rows = json::array();
  for (Eigen::Index i = 0; i < M.rows(); ++i) rows.push_back(VectorToJson(M.row(i).transpose()));
  return rows;
}

[[noreturn]] void Fail(const std::string& where, const std::string& what) {
  throw std::runtime_error(where + ": " + what);
}

const json& Key(const json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) Fail(where, std::string("missing key '") + key + "'");
  return j.at(key);
}

// A JSON integer in [lo, hi]: not 1.5, not 1e20 (whose conversion to int would be undefined).
long long Integer(const json& j, const char* key, const std::string& where, long long lo,
                  long long hi) {
  const json& v = Key(j, key, where);
  bool ok = false;
  long long value = 0;
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    ok = hi >= 0 && u <= static_cast<std::uint64_t>(hi) &&
         (lo <= 0 || u >= static_cast<std::uint64_t>(lo));
    if (ok) value = static_cast<long long>(u);
  } else if (v.is_number_integer()) {
    value = v.get<std::int64_t>();
    ok = value >= lo && value <= hi;
  }
  if (!ok) {
    Fail(where, std::string("'") + key + "' must be an integer in [" + std::to_string(lo) + ", " +
                    std::to_string(hi) + "], got " + v.dump().substr(0, 40));
  }
  return value;
}

std::string String(const json& j, const char* key, const std::string& where) {
  const json& v = Key(j, key, where);
  if (!v.is_string()) Fail(where, std::string("'") + key + "' must be a string");
  return v.get<std::string>();
}

// A vector of `size` numbers (any size when size < 0).
Eigen::VectorXd JsonToVector(const json& a, const std::string& where, Eigen::Index size = -1) {
  if (!a.is_array()) Fail(where, "expected an array of numbers");
  if (size >= 0 && a.size() != static_cast<std::size_t>(size)) {
    Fail(where, "expected " + std::to_string(size) + " entries, got " + std::to_string(a.size()));
  }
  Eigen::VectorXd v(static_cast<Eigen::Index>(a.size()));
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_number()) Fail(where, "entry " + std::to_string(i) + " is not a number");
    v(static_cast<Eigen::Index>(i)) = FromFile(a[i].get<double>());
  }
  return v;
}

// Every row is checked before the matrix is allocated, so its size is one the file holds.
Eigen::MatrixXd JsonToMatrix(const json& rows, Eigen::Index num_rows, Eigen::Index cols,
                             const std::string& where) {
  if (!rows.is_array()) Fail(where, "expected an array of rows");
  if (rows.size() != static_cast<std::size_t>(num_rows)) {
    Fail(where,
         "expected " + std::to_string(num_rows) + " rows, got " + std::to_string(rows.size()));
  }
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (!rows[i].is_array() || rows[i].size() != static_cast<std::size_t>(cols)) {
      Fail(where + " row " + std::to_string(i), "expected " + std::to_string(cols) + " entries");
    }
  }
  Eigen::MatrixXd M(num_rows, cols);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    M.row(static_cast<Eigen::Index>(i)) =
        JsonToVector(rows[i], where + " row " + std::to_string(i), cols).transpose();
  }
  return M;
}

}  // namespace

std::uint64_t QpSequenceJsonBytesBound(long num_states, long num_variables, long num_rows,
                                       long steps) {
  constexpr std::uint64_t kMax = std::numeric_limits<std::uint64_t>::max();
  const auto size = [](long v) { return static_cast<std::uint64_t>(std::max(v, 0L)); };
  const auto times = [&](std::uint64_t a, std::uint64_t b) {
    return a != 0 && b > kMax / a ? kMax : a * b;
  };
  const auto plus = [&](std::uint64_t a, std::uint64_t b) { return b > kMax - a ? kMax : a + b; };
  constexpr std::uint64_t kNumber = 24, kActive = 32, kStepKeys = 128, kHeader = 512;
  const std::uint64_t n = size(num_states), nv = size(num_variables), rows = size(num_rows);
  const std::uint64_t matrices = times(kNumber, plus(times(nv, nv), times(rows, nv)));
  // x, h, lower, upper, lb, ub, solution; the active set; the step's keys and counters.
  const std::uint64_t numbers = plus(plus(n, times(4, nv)), times(2, rows));
  const std::uint64_t per_step =
      plus(plus(times(kNumber, numbers), times(kActive, plus(rows, nv))), kStepKeys);
  return plus(plus(kHeader, matrices), times(per_step, size(steps)));
}

void WriteQpSequenceJson(const QpSequence& seq, const std::string& path) {
  json j;
  j["format"] = "epc-qp-sequence";
  j["version"] = kQpSequenceFormatVersion;
  j["problem"] = seq.problem;
  j["horizon"] = seq.horizon;
  j["dt"] = seq.dt;
  j["num_variables"] = seq.H.rows();
  j["num_rows"] = seq.A.rows();
  j["infinity"] = kQpExportInfinity;
  j["H"] = MatrixToJson(seq.H);
  j["A"] = MatrixToJson(seq.A);
  json steps = json::array();
  for (std::size_t k = 0; k < seq.steps.size(); ++k) {
    const RecordedQp& s = seq.steps[k];
    json active = json::array();
    for (const ActiveConstraint& a : s.active_set) {
      active.push_back({{"index", a.index}, {"side", a.upper ? "upper" : "lower"}});
    }
    steps.push_back({{"step", k},
                     {"x", VectorToJson(s.x)},
                     {"h", VectorToJson(s.h)},
                     {"lower", VectorToJson(s.lower)},
                     {"upper", VectorToJson(s.upper)},
                     {"lb", VectorToJson(s.lower_bound)},
                     {"ub", VectorToJson(s.upper_bound)},
                     {"status", ToString(s.status)},
                     {"solution", VectorToJson(s.solution)},
                     {"active_set", active},
                     {"iterations", s.iterations}});
  }
  j["steps"] = std::move(steps);
  WriteFileAtomically(path, [&](std::ostream& out) { out << j.dump() << '\n'; });
}

QpSequence ReadQpSequenceJson(const std::string& path, std::size_t max_bytes) {
  std::string text;
  try {
    text = ReadFileBounded(path, max_bytes, "QP sequence file");
  } catch (const FileTooLargeError& e) {
    Fail(path, std::string("QP sequence file ") + e.what());
  }
  std::string why;
  const json j = bounded_json::Parse(text, {kMaxDepth, kMaxValues}, &why);
  if (j.is_discarded()) Fail(path, why);
  if (!j.is_object() || !j.contains("format") || j.at("format") != "epc-qp-sequence") {
    Fail(path, "not an epc QP sequence (format key)");
  }
  const long long version = Integer(j, "version", path, INT_MIN, INT_MAX);
  if (version != kQpSequenceFormatVersion) {
    Fail(path, "format version " + std::to_string(version) + ", this build reads version " +
                   std::to_string(kQpSequenceFormatVersion));
  }
  QpSequence seq;
  seq.problem = String(j, "problem", path);
  seq.horizon = static_cast<int>(Integer(j, "horizon", path, 1, INT_MAX));
  const json& dt = Key(j, "dt", path);
  if (!dt.is_number() || !(dt.get<double>() > 0.0) || !std::isfinite(dt.get<double>())) {
    Fail(path, "'dt' must be a finite number > 0");
  }
  seq.dt = dt.get<double>();
  const auto nv = static_cast<Eigen::Index>(Integer(j, "num_variables", path, 0, INT_MAX));
  const auto nr = static_cast<Eigen::Index>(Integer(j, "num_rows", path, 0, INT_MAX));
  seq.H = JsonToMatrix(Key(j, "H", path), nv, nv, path + ": H");
  seq.A = JsonToMatrix(Key(j, "A", path), nr, nv, path + ": A");
  const json& steps = Key(j, "steps", path);
  if (!steps.is_array()) Fail(path, "'steps' must be an array");
  for (const json& s : steps) {
    const std::string where = path + ": step " + std::to_string(seq.steps.size());
    RecordedQp r;
    r.x = JsonToVector(Key(s, "x", where), where + " x");
    r.h = JsonToVector(Key(s, "h", where), where + " h", nv);
    r.lower = JsonToVector(Key(s, "lower", where), where + " lower", nr);
    r.upper = JsonToVector(Key(s, "upper", where), where + " upper", nr);
    r.lower_bound = JsonToVector(Key(s, "lb", where), where + " lb", nv);
    r.upper_bound = JsonToVector(Key(s, "ub", where), where + " ub", nv);
    r.solution = JsonToVector(Key(s, "solution", where), where + " solution", nv);
    r.iterations = static_cast<int>(Integer(s, "iterations", where, 0, INT_MAX));
    const std::string status = String(s, "status", where);
    bool known = false;
    for (QpStatus st : {QpStatus::kSolved, QpStatus::kInfeasible, QpStatus::kIterationLimit,
                        QpStatus::kTimeLimit, QpStatus::kBadInput, QpStatus::kInaccurate}) {
      if (status == ToString(st)) {
        r.status = st;
        known = true;
      }
    }
    if (!known) Fail(where, "unknown status '" + status.substr(0, 40) + "'");
    const json& active = Key(s, "active_set", where);
    if (!active.is_array()) Fail(where, "'active_set' must be an array");
    for (const json& a : active) {
      const int index =
          static_cast<int>(Integer(a, "index", where + " active_set", 0, nr + nv - 1));
      const std::string side = String(a, "side", where + " active_set");
      if (side != "upper" && side != "lower") {
        Fail(where + " active_set", "'side' must be \"upper\" or \"lower\"");
      }
      r.active_set.push_back({index, side == "upper"});
    }
    seq.steps.push_back(std::move(r));
  }
  return seq;
}

}  // namespace epc
