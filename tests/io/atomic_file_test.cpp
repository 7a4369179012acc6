// WriteFileAtomically against hostile and failing file systems (issue 13, item 10): a planted
// symlink or file at the temporary's name is never followed or overwritten, temporaries of dead
// processes are removed, and failures name the step and the system's reason.
#include "epc/io/atomic_file.hpp"

#include <grp.h>
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace epc {
namespace {

namespace fs = std::filesystem;

std::string ReadAll(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

void WriteAll(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary);
  f << text;
}

void WriteText(const fs::path& p, const std::string& text) {
  WriteFileAtomically(p.string(), [&](std::ostream& os) { os << text; });
}

// A fresh, empty folder per test.
fs::path Folder(const std::string& name) {
  const fs::path dir =
      fs::path(::testing::TempDir()) / ("atomic_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string Temporary(const fs::path& target, long pid) {
  return target.string() + ".tmp." + std::to_string(pid);
}

// The pid of a process that has exited and been reaped.
long DeadPid() {
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  int status = 0;
  ::waitpid(child, &status, 0);
  return static_cast<long>(child);
}

TEST(AtomicFile, APlantedSymlinkIsNeitherFollowedNorMovedOverTheTarget) {
  const fs::path dir = Folder("symlink");
  const fs::path victim = dir / "victim.txt", target = dir / "db.json";
  WriteAll(victim, "precious");
  fs::create_symlink(victim, Temporary(target, ::getpid()));
  // Before: the temporary was opened through the link (the victim got the data) and the link was
  // then renamed over the target.
  WriteText(target, "new contents");
  EXPECT_EQ(ReadAll(victim), "precious");
  EXPECT_FALSE(fs::is_symlink(target));
  EXPECT_EQ(ReadAll(target), "new contents");
  fs::remove_all(dir);
}

TEST(AtomicFile, APlantedFileAtTheTemporaryNameIsNotOverwritten) {
  const fs::path dir = Folder("planted");
  const fs::path target = dir / "log.csv";
  const std::string planted = Temporary(target, ::getpid());
  WriteAll(planted, "someone else's");
  WriteText(target, "a,b\n1,2\n");
  EXPECT_EQ(ReadAll(planted), "someone else's");
  EXPECT_EQ(ReadAll(target), "a,b\n1,2\n");
  fs::remove_all(dir);
}

TEST(AtomicFile, TemporariesOfDeadProcessesAreRemoved) {
  const fs::path dir = Folder("stale");
  const fs::path target = dir / "summary.json";
  const long dead = DeadPid();
  const std::string stale = Temporary(target, dead), stale_k = stale + ".2";
  const std::string live = Temporary(target, 1);                   // init never dies
  const std::string other = Temporary(dir / "other.json", dead);   // another target's
  const std::string unrelated = target.string() + ".tmp.notapid";  // not ours to judge
  for (const std::string& p : {stale, stale_k, live, other, unrelated}) WriteAll(p, "x");
  WriteText(target, "{}");
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_FALSE(fs::exists(stale_k));
  EXPECT_TRUE(fs::exists(live));
  EXPECT_TRUE(fs::exists(other));
  EXPECT_TRUE(fs::exists(unrelated));
  EXPECT_EQ(ReadAll(target), "{}");
  fs::remove_all(dir);
}

TEST(AtomicFile, AFolderAtTheTargetIsRefusedBeforeAnyTemporary) {
  // Used to fail at the rename (EISDIR); now refused up front as a non-regular target.
  const fs::path dir = Folder("move");
  const fs::path target = dir / "out";
  fs::create_directories(target / "inside");
  try {
    WriteText(target, "data");
    ADD_FAILURE() << "expected the write to fail";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("not a regular file"), std::string::npos) << msg;
    EXPECT_NE(msg.find(target.string()), std::string::npos) << msg;
  }
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1) << "a temporary was left behind";
  EXPECT_TRUE(fs::is_directory(target / "inside"));
  fs::remove_all(dir);
}

TEST(AtomicFile, NonRegularTargetsAreRefusedAndLeftAsTheyAre) {
  const fs::path dir = Folder("nonregular");
  // A symlink at the target: neither followed nor replaced.
  WriteAll(dir / "real", "real");
  fs::create_symlink(dir / "real", dir / "link");
  EXPECT_THROW(WriteText(dir / "link", "data"), std::runtime_error);
  EXPECT_TRUE(fs::is_symlink(dir / "link"));
  EXPECT_EQ(ReadAll(dir / "real"), "real");
  // A named pipe stands for device nodes (--db-out /dev/null used to become a regular file).
  ASSERT_EQ(::mkfifo((dir / "pipe").c_str(), 0600), 0);
  EXPECT_THROW(WriteText(dir / "pipe", "data"), std::runtime_error);
  EXPECT_TRUE(fs::is_fifo(dir / "pipe"));
  EXPECT_THROW(CheckWritableTarget("/dev/null"), std::runtime_error);
  // A file below a regular file: its "folder" is not a folder.
  EXPECT_THROW(CheckWritableTarget((dir / "real" / "x").string()), std::runtime_error);
  // A regular file and a new file in a new folder are fine.
  EXPECT_NO_THROW(CheckWritableTarget((dir / "real").string()));
  EXPECT_NO_THROW(CheckWritableTarget((dir / "new" / "deeper" / "db.json").string()));
  fs::remove_all(dir);
}

// Root may write into any folder whatever its mode, so as root the check runs in a child that
// has given root up for the unprivileged ids 65534 (`nobody`) and reports through its exit code.
TEST(AtomicFile, AReadOnlyFolderIsFoundByTheCheck) {
  const fs::path dir = Folder("readonly");
  const auto read_and_enter = fs::perms::owner_read | fs::perms::owner_exec |
                              fs::perms::group_read | fs::perms::group_exec |
                              fs::perms::others_read | fs::perms::others_exec;
  fs::permissions(dir, read_and_enter);
  const auto check_message = [&] {
    std::string msg;
    try {
      CheckWritableTarget((dir / "db.json").string());
    } catch (const std::runtime_error& e) {
      msg = e.what();
    }
    return msg;
  };
  if (::geteuid() != 0) {
    const std::string msg = check_message();
    EXPECT_NE(msg.find("not writable"), std::string::npos) << msg;
  } else {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0) << std::strerror(errno);
    if (child == 0) {
      const bool unprivileged =
          ::setgroups(0, nullptr) == 0 && ::setgid(65534) == 0 && ::setuid(65534) == 0;
      if (!unprivileged) ::_exit(2);
      ::_exit(check_message().find("not writable") != std::string::npos ? 0 : 1);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0)
        << "1: the check let uid 65534 write into " << dir << "; 2: could not drop root";
  }
  fs::permissions(dir, fs::perms::owner_all);
  fs::remove_all(dir);
}

