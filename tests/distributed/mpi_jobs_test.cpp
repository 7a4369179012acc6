// `epc reproduce` and `epc explicit-build` under `mpirun -np 2` (distributed/): the same
// database and report as one process, resume after a killed build, and a rank's error ending the
// job without touching a good file. Each test starts and stops its own mpirun (loopback only).
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "epc/controllers/explicit/explicit_database.hpp"

extern char** environ;

namespace epc {
namespace {

namespace fs = std::filesystem;

const std::string kEpc = std::string(EPC_BINARY_DIR) + "/bin/epc";
// A small pendulum tree (ch6_pendulum's build, M = 3000 covered steps, rounds of 4 branches).
const std::string kSmallTree =
    " ch6_pendulum --quiet --set control.loop.settings.build.consecutive_covered=3000"
    " --set control.loop.settings.build.threads=4";

// mpirun on PATH, or empty.
std::string FindMpirun() {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path != nullptr ? path : "/usr/bin:/bin");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    const fs::path p = fs::path(dir) / "mpirun";
    if (::access(p.c_str(), X_OK) == 0) return p.string();
  }
  return {};
}

std::string Mpirun(int ranks) {
  return FindMpirun() + " --allow-run-as-root --oversubscribe -np " + std::to_string(ranks) + " ";
}

#define REQUIRE_MPIRUN()                                                                       \
  if (FindMpirun().empty()) {                                                                  \
    FAIL() << "mpirun not found: install OpenMPI with scripts/install_deps.sh (openmpi-bin), " \
              "or configure with -DEPC_WITH_MPI=OFF";                                          \
  }

fs::path WorkDir(const std::string& name) {
  const fs::path dir = fs::path(EPC_BINARY_DIR) / "distributed_tests" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Runs `cmd` with its output in `log`; returns the exit status.
int Shell(const std::string& cmd, const fs::path& log) {
  const int status = std::system((cmd + " > '" + log.string() + "' 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::string ReadText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The database file without its wall time (stats.seconds, the one field that differs).
std::string WithoutWallTime(const fs::path& p) {
  ExplicitDatabase db = ExplicitDatabase::Load(p.string());
  db.stats().seconds = 0.0;
  const fs::path norm = p.string() + ".no_wall_time.json";
  db.Save(norm.string());
  return ReadText(norm);
}

// REPORT.md without what the clock decides: the elapsed time and the compute-time tables.
std::string WithoutTimings(const fs::path& p) {
  std::istringstream in(ReadText(p));
  std::ostringstream out;
  bool in_timing = false;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("Compute times,", 0) == 0) in_timing = true;
    if (in_timing && line.rfind("|", 0) == 0) continue;
    if (!line.empty() && line.rfind("|", 0) != 0 && line.rfind("Compute times,", 0) != 0) {
      in_timing = false;
    }
    out << std::regex_replace(line, std::regex(" in [0-9]+:[0-9]{2} \\(min:s\\)"), "") << "\n";
  }
  return out.str();
}

TEST(MpiExplicitBuild, OneAndTwoRanksGiveTheSameDatabaseAsThreads) {
  REQUIRE_MPIRUN();
  const fs::path dir = WorkDir("build_same");
  ASSERT_EQ(
      Shell(kEpc + " explicit-build" + kSmallTree + " --out " + (dir / "threads.json").string(),
            dir / "threads.log"),
      0)
      << ReadText(dir / "threads.log");
  for (const int ranks : {1, 2}) {
    const fs::path out = dir / ("ranks_" + std::to_string(ranks) + ".json");
    const fs::path log = dir / ("ranks_" + std::to_string(ranks) + ".log");
    ASSERT_EQ(
        Shell(Mpirun(ranks) + kEpc + " explicit-build" + kSmallTree + " --out " + out.string(),
              log),
        0)
        << ReadText(log);
    EXPECT_NE(ReadText(log).find(std::to_string(ranks) + (ranks == 1 ? " rank:" : " ranks:")),
              std::string::npos)
        << ReadText(log);
    EXPECT_TRUE(WithoutWallTime(out) == WithoutWallTime(dir / "threads.json"))
        << ranks << " ranks: the database differs from the threads' build";
  }
  EXPECT_GT(ExplicitDatabase::Load((dir / "ranks_2.json").string()).size(), 10);
}

TEST(MpiExplicitBuild, ResumeAfterAKilledBuildEndsWithTheUninterruptedDatabase) {
  REQUIRE_MPIRUN();
  const fs::path dir = WorkDir("build_resume");
  // Large enough that the build outlasts mpirun's teardown after SIGTERM by seconds even on a
  // loaded machine (the ranks compute until the signal reaches them): 8,000 covered steps built
  // in 1.2 s, and the ranks could finish before they were stopped.
  const std::string tree =
      " ch6_pendulum --quiet --set control.loop.settings.build.consecutive_covered=30000"
      " --set control.loop.settings.build.threads=4";
  ASSERT_EQ(Shell(kEpc + " explicit-build" + tree + " --out " + (dir / "whole.json").string(),
                  dir / "whole.log"),
            0)
      << ReadText(dir / "whole.log");
  // The interrupted build: mpirun is terminated once the first checkpoint is on disk.
  const fs::path checkpoint = dir / "build.checkpoint";
  const std::string cmd = "exec " + Mpirun(2) + kEpc + " explicit-build" + tree + " --out " +
                          (dir / "killed.json").string() + " --checkpoint " + checkpoint.string() +
                          " --checkpoint-rounds 3 > '" + (dir / "killed.log").string() + "' 2>&1";
  const char* argv[] = {"/bin/sh", "-c", cmd.c_str(), nullptr};
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ), 0);
  int status = 0;
  bool exited = false;
  while (!fs::exists(checkpoint)) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      exited = true;
      break;
    }
    usleep(2000);
  }
  if (!exited) {
    ::kill(pid, SIGTERM);
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
  }
  ASSERT_FALSE(exited) << "the build ended before its first checkpoint: "
                       << ReadText(dir / "killed.log");
  EXPECT_FALSE(fs::exists(dir / "killed.json"));
  const fs::path log = dir / "resumed.log";
  ASSERT_EQ(Shell(Mpirun(2) + kEpc + " explicit-build" + tree + " --out " +
                      (dir / "resumed.json").string() + " --resume " + checkpoint.string(),
                  log),
            0)
      << ReadText(log);
  EXPECT_EQ(ReadText(log).find("(0 replayed"), std::string::npos) << ReadText(log);
  EXPECT_TRUE(WithoutWallTime(dir / "resumed.json") == WithoutWallTime(dir / "whole.json"))
      << "the resumed build's database differs from the uninterrupted one";
  // A checkpoint of another build is refused, by name.
  ASSERT_NE(Shell(kEpc + " explicit-build" + kSmallTree + " --out " +
                      (dir / "other.json").string() + " --resume " + checkpoint.string(),
                  dir / "other.log"),
            0);
  EXPECT_NE(ReadText(dir / "other.log").find("checkpoint of another build"), std::string::npos)
      << ReadText(dir / "other.log");
}

