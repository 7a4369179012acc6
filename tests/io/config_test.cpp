#include "epc/io/config.hpp"

#include <gtest/gtest.h>

#include "testing/config_error.hpp"

namespace epc {
namespace {

using testing::MessageOf;

const char* kText = R"(name: test
duration_s: 12.5
control:
  inner:
    horizon: fifteen
    weights: [1, 2, 3]
  rate_hz: 200
)";

TEST(ConfigNode, ReadsValuesAndDefaults) {
  const ConfigNode c = ConfigNode::LoadString(kText, "x.yaml");
  EXPECT_EQ(c.Get<std::string>("name"), "test");
  EXPECT_DOUBLE_EQ(c.Get<double>("duration_s"), 12.5);
  EXPECT_EQ(c.Get<int>("seed", 7), 7);
  EXPECT_EQ(c.Child("control").Child("inner").GetVector("weights", 3).size(), 3);
}

TEST(ConfigNode, TypeErrorsNameFileLineKeyAndExpectation) {
  const ConfigNode c = ConfigNode::LoadString(kText, "x.yaml");
  const std::string msg = MessageOf([&] { c.Child("control").Child("inner").Get<int>("horizon"); });
  EXPECT_NE(msg.find("x.yaml:5"), std::string::npos) << msg;
  EXPECT_NE(msg.find("control.inner.horizon"), std::string::npos) << msg;
  EXPECT_NE(msg.find("expected an integer"), std::string::npos) << msg;
  EXPECT_NE(msg.find("fifteen"), std::string::npos) << msg;
}

TEST(ConfigNode, MissingKeysAndWrongLengthsAreErrors) {
  const ConfigNode c = ConfigNode::LoadString(kText, "x.yaml");
  EXPECT_NE(MessageOf([&] { c.Get<double>("seed"); }).find("missing required key 'seed'"),
            std::string::npos);
  const std::string msg =
      MessageOf([&] { c.Child("control").Child("inner").GetVector("weights", 4); });
  EXPECT_NE(msg.find("expected 4 numbers, got 3"), std::string::npos) << msg;
}

TEST(ConfigNode, UnknownKeysAreReportedWithTheirLine) {
  const ConfigNode c = ConfigNode::LoadString(kText, "x.yaml");
  c.Get<std::string>("name");
  c.Get<double>("duration_s");
  c.Child("control").Child("inner").MarkSubtreeUsed();
  const std::string msg = MessageOf([&] { c.CheckAllKeysUsed(); });
  EXPECT_NE(msg.find("x.yaml:7: unknown key 'control.rate_hz'"), std::string::npos) << msg;
  c.Child("control").Get<int>("rate_hz");
  EXPECT_NO_THROW(c.CheckAllKeysUsed());
}

TEST(ConfigNode, OverridesReplaceAndAddValues) {
  ConfigNode c = ConfigNode::LoadString(kText, "x.yaml");
  c.Override("duration_s=3");
  c.Override("control.inner.horizon=10");
  c.Override("plant.mass=0.8");
  EXPECT_DOUBLE_EQ(c.Get<double>("duration_s"), 3.0);
  EXPECT_EQ(c.Child("control").Child("inner").Get<int>("horizon"), 10);
  EXPECT_DOUBLE_EQ(c.Child("plant").Get<double>("mass"), 0.8);
  EXPECT_THROW(c.Override("novalue"), ConfigError);
  EXPECT_THROW(c.Override("name.sub=1"), ConfigError);
}

TEST(ConfigNode, MatricesFromRowsOrDiagonal) {
  const ConfigNode c = ConfigNode::LoadString("Q: [1, 2]\nR: [[1, 0.5], [0.5, 2]]\n", "m.yaml");
  const Eigen::MatrixXd Q = c.Child("Q").AsMatrix(2, 2);
  EXPECT_EQ(Q(1, 1), 2.0);
  EXPECT_EQ(Q(0, 1), 0.0);
  EXPECT_EQ(c.Child("R").AsMatrix(2, 2)(0, 1), 0.5);
  EXPECT_THROW(c.Child("R").AsMatrix(3, 3), ConfigError);
}

TEST(ConfigNode, SyntaxErrorsNameTheLine) {
  const std::string msg = MessageOf([] { ConfigNode::LoadString("a: [1, 2\nb: 3\n", "bad.yaml"); });
  EXPECT_NE(msg.find("bad.yaml:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("syntax"), std::string::npos) << msg;
}

}  // namespace
}  // namespace epc
