// Hostile NPE table files (issue 13, items 2 and 5), read by the same table-file reader as the EPC
// database: deep nesting, endless files, non-integer or out-of-range integers, negative or huge
// hit counts and duplicate elements are refused, naming the file and the field, and leave the
// table as it was.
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
#include <vector>

#include "epc/controllers/npe/npe.hpp"
#include "epc/models/quadrotor.hpp"
#include "epc/nlp/quadrotor_nlp.hpp"

namespace epc {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

constexpr int kN = 10;

std::unique_ptr<Npe<Quadrotor>> MakeNpe() {
  const QuadrotorParameters params = QuadrotorParameters::Thesis790g();
  const Quadrotor model(params);
  NpeSettings settings;
  settings.worker.mode = WorkerMode::kDeterministic;
  settings.reserve_steps = 10;
  const Eigen::VectorXd u_hover = model.HoverInput();
  return std::make_unique<Npe<Quadrotor>>(model, MakeQuadrotorNlpProblem(params, kN, 0.02),
                                          u_hover, Eigen::VectorXd::Zero(12), u_hover, settings);
}

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "/npe_hardening_" + std::to_string(::getpid()) + "_" + name;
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

#define EXPECT_CONTAINS(haystack, needle)                                          \
  do {                                                                            \
    const std::string h_ = (haystack);                                            \
    EXPECT_NE(h_.find(needle), std::string::npos) << "message: '" << h_ << "'"; \
  } while (0)

class NpeTableFileHardening : public ::testing::Test {
 protected:
  void SetUp() override {
    // A table with one element at hover (no active constraints), written by the controller's own
    // SaveTable around a hand-made element.
    npe_->SaveTable(good_);
    good_file_ = json::parse(ReadAll(good_));
    const Eigen::VectorXd hover = Quadrotor(QuadrotorParameters::Thesis790g()).HoverInput();
    std::vector<double> u;
    for (int k = 0; k < kN; ++k) u.insert(u.end(), hover.data(), hover.data() + hover.size());
    good_file_["payload"]["elements"] = json::array(
        {{{"x_nominal", std::vector<double>(12, 0.0)},
          {"u_nominal", u},
          {"rows", json::array()},
          {"importance", 1.0},
          {"created", 0.5},
          {"hits", 3}}});
    Reseal(&good_file_);
    WriteAll(good_, good_file_.dump(1));
  }
  void TearDown() override {
    fs::remove(good_);
    fs::remove(bad_);
  }

  std::string Refusal(const std::string& path) {
    const int before = npe_->table().size();
    try {
      npe_->LoadTable(path);
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(npe_->table().size(), before) << "a refused file changed the table";
      return e.what();
    }
    return "";
  }
  std::string RefusalOfEdit(const std::function<void(json&)>& edit, bool reseal = true) {
    json file = good_file_;
    edit(file);
    if (reseal) Reseal(&file);
    WriteAll(bad_, file.dump(1));
    return Refusal(bad_);
  }

  std::unique_ptr<Npe<Quadrotor>> npe_ = MakeNpe();
  const std::string good_ = TempPath("good.json"), bad_ = TempPath("bad.json");
  json good_file_;
};

TEST_F(NpeTableFileHardening, TheHandMadeTableLoads) {
  npe_->LoadTable(good_);
  ASSERT_EQ(npe_->table().size(), 1);
  EXPECT_EQ(npe_->table().at(0).hits, 3);
}

TEST_F(NpeTableFileHardening, DeeplyNestedJsonAndEndlessFilesAreRefused) {
  const int depth = 100000;
  WriteAll(bad_, R"({"format": "epc-npe-table", "version": 1, "checksum": "x", "payload": [)" +
                     std::string(depth, '[') + std::string(depth, ']') + "]}");
  EXPECT_CONTAINS(Refusal(bad_), "NPE table file " + bad_ + " refused: nested deeper than 16 levels");
  EXPECT_CONTAINS(Refusal("/dev/zero"),
                  "NPE table file /dev/zero refused: larger than the limit of 64 MiB");
}

TEST_F(NpeTableFileHardening, IntegersMustBeIntegersInRange) {
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["version"] = 1.5; }, false),
                  "refused: version: expected an integer, got 1.5");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["horizon"] = 1e20; }),
                  "payload.horizon: expected an integer, got 1e+20");
  // Before: a hit count of 1e30 was an undefined float-to-integer conversion.
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["elements"][0]["hits"] = 1e30; }),
                  "payload.elements[0].hits: expected an integer, got 1e+30");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["elements"][0]["rows"] = json::array({1.7}); }),
                  "payload.elements[0].rows[0]: expected an integer, got 1.7");
  EXPECT_CONTAINS(
      RefusalOfEdit([](json& f) { f["payload"]["elements"][0]["x_nominal"][3] = "fast"; }),
      "payload.elements[0].x_nominal[3]: expected a finite number, got \"fast\"");
}

TEST_F(NpeTableFileHardening, NegativeHitCountsAndDuplicateElementsAreRefusedAsByEpc) {
  // Before: both loaded.
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["payload"]["elements"][0]["hits"] = -1; }),
                  "payload.elements[0].hits: expected an integer in [0, 9223372036854775807], "
                  "got -1");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) {
                    f["payload"]["elements"].push_back(f["payload"]["elements"][0]);
                  }),
                  "payload.elements[1] duplicates element 0");
}

}  // namespace
}  // namespace epc
