#include "serialization.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "../io/bounded_json.hpp"
#include "epc/io/atomic_file.hpp"
#include "epc/io/read_file.hpp"
#include "epc/learning/perturbation_learner.hpp"

namespace epc::learning_internal {
namespace {

std::string Fnv1a64Hex(const std::string& text) {
  std::uint64_t h = 1469598103934665603ULL;
  for (const char ch : text) {
    h ^= static_cast<unsigned char>(ch);
    h *= 1099511628211ULL;
  }
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

[[noreturn]] void Fail(const std::string& message) { throw std::runtime_error(message); }

}  // namespace

Json MatrixToJson(const Eigen::MatrixXd& m) {
  Json data = Json::array();
  for (Eigen::Index k = 0; k < m.size(); ++k) data.push_back(m.data()[k]);
  return Json{{"rows", m.rows()}, {"cols", m.cols()}, {"data", std::move(data)}};
}

Eigen::MatrixXd MatrixFromJson(const Json& j, const std::string& what, Eigen::Index rows,
                               Eigen::Index cols) {
  if (!j.is_object() || !j.contains("rows") || !j.contains("cols") || !j.contains("data") ||
      !j["rows"].is_number_integer() || !j["cols"].is_number_integer() || !j["data"].is_array()) {
    Fail(what + ": expected a matrix {rows, cols, data}");
  }
  // nlohmann stores every non-negative integer as unsigned: a signed one is negative.
  const auto dimension = [](const Json& d, std::uint64_t* out) {
    *out = d.is_number_unsigned() ? d.get<std::uint64_t>() : 0;
    return d.is_number_unsigned() && *out <= static_cast<std::uint64_t>(INT32_MAX);
  };
  std::uint64_t r_u = 0, c_u = 0;
  const std::uint64_t entries = j["data"].size();
  // rows * cols == entries, tested without forming a product that could overflow.
  if (!dimension(j["rows"], &r_u) || !dimension(j["cols"], &c_u) ||
      !(r_u == 0 || c_u == 0 ? entries == 0 : entries % r_u == 0 && entries / r_u == c_u)) {
    Fail(what + ": matrix data does not match its size");
  }
  const auto r = static_cast<Eigen::Index>(r_u);
  const auto c = static_cast<Eigen::Index>(c_u);
  if ((rows >= 0 && r != rows) || (cols >= 0 && c != cols)) {
    std::ostringstream os;
    os << what << ": expected a " << rows << "x" << cols << " matrix, got " << r << "x" << c;
    Fail(os.str());
  }
  Eigen::MatrixXd m(r, c);
  const Json& data = j["data"];
  for (Eigen::Index k = 0; k < m.size(); ++k) {
    const Json& v = data[static_cast<std::size_t>(k)];
    if (!v.is_number()) Fail(what + ": non-numeric entry");
    m.data()[k] = v.get<double>();
    if (!std::isfinite(m.data()[k])) Fail(what + ": non-finite entry");
  }
  return m;
}

Eigen::VectorXd VectorFromJson(const Json& j, const std::string& what, Eigen::Index size) {
  return MatrixFromJson(j, what, size, 1);
}

const Json& Field(const Json& j, const char* key, const std::string& context) {
  if (!j.is_object() || !j.contains(key)) Fail(context + ": missing field '" + key + "'");
  return j[key];
}

double NumberField(const Json& j, const char* key, const std::string& context) {
  const Json& v = Field(j, key, context);
  if (!v.is_number()) Fail(context + ": field '" + key + "' is not a number");
  return v.get<double>();
}

std::int64_t IntegerField(const Json& j, const char* key, const std::string& context,
                          std::int64_t lo, std::int64_t hi) {
  const Json& v = Field(j, key, context);
  bool in_range = false;
  std::int64_t value = 0;
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    in_range = hi >= 0 && u <= static_cast<std::uint64_t>(hi) &&
               (lo <= 0 || u >= static_cast<std::uint64_t>(lo));
    if (in_range) value = static_cast<std::int64_t>(u);
  } else if (v.is_number_integer()) {
    value = v.get<std::int64_t>();
    in_range = value >= lo && value <= hi;
  }
  if (!in_range) {
    Fail(context + ": field '" + key + "' must be an integer in [" + std::to_string(lo) + ", " +
         std::to_string(hi) + "], got " + v.dump().substr(0, 40));
  }
  return value;
}

bool BoolField(const Json& j, const char* key, const std::string& context) {
  const Json& v = Field(j, key, context);
  if (!v.is_boolean()) Fail(context + ": field '" + key + "' is not a boolean");
  return v.get<bool>();
}

std::string Seal(const std::string& format, int version, const Json& payload) {
  const std::string body = payload.dump();
  Json file{{"format", format},
            {"version", version},
            {"checksum", Fnv1a64Hex(body)},
            {"payload", payload}};
  return file.dump();
}

Json Unseal(const std::string& text, const std::string& format, int version) {
  const std::string context = format + " model";
  if (text.size() > kMaxLearnerModelBytes) {
    Fail(context + ": larger than the limit of " + DescribeByteLimit(kMaxLearnerModelBytes));
  }
  std::string why;
  const Json file = bounded_json::Parse(text, {kMaxModelDepth, kMaxModelValues}, &why);
  if (file.is_discarded()) Fail(context + ": file refused: " + why);
  const Json& f = Field(file, "format", context);
  if (!f.is_string() || f.get<std::string>() != format) {
    Fail(context + ": not a " + format + " file (format '" +
         (f.is_string() ? f.get<std::string>() : "?") + "')");
  }
  const Json& v = Field(file, "version", context);
  if (!v.is_number_integer() || v.get<std::int64_t>() != version) {
    Fail(context + ": unsupported version " + v.dump() + " (expected " + std::to_string(version) +
         ")");
  }
  const Json& sum = Field(file, "checksum", context);
  const Json& payload = Field(file, "payload", context);
  if (!sum.is_string() || sum.get<std::string>() != Fnv1a64Hex(payload.dump())) {
    Fail(context + ": checksum mismatch (file corrupted)");
  }
  return payload;
}

void WriteTextFile(const std::string& path, const std::string& text) {
  // Through the atomic writer: a reader never sees half a model, and a symlink, device node or
  // folder planted at `path` is refused, not followed or replaced (io/atomic_file.hpp).
  WriteFileAtomically(path, [&](std::ostream& out) { out << text; });
}

std::string ReadTextFile(const std::string& path) {
  try {
    return ReadFileBounded(path, kMaxLearnerModelBytes, "model file");
  } catch (const FileTooLargeError& e) {
    Fail(std::string("file ") + e.what());
  }
}

}  // namespace epc::learning_internal
