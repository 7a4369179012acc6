// A finding's `figure:` key (runner/findings.hpp, FindingFigure): the overlay's signal, thesis
// figure and extra rows, parsed with the finding; a key it does not know is refused by name.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "epc/runner/findings.hpp"

namespace epc {
namespace {

std::vector<FindingSpec> Parse(const std::string& yaml) {
  return ParseFindings(ConfigNode::LoadString(yaml, "t.yaml"));
}

TEST(FindingFigure, ParsedWithTheFindingAndAddsItsRowsOnce) {
  const std::vector<FindingSpec> f = Parse(R"(
findings:
  - {claim: "x", metric: py_error_abs_mean_m, lower: a, than: b,
     figure: {signal: "py,pz", thesis: "5.11", rows: [c, a, c]}}
  - {claim: "y", metric: velocity_violation_count, row: a, at_most: 0,
     figure: {signal: "error:px"}}
  - {claim: "z", metric: velocity_violation_count, row: a, at_most: 0}
)");
  ASSERT_EQ(f.size(), 3u);
  EXPECT_EQ(f[0].figure.signal, "py,pz");
  EXPECT_EQ(f[0].figure.thesis, "5.11");
  EXPECT_EQ(f[0].Rows(), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(f[0].FigureRows(), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(f[1].figure.signal, "error:px");
  EXPECT_EQ(f[1].FigureRows(), (std::vector<std::string>{"a"}));
  // No key: the script derives the signal from the metric.
  EXPECT_EQ(f[2].figure.signal, "");
  EXPECT_EQ(f[2].figure.thesis, "");
  EXPECT_TRUE(f[2].figure.rows.empty());
}

TEST(FindingFigure, UnknownKeysAndMalformedSignalsAreRefusedByName) {
  struct Case {
    const char* figure;
    const char* must_mention;
  };
  for (const Case& c : {
           Case{"{signl: path}", "findings[0].figure.signl"},
           Case{"{signal: path, colour: red}", "unknown key 'colour'"},
           Case{"{signal: 'py,,pz'}", "findings[0].figure.signal"},
           Case{"{signal: 'error:'}", "got 'error:'"},
           Case{"{signal: 'p y'}", "findings[0].figure.signal"},
           Case{"{signal: [py, pz]}", "findings[0].figure.signal"},
           Case{"{rows: a}", "findings[0].figure.rows"},
           Case{"path", "findings[0].figure"},
       }) {
    SCOPED_TRACE(c.figure);
    try {
      Parse(std::string("findings: [{claim: x, metric: m, row: a, at_most: 0, figure: ") +
            c.figure + "}]");
      ADD_FAILURE() << "accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(c.must_mention), std::string::npos) << e.what();
    }
  }
}

TEST(ScenarioOverlay, AFigureNoFindingDecidesIsParsedWithItsTitleAndRows) {
  const std::vector<ScenarioOverlay> o = ParseOverlays(ConfigNode::LoadString(R"(
overlays:
  - {title: "Disturbance estimates", signal: disturbance, thesis: "4.15", rows: [a, b]}
)",
                                                                              "t.yaml"));
  ASSERT_EQ(o.size(), 1u);
  EXPECT_EQ(o[0].title, "Disturbance estimates");
  EXPECT_EQ(o[0].figure.signal, "disturbance");
  EXPECT_EQ(o[0].figure.thesis, "4.15");
  EXPECT_EQ(o[0].figure.rows, (std::vector<std::string>{"a", "b"}));
  EXPECT_TRUE(ParseOverlays(ConfigNode::LoadString("findings: []", "t.yaml")).empty());
}

TEST(ScenarioOverlay, AMissingTitleOrRowsOrAnUnknownKeyIsRefusedByName) {
  struct Case {
    const char* overlay;
    const char* must_mention;
  };
  for (const Case& c : {
           Case{"{signal: disturbance, rows: [a]}", "needs a title"},
           Case{"{title: t, signal: disturbance}", "needs rows"},
           Case{"{title: t, rows: [a], colour: red}", "overlays[0].colour"},
           Case{"{title: t, rows: [a], signal: 'p y'}", "overlays[0].signal"},
       }) {
    SCOPED_TRACE(c.overlay);
    try {
      ParseOverlays(ConfigNode::LoadString(std::string("overlays: [") + c.overlay + "]", "t.yaml"));
      ADD_FAILURE() << "accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(c.must_mention), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace epc
