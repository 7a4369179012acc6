// File names that are not UTF-8 (issue 29 item 9): a Linux path is any byte string, a JSON string
// is Unicode. PathForJson writes every name as valid UTF-8, reversibly; the CLI's JSON outputs
// (summary.json, export.json) and its database files take such names without an error.
#include "epc/io/path_for_json.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>
#include <string>

namespace epc {
namespace {

namespace fs = std::filesystem;

// Dumping and parsing it as nlohmann::json gives it back: it is valid UTF-8.
std::string ThroughJson(const std::string& text) {
  return nlohmann::json::parse(nlohmann::json(text).dump()).get<std::string>();
}

TEST(PathForJson, ValidUtf8WithoutABackslashIsUnchanged) {
  for (const std::string name :
       {"", "out/pendulum_swing", "caf\xc3\xa9", "\xe6\x97\xa5\xe6\x9c\xac",
        "\xf0\x9f\x9a\x81 drone", "a b\tc\"d'e"}) {
    EXPECT_EQ(PathForJson(name), name);
  }
}

TEST(PathForJson, EveryOtherByteIsEscapedAndTheBackslashDoubled) {
  EXPECT_EQ(PathForJson("o\xff"), "o\\xff");
  EXPECT_EQ(PathForJson("a\\xff"), "a\\\\xff");                        // the text, not the byte
  EXPECT_EQ(PathForJson("\xc3"), "\\xc3");                             // a sequence cut short
  EXPECT_EQ(PathForJson("\xc0\xaf"), "\\xc0\\xaf");                    // an overlong '/'
  EXPECT_EQ(PathForJson("\xed\xa0\x80"), "\\xed\\xa0\\x80");           // a surrogate
  EXPECT_EQ(PathForJson("\xf4\x90\x80\x80"), "\\xf4\\x90\\x80\\x80");  // above U+10FFFF
  EXPECT_EQ(PathForJson("\xe9t\xc3\xa9"), "\\xe9t\xc3\xa9");           // Latin-1 beside UTF-8
}

TEST(PathForJson, IsReversibleAndValidForEveryByteString) {
  for (int b = 0; b < 256; ++b) {
    const std::string one(1, static_cast<char>(b));
    EXPECT_EQ(PathFromJson(ThroughJson(PathForJson(one))), one) << b;
  }
  std::mt19937_64 random(29);
  std::uniform_int_distribution<int> byte(0, 255), length(0, 24);
  for (int trial = 0; trial < 20000; ++trial) {
    std::string s(static_cast<std::size_t>(length(random)), '\0');
    for (char& c : s) c = static_cast<char>(byte(random));
    const std::string text = PathForJson(s);
    ASSERT_NO_THROW(ThroughJson(text)) << trial;
    ASSERT_EQ(PathFromJson(text), s) << trial;
  }
}

TEST(PathForJson, TextItCannotHaveWrittenIsRefused) {
  for (const std::string text : {"a\\", "a\\x", "a\\xf", "a\\xg0", "a\\n", "\\u00ff"}) {
    EXPECT_THROW(PathFromJson(text), std::invalid_argument) << text;
  }
}

// --- Through the binary ---------------------------------------------------------------------

const std::string kEpc = std::string(EPC_BINARY_DIR) + "/bin/epc";
// A folder and a scenario whose names hold the byte 0xff (a Latin-1 'y' with diaeresis).
const std::string kLatin1 = "\xff";

std::string Quote(const fs::path& p) {
  std::string quoted = "'";  // appended, not "'" + ...: GCC 12 warns on that (-Wrestrict)
  quoted += p.string();
  quoted += "'";
  return quoted;
}

int Shell(const std::string& command, const fs::path& log) {
  const int status = std::system((command + " > " + Quote(log) + " 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string Contents(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

nlohmann::json ParseFile(const fs::path& p) { return nlohmann::json::parse(Contents(p)); }

fs::path FreshFolder(const std::string& test) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "io_tests" / (test + kLatin1);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(NonUtf8Names, RunWritesSummaryAndDatabaseIntoSuchAFolder) {
  const fs::path dir = FreshFolder("run");
  // The scenario's name must match its file's: both hold the byte.
  const std::string name = "pendulum" + kLatin1;
  std::string text = Contents(fs::path(EPC_SOURCE_DIR) / "scenarios" / "pendulum_swing.yaml");
  const std::string first_line = "name: pendulum_swing";
  ASSERT_EQ(text.rfind(first_line, 0), 0u);
  text.replace(0, first_line.size(), "name: \"" + name + "\"");
  const fs::path scenario = dir / (name + ".yaml");
  std::ofstream(scenario) << text;
  const fs::path out = dir / ("out" + kLatin1);
  ASSERT_EQ(Shell(kEpc + " run " + Quote(scenario) + " --quiet --set duration_s=0.3 --out " +
                      Quote(out) + " --db-out " + Quote(dir / ("db" + kLatin1 + ".json")),
                  dir / "run.log"),
            0)
      << Contents(dir / "run.log");
  const nlohmann::json summary = ParseFile(out / "summary.json");
  EXPECT_EQ(summary.at("scenario").get<std::string>(), "pendulum\\xff");
  EXPECT_EQ(PathFromJson(summary.at("scenario").get<std::string>()), name);
  EXPECT_TRUE(fs::is_regular_file(dir / ("db" + kLatin1 + ".json")));
}

TEST(NonUtf8Names, ExplicitBuildAndExportTakeSuchNames) {
  const fs::path dir = FreshFolder("export");
  const fs::path problem = dir / ("problem" + kLatin1 + ".yaml");
  fs::copy_file(fs::path(EPC_SOURCE_DIR) / "examples" / "user_problem" / "double_integrator.yaml",
                problem);
  const fs::path db = dir / ("db" + kLatin1 + ".json");
  const std::string small = " --set settings.build.consecutive_covered=300";
  ASSERT_EQ(Shell(kEpc + " explicit-build " + Quote(problem) + " --out " + Quote(db) + small,
                  dir / "build.log"),
            0)
      << Contents(dir / "build.log");
  const fs::path mcu = dir / ("mcu" + kLatin1);
  ASSERT_EQ(Shell(kEpc + " explicit-export " + Quote(db) + " --scenario " + Quote(problem) +
                      " --out " + Quote(mcu),
                  dir / "export.log"),
            0)
      << Contents(dir / "export.log");
  const nlohmann::json exported = ParseFile(mcu / "export.json");
  EXPECT_EQ(PathFromJson(exported.at("database").get<std::string>()), db.string());
  EXPECT_EQ(PathFromJson(exported.at("problem").get<std::string>()), problem.string());
  EXPECT_TRUE(fs::is_regular_file(mcu / "epc_database.c"));
}

}  // namespace
}  // namespace epc
