#include "epc/io/config.hpp"

#include <yaml-cpp/eventhandler.h>

#include <cctype>
#include <cmath>
#include <cstdint>
#include <map>
#include <sstream>
#include <vector>

#include "epc/core/closest_name.hpp"
#include "epc/io/read_file.hpp"

namespace epc {
namespace {

std::string Join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

template <class T>
const char* TypeName() {
  if constexpr (std::is_same_v<T, double>) return "a number";
  if constexpr (std::is_same_v<T, int> || std::is_same_v<T, long>) return "an integer";
  if constexpr (std::is_same_v<T, bool>) return "true or false";
  return "a string";
}

// What a node is, for "expected ..., got ..." messages.
std::string Shape(const YAML::Node& node) {
  if (node.IsMap()) return "a mapping";
  if (node.IsSequence()) return "a list";
  if (node.IsScalar()) {
    std::string s = node.Scalar();
    if (s.size() > 40) s = s.substr(0, 37) + "...";
    return "'" + s + "'";
  }
  return "nothing";
}

bool IsUnset(const YAML::Node& node) { return !node.IsDefined() || node.IsNull(); }

// The keys a reader asked for (Has) are kept beside the used ones in the same set, under this
// prefix (never a key's first character), for "did you mean" of an unknown key.
constexpr char kAskedMark = '\x01';

// The innermost --set override the key is (or lies below), or null.
const std::string* OverrideOf(const std::map<std::string, std::string>& overrides,
                              const std::string& key_path) {
  const std::string* origin = nullptr;
  std::size_t origin_length = 0;
  for (const auto& [key, text] : overrides) {
    const bool below = key_path.size() > key.size() && key_path.compare(0, key.size(), key) == 0 &&
                       (key_path[key.size()] == '.' || key_path[key.size()] == '[');
    if ((key_path == key || below) && key.size() >= origin_length) {
      origin = &text;
      origin_length = key.size();
    }
  }
  return origin;
}

// The first --set override below `key_path` (that created it when the file has no such key), or
// null.
const std::string* OverrideBelow(const std::map<std::string, std::string>& overrides,
                                 const std::string& key_path) {
  for (const auto& [key, text] : overrides) {
    if (key.size() > key_path.size() && key.compare(0, key_path.size(), key_path) == 0 &&
        (key[key_path.size()] == '.' || key[key_path.size()] == '[')) {
      return &text;
    }
  }
  return nullptr;
}

// "unknown key 'a.b'" at its line, or at the --set that gave it, with the closest key read or
// asked for beside it.
[[noreturn]] void ThrowUnknownKey(const std::string& key_path, int line, const std::string& file,
                                  const std::set<std::string>& used,
                                  const std::map<std::string, std::string>& overrides) {
  // The keys read or asked for beside it are what it may have meant.
  const std::size_t dot = key_path.rfind('.');
  const std::string parent = dot == std::string::npos ? "" : key_path.substr(0, dot);
  const std::string word = key_path.substr(dot == std::string::npos ? 0 : dot + 1);
  std::vector<std::string> known;
  for (const std::string& entry : used) {
    const std::string p = !entry.empty() && entry[0] == kAskedMark ? entry.substr(1) : entry;
    const std::size_t d = p.rfind('.');
    if ((d == std::string::npos ? std::string() : p.substr(0, d)) == parent &&
        p.find('[', parent.size()) == std::string::npos) {
      known.push_back(p.substr(d == std::string::npos ? 0 : d + 1));
    }
  }
  const std::string suggestion = ClosestName(word, known);
  const std::string hint =
      suggestion.empty() ? "" : " (did you mean '" + Join(parent, suggestion) + "'?)";
  // A key that came from --set is named by its override, not by a line it never was on.
  const std::string* origin = OverrideOf(overrides, key_path);
  // A mapping an override created on its way (`--set a.b.c=1` without `a.b` in the file) is on
  // no line either.
  if (origin == nullptr && line < 0) origin = OverrideBelow(overrides, key_path);
  const std::string where = origin != nullptr ? *origin : file + ":" + std::to_string(line + 1);
  throw ConfigError(where + ": unknown key '" + key_path + "'" + hint);
}

// A C++ setting named at the start of a message from the settings' own checks
// ("ClRrtSettings.max_speed must be > 0", "StepSequence.Settings.cycles must be >= 1"): a type
// name, then dotted names, the last one the field. Sets `field` and `rest` ("must be > 0").
bool SplitSettingName(const std::string& message, std::string* field, std::string* rest) {
  const auto identifier_end = [&](std::size_t from) {
    std::size_t j = from;
    while (j < message.size() &&
           (std::isalnum(static_cast<unsigned char>(message[j])) != 0 || message[j] == '_')) {
      ++j;
    }
    return j;
  };
  if (message.empty() || std::isupper(static_cast<unsigned char>(message[0])) == 0) return false;
  std::size_t end = identifier_end(0);
  std::size_t last = std::string::npos;
  while (end < message.size() && message[end] == '.') {
    last = end + 1;
    end = identifier_end(last);
    if (end == last) return false;
  }
  if (last == std::string::npos || std::isupper(static_cast<unsigned char>(message[last])) != 0) {
    return false;  // no field, or the last name is a type
  }
  *field = message.substr(last, end - last);
  std::size_t from = end;
  while (from < message.size() && (message[from] == ' ' || message[from] == ':')) ++from;
  *rest = message.substr(from);
  return !rest->empty();
}

// A YAML key holding the C++ field: the same name, or with a prefix or a unit
// (`true_traction_linear` for traction_linear, `max_speed_mps` for max_speed).
bool KeyHoldsField(const std::string& key, const std::string& field) {
  if (key == field) return true;
  const auto ends_with = [&](const std::string& tail) {
    return key.size() > tail.size() &&
           key.compare(key.size() - tail.size(), tail.size(), tail) == 0;
  };
  return ends_with("_" + field) || key.rfind(field + "_", 0) == 0;
}

// The one key below `node` (relative dotted path) holding `field`, searched breadth first: the
// shallowest match, and none when two keys at that depth hold it (it could be either).
std::string FindFieldKey(const YAML::Node& node, const std::string& field) {
  std::vector<std::pair<std::string, YAML::Node>> level = {{"", node}};
  for (int depth = 0; depth < 8 && !level.empty(); ++depth) {
    std::vector<std::pair<std::string, YAML::Node>> next;
    std::vector<std::string> found;
    for (const auto& [path, n] : level) {
      if (!n.IsMap()) continue;
      for (const auto& kv : n) {
        const std::string key = kv.first.as<std::string>();
        const std::string p = Join(path, key);
        if (KeyHoldsField(key, field) && !IsUnset(kv.second)) found.push_back(p);
        next.emplace_back(p, kv.second);
      }
    }
    if (found.size() == 1) return found.front();
    if (!found.empty()) return "";
    level = std::move(next);
  }
  return "";
}

// A first pass over the event stream of a document, before yaml-cpp builds the tree: refuses
// duplicate keys (yaml-cpp keeps both and lookups see the first) and documents that expand to more
// than kMaxYamlNodes nodes. yaml-cpp shares an aliased node instead of copying it, so a
// "billion laughs" document (each level a list of aliases to the previous one) is small as a tree
// but every walk over it (unused-key check, MarkSubtreeUsed, Dump) visits each expansion. Here an
// alias counts as the size of the node it names, recorded when that node ended: linear time.
class DocumentChecker : public YAML::EventHandler {
 public:
  explicit DocumentChecker(const std::string& source) : source_(source) {}
  /// Line (1-based) where the document began.
  int start_line() const { return start_line_; }

