// The verdict rules of a thesis finding (runner/findings.hpp) on known samples.
#include "epc/runner/findings.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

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
  s["a"]["err"] = {0.94, 0.95, 0.96};
  s["b"]["err"] = {0.99, 1.0, 1.01};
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
  // No violation in five different runs (they differ in their error).
  s["npe"]["violations"] = {0, 0, 0, 0, 0};
  s["npe"]["rmse"] = {0.1, 0.2, 0.3, 0.4, 0.5};
  const FindingResult held = EvaluateFinding(f, s);
  EXPECT_EQ(held.verdict, "reproduced");
  EXPECT_EQ(held.trials, 5);
  EXPECT_NE(held.ours.find("held in 5 of 5 seeds, 5 distinct)"), std::string::npos) << held.ours;
  s["npe"].erase("rmse");
  f.bound = 1.0;
  s["npe"]["violations"] = {0, 0, 3, 0, 0};
  EXPECT_EQ(EvaluateFinding(f, s).verdict, "partly");
  s["npe"]["violations"] = {2, 2, 3, 2, 2};
  EXPECT_EQ(EvaluateFinding(f, s).verdict, "not reproduced");
  f.kind = FindingSpec::Kind::kAtLeast;
  EXPECT_EQ(EvaluateFinding(f, s).verdict, "reproduced");
}

// Identical runs are one trial, whatever the number of seeds: no statistical verdict.
TEST(Findings, ADeterministicPairIsASingleRun) {
  RowSamples s;
  s["a"]["err"] = {0.95, 0.95, 0.95, 0.95, 0.95};
  s["b"]["err"] = {1.0, 1.0, 1.0, 1.0, 1.0};
  FindingResult r = EvaluateFinding(Lower(0.05), s);
  EXPECT_EQ(r.verdict, "single run");
  EXPECT_EQ(r.trials, 1);
  EXPECT_EQ(r.than_trials, 1);
  EXPECT_EQ(r.seeds, 5);
  EXPECT_NEAR(r.relative_change, -0.05, 1e-12);
  EXPECT_NE(r.ours.find("(-5.0%, lower; 5 seeds, 1 distinct run)"), std::string::npos) << r.ours;
  s["a"]["err"] = {1.1, 1.1, 1.1, 1.1, 1.1};
  r = EvaluateFinding(Lower(), s);
  EXPECT_EQ(r.verdict, "single run");
  EXPECT_NE(r.ours.find("(+10.0%, not lower; 5 seeds, 1 distinct run)"), std::string::npos)
      << r.ours;
  // Seeds that differ only in a wall-clock time are still one run.
  s["a"]["explicit_loop_mean_us"] = {10, 12, 11, 13, 9};
  EXPECT_EQ(EvaluateFinding(Lower(), s).verdict, "single run");
  // A single seed is a single run too.
  RowSamples one;
  one["a"]["err"] = {0.5};
  one["b"]["err"] = {1.0};
  EXPECT_EQ(EvaluateFinding(Lower(), one).verdict, "single run");
}

TEST(Findings, IdenticalRunsOnABoundAreASingleRun) {
  FindingSpec f;
  f.metric = "violations";
  f.kind = FindingSpec::Kind::kAtMost;
  f.row = "npe";
  f.bound = 0.0;
  RowSamples s;
  s["npe"]["violations"] = {0, 0, 0, 0, 0};
  s["npe"]["rmse"] = {0.1, 0.1, 0.1, 0.1, 0.1};
  FindingResult r = EvaluateFinding(f, s);
  EXPECT_EQ(r.verdict, "single run");
  EXPECT_EQ(r.trials, 1);
  EXPECT_EQ(r.ours, "0 (bound 0 held; 5 seeds, 1 distinct run)");
  s["npe"]["violations"] = {3, 3, 3, 3, 3};
  r = EvaluateFinding(f, s);
  EXPECT_EQ(r.verdict, "single run");
  EXPECT_EQ(r.ours, "3 (bound 0 not held; 5 seeds, 1 distinct run)");
}

