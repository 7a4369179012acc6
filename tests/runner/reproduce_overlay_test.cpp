// `epc reproduce` draws one overlay per finding (scripts/plot_overlay.py) over the first seed of
// the rows the finding compares, and REPORT.md links each under its finding.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace epc {
namespace {

namespace fs = std::filesystem;

std::string ReadText(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST(ReproduceOverlay, AQuickReproduceDrawsAndLinksOneOverlayPerFinding) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "reproduce_overlay";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string log = (dir / "output.txt").string();
  const std::string cmd = "cd '" + std::string(EPC_SOURCE_DIR) + "' && '" + EPC_BINARY_DIR +
                          "/bin/epc' reproduce --quick --scenario ch3_ellipse_velocity_limit "
                          "--seeds 1 --out '" +
                          (dir / "out").string() + "' > '" + log + "' 2>&1";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << ReadText(log);
  // The plots need /usr/bin/python3 with matplotlib, as the per-run plots do: without them the
  // overlays are skipped, which is not what this test checks.
  ASSERT_EQ(std::system("/usr/bin/python3 -c 'import matplotlib' > /dev/null 2>&1"), 0)
      << "this test needs /usr/bin/python3 with matplotlib";
  const fs::path scenario = dir / "out" / "ch3_ellipse_velocity_limit";
  // Two findings: NPE against LQR, and NPE's bound.
  for (const char* png : {"overlay_1.png", "overlay_2.png"}) {
    SCOPED_TRACE(png);
    ASSERT_TRUE(fs::exists(scenario / png)) << ReadText(log);
    EXPECT_GT(fs::file_size(scenario / png), 10000u);
  }
  EXPECT_FALSE(fs::exists(scenario / "overlay_3.png"));
  const std::string md = ReadText(dir / "out" / "REPORT.md");
  EXPECT_NE(md.find("  - Overlay: [NPE holds the 1.0 m/s limit where LQR exceeds it (Fig. 3.9)]"
                    "(ch3_ellipse_velocity_limit/overlay_1.png)"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("(ch3_ellipse_velocity_limit/overlay_2.png)"), std::string::npos) << md;
  // Each link follows its finding's line.
  const std::size_t finding = md.find("- NPE's violations of the velocity limit are minor");
  ASSERT_NE(finding, std::string::npos) << md;
  EXPECT_LT(finding, md.find("overlay_2.png"));
  EXPECT_GT(finding, md.find("overlay_1.png"));
}

// A failing overlay (a signal naming no column of the log) is reported in REPORT.md and on stderr;
// the reproduce goes on and draws the next finding's. Scenarios from a copy whose scripts/ is
// the source tree's (the scripts are found beside the scenario directory).
TEST(ReproduceOverlay, AFailingOverlayIsReportedAndTheReproduceGoesOn) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "runner_tests" / "reproduce_overlay_failing";
  fs::remove_all(dir);
  fs::create_directories(dir / "root" / "scenarios");
  fs::create_directory_symlink(fs::path(EPC_SOURCE_DIR) / "scripts", dir / "root" / "scripts");
  std::string text = ReadText(fs::path(EPC_SOURCE_DIR) / "scenarios" / "pendulum_swing.yaml");
  const std::string anchor = "thesis:\n  chapter: 6\n";
  const std::string findings = R"(  findings:
    - {claim: "a column that is not logged", metric: angle_rmse_rad, lower: epc, than: linear_mpc,
       figure: {signal: no_such_column}}
    - {claim: "epc against linear mpc", metric: angle_rmse_rad, lower: epc, than: linear_mpc,
       figure: {signal: "theta"}}
)";
  const std::size_t at = text.find(anchor);
  ASSERT_NE(at, std::string::npos);
  text = text.substr(0, at) + anchor + findings + text.substr(at + anchor.size());
  std::ofstream(dir / "root" / "scenarios" / "pendulum_swing.yaml") << text;
  const std::string log = (dir / "output.txt").string();
  const std::string cmd =
      "cd '" + std::string(EPC_SOURCE_DIR) + "' && EPC_SCENARIO_DIR='" +
      (dir / "root" / "scenarios").string() + "' '" + EPC_BINARY_DIR +
      "/bin/epc' reproduce --scenario pendulum_swing --seeds 1 --quick --out '" +
      (dir / "out").string() + "' > '" + log + "' 2>&1";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << ReadText(log);
  const std::string output = ReadText(log);
  EXPECT_NE(output.find("the overlay of 'a column that is not logged' failed (continuing)"),
            std::string::npos)
      << output;
  const fs::path scenario = dir / "out" / "pendulum_swing";
  EXPECT_FALSE(fs::exists(scenario / "overlay_1.png"));
  EXPECT_TRUE(fs::exists(scenario / "overlay_2.png")) << output;
  const std::string md = ReadText(dir / "out" / "REPORT.md");
  EXPECT_NE(md.find("  - Overlay: **plotting failed**"), std::string::npos) << md;
  EXPECT_NE(md.find("(pendulum_swing/overlay_2.png)"), std::string::npos) << md;
}

}  // namespace
}  // namespace epc