  void OnDocumentStart(const YAML::Mark& mark) override { start_line_ = mark.line + 1; }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& mark, YAML::anchor_t anchor) override {
    Count(1, mark);
    Record(anchor, 1, nullptr);
    static const std::string kNull = "~";
    Complete(mark, &kNull);
  }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t anchor) override {
    // yaml-cpp resolves unknown anchors itself; one without a size is a node still open, so the
    // alias would make the tree cyclic (and every walk over it endless).
    const auto size = sizes_.find(anchor);
    if (size == sizes_.end()) {
      throw ConfigError(source_ + ":" + std::to_string(mark.line + 1) +
                        ": an alias refers to a node that contains it (a cycle)");
    }
    Count(size->second, mark);
    const auto scalar = scalars_.find(anchor);
    Complete(mark, scalar == scalars_.end() ? nullptr : &scalar->second);
  }
  void OnScalar(const YAML::Mark& mark, const std::string&, YAML::anchor_t anchor,
                const std::string& value) override {
    Count(1, mark);
    Record(anchor, 1, &value);
    Complete(mark, &value);
  }
  void OnSequenceStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t anchor,
                       YAML::EmitterStyle::value) override {
    Open(mark, anchor, /*is_map=*/false);
  }
  void OnSequenceEnd() override { Close(); }
  void OnMapStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t anchor,
                  YAML::EmitterStyle::value) override {
    Open(mark, anchor, /*is_map=*/true);
  }
  void OnMapEnd() override { Close(); }

 private:
  struct Frame {
    bool is_map = false;
    YAML::Mark mark;  // where the container starts
    std::string path;
    YAML::anchor_t anchor = 0;
    std::uint64_t first = 0;           // count_ before this container
    bool expecting_key = true;         // maps: the next node is a key
    std::string key;                   // maps: the key of the value being read
    std::size_t index = 0;             // lists: index of the next element
    std::map<std::string, int> lines;  // maps: line (1-based) of each key read so far
  };

  void Count(std::uint64_t nodes, const YAML::Mark& mark) {
    count_ += nodes;
    if (count_ > ConfigNode::kMaxYamlNodes) {
      throw ConfigError(
          source_ + ":" + std::to_string(mark.line + 1) + ": document too large: more than " +
          std::to_string(ConfigNode::kMaxYamlNodes) + " nodes once its aliases are expanded");
    }
  }
  void Record(YAML::anchor_t anchor, std::uint64_t size, const std::string* scalar) {
    if (anchor == YAML::NullAnchor) return;
    sizes_[anchor] = size;
    if (scalar != nullptr) scalars_[anchor] = *scalar;
  }
  // Path of the node starting now (for messages), from the frame that holds it.
  std::string ChildPath() const {
    if (stack_.empty()) return "";
    const Frame& f = stack_.back();
    if (!f.is_map) return f.path + "[" + std::to_string(f.index) + "]";
    return f.expecting_key ? f.path : Join(f.path, f.key);
  }
  void Open(const YAML::Mark& mark, YAML::anchor_t anchor, bool is_map) {
    if (static_cast<int>(stack_.size()) >= ConfigNode::kMaxYamlDepth) {
      throw ConfigError(source_ + ":" + std::to_string(mark.line + 1) +
                        ": lists and mappings nested deeper than " +
                        std::to_string(ConfigNode::kMaxYamlDepth) + " levels");
    }
    Frame f;
    f.is_map = is_map;
    f.mark = mark;
    f.path = ChildPath();
    f.anchor = anchor;
    f.first = count_;
    Count(1, mark);
    stack_.push_back(std::move(f));
  }
  void Close() {
    const Frame f = std::move(stack_.back());
    stack_.pop_back();
    Record(f.anchor, count_ - f.first, nullptr);
    Complete(f.mark, nullptr);
  }
  // A node ended; `scalar` is its text when it is a scalar (a possible key).
  void Complete(const YAML::Mark& mark, const std::string* scalar) {
    if (stack_.empty()) return;
    Frame& f = stack_.back();
    if (!f.is_map) {
      ++f.index;
      return;
    }
    if (!f.expecting_key) {
      f.expecting_key = true;
      return;
    }
    f.expecting_key = false;
    const int line = mark.line + 1;
    if (scalar == nullptr) {
      // A list or mapping as a key (`? [a, b]`): no key path can name it, and yaml-cpp cannot
      // read it as a string.
      throw ConfigError(source_ + ":" + std::to_string(line) + ": " +
                        (f.path.empty() ? std::string("(top level)") : f.path) +
                        ": a key must be a plain value, not a list or a mapping");
    }
    if (stack_.size() == 1 && scalar->find('.') != std::string::npos) {
      // A dotted path is --set's and the variants' syntax; as a key of the file it would be a
      // key no reader asks for.
      throw ConfigError(source_ + ":" + std::to_string(line) + ": top-level key '" + *scalar +
                        "' contains '.': nest it as a mapping (a: {b: value}); dotted paths are "
                        "for --set and variant overrides");
    }
    f.key = *scalar;
    const auto [first, fresh] = f.lines.emplace(*scalar, line);
    if (!fresh) {
      throw ConfigError(source_ + ":" + std::to_string(line) + ": duplicate key '" +
                        Join(f.path, *scalar) + "' (first given at line " +
                        std::to_string(first->second) + ")");
    }
  }

  const std::string& source_;
  int start_line_ = 0;  // line of the document start
  std::uint64_t count_ = 0;
  std::vector<Frame> stack_;
  std::map<YAML::anchor_t, std::uint64_t> sizes_;  // expanded size of each anchored node
  std::map<YAML::anchor_t, std::string> scalars_;  // text of each anchored scalar
};

