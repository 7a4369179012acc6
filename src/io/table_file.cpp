#include "table_file.hpp"

#include <algorithm>
#include <cinttypes>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "bounded_json.hpp"
#include "epc/io/atomic_file.hpp"
#include "epc/io/read_file.hpp"

namespace epc::table_file {
namespace {

std::string Join(const std::string& field, const char* key) {
  return field.empty() ? std::string(key) : field + "." + key;
}

// A short rendering of a value for messages (never the dump of a whole subtree).
std::string Describe(const Json& j) {
  if (j.is_object()) return "an object";
  if (j.is_array()) return "a list";
  std::string s = j.dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

std::string IntList(const std::vector<int>& v) {
  std::ostringstream s;
  s << "[";
  for (std::size_t i = 0; i < v.size(); ++i) s << (i ? ", " : "") << v[i];
  s << "]";
  return s.str();
}

}  // namespace

std::string Checksum(const std::string& text) {
  std::uint64_t hash = 1469598103934665603ull;
  for (const unsigned char ch : text) {
    hash ^= ch;
    hash *= 1099511628211ull;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "fnv1a64:%016" PRIx64, hash);
  return buf;
}

void PutHeader(const Header& header, Json* payload) {
  Json& p = *payload;
  p["model"] = {{"name", header.model_name},
                {"state_size", header.state_size},
                {"input_size", header.input_size}};
  p["horizon"] = header.horizon;
  p["constraints"]["state_rows"] = header.state_rows;
  p["constraints"]["variables"] = header.variables;
  p["constraints"]["bounded_states"] = header.bounded_states;
}

void Write(const std::string& path, const Format& format, Json payload) {
  Json file;
  file["format"] = format.name;
  file["version"] = format.version;
  file["checksum"] = Checksum(payload.dump());
  file["payload"] = std::move(payload);
  const std::string text = file.dump(1);
  WriteFileAtomically(path, [&](std::ostream& os) { os << text << '\n'; });
}

Reader::Reader(const std::string& path, const Format& format) : path_(path), format_(format) {
  std::string text;
  try {
    text = ReadFileBounded(path, kMaxFileBytes, format.kind);
  } catch (const FileTooLargeError& e) {
    Refuse(e.what());
  }
  std::string why;
  file_ = bounded_json::Parse(text, {kMaxDepth, kMaxValues}, &why);
  if (file_.is_discarded()) Refuse(why);
  if (!file_.is_object()) Refuse("not a JSON object");
  if (!file_.contains("format") || file_.at("format") != format.name) {
    Refuse(std::string("not ") + format.description + " (format must be '" + format.name + "')");
  }
  const long long version = Integer(file_, "version", "", INT_MIN, INT_MAX);
  if (version != format.version) {
    Refuse("file version " + std::to_string(version) + ", this build reads version " +
           std::to_string(format.version));
  }
  const Json& p = Object(file_, "payload", "");
  if (String(file_, "checksum", "") != Checksum(p.dump())) {
    Refuse("checksum mismatch (the file is corrupted)");
  }
}

void Reader::CheckHeader(const Header& expected) const {
  const Json& p = payload();
  const Json& model = Object(p, "model", "payload");
  const std::string name = String(model, "name", "payload.model");
  if (name != expected.model_name) {
    Refuse("model mismatch: this controller runs '" + expected.model_name + "', the file is for '" +
           name + "'");
  }
  const long long n = Integer(model, "state_size", "payload.model", 0, INT_MAX);
  const long long m = Integer(model, "input_size", "payload.model", 0, INT_MAX);
  if (n != expected.state_size || m != expected.input_size) {
    Refuse("model dimension mismatch: expected n = " + std::to_string(expected.state_size) +
           ", m = " + std::to_string(expected.input_size) + ", file has n = " + std::to_string(n) +
           ", m = " + std::to_string(m));
  }
  const long long horizon = Integer(p, "horizon", "payload", 1, INT_MAX);
  if (horizon != expected.horizon) {
    Refuse("horizon mismatch: expected N = " + std::to_string(expected.horizon) +
           ", file has N = " + std::to_string(horizon));
  }
  const Json& c = Object(p, "constraints", "payload");
  const std::vector<int> bounded =
      IntegerList(c, "bounded_states", "payload.constraints", 0, INT_MAX);
  if (bounded != expected.bounded_states) {
    Refuse("constraint layout mismatch: bounded states expected " +
           IntList(expected.bounded_states) + ", file has " + IntList(bounded));
  }
  const long long state_rows = Integer(c, "state_rows", "payload.constraints", 0, INT_MAX);
  const long long variables = Integer(c, "variables", "payload.constraints", 0, INT_MAX);
  if (state_rows != expected.state_rows || variables != expected.variables) {
    Refuse("constraint layout mismatch: expected " + std::to_string(expected.state_rows) +
           " state rows and " + std::to_string(expected.variables) + " variables, file has " +
           std::to_string(state_rows) + " and " + std::to_string(variables));
  }
}

const Json& Reader::Elements(int capacity, const std::string& capacity_name) const {
  const Json& elements = Member(payload(), "elements", "payload");
  if (!elements.is_array()) {
    Refuse("payload.elements: expected a list, got " + Describe(elements));
  }
  if (elements.size() > static_cast<std::size_t>(std::max(capacity, 0))) {
    Refuse("holds " + std::to_string(elements.size()) + " elements, more than " + capacity_name +
           " = " + std::to_string(capacity));
  }
  return elements;
}

const Json& Reader::Member(const Json& parent, const char* key, const std::string& field) const {
  if (!parent.is_object()) {
    Refuse((field.empty() ? std::string("the file") : field) + ": expected an object, got " +
           Describe(parent));
  }
  const auto it = parent.find(key);
  if (it == parent.end()) Refuse(Join(field, key) + ": missing");
  return *it;
}

const Json& Reader::Object(const Json& parent, const char* key, const std::string& field) const {
  const Json& j = Member(parent, key, field);
  if (!j.is_object()) Refuse(Join(field, key) + ": expected an object, got " + Describe(j));
  return j;
}

long long Reader::Integer(const Json& parent, const char* key, const std::string& field,
                          long long lo, long long hi) const {
  return IntegerValue(Member(parent, key, field), Join(field, key), lo, hi);
}

long long Reader::IntegerValue(const Json& j, const std::string& name, long long lo,
                               long long hi) const {
  if (!j.is_number_integer()) Refuse(name + ": expected an integer, got " + Describe(j));
  bool in_range = false;
  long long v = 0;
  if (j.is_number_unsigned()) {
    const std::uint64_t u = j.get<std::uint64_t>();
    in_range = hi >= 0 && u <= static_cast<std::uint64_t>(hi) &&
               (lo <= 0 || u >= static_cast<std::uint64_t>(lo));
    if (in_range) v = static_cast<long long>(u);
  } else {
    v = j.get<std::int64_t>();
    in_range = v >= lo && v <= hi;
  }
  if (!in_range) {
    Refuse(name + ": expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
           "], got " + Describe(j));
  }
  return v;
}

double Reader::Finite(const Json& parent, const char* key, const std::string& field) const {
  const Json& j = Member(parent, key, field);
  if (!j.is_number() || !std::isfinite(j.get<double>())) {
    Refuse(Join(field, key) + ": expected a finite number, got " + Describe(j));
  }
  return j.get<double>();
}

std::string Reader::String(const Json& parent, const char* key, const std::string& field) const {
  const Json& j = Member(parent, key, field);
  if (!j.is_string()) Refuse(Join(field, key) + ": expected a string, got " + Describe(j));
  return j.get<std::string>();
}

std::vector<int> Reader::IntegerList(const Json& parent, const char* key, const std::string& field,
                                     int lo, int hi) const {
  const Json& j = Member(parent, key, field);
  const std::string name = Join(field, key);
  if (!j.is_array()) Refuse(name + ": expected a list of integers, got " + Describe(j));
  std::vector<int> v;
  v.reserve(j.size());
  for (std::size_t i = 0; i < j.size(); ++i) {
    v.push_back(static_cast<int>(IntegerValue(j[i], name + "[" + std::to_string(i) + "]", lo, hi)));
  }
  return v;
}

std::vector<double> Reader::FiniteList(const Json& parent, const char* key,
                                       const std::string& field) const {
  const Json& j = Member(parent, key, field);
  const std::string name = Join(field, key);
  if (!j.is_array()) Refuse(name + ": expected a list of numbers, got " + Describe(j));
  std::vector<double> v;
  v.reserve(j.size());
  for (std::size_t i = 0; i < j.size(); ++i) {
    const Json& e = j[i];
    if (!e.is_number() || !std::isfinite(e.get<double>())) {
      Refuse(name + "[" + std::to_string(i) + "]: expected a finite number, got " + Describe(e));
    }
    v.push_back(e.get<double>());
  }
  return v;
}

void Reader::Refuse(const std::string& why) const {
  throw std::invalid_argument(std::string(format_.kind) + " " + path_ + " refused: " + why);
}

}  // namespace epc::table_file
