// Hostile EPC database files (issue 13, items 2 and 5): deep nesting, endless or huge files,
// non-integer or out-of-range integers, negative or huge hit counts. Each is refused with a
// message naming the file and the field, and leaves the database as it was.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cinttypes>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "epc/controllers/epc/epc.hpp"
#include "epc/mpc/standard_problems.hpp"

namespace epc {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

EpcSetup AttitudeSetup() {
  const StandardMpc s = MakeStandardMpc("attitude", 15, true);
  return EpcSetup{s.name, s.problem, s.model, s.x_nominal, s.u_nominal};
}

EpcSettings Deterministic() {
  EpcSettings s;
  s.worker.mode = WorkerMode::kDeterministic;
  return s;
}

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "/epc_hardening_" + std::to_string(::getpid()) + "_" + name;
}

std::string ReadAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

void WriteAll(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

// FNV-1a 64 of payload.dump(), as the writer seals a file.
void Reseal(json* file) {
  std::uint64_t hash = 1469598103934665603ull;
  for (const unsigned char ch : (*file)["payload"].dump()) {
    hash ^= ch;
    hash *= 1099511628211ull;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "fnv1a64:%016" PRIx64, hash);
  (*file)["checksum"] = buf;
}

class EpcDatabaseFileHardening : public ::testing::Test {
 protected:
  void SetUp() override {
    Epc source(setup_, Deterministic());
    source.InsertActiveSet(std::vector<int>{}, 1.0);
    source.InsertActiveSet(std::vector<int>{0}, 2.0);
    source.SaveDatabase(good_);
    good_file_ = json::parse(ReadAll(good_));
    ASSERT_EQ(good_file_["payload"]["elements"].size(), 2u);
    target_.InsertActiveSet(std::vector<int>{}, 0.0);
  }
  void TearDown() override {
    fs::remove(good_);
    fs::remove(bad_);
  }

  // Loads `text` into target_ and returns the refusal's message ("" if it loaded).
  std::string Refusal(const std::string& path) {
    const int before = target_.database().size();
    try {
      target_.LoadDatabase(path);
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(target_.database().size(), before) << "a refused file changed the database";
      return e.what();
    }
    return "";
  }
  std::string RefusalOfText(const std::string& text) {
    WriteAll(bad_, text);
    return Refusal(bad_);
  }
  // The good file with `edit` applied to it, resealed unless `reseal` is false.
  std::string RefusalOfEdit(const std::function<void(json&)>& edit, bool reseal = true) {
    json file = good_file_;
    edit(file);
    if (reseal) Reseal(&file);
    return RefusalOfText(file.dump(1));
  }

  const EpcSetup setup_ = AttitudeSetup();
  Epc target_{setup_, Deterministic()};
  const std::string good_ = TempPath("good.json"), bad_ = TempPath("bad.json");
  json good_file_;
};

#define EXPECT_CONTAINS(haystack, needle)                                       \
  do {                                                                          \
    const std::string h_ = (haystack);                                          \
    EXPECT_NE(h_.find(needle), std::string::npos) << "message: '" << h_ << "'"; \
  } while (0)

TEST_F(EpcDatabaseFileHardening, DeeplyNestedJsonIsRefusedWithoutRecursing) {
  // Before: payload.dump() recursed 100,000 levels deep (stack overflow, segfault).
  const int depth = 100000;
  const std::string text = R"({"format": "epc-experience-database", "version": 1, )"
                           R"("checksum": "fnv1a64:0000000000000000", "payload": {"x": )" +
                           std::string(depth, '[') + std::string(depth, ']') + "}}";
  const std::string msg = RefusalOfText(text);
  EXPECT_CONTAINS(msg, "database file " + bad_ + " refused: nested deeper than 16 levels");
  // Brackets inside strings are not nesting.
  EXPECT_CONTAINS(
      RefusalOfEdit([](json& f) { f["payload"]["model"]["name"] = std::string(100, '[') + "}}}"; }),
      "model mismatch");
}

TEST_F(EpcDatabaseFileHardening, EndlessAndHugeFilesAreRefusedByTheirSize) {
  // Before: /dev/zero was read until the memory ran out.
  EXPECT_CONTAINS(Refusal("/dev/zero"),
                  "database file /dev/zero refused: larger than the limit of 64 MiB");
  { std::ofstream f(bad_); }
  fs::resize_file(bad_, std::uintmax_t{65} << 20);  // sparse, never read
  EXPECT_CONTAINS(Refusal(bad_), "refused: larger than the limit of 64 MiB (67108864 bytes)");
}

TEST_F(EpcDatabaseFileHardening, TheVersionMustBeAnIntegerInRange) {
  // Before: 1.5 was read as 1 (and loaded); 1e20 was an undefined conversion.
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["version"] = 1.5; }, false),
                  "refused: version: expected an integer, got 1.5");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["version"] = 1e20; }, false),
                  "refused: version: expected an integer, got 1e+20");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["version"] = "1"; }, false),
                  "refused: version: expected an integer, got \"1\"");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["version"] = 1ull << 63; }, false),
                  "refused: version: expected an integer in [-2147483648, 2147483647]");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["version"] = 2; }, false),
                  "file version 2, this build reads version 1");
}