// Checks (DocumentChecker) and parses the one document of `text`; a second document would be
// dropped unread, so it is an error.
YAML::Node ParseDocument(const std::string& text, const std::string& source) {
  try {
    std::istringstream in(text);
    YAML::Parser parser(in);
    DocumentChecker checker(source);
    parser.HandleNextDocument(checker);
    DocumentChecker next(source);
    if (parser.HandleNextDocument(next)) {
      throw ConfigError(source + ":" + std::to_string(next.start_line()) +
                        ": a second YAML document ('---'): a file holds one document");
    }
    return YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw ConfigError(source + ":" + std::to_string(e.mark.line + 1) +
                      ": YAML syntax error: " + e.msg);
  }
}

}  // namespace

ConfigNode::ConfigNode(YAML::Node node, std::shared_ptr<const std::string> file, std::string path,
                       std::shared_ptr<std::set<std::string>> used)
    : node_(std::move(node)),
      file_(std::move(file)),
      path_(std::move(path)),
      used_(std::move(used)) {}

ConfigNode ConfigNode::LoadFile(const std::string& path) {
  std::string text;
  try {
    text = ReadFileBounded(path, kMaxFileBytes, "file");
  } catch (const FileTooLargeError& e) {
    throw ConfigError(path + ": " + e.what());
  } catch (const std::runtime_error& e) {
    throw ConfigError(e.what());
  }
  return LoadString(text, path);
}

