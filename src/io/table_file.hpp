#pragma once
// Private reader and writer of the controllers' table files: the EPC experience database
// (src/controllers/epc/database_file.cpp) and the NPE table (src/controllers/npe/npe.cpp).
//
// A table file is a JSON object
//   {"format": "<name>", "version": <int>, "checksum": "fnv1a64:<16 hex digits>",
//    "payload": {"model": {"name", "state_size", "input_size"}, "horizon": <int>,
//                "constraints": {"state_rows", "variables", "bounded_states", ...},
//                "elements": [...], ...}}
// The checksum is taken over payload.dump(); nlohmann prints numbers in their shortest round-trip
// form and objects with sorted keys, so the dump of the parsed payload is byte-identical to the
// one written.
//
// Files are hostile input. The reader refuses, before anything recurses over the document:
//   - a file larger than kMaxFileBytes (a regular file from its size; a device or pipe, such as
//     /dev/zero, after reading one byte past the limit);
//   - JSON nested deeper than kMaxDepth levels (a shipped file uses 5) or holding more than
//     kMaxValues values (src/io/bounded_json.hpp; the parse is iterative, dump() is not).
// Every field is read through a typed accessor that names it in the message: integers must be
// JSON integers within the range of their destination, numbers must be finite.
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace epc::table_file {

using Json = nlohmann::json;

inline constexpr std::size_t kMaxFileBytes = std::size_t{64} << 20;
inline constexpr int kMaxDepth = 16;
inline constexpr std::size_t kMaxValues = 4'000'000;

/// What a file is, for framing and messages.
struct Format {
  const char* kind;         ///< "database file": messages read "<kind> <path> refused: ..."
  const char* description;  ///< "an EPC database": "not an EPC database (format must be ...)"
  const char* name;         ///< the "format" field
  int version;              ///< the one version this build reads and writes
};

/// The model, horizon and constraint layout a table was learned for.
struct Header {
  std::string model_name;
  int state_size = 0;
  int input_size = 0;
  int horizon = 0;
  int state_rows = 0;  ///< n_s
  int variables = 0;   ///< n_v
  std::vector<int> bounded_states;
};

/// "fnv1a64:<16 hex digits>" of `text`.
std::string Checksum(const std::string& text);

/// Writes `header` into `payload` (model, horizon, constraints.{state_rows, variables,
/// bounded_states}); the caller adds its own fields.
void PutHeader(const Header& header, Json* payload);

/// Seals `payload` (format, version, checksum) and writes it atomically.
/// @throws std::runtime_error if the file cannot be written.
void Write(const std::string& path, const Format& format, Json payload);

/// A table file read, parsed within the limits above and verified (format, version, checksum).
class Reader {
 public:
  /// @throws std::runtime_error if the file cannot be read; std::invalid_argument
  ///   ("<kind> <path> refused: <why>") for everything else.
  Reader(const std::string& path, const Format& format);

  const Json& payload() const { return file_.at("payload"); }

  /// Compares the file's header with `expected` (the running controller's).
  /// @throws std::invalid_argument naming the first mismatch.
  void CheckHeader(const Header& expected) const;
  /// payload.elements, an array of at most `capacity` entries (`capacity_name` names the setting).
  const Json& Elements(int capacity, const std::string& capacity_name) const;

  // Typed access to parent[key]. `field` is the dotted name of `parent` ("payload.elements[3]"),
  // so that messages name the full path ("payload.elements[3].hits: expected ...").
  /// parent[key], which must exist.
  const Json& Member(const Json& parent, const char* key, const std::string& field) const;
  const Json& Object(const Json& parent, const char* key, const std::string& field) const;
  long long Integer(const Json& parent, const char* key, const std::string& field, long long lo,
                    long long hi) const;
  double Finite(const Json& parent, const char* key, const std::string& field) const;
  std::string String(const Json& parent, const char* key, const std::string& field) const;
  std::vector<int> IntegerList(const Json& parent, const char* key, const std::string& field,
                               int lo, int hi) const;
  std::vector<double> FiniteList(const Json& parent, const char* key,
                                 const std::string& field) const;

  /// @throws std::invalid_argument "<kind> <path> refused: <why>".
  [[noreturn]] void Refuse(const std::string& why) const;

 private:
  long long IntegerValue(const Json& j, const std::string& name, long long lo, long long hi) const;

  std::string path_;
  Format format_;
  Json file_;
};

}  // namespace epc::table_file
