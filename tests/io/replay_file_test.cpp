// The replay files of `epc explicit-replay-check` (io/replay_file.hpp): a file as the writers
// make it is read back field for field, and every declared size is checked against the file's
// size before anything is allocated for it (a 16-byte header declaring 2^32 - 1 queries used to
// allocate gigabytes before finding the file truncated).
#include "epc/io/replay_file.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>

#include "epc/io/section_sizes.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

template <class T>
void Put(std::string* s, T v) {
  char b[sizeof v];
  std::memcpy(b, &v, sizeof v);
  s->append(b, sizeof v);
}

// A host replay of `queries` queries of two inputs (as `explicit-export --replay-s` writes it).
std::string HostBytes(std::uint32_t queries, std::uint32_t declared) {
  std::string s;
  for (std::uint32_t v : {kReplayHostMagic, kReplayVersion, 2u, declared}) Put(&s, v);
  for (double v : {-1.0, -2.0, 1.0, 2.0}) Put(&s, v);
  for (std::uint32_t k = 0; k < queries; ++k) {
    Put(&s, static_cast<std::int32_t>(k));
    Put(&s, static_cast<std::int32_t>(3 + k));
    Put(&s, 0.25 * k);
    Put(&s, -0.5 * k);
  }
  return s;
}

// The firmware's answers to them (embedded/firmware/replay_main.c).
std::string FirmwareBytes(std::uint32_t queries, std::uint32_t trailer_queries) {
  std::string s;
  for (std::uint32_t v : {kReplayOutMagic, kReplayVersion, 0u, 2u, 100u, 50u, 7000u, 1u}) {
    Put(&s, v);
  }
  for (std::uint32_t k = 0; k < queries; ++k) {
    Put(&s, static_cast<std::int32_t>(0));
    Put(&s, static_cast<std::int32_t>(k));
    Put(&s, static_cast<std::int32_t>(3 + k));
    Put(&s, 40u + k);
    Put(&s, 0.25f * static_cast<float>(k));
    Put(&s, -0.5f * static_cast<float>(k));
  }
  for (std::uint32_t v : {kReplayEndMagic, trailer_queries, 512u, 2048u}) Put(&s, v);
  return s;
}

std::string HostRefusal(const std::string& bytes) {
  try {
    ParseHostReplay(bytes, "replay_host.bin");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "accepted";
}

std::string FirmwareRefusal(const std::string& bytes, int m, std::size_t queries) {
  try {
    ParseFirmwareReplay(bytes, "replay_out.bin", m, queries);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "accepted";
}

TEST(ReplayFile, FilesAsWrittenAreReadFieldForField) {
  const HostReplay host = ParseHostReplay(HostBytes(3, 3), "replay_host.bin");
  ASSERT_EQ(host.input_size(), 2);
  EXPECT_EQ(host.input_lower, (std::vector<double>{-1.0, -2.0}));
  EXPECT_EQ(host.input_upper, (std::vector<double>{1.0, 2.0}));
  ASSERT_EQ(host.queries.size(), 3u);
  EXPECT_EQ(host.queries[2].index, 2);
  EXPECT_EQ(host.queries[2].candidates, 5);
  EXPECT_EQ(host.queries[2].u, (std::vector<double>{0.5, -1.0}));
  const FirmwareReplay fw = ParseFirmwareReplay(FirmwareBytes(3, 3), "replay_out.bin", 2, 3);
  EXPECT_EQ(fw.init_status, 0u);
  EXPECT_EQ(fw.calibration_ticks, 100u);
  EXPECT_EQ(fw.calibration_instructions, 50u);
  EXPECT_EQ(fw.init_ticks, 7000u);
  EXPECT_TRUE(fw.cached);
  ASSERT_EQ(fw.queries.size(), 3u);
  EXPECT_EQ(fw.queries[1].ticks, 41u);
  EXPECT_EQ(fw.queries[2].u, (std::vector<float>{0.5f, -1.0f}));
  EXPECT_EQ(fw.stack_bytes, 512u);
  EXPECT_EQ(fw.workspace_bytes, 2048u);
}

TEST(ReplayFile, AHugeDeclaredCountIsRefusedFromTheFileSizeBeforeAllocating) {
  const std::string header = HostBytes(0, 0xFFFFFFFFu);
  std::string refusal;
  long allocations = 0;
  {
    testing::AllocationCounter counter;
    refusal = HostRefusal(header);
    allocations = counter.Stop();
  }
  EXPECT_NE(refusal.find("declares 4294967295 queries of 24 bytes but holds 0 bytes"),
            std::string::npos)
      << refusal;
  // The message and its exception only, never the declared queries (2^32 x 24 bytes).
  if (testing::AllocationCountingAvailable()) {
    EXPECT_LT(allocations, 20);
  }
  std::string only_header;
  for (std::uint32_t v : {kReplayHostMagic, kReplayVersion, 0xFFFFFFFFu, 0xFFFFFFFFu}) {
    Put(&only_header, v);
  }
  EXPECT_NE(HostRefusal(only_header).find("declares 4294967295 inputs"), std::string::npos);
}

TEST(ReplayFile, TruncatedPaddedOrForeignFilesAreRefusedNamingTheFile) {
  const std::string good = HostBytes(3, 3);
  EXPECT_NE(HostRefusal(good.substr(0, good.size() - 1)).find("replay_host.bin declares 3"),
            std::string::npos);
  EXPECT_NE(HostRefusal(good + "x").find("holds 73 bytes"), std::string::npos)
      << HostRefusal(good + "x");
  EXPECT_NE(HostRefusal(good.substr(0, 10)).find("is truncated"), std::string::npos);
  EXPECT_NE(HostRefusal(good.substr(0, 20)).find("is truncated"), std::string::npos);
  std::string other = good;
  other[0] = 'X';
  EXPECT_NE(HostRefusal(other).find("is not a host replay file"), std::string::npos);
  other = good;
  other[4] = 9;
  EXPECT_NE(HostRefusal(other).find("has version 9, expected 1"), std::string::npos);

  const std::string fw = FirmwareBytes(3, 3);
  EXPECT_EQ(FirmwareRefusal(fw, 2, 3), "accepted");
  EXPECT_NE(FirmwareRefusal(fw, 2, 4).find("declares 4 queries"), std::string::npos);
  EXPECT_NE(FirmwareRefusal(fw, 3, 3).find("has 2 inputs, the host replay 3"), std::string::npos);
  EXPECT_NE(FirmwareRefusal(FirmwareBytes(3, 2), 2, 3).find("states 2 queries in its trailer"),
            std::string::npos);
  std::string no_trailer = fw;
  no_trailer[no_trailer.size() - 16] = 'X';
  EXPECT_NE(FirmwareRefusal(no_trailer, 2, 3).find("has no trailer"), std::string::npos);
  // A failed epc_init ends the file after its header: read, with no queries.
  std::string failed = fw.substr(0, 32);
  failed[8] = 3;
  const FirmwareReplay r = ParseFirmwareReplay(failed, "replay_out.bin", 2, 3);
  EXPECT_EQ(r.init_status, 3u);
  EXPECT_TRUE(r.queries.empty());
}

TEST(ReplayFile, ReadingNamesThePathAndAMissingSizeReportIsNotANumber) {
  EXPECT_THROW(ReadHostReplay("/nonexistent/replay_host.bin"), std::runtime_error);
  EXPECT_FALSE(ReadSectionSizes("/nonexistent/size_firmware.txt").has_value());
}

}  // namespace
}  // namespace epc
