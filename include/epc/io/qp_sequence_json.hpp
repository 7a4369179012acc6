#pragma once
/// @file
/// JSON form of a closed-loop QP sequence (`epc qp-export`), so any other QP solver can be run
/// on exactly the QPs our controllers meet. The format is documented in README.md
/// ("QP export format"); `version` changes whenever a key changes meaning.

#include <cstddef>
#include <cstdint>
#include <string>

#include "epc/mpc/closed_loop_qps.hpp"

namespace epc {

/// Current version of the QP export format.
inline constexpr int kQpSequenceFormatVersion = 1;

/// Bounds at or beyond this magnitude mean "no bound" in the file (JSON has no infinity).
inline constexpr double kQpExportInfinity = 1e30;

/// Writes `seq` to `path` atomically.
/// @throws std::runtime_error if the file cannot be written.
void WriteQpSequenceJson(const QpSequence& seq, const std::string& path);

/// Largest file ReadQpSequenceJson reads by default, 256 MiB: `epc qp-export --problem
/// crazyflie-hover --horizon 200` writes about 100 KB per step, so about 2600 steps.
inline constexpr std::size_t kMaxQpSequenceFileBytes = std::size_t{256} << 20;

/// An upper bound of the bytes WriteQpSequenceJson writes for `steps` QPs of `num_states`
/// states, `num_variables` variables and `num_rows` state rows: 24 bytes a number (17
/// significant digits, sign, point, exponent and comma), 32 an active-set entry (at most one per
/// row and variable), 128 the keys of a step, H and A as dense. Computed without overflow for any
/// sizes (saturating at UINT64_MAX), so that a request is judged before anything is allocated.
std::uint64_t QpSequenceJsonBytesBound(long num_states, long num_variables, long num_rows,
                                       long steps);

/// Reads a file written by WriteQpSequenceJson, of at most `max_bytes` (a larger file, or an
/// endless one such as /dev/zero, is refused before it is read). Every size is checked against
/// `num_variables` and `num_rows`, every integer must be an integer in range.
/// @throws std::runtime_error naming the file and the limit, or the missing or malformed key.
QpSequence ReadQpSequenceJson(const std::string& path,
                              std::size_t max_bytes = kMaxQpSequenceFileBytes);

}  // namespace epc
