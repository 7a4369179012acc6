// ConfigNode refuses what it used to accept silently (issue 13, items 6 and 8): a scalar or list
// where a mapping belongs, a scalar or mapping where a list belongs, duplicate keys, and alias
// bombs.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "epc/io/config.hpp"
#include "testing/config_error.hpp"

namespace epc {
namespace {

using testing::MessageOf;

#define EXPECT_CONTAINS(haystack, needle)                                       \
  do {                                                                          \
    const std::string h_ = (haystack);                                          \
    EXPECT_NE(h_.find(needle), std::string::npos) << "message: '" << h_ << "'"; \
  } while (0)

TEST(ConfigShape, ReadingAKeyOfAScalarOrAListIsAnError) {
  const ConfigNode c = ConfigNode::LoadString("qp: 5\nworker: [1, 2]\nok: {mode: x}\n", "s.yaml");
  // Before: Has() answered false and Get(key, fallback) returned the default.
  EXPECT_CONTAINS(MessageOf([&] { c.Child("qp").Get<int>("max_iterations", 10); }),
                  "s.yaml:1: qp: expected a mapping with key 'max_iterations', got '5'");
  EXPECT_CONTAINS(MessageOf([&] { c.Child("qp").Has("max_iterations"); }),
                  "s.yaml:1: qp: expected a mapping");
  EXPECT_CONTAINS(MessageOf([&] { c.Child("worker").Get<std::string>("mode"); }),
                  "s.yaml:2: worker: expected a mapping with key 'mode', got a list");
  EXPECT_CONTAINS(MessageOf([&] { c.Child("worker").Keys(); }),
                  "s.yaml:2: worker: expected a mapping, got a list");
  EXPECT_CONTAINS(MessageOf([&] { c.Child("qp").Child("x"); }), "s.yaml:1: qp: expected a mapping");
  EXPECT_EQ(c.Child("ok").Get<std::string>("mode"), "x");
}

TEST(ConfigShape, ReadingTheLengthOrAnElementOfAScalarOrAMappingIsAnError) {
  const ConfigNode c = ConfigNode::LoadString(
      "state_bounds: 1.0\ndisturbances: {type: wind}\nmetrics: 5\nempty: []\n", "s.yaml");
  // Before: size() of a scalar was 0, so `state_bounds: 1.0` silently removed every state bound.
  EXPECT_CONTAINS(MessageOf([&] { c.Child("state_bounds").size(); }),
                  "s.yaml:1: state_bounds: expected a list, got '1.0'");
  EXPECT_CONTAINS(MessageOf([&] { c.Child("state_bounds").Element(0); }),
                  "s.yaml:1: state_bounds: expected a list, got '1.0'");
  EXPECT_CONTAINS(MessageOf([&] { c.Child("disturbances").size(); }),
                  "s.yaml:2: disturbances: expected a list, got a mapping");
  EXPECT_CONTAINS(MessageOf([&] { c.Child("metrics").Has("velocity_limit_mps"); }),
                  "s.yaml:3: metrics: expected a mapping with key 'velocity_limit_mps', got '5'");
  EXPECT_EQ(c.Child("empty").size(), 0u);
}

TEST(ConfigShape, NullAndAbsentValuesStayUnset) {
  const ConfigNode c = ConfigNode::LoadString("qp: ~\nlist: ~\n", "s.yaml");
  EXPECT_FALSE(c.Has("qp"));
  EXPECT_FALSE(c.Has("absent"));
  const ConfigNode qp = c.Child("qp");
  EXPECT_FALSE(qp.Has("max_iterations"));
  EXPECT_EQ(qp.Get<int>("max_iterations", 7), 7);
  EXPECT_TRUE(qp.Keys().empty());
  EXPECT_EQ(c.Child("list").size(), 0u);
  EXPECT_CONTAINS(MessageOf([&] { qp.Get<int>("max_iterations"); }),
                  "missing required key 'max_iterations'");
  EXPECT_CONTAINS(MessageOf([&] { c.Child("list").Element(0); }), "list has no element 0");
}

TEST(ConfigDuplicateKeys, AreErrorsNamingFileLineAndKey) {
  // Before: accepted, and every read saw the first value.
  EXPECT_CONTAINS(MessageOf([] { ConfigNode::LoadString("a: 1\nb: 2\na: 3\n", "d.yaml"); }),
                  "d.yaml:3: duplicate key 'a' (first given at line 1)");
  EXPECT_CONTAINS(MessageOf([] {
                    ConfigNode::LoadString("name: x\ncontrol:\n  rate_hz: 100\n  rate_hz: 200\n",
                                           "d.yaml");
                  }),
                  "d.yaml:4: duplicate key 'control.rate_hz' (first given at line 3)");
  EXPECT_CONTAINS(MessageOf([] { ConfigNode::LoadString("m: {x: 1, x: 2}\n", "d.yaml"); }),
                  "duplicate key 'm.x'");
  EXPECT_CONTAINS(
      MessageOf([] { ConfigNode::LoadString("l:\n  - {k: 1}\n  - {k: 2, k: 3}\n", "d.yaml"); }),
      "d.yaml:3: duplicate key 'l[1].k'");
  // The same key in different mappings is fine.
  const ConfigNode ok =
      ConfigNode::LoadString("a: {k: 1}\nb: {k: 2}\nl: [{k: 1}, {k: 2}]\n", "d.yaml");
  EXPECT_EQ(ok.Child("b").Get<int>("k"), 2);

  ConfigNode c = ConfigNode::LoadString("a: 1\n", "d.yaml");
  EXPECT_CONTAINS(MessageOf([&] { c.Override("a={x: 1, x: 2}"); }), "duplicate key 'x'");

  const std::string path = ::testing::TempDir() + "/config_duplicate_keys.yaml";
  {
    std::ofstream f(path);
    f << "name: x\nseed: 1\nseed: 2\n";
  }
  EXPECT_CONTAINS(MessageOf([&] { ConfigNode::LoadFile(path); }),
                  path + ":3: duplicate key 'seed' (first given at line 2)");
  std::filesystem::remove(path);
}

// Nine levels of nine aliases each: 9^9 ~ 3.9e8 nodes once expanded, from about 400 bytes.
std::string BillionLaughs() {
  std::string text = "a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n";
  for (int level = 1; level < 9; ++level) {
    const std::string prev = "*a" + std::to_string(level - 1);
    text += "a" + std::to_string(level) + ": &a" + std::to_string(level) + " [";
    for (int i = 0; i < 9; ++i) text += (i ? ", " : "") + prev;
    text += "]\n";
  }
  return text;
}

// Seen while writing the scenario fuzz target (which aborts on it): a list or mapping as a key
// made every walk over the document (unused-key check, Keys, MarkSubtreeUsed) throw yaml-cpp's
// "bad conversion", naming no file.
TEST(ConfigKeys, AListOrMappingAsAKeyIsAnErrorNamingFileAndLine) {
  EXPECT_EQ(MessageOf([] { ConfigNode::LoadString("? [a, b]\n: 1\nname: x\n", "k.yaml"); }),
            "k.yaml:1: (top level): a key must be a plain value, not a list or a mapping");
  EXPECT_EQ(MessageOf([] { ConfigNode::LoadString("control:\n  ? {a: 1}\n  : 2\n", "k.yaml"); }),
            "k.yaml:2: control: a key must be a plain value, not a list or a mapping");
  EXPECT_CONTAINS(MessageOf([] { ConfigNode::LoadString("l: &x [1]\nm: {*x : 1}\n", "k.yaml"); }),
                  "k.yaml:2: m: a key must be a plain value");
  ConfigNode c = ConfigNode::LoadString("a: 1\n", "k.yaml");
  EXPECT_CONTAINS(MessageOf([&] { c.Override("a={? [1] : 2}"); }), "a key must be a plain value");
  // Scalar keys, quoted or not, and aliases of scalars still work.
  const ConfigNode ok = ConfigNode::LoadString("s: &k key\nm: {\"q\": 1, *k : 2}\n", "k.yaml");
  EXPECT_EQ(ok.Child("m").Keys(), (std::vector<std::string>{"q", "key"}));
}

TEST(ConfigAliases, AnAliasBombIsRefusedAtLoad) {
  // Before: the load succeeded (yaml-cpp shares aliased nodes) and the unused-key check then
  // walked every expansion: minutes and gigabytes. The check is linear in the text.
  const std::string msg = MessageOf([] { ConfigNode::LoadString(BillionLaughs(), "bomb.yaml"); });
  EXPECT_CONTAINS(msg, "bomb.yaml:");
  EXPECT_CONTAINS(msg, "document too large: more than 100000 nodes once its aliases are expanded");
  // The same bomb in flow style as a --set value.
  std::string flow = "[&a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]";
  for (int level = 1; level < 9; ++level) {
    flow += ", &a" + std::to_string(level) + " [";
    for (int i = 0; i < 9; ++i) flow += (i ? ", *a" : "*a") + std::to_string(level - 1);
    flow += "]";
  }
  flow += "]";
  ConfigNode c = ConfigNode::LoadString("a: 1\n", "x.yaml");
  EXPECT_CONTAINS(MessageOf([&] { c.Override("a=" + flow); }), "more than 100000 nodes");
}

TEST(ConfigAliases, AnAliasInsideTheNodeItNamesIsRefused) {
  EXPECT_CONTAINS(MessageOf([] { ConfigNode::LoadString("a: &a [1, *a]\n", "cycle.yaml"); }),
                  "cycle.yaml:1: an alias refers to a node that contains it (a cycle)");
}

TEST(ConfigAliases, OrdinaryAliasesStillWork) {
  const ConfigNode c = ConfigNode::LoadString(
      "base: &b {horizon: 10, Q: [1, 2]}\nouter: *b\ninner: *b\nname: &n hello\ncopy: *n\n",
      "a.yaml");
  EXPECT_EQ(c.Child("outer").Get<int>("horizon"), 10);
  EXPECT_EQ(c.Child("inner").GetVector("Q", 2)(1), 2.0);
  EXPECT_EQ(c.Get<std::string>("copy"), "hello");
  c.MarkSubtreeUsed();
  EXPECT_NO_THROW(c.CheckAllKeysUsed());
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

TEST(ConfigDocuments, ASecondDocumentIsAnErrorNamingItsLine) {
  // Used to be dropped unread.
  const std::string what =
      MessageOf([] { ConfigNode::LoadString("a: 1\n---\nb: 2\n", "two.yaml"); });
  EXPECT_CONTAINS(what, "two.yaml:2");
  EXPECT_CONTAINS(what, "second YAML document");
  EXPECT_EQ(MessageOf([] { ConfigNode::LoadString("---\na: 1\n...\n", "one.yaml"); }), "");
}

TEST(ConfigKeys, ADottedTopLevelKeyIsAnErrorButNestedOverridePathsAreNot) {
  const std::string what = MessageOf(
      [] { ConfigNode::LoadString("a: 1\n\"control.loop.rate_hz\": 5\n", "dotted.yaml"); });
  EXPECT_CONTAINS(what, "dotted.yaml:2");
  EXPECT_CONTAINS(what, "control.loop.rate_hz");
  // Variant rows are dotted paths by design.
  EXPECT_EQ(MessageOf([] {
              ConfigNode::LoadString("variants: {a: {control.loop.rate_hz: 5}}\n", "v.yaml");
            }),
            "");
}

TEST(ConfigRanges, NumbersOutsideTheirRangeNameTheKeyAndNaNIsRefused) {
  const NumberRange speed{0.0, 340.0, false, true, "m/s"};
  const ConfigNode root = ConfigNode::LoadString(
      "t:\n  v: 2\n  legs: [1, 2, 1e300]\n  nan: .nan\n  inf: .inf\n  zero: 0\n", "r.yaml");
  const ConfigNode t = root.Child("t");
  EXPECT_EQ(t.GetNumberIn("v", speed), 2.0);
  EXPECT_EQ(t.GetNumberIn("absent", 7.0, speed), 7.0);
  const std::string legs = MessageOf([&] { t.GetVectorIn("legs", speed); });
  EXPECT_CONTAINS(legs, "r.yaml:3: t.legs[2]: expected a number in (0, 340] m/s, got 1e+300");
  EXPECT_CONTAINS(MessageOf([&] { t.GetNumberIn("nan", speed); }), "t.nan");
  EXPECT_CONTAINS(MessageOf([&] { t.GetNumberIn("inf", speed); }), "t.inf");
  EXPECT_CONTAINS(MessageOf([&] { t.GetNumberIn("zero", speed); }), "(0, 340] m/s, got 0");
}

TEST(ConfigOverrides, AnErrorInAnOverriddenValueNamesTheOverride) {
  ConfigNode root = ConfigNode::LoadString("a:\n  b: 1\n  c: [1, 2]\n", "file.yaml");
  root.Override("a.b=-3");
  root.Override("a.c=[1, 1e300]");
  const NumberRange positive{0.0, 10.0, false, true, ""};
  EXPECT_CONTAINS(MessageOf([&] { root.Child("a").GetNumberIn("b", positive); }),
                  "--set 'a.b=-3': a.b: expected a number in (0, 10], got -3");
  EXPECT_CONTAINS(MessageOf([&] { root.Child("a").GetVectorIn("c", positive); }),
                  "--set 'a.c=[1, 1e300]': a.c[1]");
  // Keys the override did not touch keep their file and line.
  root.Override("a.d=1");
  EXPECT_CONTAINS(MessageOf([&] { root.Child("a").Child("b").Fail("x"); }), "--set 'a.b=-3'");
  ConfigNode other = ConfigNode::LoadString("a:\n  b: 1\n  c: 2\n", "file.yaml");
  other.Override("a.b=5");
  EXPECT_CONTAINS(MessageOf([&] { other.Child("a").Child("c").Fail("x"); }), "file.yaml:3: a.c");
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

TEST(ConfigDocuments, DeepNestingIsRefusedNamingTheDepth) {
  std::string deep = "a: ";
  for (int i = 0; i < 200; ++i) deep += "[";
  for (int i = 0; i < 200; ++i) deep += "]";
  const std::string what = MessageOf([&] { ConfigNode::LoadString(deep + "\n", "deep.yaml"); });
  EXPECT_CONTAINS(what, "deep.yaml:1");
  EXPECT_CONTAINS(what, "nested deeper than " + std::to_string(ConfigNode::kMaxYamlDepth));
  std::string fine = "a: ";
  for (int i = 0; i < 20; ++i) fine += "[";
  for (int i = 0; i < 20; ++i) fine += "]";
  EXPECT_EQ(MessageOf([&] { ConfigNode::LoadString(fine + "\n", "fine.yaml"); }), "");
}

}  // namespace
}  // namespace epc
