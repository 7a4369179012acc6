#pragma once
/// @file
/// The replay files of the microcontroller check (Sect. 6.2's explicit law on the target): the
/// host's record of each query (`replay_host.bin`, written by `epc explicit-export --replay-s`)
/// and the firmware's answers to the same queries (`replay_out.bin`, written by
/// embedded/firmware/replay_main.c under QEMU), both little-endian binary:
///
///     replay_host.bin: u32 magic "EPCH", u32 version, u32 m, u32 queries,
///                      f64 input_lower[m], f64 input_upper[m],
///                      queries x { i32 index, i32 candidates, f64 u[m] }
///     replay_out.bin:  u32 magic "EPCO", u32 version, u32 init_status, u32 m,
///                      u32 calibration_ticks, u32 calibration_instructions, u32 init_ticks,
///                      u32 cached,
///                      (init_status == 0 only) queries x { i32 status, i32 index,
///                      i32 candidates, u32 ticks, f32 u[m] },
///                      u32 magic "EPCE", u32 queries, u32 stack_bytes, u32 workspace_bytes
///
/// The readers check every declared size against the file's size before allocating anything
/// for it, so a 16-byte header that declares 2^32 queries is refused at once, not after a
/// gigabyte has been allocated.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace epc {

inline constexpr std::uint32_t kReplayInMagic = 0x52435045u;    // "EPCR"
inline constexpr std::uint32_t kReplayHostMagic = 0x48435045u;  // "EPCH"
inline constexpr std::uint32_t kReplayOutMagic = 0x4F435045u;   // "EPCO"
inline constexpr std::uint32_t kReplayEndMagic = 0x45435045u;   // "EPCE"
inline constexpr std::uint32_t kReplayVersion = 1u;
/// The most inputs a replay may declare (the runtime's limit is far lower).
inline constexpr std::uint32_t kReplayMaxInputs = 4096u;
/// The largest replay file read (a 3600 s replay at 1 kHz with 16 inputs is ~0.5 GB).
inline constexpr std::size_t kReplayMaxFileBytes = std::size_t{1} << 30;

/// One query as the host answered it.
struct HostReplayQuery {
  int index = -1;  ///< database entry hit, -1 for the safety law
  int candidates = 0;
  std::vector<double> u;  ///< m
};

/// replay_host.bin.
struct HostReplay {
  std::vector<double> input_lower, input_upper;  ///< m each
  std::vector<HostReplayQuery> queries;
  int input_size() const { return static_cast<int>(input_lower.size()); }
};

/// One query as the firmware answered it.
struct FirmwareReplayQuery {
  int status = 0;  ///< epc_status
  int index = -1;
  int candidates = 0;
  std::uint32_t ticks = 0;  ///< SysTick ticks of the query
  std::vector<float> u;     ///< m
};

/// replay_out.bin.
struct FirmwareReplay {
  std::uint32_t init_status = 0;  ///< epc_status of epc_init; no queries unless 0 (EPC_OK)
  int input_size = 0;
  std::uint32_t calibration_ticks = 0, calibration_instructions = 0, init_ticks = 0;
  bool cached = false;
  std::vector<FirmwareReplayQuery> queries;
  std::uint32_t trailer_queries = 0;  ///< the count the trailer states (== queries.size())
  std::uint32_t stack_bytes = 0, workspace_bytes = 0;
};

/// Parses the bytes of replay_host.bin; `name` names it in messages.
/// @throws std::runtime_error "<name> ..." for a wrong magic or version, an input count out of
///   range, or a size other than the header declares (truncated or with trailing bytes).
HostReplay ParseHostReplay(const std::string& bytes, const std::string& name);

/// Parses the bytes of replay_out.bin for the host's `expected_queries` queries of `input_size`
/// inputs (its trailer must state the same count).
/// @throws std::runtime_error "<name> ..." as ParseHostReplay, or when its input size or query
///   count differs from the host's.
FirmwareReplay ParseFirmwareReplay(const std::string& bytes, const std::string& name,
                                   int input_size, std::size_t expected_queries);

/// Reads (at most kReplayMaxFileBytes) and parses the file; messages name `path`.
HostReplay ReadHostReplay(const std::string& path);
FirmwareReplay ReadFirmwareReplay(const std::string& path, int input_size,
                                  std::size_t expected_queries);

}  // namespace epc
