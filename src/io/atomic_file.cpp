#include "epc/io/atomic_file.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <streambuf>
#include <system_error>

namespace epc {
namespace {

namespace fs = std::filesystem;

std::string Reason(int error) { return std::strerror(error); }

// An ostream buffer over a file descriptor that keeps the errno of the first failed write, so that
// the message says why (std::ofstream only says that something failed).
class DescriptorBuffer : public std::streambuf {
 public:
  explicit DescriptorBuffer(int fd) : fd_(fd) { setp(buffer_, buffer_ + sizeof(buffer_)); }
  int error() const { return error_; }

 protected:
  int_type overflow(int_type ch) override {
    if (!Drain()) return traits_type::eof();
    if (!traits_type::eq_int_type(ch, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(ch);
      pbump(1);
    }
    return traits_type::not_eof(ch);
  }
  int sync() override { return Drain() ? 0 : -1; }

 private:
  bool Drain() {
    if (error_ != 0) return false;
    for (const char* p = pbase(); p < pptr();) {
      const ssize_t n = ::write(fd_, p, static_cast<std::size_t>(pptr() - p));
      if (n < 0) {
        if (errno == EINTR) continue;
        error_ = errno;
        return false;
      }
      p += n;
    }
    setp(buffer_, buffer_ + sizeof(buffer_));
    return true;
  }

  int fd_;
  int error_ = 0;
  char buffer_[1 << 16];
};

// The pid in "<stem>.tmp.<pid>" or "<stem>.tmp.<pid>.<k>", or -1 for any other name.
long TemporaryPid(const std::string& name, const std::string& prefix) {
  if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) return -1;
  long pid = 0;
  std::size_t i = prefix.size();
  for (; i < name.size() && name[i] >= '0' && name[i] <= '9'; ++i) {
    if (pid > 100'000'000) return -1;
    pid = pid * 10 + (name[i] - '0');
  }
  if (i == prefix.size() || pid <= 0) return -1;
  if (i < name.size()) {
    if (name[i] != '.' || i + 1 == name.size()) return -1;
    for (std::size_t j = i + 1; j < name.size(); ++j) {
      if (name[j] < '0' || name[j] > '9') return -1;
    }
  }
  return pid;
}

// Removes the temporaries of `target` whose process is gone (kill(pid, 0) fails with ESRCH; a
// live process of another user answers EPERM and keeps its file). Never follows a symlink: a
// planted one is removed as a link. Best effort: a file that cannot be removed is left.
void RemoveStaleTemporaries(const fs::path& target) {
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string prefix = target.filename().string() + ".tmp.";
  const long self = static_cast<long>(::getpid());
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const long pid = TemporaryPid(it->path().filename().string(), prefix);
    if (pid < 0 || pid == self) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;
    std::error_code type_ec;
    if (fs::is_directory(fs::symlink_status(it->path(), type_ec))) continue;
    std::error_code remove_ec;
    fs::remove(it->path(), remove_ec);
  }
}

// Creates the temporary exclusively (never an existing file, never through a symlink).
int CreateTemporary(const fs::path& target, std::string* temp) {
  const std::string base = target.string() + ".tmp." + std::to_string(::getpid());
  for (int k = 0; k < 100; ++k) {
    *temp = k == 0 ? base : base + "." + std::to_string(k);
    const int fd =
        ::open(temp->c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0666);
    if (fd >= 0) return fd;
    if (errno != EEXIST) {
      throw std::runtime_error("cannot create " + *temp + ": " + Reason(errno));
    }
  }
  throw std::runtime_error("cannot create a temporary file beside " + target.string() + ": " +
                           base + " and 99 alternatives exist");
}

// fsync of the folder holding `target`, so that a completed rename survives a crash. File systems
// that cannot sync a folder answer EINVAL (nothing to do there).
int SyncFolder(const fs::path& target) {
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return errno;
  int error = 0;
  if (::fsync(fd) != 0 && errno != EINVAL) error = errno;
  ::close(fd);
  return error;
}

}  // namespace

void CheckWritableTarget(const std::string& path) {
  const fs::path target(path);
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (S_ISLNK(st.st_mode)) {
      throw std::runtime_error("refusing to write " + path +
                               ": it is a symbolic link (give the file it points to)");
    }
    if (!S_ISREG(st.st_mode)) {
      throw std::runtime_error("refusing to write " + path + ": it exists and is not a regular " +
                               (S_ISDIR(st.st_mode) ? "file but a folder" : "file"));
    }
  } else if (errno != ENOENT && errno != ENOTDIR) {  // ENOTDIR: the folder check names it
    throw std::runtime_error("cannot write " + path + ": " + Reason(errno));
  }
  // The nearest existing folder on the way is where the file (or its folders) will be created.
  fs::path folder = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  while (!fs::exists(fs::symlink_status(folder, ec)) && folder.has_parent_path() &&
         folder != folder.parent_path()) {
    folder = folder.parent_path();
  }
  if (!fs::is_directory(folder, ec)) {
    throw std::runtime_error("cannot write " + path + ": " + folder.string() + " is not a folder");
  }
  if (::access(folder.c_str(), W_OK | X_OK) != 0) {
    throw std::runtime_error("cannot write " + path + ": folder " + folder.string() +
                             " is not writable: " + Reason(errno));
  }
  if (fs::is_directory(target.has_parent_path() ? target.parent_path() : fs::path("."), ec)) {
    RemoveStaleTemporaries(target);
  }
}

void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write) {
  CheckWritableTarget(path);
  const fs::path target(path);
  std::error_code ec;
  if (target.has_parent_path()) fs::create_directories(target.parent_path(), ec);
  if (ec) {
    throw std::runtime_error("cannot create directory " + target.parent_path().string() + ": " +
                             ec.message());
  }
  RemoveStaleTemporaries(target);
  std::string temp;
  const int fd = CreateTemporary(target, &temp);
  // Closes and removes the temporary, then throws `message` (a failure before the rename).
  const auto abandon = [&](const std::string& message) {
    ::close(fd);
    ::unlink(temp.c_str());
    throw std::runtime_error(message);
  };
  {
    DescriptorBuffer buffer(fd);
    std::ostream out(&buffer);
    try {
      write(out);
    } catch (...) {
      ::close(fd);
      ::unlink(temp.c_str());
      throw;
    }
    out.flush();
    if (buffer.error() != 0) abandon("cannot write " + temp + ": " + Reason(buffer.error()));
    if (!out) abandon("writing " + path + " failed (the output stream reported an error)");
  }
  if (::fsync(fd) != 0) abandon("cannot sync " + temp + " to disk: " + Reason(errno));
  if (::close(fd) != 0) {
    const int error = errno;
    ::unlink(temp.c_str());
    throw std::runtime_error("cannot write " + temp + ": " + Reason(error));
  }
  if (::rename(temp.c_str(), path.c_str()) != 0) {
    const int error = errno;
    ::unlink(temp.c_str());
    throw std::runtime_error("cannot move " + temp + " to " + path + ": " + Reason(error));
  }
  if (const int error = SyncFolder(target); error != 0) {
    throw std::runtime_error("wrote " + path +
                             " but cannot sync its folder to disk: " + Reason(error));
  }
}

}  // namespace epc