ConfigNode ConfigNode::LoadString(const std::string& text, const std::string& source) {
  const YAML::Node root = ParseDocument(text, source);
  if (!root.IsMap()) throw ConfigError(source + ": expected a mapping at the top level");
  return ConfigNode(root, std::make_shared<const std::string>(source), "",
                    std::make_shared<std::set<std::string>>());
}

void ConfigNode::Override(const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw ConfigError("--set '" + assignment + "': expected key=value (e.g. duration_s=10)");
  }
  const std::string key = assignment.substr(0, eq);
  const YAML::Node value = ParseDocument(assignment.substr(eq + 1), "--set '" + assignment + "'");
  SetPath(node_, key, value, "--set '" + assignment + "'");
  (*overrides_)[Join(path_, key)] = "--set '" + assignment + "'";
}

void ConfigNode::Override(const std::string& key, const ConfigNode& value) {
  const std::string path = Join(path_, key);
  std::erase_if(*overrides_, [&](const auto& entry) {  // the file's value replaces them
    return entry.first == path || entry.first.rfind(path + ".", 0) == 0;
  });
  SetPath(node_, key, value.node_, value.Where());  // shared, so errors keep its line
}

void ConfigNode::OverrideText(const std::string& key, const std::string& text,
                              const std::string& origin) {
  SetPath(node_, key, YAML::Node(text), origin);
  (*overrides_)[Join(path_, key)] = origin;
}

