// Hostile learner model files (issue 13, item 11 and the fuzz targets of fuzz/): a file larger
// than kMaxLearnerModelBytes or an endless one is refused from its size, deep nesting before
// anything recurses, integers must be integers in range (a float-to-int conversion of 1e20 is
// undefined), and no size is allocated that the file does not hold.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "epc/learning/issgpr.hpp"
#include "epc/learning/lwpr.hpp"

namespace epc {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

#define EXPECT_CONTAINS(haystack, needle)                                       \
  do {                                                                          \
    const std::string h_ = (haystack);                                          \
    EXPECT_NE(h_.find(needle), std::string::npos) << "message: '" << h_ << "'"; \
  } while (0)

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "/model_hardening_" + std::to_string(::getpid()) + "_" + name;
}

// Seals `file` as the writer does: FNV-1a 64 of payload.dump() in 16 hex digits.
std::string Sealed(json file) {
  std::uint64_t hash = 1469598103934665603ull;
  for (const unsigned char ch : file["payload"].dump()) {
    hash ^= ch;
    hash *= 1099511628211ull;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%016" PRIx64, hash);
  file["checksum"] = buf;
  return file.dump();
}

template <class Learner>
std::string Refusal(const std::string& text) {
  try {
    Learner::FromJson(text);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

template <class Learner>
std::string RefusalOfEdit(const Learner& model, const std::function<void(json&)>& edit) {
  json file = json::parse(model.ToJson());
  edit(file);
  return Refusal<Learner>(Sealed(file));
}

Lwpr TrainedLwpr() {
  Lwpr model(2, 1);
  for (int k = 0; k < 100; ++k) {
    const Eigen::Vector2d z(std::sin(0.1 * k), std::cos(0.07 * k));
    model.Update(z, Eigen::VectorXd::Constant(1, z(0) * z(1)));
  }
  return model;
}

Issgpr SmallIssgpr() {
  IssgprSettings s;
  s.num_frequencies = 3;
  Issgpr model(2, 1, s);
  model.Update(Eigen::Vector2d(0.1, 0.2), Eigen::VectorXd::Constant(1, 0.3));
  return model;
}

TEST(LearnerModelFiles, EndlessAndHugeFilesAreRefusedNamingTheFileAndTheLimit) {
  const std::string limit = "larger than the limit of 128 MiB (134217728 bytes)";
  try {
    Lwpr::Load("/dev/zero");
    ADD_FAILURE() << "/dev/zero loaded";
  } catch (const std::runtime_error& e) {
    EXPECT_CONTAINS(e.what(), "Lwpr::Load('/dev/zero')");
    EXPECT_CONTAINS(e.what(), limit);
  }
  // A sparse file one byte past the limit: refused from its size, before reading.
  const std::string huge = TempPath("huge.json");
  { std::ofstream f(huge, std::ios::binary); }
  fs::resize_file(huge, kMaxLearnerModelBytes + 1);
  try {
    Issgpr::Load(huge);
    ADD_FAILURE() << "a file past the limit loaded";
  } catch (const std::runtime_error& e) {
    EXPECT_CONTAINS(e.what(), "Issgpr::Load('" + huge + "')");
    EXPECT_CONTAINS(e.what(), limit);
  }
  fs::remove(huge);
  // A file of exactly the documented size limit passes the size check (then fails to parse).
  EXPECT_EQ(kMaxLearnerModelBytes, std::size_t{128} << 20);
}

TEST(LearnerModelFiles, DeepNestingIsRefusedBeforeAnythingRecurses) {
  const std::string deep = std::string(200000, '[') + std::string(200000, ']');
  EXPECT_CONTAINS(Refusal<Lwpr>(deep), "nested deeper than 16 levels");
  json file = json::parse(TrainedLwpr().ToJson());
  file["payload"]["extra"] = json::parse(std::string(20, '[') + std::string(20, ']'));
  EXPECT_CONTAINS(Refusal<Lwpr>(Sealed(file)), "nested deeper than 16 levels");
}

TEST(LearnerModelFiles, IntegersMustBeIntegersInRange) {
  const Lwpr lwpr = TrainedLwpr();
  EXPECT_CONTAINS(RefusalOfEdit(lwpr, [](json& f) { f["payload"]["num_inputs"] = 1.5; }),
                  "field 'num_inputs' must be an integer in [1, 1000], got 1.5");
  EXPECT_CONTAINS(RefusalOfEdit(lwpr, [](json& f) { f["payload"]["num_samples"] = 1e20; }),
                  "field 'num_samples' must be an integer");
  EXPECT_CONTAINS(
      RefusalOfEdit(lwpr, [](json& f) { f["payload"]["settings"]["max_receptive_fields"] = 1e30; }),
      "field 'max_receptive_fields' must be an integer");
  EXPECT_CONTAINS(
      RefusalOfEdit(lwpr, [](json& f) { f["payload"]["outputs"][0][0]["num_proj"] = 2.5; }),
      "field 'num_proj' must be an integer in [1, 2]");
  EXPECT_CONTAINS(RefusalOfEdit(lwpr, [](json& f) { f["version"] = 1.5; }),
                  "unsupported version 1.5");
  const Issgpr issgpr = SmallIssgpr();
  EXPECT_CONTAINS(RefusalOfEdit(issgpr, [](json& f) { f["payload"]["num_frequencies"] = 3.5; }),
                  "field 'num_frequencies' must be an integer in [1, 100000], got 3.5");
  EXPECT_CONTAINS(RefusalOfEdit(issgpr, [](json& f) { f["payload"]["num_samples"] = -1; }),
                  "field 'num_samples' must be an integer in [0, ");
}

TEST(LearnerModelFiles, NoSizeIsAllocatedThatTheFileDoesNotHold) {
  const Lwpr lwpr = TrainedLwpr();
  // 10^6 outputs of an LWPR would reserve receptive fields for each; the file lists one.
  EXPECT_CONTAINS(RefusalOfEdit(lwpr, [](json& f) { f["payload"]["num_outputs"] = 1000000; }),
                  "expected 1000000 outputs");
  EXPECT_CONTAINS(RefusalOfEdit(lwpr, [](json& f) { f["payload"]["num_inputs"] = 1000000; }),
                  "must be an integer in [1, 1000]");
  // More receptive fields than the model's own limit.
  EXPECT_CONTAINS(
      RefusalOfEdit(lwpr,
                    [](json& f) {
                      f["payload"]["settings"]["max_receptive_fields"] = 1;
                      f["payload"]["outputs"][0].push_back(f["payload"]["outputs"][0][0]);
                    }),
      "more than max_receptive_fields = 1");
  // A matrix whose rows x cols overflows 64 bits, or does not match its data.
  const Issgpr issgpr = SmallIssgpr();
  EXPECT_CONTAINS(RefusalOfEdit(issgpr,
                                [](json& f) {
                                  f["payload"]["R"]["rows"] = 4294967296ull;
                                  f["payload"]["R"]["cols"] = 4294967296ull;
                                }),
                  "R: matrix data does not match its size");
  // 10^5 frequencies need a 2e5 x 2e5 factor R: refused from the file's R, before the model
  // (which would allocate it) is built.
  EXPECT_CONTAINS(RefusalOfEdit(issgpr, [](json& f) { f["payload"]["num_frequencies"] = 100000; }),
                  "xi: expected a 100000x2 matrix, got 3x2");
}

TEST(LearnerModelFiles, WrittenModelsStillLoad) {
  const Lwpr lwpr = TrainedLwpr();
  const Lwpr lwpr_loaded = Lwpr::FromJson(lwpr.ToJson());
  EXPECT_EQ(lwpr_loaded.num_receptive_fields(), lwpr.num_receptive_fields());
  const Issgpr issgpr = SmallIssgpr();
  const Issgpr issgpr_loaded = Issgpr::FromJson(issgpr.ToJson());
  EXPECT_EQ(issgpr_loaded.num_samples(), 1);
  EXPECT_EQ(issgpr_loaded.Predict(Eigen::Vector2d(0.1, 0.2)).mean(0),
            issgpr.Predict(Eigen::Vector2d(0.1, 0.2)).mean(0));
}

// Entries of a matrix as the file stores them (column-major).
std::vector<double> Data(const json& matrix) { return matrix["data"].get<std::vector<double>>(); }

TEST(LearnerModelFiles, IssgprPivotBelowTheNoiseIsRefused) {
  // A pivot of R below sigma_n cannot come from sigma_n^2 I + Phi^T Phi; 3.7e-320 made
  // V = R^{-T} b infinite (a fuzz finding).
  const Issgpr issgpr = SmallIssgpr();
  EXPECT_CONTAINS(RefusalOfEdit(issgpr,
                                [](json& f) {
                                  f["payload"]["R"]["data"][7] = 3.678e-320;  // R(1, 1)
                                  f["payload"].erase("V");
                                }),
                  "pivot below noise_std");
}

TEST(LearnerModelFiles, IssgprSampleThatCouldOverflowIsRefusedUntouched) {
  // R(1, 4) = 1e299 is finite, but the rotations of a sample could carry it past the largest
  // double (column 4's sum of squares is beyond 1e300): the sample is refused before anything
  // changes, and the model still predicts, learns and saves.
  Issgpr small = SmallIssgpr();
  EXPECT_EQ(small.num_samples_refused(), 0);
  json file = json::parse(small.ToJson());
  file["payload"]["R"]["data"][4 * 6 + 1] = 1e299;
  Issgpr model = Issgpr::FromJson(Sealed(file));
  const json before = json::parse(model.ToJson())["payload"];
  model.Update(Eigen::Vector2d(-0.3, 0.4), Eigen::VectorXd::Constant(1, 0.5));
  EXPECT_EQ(model.num_samples_refused(), 1);
  EXPECT_EQ(model.num_samples(), 1);
  const json after = json::parse(model.ToJson())["payload"];
  for (const char* name : {"R", "V", "b"}) EXPECT_EQ(Data(before[name]), Data(after[name])) << name;
  const Issgpr reloaded = Issgpr::FromJson(model.ToJson());
  EXPECT_EQ(reloaded.num_samples(), 1);
}

TEST(LearnerModelFiles, SamplesThatOverflowTheScalingAreRefused) {
  IssgprSettings is;
  is.num_frequencies = 3;
  is.norm_out = Eigen::VectorXd::Constant(1, 1e-300);
  Issgpr issgpr(2, 1, is);
  issgpr.Update(Eigen::Vector2d(0.1, 0.2), Eigen::VectorXd::Constant(1, 1e10));
  EXPECT_EQ(issgpr.num_samples(), 0);
  EXPECT_EQ(issgpr.num_samples_refused(), 1);
  EXPECT_TRUE(issgpr.Predict(Eigen::Vector2d(0.1, 0.2)).mean.allFinite());
  LwprSettings ls;
  ls.norm_out = Eigen::VectorXd::Constant(1, 1e-300);
  Lwpr lwpr(2, 1, ls);
  lwpr.Update(Eigen::Vector2d(0.1, 0.2), Eigen::VectorXd::Constant(1, 1e10));
  EXPECT_EQ(lwpr.num_samples(), 0);
  EXPECT_EQ(lwpr.num_samples_refused(), 1);
  EXPECT_EQ(lwpr.num_receptive_fields(), 0);
}

TEST(LearnerModelFiles, LwprFieldThatOverflowsIsDroppedAndTheModelStaysFinite) {
  Lwpr trained = TrainedLwpr();
  EXPECT_EQ(trained.num_fields_dropped(), 0);
  EXPECT_EQ(trained.num_samples_refused(), 0);
  // Field 0's loadings and their sums near the largest double, over a tiny a_ss: its next update
  // divides them by a_ss and overflows (a fuzz finding: the update wrote infinities into P).
  json file = json::parse(trained.ToJson());
  json& field = file["payload"]["outputs"][0][0];
  for (const char* name : {"P", "SXs"}) {
    for (json& v : field[name]["data"]) v = 1.7e308;
  }
  for (json& v : field["a_ss"]["data"]) v = 1e-3;
  const std::vector<double> c = Data(field["c"]);
  Lwpr model = Lwpr::FromJson(Sealed(file));
  const int fields = model.num_receptive_fields();
  const Eigen::Vector2d z(c[0], c[1]);  // the field's centre (norm_in is 1): it is updated
  model.Update(z, Eigen::VectorXd::Constant(1, 0.1));
  EXPECT_EQ(model.num_fields_dropped(), 1);
  EXPECT_EQ(model.num_samples(), trained.num_samples() + 1);
  EXPECT_GE(model.num_receptive_fields(), fields - 1);
  const Lwpr reloaded = Lwpr::FromJson(model.ToJson());
  EXPECT_EQ(reloaded.num_receptive_fields(), model.num_receptive_fields());
  const LearnerPrediction p = reloaded.Predict(z);
  EXPECT_FALSE(std::isnan(p.mean(0)));
  EXPECT_FALSE(std::isnan(p.stddev(0)));
}

}  // namespace
}  // namespace epc