TEST_F(EpcDatabaseFileHardening, HeaderIntegersMustBeIntegersInRange) {
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["horizon"] = 1e20; }),
                  "payload.horizon: expected an integer, got 1e+20");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["horizon"] = 15.0; }),
                  "payload.horizon: expected an integer, got 15.0");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["horizon"] = -15; }),
                  "payload.horizon: expected an integer in [1, 2147483647], got -15");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["model"]["state_size"] = 6.5; }),
                  "payload.model.state_size: expected an integer, got 6.5");
  EXPECT_CONTAINS(
      RefusalOfEdit([](json& f) { f["payload"]["constraints"]["bounded_states"][0] = 0.5; }),
      "payload.constraints.bounded_states[0]: expected an integer, got 0.5");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["constraints"]["rows"] = 1e300; }),
                  "payload.constraints.rows: expected an integer, got 1e+300");
}

TEST_F(EpcDatabaseFileHardening, ElementFieldsMustBeIntegersAndFiniteNumbersInRange) {
  // Before: row 1.7 was truncated to 1; a hit count of 1e30 was an undefined conversion.
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["elements"][1]["rows"][0] = 1.7; }),
                  "payload.elements[1].rows[0]: expected an integer, got 1.7");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["elements"][0]["hits"] = 1e30; }),
                  "payload.elements[0].hits: expected an integer, got 1e+30");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["elements"][0]["hits"] = -1; }),
                  "payload.elements[0].hits: expected an integer in [0, 9223372036854775807], "
                  "got -1");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["elements"][0]["importance"] = "x"; }),
                  "payload.elements[0].importance: expected a finite number, got \"x\"");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["elements"][0].erase("created"); }),
                  "payload.elements[0].created: missing");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["elements"] = 5; }),
                  "payload.elements: expected a list, got 5");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) {
                    f["payload"]["elements"][1]["rows"] = f["payload"]["elements"][0]["rows"];
                  }),
                  "payload.elements[1] duplicates element 0");
}

TEST_F(EpcDatabaseFileHardening, TheGoodFileStillLoads) {
  target_.LoadDatabase(good_);
  EXPECT_EQ(target_.database().size(), 2);
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

TEST_F(EpcDatabaseFileHardening, AnArrayOfManyObjectsIsReadInLinearTime) {
  // 400,000 empty objects in one array (1.2 MB) took 64-135 s to refuse: the parser scanned the
  // whole array after each object. Read linearly, the refusal (the checksum, never the parse)
  // comes at once; the counting pass still refuses past the value limit.
  std::string many = R"({"format": "epc-experience-database", "version": 1, )"
                     R"("checksum": "fnv1a64:0000000000000000", "payload": {"elements": [)";
  for (int i = 0; i < 400000; ++i) many += i == 0 ? "{}" : ",{}";
  many += "]}}";
  const std::string msg = RefusalOfText(many);
  EXPECT_NE(msg, "");
  EXPECT_EQ(msg.find("not valid JSON"), std::string::npos) << msg;
  std::string too_many = R"({"payload": [)";
  for (int i = 0; i < 4'100'000; ++i) too_many += i == 0 ? "0" : ",0";
  too_many += "]}";
  EXPECT_CONTAINS(RefusalOfText(too_many), "holds more than 4000000 JSON values");
  EXPECT_CONTAINS(RefusalOfText(R"({"payload": [1, 2)"), "not valid JSON");
}

}  // namespace
}  // namespace epc