TEST(MpiExplicitBuild, ARankThatFailsEndsTheJobWithItsErrorAndLeavesAGoodFile) {
  REQUIRE_MPIRUN();
  const fs::path dir = WorkDir("build_rank_error");
  const fs::path good = dir / "good.json";
  ASSERT_EQ(
      Shell(kEpc + " explicit-build" + kSmallTree + " --out " + good.string(), dir / "good.log"),
      0);
  const std::string before = ReadText(good);
  // Two programs in one job (MPMD): rank 1 is given a build setting out of range.
  const std::string cmd =
      FindMpirun() + " --allow-run-as-root --oversubscribe -np 1 " + kEpc + " explicit-build" +
      kSmallTree + " --out " + good.string() + " : -np 1 " + kEpc + " explicit-build" + kSmallTree +
      " --set control.loop.settings.build.consecutive_covered=0 --out " + good.string();
  const fs::path log = dir / "failed.log";
  EXPECT_NE(Shell(cmd, log), 0);
  const std::string text = ReadText(log);
  EXPECT_NE(text.find("rank 1 of 2"), std::string::npos) << text;
  EXPECT_NE(text.find("consecutive_covered"), std::string::npos) << text;
  EXPECT_TRUE(ReadText(good) == before) << "the good file was overwritten";
  for (const auto& e : fs::directory_iterator(dir)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  }
}

TEST(MpiReproduce, TwoRanksWriteTheReportOfOneProcessAndResumeReusesTheRuns) {
  REQUIRE_MPIRUN();
  const fs::path dir = WorkDir("reproduce");
  const std::string args = " reproduce --quick --scenario pendulum_swing --seeds 2 --out ";
  ASSERT_EQ(Shell(kEpc + args + (dir / "one").string(), dir / "one.log"), 0)
      << ReadText(dir / "one.log");
  ASSERT_EQ(Shell(Mpirun(2) + kEpc + args + (dir / "two").string(), dir / "two.log"), 0)
      << ReadText(dir / "two.log");
  const std::string two_log = ReadText(dir / "two.log");
  EXPECT_NE(two_log.find("(rank 1)"), std::string::npos) << two_log;  // both ranks ran runs
  EXPECT_NE(two_log.find("(rank 0)"), std::string::npos) << two_log;
  const auto report = [&](const std::string& out) {
    std::string r = WithoutTimings(dir / out / "REPORT.md");
    const std::string prefix = (dir / out).string();
    for (std::size_t at = r.find(prefix); at != std::string::npos; at = r.find(prefix)) {
      r.replace(at, prefix.size(), "OUT");
    }
    return r;
  };
  const std::string one = report("one");
  EXPECT_NE(one.find("pendulum_swing"), std::string::npos);
  EXPECT_EQ(report("two"), one);
  // Rerun with --resume: every run is read back, none is run, the report is the same.
  ASSERT_EQ(Shell(kEpc + args + (dir / "two").string() + " --resume", dir / "resume.log"), 0);
  EXPECT_NE(ReadText(dir / "resume.log").find("4 runs reused"), std::string::npos)
      << ReadText(dir / "resume.log");
  EXPECT_NE(ReadText(dir / "resume.log").find("0 to run"), std::string::npos);
  EXPECT_EQ(report("two"), one);
}

}  // namespace
}  // namespace epc
