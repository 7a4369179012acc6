// libFuzzer target: the replay readers of `epc explicit-replay-check` (io/replay_file.hpp). The
// first input byte picks the file (even: replay_host.bin, odd: replay_out.bin, for the host's
// query count and input size taken from the next two bytes); the rest is its content. The seeds
// in fuzz/corpus/replay_file/ are small replays (see seed_writer.cpp). A refusal is
// std::runtime_error; anything else escaping, a crash, or a file read with other sizes than it
// declares, is a finding.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "epc/io/replay_file.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 3) return 0;
  const bool firmware = (data[0] & 1u) != 0;
  const std::size_t queries = data[1];
  const int inputs = 1 + data[2] % 8;
  const std::string bytes = epc::fuzz::Text(data + 3, size - 3);
  try {
    if (firmware) {
      const epc::FirmwareReplay r =
          epc::ParseFirmwareReplay(bytes, "replay_out.bin", inputs, queries);
      if (r.init_status == 0) {
        if (r.queries.size() != queries || r.trailer_queries != queries) {
          epc::fuzz::Violated("a firmware replay was read with another query count");
        }
        for (const epc::FirmwareReplayQuery& q : r.queries) {
          if (q.u.size() != static_cast<std::size_t>(inputs)) {
            epc::fuzz::Violated("a firmware query was read with another input size");
          }
        }
      }
    } else {
      const epc::HostReplay r = epc::ParseHostReplay(bytes, "replay_host.bin");
      const std::size_t m = r.input_lower.size();
      if (m == 0 || r.input_upper.size() != m ||
          bytes.size() != 16 + 16 * m + r.queries.size() * (8 + 8 * m)) {
        epc::fuzz::Violated("a host replay was read with other sizes than the file holds");
      }
      for (const epc::HostReplayQuery& q : r.queries) {
        if (q.u.size() != m) epc::fuzz::Violated("a host query was read with another input size");
      }
    }
  } catch (const std::runtime_error&) {
    return 0;
  }
  return 0;
}