TEST(AtomicFile, TheCheckAtStartRemovesTemporariesOfDeadProcesses) {
  // A killed run left db.json.tmp.<pid>; with no later write of db.json it used to stay.
  const fs::path dir = Folder("check_stale");
  const fs::path target = dir / "db.json";
  const std::string stale = Temporary(target, DeadPid());
  WriteAll(stale, "half");
  const std::string live = Temporary(target, static_cast<long>(::getppid()));
  WriteAll(live, "in progress");
  CheckWritableTarget(target.string());
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_TRUE(fs::exists(live)) << "a live process keeps its temporary";
  EXPECT_FALSE(fs::exists(target));
  fs::remove_all(dir);
}

TEST(AtomicFile, AFailedWriteNamesTheReasonAndKeepsTheOldFile) {
  const fs::path dir = Folder("write");
  const fs::path target = dir / "db.json";
  WriteAll(target, "old");
  // A file size limit makes write(2) fail with EFBIG, as a full disk fails with ENOSPC.
  rlimit saved{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  rlimit small = saved;
  small.rlim_cur = 4096;
  const auto previous = std::signal(SIGXFSZ, SIG_IGN);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string msg;
  try {
    WriteText(target, std::string(1 << 20, 'x'));
  } catch (const std::runtime_error& e) {
    msg = e.what();
  }
  ::setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, previous);
  EXPECT_NE(msg.find("cannot write " + Temporary(target, ::getpid())), std::string::npos) << msg;
  EXPECT_NE(msg.find(std::strerror(EFBIG)), std::string::npos) << msg;
  EXPECT_EQ(ReadAll(target), "old");
  EXPECT_FALSE(fs::exists(Temporary(target, ::getpid())));
  fs::remove_all(dir);
}

TEST(AtomicFile, AnExceptionOfTheWriterRemovesTheTemporary) {
  const fs::path dir = Folder("throw");
  const fs::path target = dir / "x.txt";
  EXPECT_THROW(WriteFileAtomically(target.string(),
                                   [](std::ostream& os) {
                                     os << "partial";
                                     throw std::logic_error("writer failed");
                                   }),
               std::logic_error);
  EXPECT_FALSE(fs::exists(target));
  EXPECT_FALSE(fs::exists(Temporary(target, ::getpid())));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace epc
