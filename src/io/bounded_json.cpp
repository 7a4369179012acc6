#include "bounded_json.hpp"

#include <algorithm>

namespace epc::bounded_json {

int NestingDepth(const std::string& text, int limit) {
  int depth = 0, deepest = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      deepest = std::max(deepest, ++depth);
      if (deepest > limit) break;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return deepest;
}

nlohmann::json Parse(const std::string& text, const Limits& limits, std::string* why) {
  using Json = nlohmann::json;
  if (NestingDepth(text, limits.max_depth) > limits.max_depth) {
    *why = "nested deeper than " + std::to_string(limits.max_depth) + " levels";
    return Json(Json::value_t::discarded);
  }
  // Past max_values values the callback discards everything, so the parse stays bounded.
  std::size_t values = 0;
  bool too_many = false;
  const Json::parser_callback_t count = [&](int /*depth*/, Json::parse_event_t event, Json&) {
    if (event == Json::parse_event_t::key || event == Json::parse_event_t::object_end ||
        event == Json::parse_event_t::array_end) {
      return !too_many;
    }
    if (++values > limits.max_values) too_many = true;
    return !too_many;
  };
  Json j = Json::parse(text, count, /*allow_exceptions=*/false);
  if (too_many) {
    *why = "holds more than " + std::to_string(limits.max_values) + " JSON values";
    return Json(Json::value_t::discarded);
  }
  if (j.is_discarded()) *why = "not valid JSON (truncated or corrupted)";
  return j;
}

}  // namespace epc::bounded_json