void ConfigNode::SetPath(YAML::Node root, const std::string& key, const YAML::Node& value,
                         const std::string& context) {
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string part; std::getline(ss, part, '.');) parts.push_back(part);
  // Walk with fresh handles: yaml-cpp nodes are references, so assigning to a child edits the tree.
  if (parts.empty()) throw ConfigError(context + ": empty key");
  std::vector<YAML::Node> chain{root};
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node next = chain.back()[parts[i]];
    if (next.IsDefined() && !next.IsMap()) {
      throw ConfigError(context + ": '" + parts[i] + "' is not a mapping");
    }
    chain.push_back(next);
  }
  chain.back()[parts.back()] = value;
}

bool ConfigNode::Has(const std::string& key) const {
  if (IsUnset(node_)) return false;
  if (!node_.IsMap()) Fail("expected a mapping with key '" + key + "', got " + Shape(node_));
  used_->insert(kAskedMark + Join(path_, key));
  const YAML::Node child = node_[key];
  return !IsUnset(child);
}

std::size_t ConfigNode::size() const {
  if (IsUnset(node_)) return 0;
  if (!node_.IsSequence()) Fail("expected a list, got " + Shape(node_));
  return node_.size();
}

ConfigNode ConfigNode::Child(const std::string& key) const {
  if (IsUnset(node_)) Fail("missing required key '" + key + "'");
  if (!node_.IsMap()) Fail("expected a mapping with key '" + key + "', got " + Shape(node_));
  const YAML::Node child = node_[key];
  if (!child.IsDefined()) Fail("missing required key '" + key + "'");
  const std::string p = Join(path_, key);
  used_->insert(p);
  ConfigNode node(child, file_, p, used_);
  node.overrides_ = overrides_;
  return node;
}

ConfigNode ConfigNode::Element(std::size_t i) const {
  if (IsUnset(node_)) Fail("list has no element " + std::to_string(i) + " (the value is unset)");
  if (!node_.IsSequence()) Fail("expected a list, got " + Shape(node_));
  if (i >= node_.size()) Fail("list has no element " + std::to_string(i));
  const std::string p = path_ + "[" + std::to_string(i) + "]";
  used_->insert(p);
  ConfigNode node(node_[i], file_, p, used_);
  node.overrides_ = overrides_;
  return node;
}

std::vector<std::string> ConfigNode::Keys() const {
  std::vector<std::string> keys;
  if (IsUnset(node_)) return keys;
  if (!node_.IsMap()) Fail("expected a mapping, got " + Shape(node_));
  for (const auto& kv : node_) keys.push_back(kv.first.as<std::string>());
  return keys;
}

template <class T>
T ConfigNode::As() const {
  if (!node_.IsScalar()) Fail(std::string("expected ") + TypeName<T>());
  try {
    T value = node_.as<T>();
    if constexpr (std::is_same_v<T, double>) {
      if (std::isnan(value)) Fail("expected a number, got NaN");
    }
    return value;
  } catch (const YAML::BadConversion&) {
    Fail(std::string("expected ") + TypeName<T>() + ", got '" + node_.Scalar() + "'");
  }
}

template double ConfigNode::As<double>() const;
template int ConfigNode::As<int>() const;
template bool ConfigNode::As<bool>() const;
template std::string ConfigNode::As<std::string>() const;
template long ConfigNode::As<long>() const;

Eigen::VectorXd ConfigNode::AsVector(int expected_size) const {
  if (node_.IsScalar() && expected_size >= 0) {
    // A scalar broadcasts to every entry.
    return Eigen::VectorXd::Constant(expected_size, As<double>());
  }
  if (!node_.IsSequence()) Fail("expected a list of numbers");
  if (expected_size >= 0 && static_cast<int>(node_.size()) != expected_size) {
    Fail("expected " + std::to_string(expected_size) + " numbers, got " +
         std::to_string(node_.size()));
  }
  Eigen::VectorXd v(static_cast<Eigen::Index>(node_.size()));
  for (std::size_t i = 0; i < node_.size(); ++i) {
    v(static_cast<Eigen::Index>(i)) = Element(i).As<double>();
  }
  return v;
}

bool NumberRange::Contains(double v) const {
  if (!std::isfinite(v)) return false;
  const bool above = lower_included ? v >= lower : v > lower;
  const bool below = upper_included ? v <= upper : v < upper;
  return above && below;
}

