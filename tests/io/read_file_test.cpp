// ReadFileBounded: a size limit checked from the size of a regular file and while reading
// anything else, so that /dev/zero is refused at once instead of filling the memory.
#include "epc/io/read_file.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace epc {
namespace {

namespace fs = std::filesystem;

std::string Message(const std::string& path, std::size_t limit) {
  try {
    ReadFileBounded(path, limit, "test file");
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(ReadFileBounded, ReadsAFileUpToTheLimit) {
  const fs::path p = fs::path(::testing::TempDir()) / ("read_" + std::to_string(::getpid()));
  {
    std::ofstream f(p, std::ios::binary);
    f << std::string(1000, 'a');
  }
  EXPECT_EQ(ReadFileBounded(p.string(), 1000, "test file"), std::string(1000, 'a'));
  EXPECT_THROW(ReadFileBounded(p.string(), 999, "test file"), FileTooLargeError);
  fs::remove(p);
}

TEST(ReadFileBounded, AnEndlessDeviceIsRefusedAfterTheLimit) {
  EXPECT_THROW(ReadFileBounded("/dev/zero", 1 << 20, "test file"), FileTooLargeError);
  EXPECT_EQ(Message("/dev/zero", 1 << 20), "larger than the limit of 1 MiB (1048576 bytes)");
}

TEST(ReadFileBounded, ALargeRegularFileIsRefusedFromItsSize) {
  const fs::path p = fs::path(::testing::TempDir()) / ("sparse_" + std::to_string(::getpid()));
  { std::ofstream f(p); }
  fs::resize_file(p, std::uintmax_t{1} << 30);  // sparse: 1 GiB that is never read
  EXPECT_THROW(ReadFileBounded(p.string(), 1 << 20, "test file"), FileTooLargeError);
  fs::remove(p);
}

TEST(ReadFileBounded, MissingFilesAndFoldersAreNamed) {
  const std::string missing = ::testing::TempDir() + "/no_such_file_here";
  EXPECT_EQ(Message(missing, 10), "cannot open test file " + missing + ": No such file or directory");
  const std::string dir = ::testing::TempDir();
  EXPECT_EQ(Message(dir, 10), "cannot read test file " + dir + ": it is a directory");
}

}  // namespace
}  // namespace epc
