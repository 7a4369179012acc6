// ReadQpSequenceJson (the format of `epc qp-export`): a round trip is exact; a file past the size
// limit, or an endless one, is refused naming the file and the limit; integers must be integers
// in range and every size must match num_variables / num_rows before anything is allocated.
#include "epc/io/qp_sequence_json.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "epc/mpc/standard_problems.hpp"

namespace epc {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

#define EXPECT_CONTAINS(haystack, needle)                                       \
  do {                                                                          \
    const std::string h_ = (haystack);                                          \
    EXPECT_NE(h_.find(needle), std::string::npos) << "message: '" << h_ << "'"; \
  } while (0)

class QpSequenceJson : public ::testing::Test {
 protected:
  void SetUp() override {
    seq_ = RecordClosedLoopQps(MakeStandardMpc("pendulum", 4, true), 3);
    WriteQpSequenceJson(seq_, good_);
    std::ifstream f(good_);
    std::stringstream s;
    s << f.rdbuf();
    good_file_ = json::parse(s.str());
  }
  void TearDown() override {
    fs::remove(good_);
    fs::remove(bad_);
  }
  std::string Refusal(const std::string& path, std::size_t max_bytes = kMaxQpSequenceFileBytes) {
    try {
      ReadQpSequenceJson(path, max_bytes);
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "";
  }
  std::string RefusalOfEdit(const std::function<void(json&)>& edit) {
    json file = good_file_;
    edit(file);
    std::ofstream(bad_) << file.dump();
    return Refusal(bad_);
  }

  const std::string dir_ = ::testing::TempDir() + "/qp_sequence_" + std::to_string(::getpid());
  const std::string good_ = dir_ + "_good.json", bad_ = dir_ + "_bad.json";
  QpSequence seq_;
  json good_file_;
};

TEST_F(QpSequenceJson, ARoundTripIsExact) {
  const QpSequence back = ReadQpSequenceJson(good_);
  EXPECT_EQ(back.problem, seq_.problem);
  EXPECT_EQ(back.horizon, seq_.horizon);
  EXPECT_EQ(back.H, seq_.H);
  EXPECT_EQ(back.A, seq_.A);
  ASSERT_EQ(back.steps.size(), seq_.steps.size());
  for (std::size_t k = 0; k < back.steps.size(); ++k) {
    EXPECT_EQ(back.steps[k].h, seq_.steps[k].h);
    EXPECT_EQ(back.steps[k].solution, seq_.steps[k].solution);
    EXPECT_EQ(back.steps[k].active_set, seq_.steps[k].active_set);
    EXPECT_EQ(back.steps[k].status, seq_.steps[k].status);
  }
}

TEST_F(QpSequenceJson, EndlessAndTooLargeFilesAreRefusedNamingTheFileAndTheLimit) {
  EXPECT_EQ(Refusal("/dev/zero"),
            "/dev/zero: QP sequence file larger than the limit of 256 MiB (268435456 bytes)");
  const std::size_t size = fs::file_size(good_);
  EXPECT_EQ(Refusal(good_, size), "");
  EXPECT_EQ(Refusal(good_, size - 1), good_ + ": QP sequence file larger than the limit of " +
                                          std::to_string(size - 1) + " bytes");
}

TEST_F(QpSequenceJson, IntegersMustBeIntegersInRange) {
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["version"] = 1e20; }),
                  "'version' must be an integer");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["horizon"] = 4.5; }),
                  "'horizon' must be an integer in [1, 2147483647], got 4.5");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["horizon"] = 0; }),
                  "'horizon' must be an integer in [1, ");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["steps"][0]["iterations"] = 1e30; }),
                  "step 0: 'iterations' must be an integer");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) {
                    f["steps"][0]["active_set"] = {{{"index", 1000}, {"side", "upper"}}};
                  }),
                  "'index' must be an integer in [0, ");
}

TEST_F(QpSequenceJson, SizesAreCheckedBeforeAllocating) {
  // One row of H with 10^12 columns would be 8 TB.
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["num_variables"] = 1000000000000ll; }),
                  "'num_variables' must be an integer in [0, 2147483647]");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["num_variables"] = 2000000000; }),
                  "H: expected 2000000000 rows, got 4");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["H"][1].push_back(0.0); }),
                  "H row 1: expected 4 entries");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["steps"][2]["lb"].erase(0); }),
                  "step 2 lb: expected 4 entries, got 3");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["steps"][0]["status"] = "fine"; }),
                  "step 0: unknown status 'fine'");
  EXPECT_CONTAINS(RefusalOfEdit([](json& f) { f["steps"] = 5; }), "'steps' must be an array");
}

// The size bound `epc qp-export` judges a request by, before it records anything (issue 29
// item 10): above every file written, on each standard problem, with and without state bounds.
TEST(QpSequenceJsonBound, BoundsTheFilesWrittenAndSaturates) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "io_tests";
  fs::create_directories(dir);
  for (const std::string problem : {"pendulum", "attitude", "crazyflie-hover"}) {
    for (const bool state_bounds : {true, false}) {
      SCOPED_TRACE(problem + (state_bounds ? " with state bounds" : ""));
      const StandardMpc mpc = MakeStandardMpc(problem, 12, state_bounds);
      const QpSequence seq = RecordClosedLoopQps(mpc, 25);
      const fs::path path = dir / "qp_bound.json";
      WriteQpSequenceJson(seq, path.string());
      const auto bytes = static_cast<std::uint64_t>(fs::file_size(path));
      const std::uint64_t bound = QpSequenceJsonBytesBound(
          mpc.problem.state_size, seq.H.rows(), seq.A.rows(), static_cast<long>(seq.steps.size()));
      EXPECT_GE(bound, bytes);
      EXPECT_LT(bound, 8 * bytes);  // a bound, not a refusal of every request
    }
  }
  constexpr long kHuge = std::numeric_limits<long>::max();
  EXPECT_EQ(QpSequenceJsonBytesBound(12, kHuge, kHuge, kHuge),
            std::numeric_limits<std::uint64_t>::max());
  EXPECT_EQ(QpSequenceJsonBytesBound(12, 800, 2400, kHuge),
            std::numeric_limits<std::uint64_t>::max());
}

TEST(QpSequenceJsonBound, QpExportRefusesARequestPastTheLimitBeforeRunning) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "io_tests";
  fs::create_directories(dir);
  const fs::path out = dir / "qp_export_too_large.json", log = dir / "qp_export_too_large.log";
  fs::remove(out);
  std::string cmd = "'";  // appended, not "'" + ...: GCC 12 warns on that (-Wrestrict)
  cmd += std::string(EPC_BINARY_DIR) + "/bin/epc' qp-export --horizon 200 --steps 1000000 --out '" +
         out.string() + "' > '" + log.string() + "' 2>&1";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1);
  std::ifstream in(log);
  const std::string message((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_CONTAINS(message, "--steps 1000000 at --horizon 200");
  EXPECT_CONTAINS(message, "more than the limit of 256 MiB");
  EXPECT_CONTAINS(message, "ask for at most ");
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace epc
