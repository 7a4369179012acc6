// Errors name the key as the user wrote it (issue 29 item 12, issue 26 item 8): a check of the
// C++ settings a section was read into ("ClRrtSettings.max_speed must be > 0") is reported at
// the YAML key that held the value, with its file and line or the --set that gave it; an unknown
// key from --set names the override and the closest key the reader knows there.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <utility>

#include "epc/core/closest_name.hpp"
#include "epc/io/config.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "testing/config_error.hpp"

namespace epc {
namespace {

using testing::MessageOf;

constexpr const char* kText = R"(name: demo
plant:
  mass: 0.5
  true_traction_linear: 1.0
control:
  loop:
    rate_hz: 100
    settings:
      build:
        max_speed_mps: 2.0
        segment_s: 0.5
      learner:
        lwpr: {init_D: 3.0}
        filter: {init_D: 4.0}
)";

TEST(ConfigKeyNames, ASettingsCheckIsReportedAtTheKeyItWasReadFrom) {
  const ConfigNode c = ConfigNode::LoadString(kText, "x.yaml");
  const ConfigNode build = c.Child("control").Child("loop").Child("settings").Child("build");
  EXPECT_EQ(MessageOf([&] { build.Fail("ClRrtSettings.max_speed must be > 0, got -1"); }),
            "x.yaml:10: control.loop.settings.build.max_speed_mps: must be > 0, got -1");
  // A prefix on the key (true_) and a nested type name (StepSequence.Settings).
  EXPECT_EQ(MessageOf([&] {
              c.Child("plant").Fail("SkidSteerParameters.traction_linear must be in (0, 1]");
            }),
            "x.yaml:4: plant.true_traction_linear: must be in (0, 1]");
  EXPECT_EQ(MessageOf([&] { c.Child("plant").Fail("Plant.Settings.mass must be > 0"); }),
            "x.yaml:3: plant.mass: must be > 0");
  // Found below the section, breadth first; two keys at one depth could be either: the section.
  const ConfigNode settings = c.Child("control").Child("loop").Child("settings");
  EXPECT_EQ(MessageOf([&] { settings.Fail("LwprSettings.init_D must be > 0"); }),
            "x.yaml:9: control.loop.settings: LwprSettings.init_D must be > 0");
  EXPECT_EQ(MessageOf([&] {
              settings.Child("learner").Child("lwpr").Fail("LwprSettings.init_D must be > 0");
            }),
            "x.yaml:13: control.loop.settings.learner.lwpr.init_D: must be > 0");
  // Not a setting's name, or no key holds it: the message as given, at the node.
  EXPECT_EQ(MessageOf([&] { build.Fail("ClRrtSettings.threads must be in [1, 256]"); }),
            "x.yaml:10: control.loop.settings.build: ClRrtSettings.threads must be in [1, 256]");
  EXPECT_EQ(MessageOf([&] { build.Fail("expected a mapping"); }),
            "x.yaml:10: control.loop.settings.build: expected a mapping");
}

TEST(ConfigKeyNames, AnOverriddenSettingIsReportedAtItsOverride) {
  ConfigNode c = ConfigNode::LoadString(kText, "x.yaml");
  c.Override("control.loop.settings.build.max_speed_mps=-1");
  const ConfigNode build = c.Child("control").Child("loop").Child("settings").Child("build");
  EXPECT_EQ(MessageOf([&] { build.Fail("ClRrtSettings.max_speed must be > 0, got -1"); }),
            "--set 'control.loop.settings.build.max_speed_mps=-1': "
            "control.loop.settings.build.max_speed_mps: must be > 0, got -1");
}

TEST(ConfigKeyNames, AnUnknownKeyFromSetNamesTheOverrideAndTheClosestKnownKey) {
  ConfigNode c = ConfigNode::LoadString(kText, "x.yaml");
  c.Override("control.loop.rate_hzz=5");
  c.Get<std::string>("name");
  c.Child("plant").MarkSubtreeUsed();
  const ConfigNode loop = c.Child("control").Child("loop");
  loop.Get<double>("rate_hz");
  loop.Child("settings").MarkSubtreeUsed();
  EXPECT_EQ(MessageOf([&] { c.CheckAllKeysUsed(); }),
            "--set 'control.loop.rate_hzz=5': unknown key 'control.loop.rate_hzz' (did you mean "
            "'control.loop.rate_hz'?)");
  // An optional key the reader asked for (absent from the file) is suggested as well.
  ConfigNode d = ConfigNode::LoadString("name: demo\nduraton_s: 3\n", "y.yaml");
  d.Get<std::string>("name");
  d.Get<double>("duration_s", 1.0);
  EXPECT_EQ(MessageOf([&] { d.CheckAllKeysUsed(); }),
            "y.yaml:2: unknown key 'duraton_s' (did you mean 'duration_s'?)");
}

TEST(ConfigKeyNames, AMappingAnOverrideCreatedIsNamedByTheOverride) {
  ConfigNode c = ConfigNode::LoadString(kText, "x.yaml");
  c.Override("control.outer.settings.build.segment_s=2");
  c.Child("plant").MarkSubtreeUsed();
  c.Get<std::string>("name");
  c.Child("control").Child("loop").MarkSubtreeUsed();
  EXPECT_EQ(MessageOf([&] { c.CheckAllKeysUsed(); }),
            "--set 'control.outer.settings.build.segment_s=2': unknown key 'control.outer'");
}

// The keys whose range errors named a C++ setting (segment_duration_s for segment_s, the
// observer's Schur test for luenberger.gain, a check after reading for laps), probed as a user
// would: each set to -1 in a shipped scenario.
std::string RunMessage(const std::string& scenario, const std::string& variant,
                       const std::string& override) {
  RunOptions o;
  o.out_dir = std::string(EPC_BINARY_DIR) + "/io_tests/key_names";
  o.variant = variant;
  o.overrides = {override};
  o.progress = false;
  return MessageOf([&] { RunScenario(scenario, o); });
}

std::string Shipped(const std::string& name) {
  return std::string(EPC_SOURCE_DIR) + "/scenarios/" + name + ".yaml";
}

TEST(ConfigKeyNames, RangeErrorsOfShippedScenariosNameTheKeyAsWritten) {
  for (const auto& [scenario, loop] : {std::pair{"ch6_attitude", "inner"},
                                       {"ch6_crazyflie_line", "outer"},
                                       {"ch6_pendulum", "loop"}}) {
    const std::string key = std::string("control.") + loop + ".settings.build.segment_s";
    EXPECT_EQ(RunMessage(Shipped(scenario), "", key + "=-1"),
              "--set '" + key + "=-1': " + key + ": expected a number in (0, 3600] s, got -1");
  }
  const std::string gain = "control.outer.settings.learner.luenberger.gain";
  EXPECT_EQ(RunMessage(Shipped("ch4_line_fans"), "epc_luenberger", gain + "=-1"),
            "--set '" + gain + "=-1': " + gain + ": expected a number in (0, 2), got -1");
  EXPECT_EQ(RunMessage(Shipped("ch3_ellipse_velocity_limit"), "", "trajectory.laps=-1"),
            "--set 'trajectory.laps=-1': trajectory.laps: expected a number in (0, 100000], "
            "got -1");
}

TEST(ConfigKeyNames, ARangeErrorInTheFileNamesItsLine) {
  std::ifstream in(Shipped("ch3_ellipse_velocity_limit"));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t at = text.find("laps: 5}");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 8, "laps: -1}");
  const std::string dir = std::string(EPC_BINARY_DIR) + "/io_tests/key_names_file";
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/ch3_ellipse_velocity_limit.yaml";
  std::ofstream(path) << text;
  EXPECT_EQ(RunMessage(path, "", "duration_s=1"),
            path + ":15: trajectory.laps: expected a number in (0, 100000], got -1");
}

TEST(ConfigKeyNames, ClosestNameIsWithinAThirdOfTheWord) {
  EXPECT_EQ(ClosestName("rate_hzz", {"rate_hz", "horizon"}), "rate_hz");
  EXPECT_EQ(ClosestName("pendulum", {"pendulum_swing"}), "pendulum_swing");
  EXPECT_EQ(ClosestName("xyz", {"rate_hz"}), "");
  EXPECT_EQ(DidYouMean("rate_hz", {"rate_hz"}), "");
}

}  // namespace
}  // namespace epc
