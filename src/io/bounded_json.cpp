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

namespace {

// Counts the values of a document without building it, stopping past `max_values`. A separate
// pass because nlohmann's callback parser scans the whole enclosing array after each object
// ends (to drop a discarded one): quadratic in the objects of one array (a 1.2 MB file of 400,000
// empty objects took a minute); this pass and the plain parse after it are linear.
class ValueCounter : public nlohmann::json_sax<nlohmann::json> {
 public:
  explicit ValueCounter(std::size_t max_values) : max_values_(max_values) {}
  bool too_many() const { return too_many_; }

  bool null() override { return Count(); }
  bool boolean(bool) override { return Count(); }
  bool number_integer(number_integer_t) override { return Count(); }
  bool number_unsigned(number_unsigned_t) override { return Count(); }
  bool number_float(number_float_t, const string_t&) override { return Count(); }
  bool string(string_t&) override { return Count(); }
  bool binary(binary_t&) override { return Count(); }
  bool start_object(std::size_t) override { return Count(); }
  bool key(string_t&) override { return true; }
  bool end_object() override { return true; }
  bool start_array(std::size_t) override { return Count(); }
  bool end_array() override { return true; }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    return false;
  }

 private:
  bool Count() {
    if (++values_ > max_values_) too_many_ = true;
    return !too_many_;
  }
  std::size_t max_values_;
  std::size_t values_ = 0;
  bool too_many_ = false;
};

}  // namespace

nlohmann::json Parse(const std::string& text, const Limits& limits, std::string* why) {
  using Json = nlohmann::json;
  if (NestingDepth(text, limits.max_depth) > limits.max_depth) {
    *why = "nested deeper than " + std::to_string(limits.max_depth) + " levels";
    return Json(Json::value_t::discarded);
  }
  ValueCounter counter(limits.max_values);
  const bool valid = Json::sax_parse(text, &counter);
  if (counter.too_many()) {
    *why = "holds more than " + std::to_string(limits.max_values) + " JSON values";
    return Json(Json::value_t::discarded);
  }
  if (!valid) {
    *why = "not valid JSON (truncated or corrupted)";
    return Json(Json::value_t::discarded);
  }
  Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) *why = "not valid JSON (truncated or corrupted)";
  return j;
}

}  // namespace epc::bounded_json
