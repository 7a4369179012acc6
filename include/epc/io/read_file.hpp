#pragma once
/// @file
/// Reading a whole input file with a size limit, so that a huge file or an endless device
/// (`/dev/zero`, a pipe that never ends) is refused promptly instead of filling the memory.

#include <cstddef>
#include <stdexcept>
#include <string>

namespace epc {

/// Thrown by ReadFileBounded when the file holds more than the limit; what() is
/// "larger than the limit of <n> bytes" (the caller names the file).
class FileTooLargeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Returns the contents of `path`, reading at most `max_bytes` + 1 bytes. A regular file larger
/// than the limit is refused from its size, before reading.
/// @param what names the file in messages, e.g. "database file".
/// @throws FileTooLargeError if the file holds more than `max_bytes` bytes.
/// @throws std::runtime_error "cannot open <what> <path>: <reason>" or "cannot read ..." (a
///   directory, an I/O error).
std::string ReadFileBounded(const std::string& path, std::size_t max_bytes,
                            const std::string& what);

/// "64 MiB (67108864 bytes)": a limit for messages.
std::string DescribeByteLimit(std::size_t bytes);

}  // namespace epc
