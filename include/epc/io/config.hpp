#pragma once
/// @file
/// Strict YAML configuration access for scenarios and controller settings.
///
/// Every read records the key it used; `CheckAllKeysUsed()` then reports the first key that
/// nothing read (an unknown or misspelt key is an error, not silently ignored). Errors name the
/// file, the line, the full key path and what was expected, e.g.
/// `scenarios/x.yaml:12: control.inner.horizon: expected an integer, got 'fifteen'`.
///
/// Shapes are strict: reading a key (`Has`, `Child`, `Get`, `Keys`) of a scalar or a list, or the
/// length or an element (`size`, `Element`) of a scalar or a mapping, is an error naming the node
/// ("expected a mapping with key 'qp', got '5'"); a null or absent value (`key: ~`) reads as unset
/// (no keys, no elements). Documents are checked before they are used: a key given twice in one
/// mapping is an error naming both lines, and a document that expands to more than
/// kMaxYamlNodes nodes once its aliases are resolved (a "billion laughs" alias bomb) is refused.

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

namespace epc {

/// Thrown for every configuration problem; what() is the full message.
class ConfigError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// An interval of valid values for a number read from a configuration (always finite): the
/// bounds and whether each is included, and the unit named in messages ("m/s").
struct NumberRange {
  double lower = 0.0;
  double upper = 0.0;
  bool lower_included = false;  ///< (lower, ... by default: a positive quantity
  bool upper_included = true;
  std::string unit;
  /// True when `v` is finite and inside.
  bool Contains(double v) const;
  /// "(0, 340] m/s".
  std::string Describe() const;
};

/// A node of a YAML document with its file and key path.
class ConfigNode {
 public:
  /// Most nodes a document may hold with every alias expanded (shipped scenarios hold < 1000).
  static constexpr std::uint64_t kMaxYamlNodes = 100'000;
  /// Deepest nesting of lists and mappings a document may have (shipped scenarios: < 10).
  static constexpr int kMaxYamlDepth = 64;
  /// Largest file LoadFile reads.
  static constexpr std::size_t kMaxFileBytes = std::size_t{4} << 20;

  /// Parses `path`. @throws ConfigError naming the file (and line for syntax errors, duplicate
  ///   keys and alias expansion past kMaxYamlNodes), or if it is larger than kMaxFileBytes.
  static ConfigNode LoadFile(const std::string& path);
  /// Parses YAML text (`source` names it in messages).
  static ConfigNode LoadString(const std::string& text, const std::string& source);

  /// Applies an override `a.b.c=value` (value parsed as YAML) before reading.
  /// @throws ConfigError if the assignment is malformed.
  void Override(const std::string& assignment);
  /// Sets the dotted `key` (e.g. `control.inner.settings`) to a copy of `value`, creating the
  /// mappings on the way. @throws ConfigError if a key on the way is not a mapping.
  void Override(const std::string& key, const ConfigNode& value);
  /// Sets the dotted `key` to the string `text` as it is, not parsed as YAML (a file name, which
  /// may hold any bytes but NUL); errors below it name `origin` (e.g. "--db-in 'x.json'").
  /// @throws ConfigError if a key on the way is not a mapping.
  void OverrideText(const std::string& key, const std::string& text, const std::string& origin);

  /// True if this mapping holds `key` with a non-null value; false if this node is unset.
  /// @throws ConfigError if this node is a scalar or a list.
  bool Has(const std::string& key) const;
  bool IsMap() const { return node_.IsMap(); }
  bool IsSequence() const { return node_.IsSequence(); }
  bool IsScalar() const { return node_.IsScalar(); }
  /// Length of this list (0 if unset). @throws ConfigError if this node is a scalar or a mapping.
  std::size_t size() const;
  const std::string& path() const { return path_; }

  /// The child `key` (marked used). @throws ConfigError if missing or this node is not a mapping.
  ConfigNode Child(const std::string& key) const;
  /// Element `i` of a sequence. @throws ConfigError if not a sequence or out of range.
  ConfigNode Element(std::size_t i) const;
  /// Keys of a map node, in document order (marks none used); none if unset.
  /// @throws ConfigError if this node is a scalar or a list.
  std::vector<std::string> Keys() const;

  /// This scalar as T. @throws ConfigError if it is not convertible.
  template <class T>
  T As() const;
  /// Required child scalar.
  template <class T>
  T Get(const std::string& key) const {
    return Child(key).As<T>();
  }
  /// Optional child scalar with a default.
  template <class T>
  T Get(const std::string& key, const T& fallback) const {
    return Has(key) ? Child(key).As<T>() : fallback;
  }
  /// A sequence of numbers; `expected_size` >= 0 enforces the length.
  Eigen::VectorXd AsVector(int expected_size = -1) const;
  Eigen::VectorXd GetVector(const std::string& key, int expected_size = -1) const {
    return Child(key).AsVector(expected_size);
  }
  /// This number, refused (naming this node, the range and the value) outside `range`.
  double AsNumberIn(const NumberRange& range) const;
  /// Required child number in `range`.
  double GetNumberIn(const std::string& key, const NumberRange& range) const {
    return Child(key).AsNumberIn(range);
  }
  /// Optional child number in `range`; absent gives `fallback` (not checked).
  double GetNumberIn(const std::string& key, double fallback, const NumberRange& range) const {
    return Has(key) ? Child(key).AsNumberIn(range) : fallback;
  }
  /// A list of numbers each in `range` (an error names the entry, e.g. `leg_speeds_mps[2]`).
  Eigen::VectorXd GetVectorIn(const std::string& key, const NumberRange& range) const;
  /// A square matrix given either as a list of rows or as a list of diagonal entries.
  Eigen::MatrixXd AsMatrix(int rows, int cols) const;

  /// Marks this node and everything below it as used (for free-form sections).
  void MarkSubtreeUsed() const;
  /// @throws ConfigError naming the first key below this node that nothing read (keys whose
  ///   value is null, `key: ~`, count as unset and are skipped).
  void CheckAllKeysUsed() const;

  /// This node as YAML text (for reports).
  std::string Dump() const;

  /// "file:line: path" for messages about this node ("--set 'k=v': path" below an override).
  std::string Where() const;
  /// Throws ConfigError "file:line: path: message".
  [[noreturn]] void Fail(const std::string& message) const;

 private:
  ConfigNode(YAML::Node node, std::shared_ptr<const std::string> file, std::string path,
             std::shared_ptr<std::set<std::string>> used);
  void CheckUsedRecursive(const YAML::Node& node, const std::string& path) const;
  static void SetPath(YAML::Node root, const std::string& key, const YAML::Node& value,
                      const std::string& context);

  YAML::Node node_;
  std::shared_ptr<const std::string> file_;
  std::string path_;
  std::shared_ptr<std::set<std::string>> used_;
  // Key path -> "--set 'key=value'" of each command-line override, so that an error below an
  // overridden key names the override instead of a line of the file it never was on.
  std::shared_ptr<std::map<std::string, std::string>> overrides_ =
      std::make_shared<std::map<std::string, std::string>>();
};

extern template double ConfigNode::As<double>() const;
extern template int ConfigNode::As<int>() const;
extern template bool ConfigNode::As<bool>() const;
extern template std::string ConfigNode::As<std::string>() const;
extern template long ConfigNode::As<long>() const;

}  // namespace epc
