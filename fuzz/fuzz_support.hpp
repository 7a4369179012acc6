#pragma once
// Shared by the fuzz targets. The readers under test take paths, so each input is written to a
// file of this process first. Table and model files carry a checksum that a mutated input never
// matches: when a reader refuses an input only for its checksum (it passed the size, nesting and
// format checks before), the target seals it as the writer would and reads it again, so that the
// fuzzer reaches the field checks behind the checksum.
#include <unistd.h>

#include <cinttypes>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <string>

namespace epc::fuzz {

/// The input as text.
inline std::string Text(const std::uint8_t* data, std::size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

/// Writes `text` to "<tmp>/epc_fuzz_<pid>_<name>" (overwritten on every call) and returns the path.
inline std::string WriteFile(const std::string& name, const std::string& text) {
  const char* dir = std::getenv("TMPDIR");
  const std::string path = std::string(dir != nullptr && *dir != '\0' ? dir : "/tmp") +
                           "/epc_fuzz_" + std::to_string(::getpid()) + "_" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
  return path;
}

/// FNV-1a 64 of `text`, the checksum of table and model files.
inline std::uint64_t Fnv1a64(const std::string& text) {
  std::uint64_t hash = 1469598103934665603ull;
  for (const unsigned char ch : text) {
    hash ^= ch;
    hash *= 1099511628211ull;
  }
  return hash;
}

/// "<prefix><16 hex digits>" of Fnv1a64(text).
inline std::string Checksum(const std::string& prefix, const std::string& text) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%016" PRIx64, Fnv1a64(text));
  return prefix + buf;
}

inline bool Contains(const std::string& haystack, const char* needle) {
  return haystack.find(needle) != std::string::npos;
}

/// Runs `read`: "" when it succeeds, else the message of the std::invalid_argument or
/// std::runtime_error it threw (a refusal). Anything else escapes: a finding.
template <class Read>
std::string Refusal(Read&& read) {
  try {
    read();
    return "";
  } catch (const std::invalid_argument& e) {
    return e.what();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
}

/// A property the code promises was broken: report it as a crash, with the input kept by libFuzzer.
[[noreturn]] inline void Violated(const std::string& what) {
  std::fprintf(stderr, "fuzz: property violated: %s\n", what.c_str());
  std::abort();
}

}  // namespace epc::fuzz
