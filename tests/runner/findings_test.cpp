// The verdict rules of a thesis finding (runner/findings.hpp) on known samples.
#include "epc/runner/findings.hpp"

#include <gtest/gtest.h>

namespace epc {
namespace {

FindingSpec Lower(double thesis_reduction = -1.0) {
  FindingSpec f;
  f.claim = "a is lower than b";
  f.metric = "err";
  f.kind = FindingSpec::Kind::kLower;
  f.row = "a";
  f.than = "b";
  f.thesis_reduction = thesis_reduction;
  return f;
}

TEST(Findings, MeanAndSampleStd) {
  const SeedStats s = ComputeSeedStats({1.0, 2.0, 3.0, 4.0});
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_NEAR(s.std, 1.2909944487358056, 1e-15);
  EXPECT_EQ(s.count, 4);
  EXPECT_EQ(ComputeSeedStats({7.0}).std, 0.0);
  EXPECT_EQ(ComputeSeedStats({0.1, 0.1, 0.1, 0.1, 0.1}).std, 0.0);  // not a rounding residue
}

TEST(Findings, AClearlyLowerRowIsReproducedAndANoisyOneOnlyPartly) {
  RowSamples s;
  s["a"]["err"] = {0.70, 0.72, 0.71, 0.69, 0.70};
  s["b"]["err"] = {1.00, 1.01, 0.99, 1.00, 1.02};
  FindingResult r = EvaluateFinding(Lower(), s);
  EXPECT_EQ(r.verdict, "reproduced");
  EXPECT_NEAR(r.relative_change, 0.704 / 1.004 - 1.0, 1e-12);
  EXPECT_NE(r.ours.find("5 seeds"), std::string::npos) << r.ours;
  // The same means with a spread that covers the difference.
  s["a"]["err"] = {0.2, 1.2, 0.4, 1.0, 0.72};
  EXPECT_EQ(EvaluateFinding(Lower(), s).verdict, "partly");
  // The wrong way round.
  s["a"]["err"] = {1.1, 1.2, 1.1, 1.2, 1.1};
  EXPECT_EQ(EvaluateFinding(Lower(), s).verdict, "not reproduced");
}

TEST(Findings, AReductionFarSmallerThanTheThesissIsOnlyPartly) {
  RowSamples s;
  s["a"]["err"] = {0.95, 0.95, 0.95};
  s["b"]["err"] = {1.0, 1.0, 1.0};
  EXPECT_EQ(EvaluateFinding(Lower(0.05), s).verdict, "reproduced");  // 5% >= 2.5%
  EXPECT_EQ(EvaluateFinding(Lower(0.268), s).verdict, "partly");     // 5% < 13.4%
}

TEST(Findings, BoundsHoldOnEverySeedOrOnlyOnAverage) {
  FindingSpec f;
  f.metric = "violations";
  f.kind = FindingSpec::Kind::kAtMost;
  f.row = "npe";
  f.bound = 0.0;
  RowSamples s;
  s["npe"]["violations"] = {0, 0, 0, 0, 0};
  EXPECT_EQ(EvaluateFinding(f, s).verdict, "reproduced");
  f.bound = 1.0;
  s["npe"]["violations"] = {0, 0, 3, 0, 0};
  EXPECT_EQ(EvaluateFinding(f, s).verdict, "partly");
  s["npe"]["violations"] = {2, 2, 3, 2, 2};
  EXPECT_EQ(EvaluateFinding(f, s).verdict, "not reproduced");
  f.kind = FindingSpec::Kind::kAtLeast;
  EXPECT_EQ(EvaluateFinding(f, s).verdict, "reproduced");
}

TEST(Findings, AMetricMayBeComparedWithAnotherOfTheSameRow) {
  RowSamples s;
  s["a"]["late"] = {0.5, 0.6, 0.5};
  s["a"]["early"] = {1.6, 1.8, 1.7};
  FindingSpec f = Lower();
  f.metric = "late";
  f.than = "a";
  f.than_metric = "early";
  EXPECT_EQ(EvaluateFinding(f, s).verdict, "reproduced");
  f.than_metric = "missing";
  EXPECT_EQ(EvaluateFinding(f, s).verdict, "not run");
}

TEST(Findings, MissingSamplesAreNotRun) {
  RowSamples s;
  s["a"]["err"] = {1.0};
  EXPECT_EQ(EvaluateFinding(Lower(), s).verdict, "not run");
  s.erase("a");
  EXPECT_EQ(EvaluateFinding(Lower(), s).verdict, "not run");
}

TEST(Findings, ParsedFromTheThesisBlockWithClearErrors) {
  const ConfigNode ok = ConfigNode::LoadString(R"(
findings:
  - {claim: "x", metric: m, lower: a, than: b, thesis_reduction: 0.2, thesis: "-20%",
     sensitivity: [{label: cutoff, keys: [control.loop.settings.cutoff_hz]}]}
  - {claim: "y", metric: n, row: c, at_most: 0}
)",
                                               "t.yaml");
  const std::vector<FindingSpec> f = ParseFindings(ok);
  ASSERT_EQ(f.size(), 2u);
  EXPECT_EQ(f[0].kind, FindingSpec::Kind::kLower);
  EXPECT_EQ(f[0].Rows(), (std::vector<std::string>{"a", "b"}));
  EXPECT_DOUBLE_EQ(f[0].thesis_reduction, 0.2);
  ASSERT_EQ(f[0].sensitivity.size(), 1u);
  EXPECT_EQ(f[0].sensitivity[0].keys[0], "control.loop.settings.cutoff_hz");
  EXPECT_EQ(f[1].kind, FindingSpec::Kind::kAtMost);
  EXPECT_EQ(f[1].row, "c");
  for (const char* bad :
       {"findings: [{claim: x, metric: m}]",
        "findings: [{claim: x, metric: m, lower: a, than: b, at_most: 1}]",
        "findings: [{claim: x, metric: m, lower: a}]",
        "findings: [{claim: x, metric: m, lower: a, than: b, thesis_reduction: 2}]",
        "findings: 5"}) {
    SCOPED_TRACE(bad);
    EXPECT_THROW(ParseFindings(ConfigNode::LoadString(bad, "t.yaml")), ConfigError);
  }
}

}  // namespace
}  // namespace epc
