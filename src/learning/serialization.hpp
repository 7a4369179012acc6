#pragma once
// Private helpers of the learners' model files. A file is a JSON object
//   {"format": "<name>", "version": <int>, "checksum": "<fnv1a-64 of payload.dump()>",
//    "payload": {...}}
// so that a truncated file fails to parse and an edited or bit-flipped one fails the checksum.
// Doubles are written with 17 significant digits by nlohmann::json, so a round trip is exact.
//
// Files are hostile input: a text larger than kMaxLearnerModelBytes, nested deeper than
// kMaxModelDepth levels or holding more than kMaxModelValues values is refused before anything
// recurses over it (src/io/bounded_json.hpp); integers must be JSON integers in range.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

namespace epc::learning_internal {

using Json = nlohmann::json;

/// A shipped model nests 7 levels (file, payload, outputs, fields, field, matrix, data).
inline constexpr int kMaxModelDepth = 16;
/// Most JSON values of a model file (an ISSGPR model of D frequencies holds about 4 D^2).
inline constexpr std::size_t kMaxModelValues = 16'000'000;

/// {"rows": r, "cols": c, "data": [column-major entries]}.
Json MatrixToJson(const Eigen::MatrixXd& m);
/// @throws std::runtime_error naming `what` if `j` is not a matrix of finite numbers (or, when
/// rows/cols >= 0, not of that size).
Eigen::MatrixXd MatrixFromJson(const Json& j, const std::string& what, Eigen::Index rows = -1,
                               Eigen::Index cols = -1);
Eigen::VectorXd VectorFromJson(const Json& j, const std::string& what, Eigen::Index size = -1);

/// Field access that throws std::runtime_error("<context>: missing field '<key>'").
const Json& Field(const Json& j, const char* key, const std::string& context);
double NumberField(const Json& j, const char* key, const std::string& context);
/// A JSON integer in [lo, hi] (not 1.5, not 1e20): throws "<context>: field '<key>' ...".
std::int64_t IntegerField(const Json& j, const char* key, const std::string& context,
                          std::int64_t lo, std::int64_t hi);
bool BoolField(const Json& j, const char* key, const std::string& context);

/// Wraps `payload` as described above and returns the text.
std::string Seal(const std::string& format, int version, const Json& payload);
/// Parses (within the limits above) and verifies a sealed text; returns the payload.
/// @throws std::runtime_error if the text is too large, does not parse, is of another format or
/// version, or fails the checksum.
Json Unseal(const std::string& text, const std::string& format, int version);

/// Writes atomically (WriteFileAtomically, io/atomic_file.hpp).
/// @throws std::runtime_error if the file cannot be written or `path` is not a regular file.
void WriteTextFile(const std::string& path, const std::string& text);
/// Reads at most kMaxLearnerModelBytes. @throws std::runtime_error if the file cannot be read or
///   is larger ("file larger than the limit of 128 MiB (134217728 bytes)").
std::string ReadTextFile(const std::string& path);

}  // namespace epc::learning_internal