// 3 seeds a row: the difference is 2.45 standard errors, which the former rule (d > 2 se)
// called reproduced; Welch's t_{0.975, 4} = 2.776 does not.
TEST(Findings, ADifferenceBetweenTwoStandardErrorsAndTheWelchQuantileIsOnlyPartly) {
  RowSamples s;
  s["a"]["err"] = {0.9, 1.0, 1.1};
  s["b"]["err"] = {1.1, 1.2, 1.3};
  const FindingResult r = EvaluateFinding(Lower(), s);
  const double se = std::sqrt(0.01 / 3 + 0.01 / 3);
  ASSERT_GT(0.2, 2.0 * se);
  ASSERT_LT(0.2, 2.776 * se);
  EXPECT_EQ(r.verdict, "partly");
  EXPECT_NEAR(r.welch_dof, 4.0, 1e-9);
  EXPECT_NEAR(r.t_critical, 2.776, 5e-4);
  EXPECT_NE(r.ours.find("3 seeds, 3 distinct)"), std::string::npos) << r.ours;
  // Three times as far apart is significant.
  s["b"]["err"] = {1.5, 1.6, 1.7};
  EXPECT_EQ(EvaluateFinding(Lower(), s).verdict, "reproduced");
}

// One deterministic row against a varying one: Welch with one variance 0, the degrees of
// freedom from the varying row (n - 1 = 2, t = 4.303).
TEST(Findings, ADeterministicRowAgainstAVaryingOneKeepsTheStatisticalVerdict) {
  RowSamples s;
  s["a"]["err"] = {0.5, 0.5, 0.5};
  s["b"]["err"] = {0.9, 1.0, 1.1};
  FindingResult r = EvaluateFinding(Lower(), s);
  EXPECT_EQ(r.verdict, "reproduced");  // d = 0.5 > 4.303 * 0.0577
  EXPECT_NEAR(r.welch_dof, 2.0, 1e-9);
  EXPECT_NEAR(r.t_critical, 4.303, 5e-4);
  EXPECT_EQ(r.trials, 1);
  EXPECT_EQ(r.than_trials, 3);
  EXPECT_NE(r.ours.find("3 seeds, 1 and 3 distinct)"), std::string::npos) << r.ours;
  s["a"]["err"] = {0.8, 0.8, 0.8};  // d = 0.2 < 0.248
  EXPECT_EQ(EvaluateFinding(Lower(), s).verdict, "partly");
  // Neither row spreads but the runs differ: every trial is lower by the same amount.
  s["a"]["err"] = {0, 0, 0};
  s["a"]["rmse"] = {0.1, 0.2, 0.3};
  s["b"]["err"] = {3, 3, 3};
  s["b"]["rmse"] = {0.4, 0.5, 0.6};
  r = EvaluateFinding(Lower(), s);
  EXPECT_EQ(r.verdict, "reproduced");
  EXPECT_EQ(r.welch_dof, 0.0);
}

TEST(Findings, StudentTQuantileMatchesTheTable) {
  EXPECT_NEAR(StudentTQuantile(0.975, 1), 12.706, 5e-4);
  EXPECT_NEAR(StudentTQuantile(0.975, 2), 4.303, 5e-4);
  EXPECT_NEAR(StudentTQuantile(0.975, 4), 2.776, 5e-4);
  EXPECT_NEAR(StudentTQuantile(0.975, 8), 2.306, 5e-4);
  EXPECT_NEAR(StudentTQuantile(0.975, 30), 2.042, 5e-4);
  EXPECT_NEAR(StudentTQuantile(0.95, 10), 1.812, 5e-4);
  EXPECT_NEAR(StudentTQuantile(0.975, 1e9), 1.960, 5e-4);
  EXPECT_NEAR(StudentTQuantile(0.975, std::numeric_limits<double>::infinity()), 1.95996, 1e-5);
  EXPECT_NEAR(StudentTQuantile(0.025, 4), -2.776, 5e-4);
  // Fractional degrees of freedom (Welch-Satterthwaite) lie between their neighbours.
  const double t = StudentTQuantile(0.975, 3.5);
  EXPECT_LT(t, StudentTQuantile(0.975, 3));
  EXPECT_GT(t, StudentTQuantile(0.975, 4));
  EXPECT_THROW(StudentTQuantile(1.0, 4), std::invalid_argument);
  EXPECT_THROW(StudentTQuantile(0.975, 0), std::invalid_argument);
  EXPECT_THROW(StudentTQuantile(0.975, std::nan("")), std::invalid_argument);
}

