#pragma once
// Private: parsing untrusted JSON within limits, for every file format the library reads (the
// controllers' table files, src/io/table_file.hpp; the learners' model files,
// src/learning/serialization.hpp).
//
// nlohmann's parser is iterative, but dump(), comparisons and copies recurse over the document,
// and a document of millions of tiny values takes many times its size in memory. Parse() refuses,
// before any value is built:
//   - text nested deeper than `max_depth` levels (a scan of the text, no recursion);
//   - text holding more than `max_values` values (counted by a first pass that builds nothing).
// Both passes are linear in the text.
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>

namespace epc::bounded_json {

struct Limits {
  int max_depth = 16;
  std::size_t max_values = 4'000'000;
};

/// The parsed document, or a discarded value (is_discarded()) with the reason in `*why`:
/// "nested deeper than <d> levels", "holds more than <n> JSON values" or
/// "not valid JSON (truncated or corrupted)".
nlohmann::json Parse(const std::string& text, const Limits& limits, std::string* why);

/// Deepest nesting of arrays and objects in `text`, stopping early once past `limit`. Exact for
/// valid JSON; for invalid JSON any answer will do (the parse refuses it).
int NestingDepth(const std::string& text, int limit);

}  // namespace epc::bounded_json
