#include "epc/io/read_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace epc {
namespace {

// Closes the descriptor on every path out of ReadFileBounded.
class Descriptor {
 public:
  explicit Descriptor(int fd) : fd_(fd) {}
  Descriptor(const Descriptor&) = delete;
  Descriptor& operator=(const Descriptor&) = delete;
  ~Descriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const { return fd_; }

 private:
  int fd_;
};

}  // namespace

std::string DescribeByteLimit(std::size_t bytes) {
  const std::size_t mib = std::size_t{1} << 20;
  std::string s;
  if (bytes >= mib && bytes % mib == 0) {
    s = std::to_string(bytes / mib) + " MiB (" + std::to_string(bytes) + " bytes)";
  } else {
    s = std::to_string(bytes) + " bytes";
  }
  return s;
}

std::string ReadFileBounded(const std::string& path, std::size_t max_bytes,
                            const std::string& what) {
  const std::string name = what.empty() ? path : what + " " + path;
  const Descriptor fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) throw std::runtime_error("cannot open " + name + ": " + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) {
    throw std::runtime_error("cannot read " + name + ": " + std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) throw std::runtime_error("cannot read " + name + ": it is a directory");
  const auto limit_error = [&] {
    return FileTooLargeError("larger than the limit of " + DescribeByteLimit(max_bytes));
  };
  if (S_ISREG(st.st_mode) && static_cast<unsigned long long>(st.st_size) > max_bytes) {
    throw limit_error();
  }
  // Devices and pipes have no useful size: read in chunks and stop one byte past the limit.
  std::string text;
  if (S_ISREG(st.st_mode)) text.reserve(static_cast<std::size_t>(st.st_size));
  char buffer[1 << 16];
  for (;;) {
    const std::size_t room = max_bytes - std::min(max_bytes, text.size()) + 1;
    const ssize_t got = ::read(fd.get(), buffer, std::min(sizeof(buffer), room));
    if (got < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("cannot read " + name + ": " + std::strerror(errno));
    }
    if (got == 0) break;
    text.append(buffer, static_cast<std::size_t>(got));
    if (text.size() > max_bytes) throw limit_error();
  }
  return text;
}

}  // namespace epc