TEST(Findings, WelchDegreesOfFreedom) {
  // Equal spreads and sizes: 2 (n - 1).
  EXPECT_NEAR(WelchDegreesOfFreedom({0, 1, 5}, {3, 1, 5}), 8.0, 1e-12);
  // Unequal: (s1^2/n1 + s2^2/n2)^2 / ((s1^2/n1)^2/(n1-1) + (s2^2/n2)^2/(n2-1)).
  const double v1 = 4.0 / 3, v2 = 1.0 / 6;
  EXPECT_NEAR(WelchDegreesOfFreedom({0, 2, 3}, {0, 1, 6}),
              (v1 + v2) * (v1 + v2) / (v1 * v1 / 2 + v2 * v2 / 5), 1e-12);
  EXPECT_NEAR(WelchDegreesOfFreedom({0, 0, 5}, {0, 1, 4}), 3.0, 1e-12);
  EXPECT_EQ(WelchDegreesOfFreedom({0, 0, 5}, {0, 0, 4}), 0.0);
}

TEST(Findings, AClampMetricIsReportedBesideThePreClampFigure) {
  FindingSpec f;
  f.metric = "commanded_peak";
  f.clamp_metric = "clamp_steps";
  f.kind = FindingSpec::Kind::kAtMost;
  f.row = "epc";
  f.bound = 2.0;
  RowSamples s;
  s["epc"]["commanded_peak"] = {1.5, 1.7, 1.6};
  s["epc"]["clamp_steps"] = {2, 4, 3};
  FindingResult r = EvaluateFinding(f, s);
  EXPECT_EQ(r.verdict, "reproduced");  // the verdict is the pre-clamp figure's
  EXPECT_NE(r.ours.find("; clamp_steps: 3 ± 1"), std::string::npos) << r.ours;
  s["epc"].erase("clamp_steps");
  r = EvaluateFinding(f, s);
  EXPECT_EQ(r.verdict, "reproduced");
  EXPECT_NE(r.ours.find("; clamp_steps: no samples"), std::string::npos) << r.ours;
  // A comparison reports both rows' companions.
  FindingSpec c = Lower();
  c.clamp_metric = "clamp_steps";
  s.clear();
  s["a"]["err"] = {0.70, 0.72, 0.71};
  s["a"]["clamp_steps"] = {0, 1, 2};
  s["b"]["err"] = {1.00, 1.01, 0.99};
  r = EvaluateFinding(c, s);
  EXPECT_EQ(r.verdict, "reproduced");
  EXPECT_NE(r.ours.find("; clamp_steps: 1 ± 1 vs no samples"), std::string::npos) << r.ours;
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

FindingSpec ThesisValue(double m, double larger, double smaller) {
  FindingSpec f;
  f.claim = "as small as the thesis's database";
  f.metric = "size";
  f.kind = FindingSpec::Kind::kThesisValue;
  f.row = "markov";
  f.thesis_value = m;
  f.larger_by_at_most = larger;
  f.smaller_by_at_most = smaller;
  return f;
}

// The thesis_value rule: ours against the thesis's own figure, within a stated relative margin.
TEST(Findings, AFigureFarAboveTheThesissIsNotReproduced) {
  RowSamples s;
  s["markov"]["size"] = {628, 628, 628, 628, 628};
  s["markov"]["rmse"] = {0.1, 0.2, 0.3, 0.4, 0.5};  // five different runs
  FindingResult r = EvaluateFinding(ThesisValue(268, 1.0, -1.0), s);
  EXPECT_EQ(r.verdict, "not reproduced");
  EXPECT_NEAR(r.relative_change, 628.0 / 268.0 - 1.0, 1e-12);
  EXPECT_EQ(r.ours,
            "ours 628 ± 0 vs thesis 268: larger by 134% (allowed: at most +100%; held in 0 of 5 "
            "seeds, 5 distinct)");
  // Within twice the thesis's figure on every seed, then on the mean only.
  s["markov"]["size"] = {500, 510, 520, 530, 536};
  EXPECT_EQ(EvaluateFinding(ThesisValue(268, 1.0, -1.0), s).verdict, "reproduced");
  s["markov"]["size"] = {500, 510, 520, 530, 600};
  EXPECT_EQ(EvaluateFinding(ThesisValue(268, 1.0, -1.0), s).verdict, "partly");
  // Smaller is free unless a shortfall is bounded too.
  s["markov"]["size"] = {50, 50, 50, 50, 50};
  r = EvaluateFinding(ThesisValue(268, 1.0, -1.0), s);
  EXPECT_EQ(r.verdict, "reproduced");
  EXPECT_NE(r.ours.find("smaller by 81%"), std::string::npos) << r.ours;
  r = EvaluateFinding(ThesisValue(268, 1.0, 0.5), s);
  EXPECT_EQ(r.verdict, "not reproduced");
  EXPECT_NE(r.ours.find("(allowed: at most +100%, -50%;"), std::string::npos) << r.ours;
  EXPECT_EQ(EvaluateFinding(ThesisValue(268, -1.0, 0.9), s).verdict, "reproduced");
}

TEST(Findings, AThesisValueOnIdenticalRunsIsASingleRun) {
  RowSamples s;
  s["markov"]["size"] = {628, 628, 628};
  FindingResult r = EvaluateFinding(ThesisValue(268, 1.0, -1.0), s);
  EXPECT_EQ(r.verdict, "single run");
  EXPECT_EQ(r.ours,
            "ours 628 vs thesis 268: larger by 134% (allowed: at most +100%; not held; 3 seeds, 1 "
            "distinct run)");
  EXPECT_EQ(EvaluateFinding(ThesisValue(268, 1.0, -1.0), RowSamples{}).verdict, "not run");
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
  - {claim: "y", metric: n, row: c, at_most: 0, clamp_metric: n_clamp_steps}
  - {claim: "z", metric: n, row: c, thesis_value: 268, larger_by_at_most: 1.0}
)",
                                               "t.yaml");
  const std::vector<FindingSpec> f = ParseFindings(ok);
  ASSERT_EQ(f.size(), 3u);
  EXPECT_EQ(f[2].kind, FindingSpec::Kind::kThesisValue);
  EXPECT_DOUBLE_EQ(f[2].thesis_value, 268.0);
  EXPECT_DOUBLE_EQ(f[2].larger_by_at_most, 1.0);
  EXPECT_LT(f[2].smaller_by_at_most, 0.0);
  EXPECT_EQ(f[2].Rows(), (std::vector<std::string>{"c"}));
  EXPECT_EQ(f[0].kind, FindingSpec::Kind::kLower);
  EXPECT_EQ(f[0].Rows(), (std::vector<std::string>{"a", "b"}));
  EXPECT_DOUBLE_EQ(f[0].thesis_reduction, 0.2);
  ASSERT_EQ(f[0].sensitivity.size(), 1u);
  EXPECT_EQ(f[0].sensitivity[0].keys[0], "control.loop.settings.cutoff_hz");
  EXPECT_EQ(f[1].kind, FindingSpec::Kind::kAtMost);
  EXPECT_EQ(f[1].row, "c");
  EXPECT_EQ(f[1].clamp_metric, "n_clamp_steps");
  EXPECT_EQ(f[0].clamp_metric, "");
  for (const char* bad :
       {"findings: [{claim: x, metric: m}]",
        "findings: [{claim: x, metric: m, lower: a, than: b, at_most: 1}]",
        "findings: [{claim: x, metric: m, lower: a}]",
        "findings: [{claim: x, metric: m, lower: a, than: b, thesis_reduction: 2}]",
        "findings: [{claim: x, metric: m, row: c, thesis_value: 268}]",
        "findings: [{claim: x, metric: m, row: c, thesis_value: 0, larger_by_at_most: 1}]",
        "findings: [{claim: x, metric: m, row: c, thesis_value: 2, larger_by_at_most: -1}]",
        "findings: [{claim: x, metric: m, row: c, thesis_value: 2, at_most: 3}]", "findings: 5"}) {
    SCOPED_TRACE(bad);
    EXPECT_THROW(ParseFindings(ConfigNode::LoadString(bad, "t.yaml")), ConfigError);
  }
  // A negative margin, with the key named as written.
  try {
    ParseFindings(ConfigNode::LoadString(
        "findings: [{claim: x, metric: m, row: c, thesis_value: 2, smaller_by_at_most: -0.5}]",
        "t.yaml"));
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("findings[0].smaller_by_at_most"), std::string::npos)
        << e.what();
  }
  // A clamp_metric that is not a metric's name, with the key named as written.
  for (const char* bad :
       {"findings: [{claim: x, metric: m, row: c, at_most: 0, clamp_metric: [a]}]",
        "findings: [{claim: x, metric: m, row: c, at_most: 0, clamp_metric: {a: 1}}]",
        "findings: [{claim: x, metric: m, row: c, at_most: 0, clamp_metric: 5}]",
        "findings: [{claim: x, metric: m, row: c, at_most: 0, clamp_metric: ''}]",
        "findings: [{claim: x, metric: m, row: c, at_most: 0, clamp_metric: m}]"}) {
    SCOPED_TRACE(bad);
    try {
      ParseFindings(ConfigNode::LoadString(bad, "t.yaml"));
      ADD_FAILURE() << "accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("findings[0].clamp_metric"), std::string::npos)
          << e.what();
    }
  }
}

}  // namespace
}  // namespace epc