std::string NumberRange::Describe() const {
  std::ostringstream out;
  out << (lower_included ? "[" : "(") << lower << ", " << upper << (upper_included ? "]" : ")");
  if (!unit.empty()) out << " " << unit;
  return out.str();
}

double ConfigNode::AsNumberIn(const NumberRange& range) const {
  const double v = As<double>();
  if (!range.Contains(v)) {
    std::ostringstream msg;
    msg << "expected a number in " << range.Describe() << ", got " << v;
    Fail(msg.str());
  }
  return v;
}

Eigen::VectorXd ConfigNode::GetVectorIn(const std::string& key, const NumberRange& range) const {
  const ConfigNode list = Child(key);
  const Eigen::VectorXd v = list.AsVector();
  for (std::size_t i = 0; i < list.size(); ++i) list.Element(i).AsNumberIn(range);
  return v;
}

Eigen::MatrixXd ConfigNode::AsMatrix(int rows, int cols) const {
  if (!node_.IsSequence()) Fail("expected a matrix (list of rows) or a diagonal (list)");
  if (node_.size() > 0 && node_[0].IsSequence()) {
    if (static_cast<int>(node_.size()) != rows) {
      Fail("expected " + std::to_string(rows) + " rows, got " + std::to_string(node_.size()));
    }
    Eigen::MatrixXd M(rows, cols);
    for (int i = 0; i < rows; ++i) M.row(i) = Element(i).AsVector(cols).transpose();
    return M;
  }
  if (rows != cols) Fail("a diagonal is only allowed for a square matrix");
  return AsVector(rows).asDiagonal();
}

void ConfigNode::MarkSubtreeUsed() const {
  used_->insert(path_);
  if (node_.IsMap()) {
    for (const auto& kv : node_) Child(kv.first.as<std::string>()).MarkSubtreeUsed();
  } else if (node_.IsSequence()) {
    for (std::size_t i = 0; i < node_.size(); ++i) Element(i).MarkSubtreeUsed();
  }
}

void ConfigNode::CheckUsedRecursive(const YAML::Node& node, const std::string& path) const {
  if (node.IsMap()) {
    for (const auto& kv : node) {
      const std::string p = Join(path, kv.first.as<std::string>());
      if (kv.second.IsNull()) continue;  // `key: ~` means unset (a variant may clear a key)
      if (!used_->count(p)) ThrowUnknownKey(p, kv.first.Mark().line, *file_, *used_, *overrides_);
      CheckUsedRecursive(kv.second, p);
    }
  } else if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i) {
      CheckUsedRecursive(node[i], path + "[" + std::to_string(i) + "]");
    }
  }
}

void ConfigNode::CheckAllKeysUsed() const { CheckUsedRecursive(node_, path_); }

std::string ConfigNode::Dump() const {
  YAML::Emitter out;
  out << node_;
  return out.c_str();
}

std::string ConfigNode::Where() const {
  const std::string* origin = OverrideOf(*overrides_, path_);
  if (origin != nullptr) return *origin + ": " + path_;
  const auto mark = node_.Mark();
  std::ostringstream s;
  s << *file_;
  if (mark.line >= 0) s << ':' << mark.line + 1;
  s << ": " << (path_.empty() ? "(top level)" : path_.c_str());
  return s.str();
}

void ConfigNode::Fail(const std::string& message) const {
  // A settings check names its C++ field ("ClRrtSettings.max_speed must be > 0"): the error is
  // the key below this node it was read from, as the user wrote it.
  std::string field, rest;
  if (SplitSettingName(message, &field, &rest)) {
    const std::string key = FindFieldKey(node_, field);
    if (!key.empty()) {
      YAML::Node n = node_;
      std::size_t from = 0;
      while (from <= key.size()) {
        const std::size_t dot = std::min(key.find('.', from), key.size());
        const YAML::Node& parent = n;                   // const: looking a key up never adds it
        n.reset(parent[key.substr(from, dot - from)]);  // reset: assigning would change the value
        from = dot + 1;
      }
      ConfigNode at(n, file_, Join(path_, key), used_);
      at.overrides_ = overrides_;
      throw ConfigError(at.Where() + ": " + rest);
    }
  }
  throw ConfigError(Where() + ": " + message);
}

}  // namespace epc
