// The pieces of distributed/ that need no mpirun: a session of one rank, the byte codecs of a
// branch and a run report, and a failing branch reported by rank, round and branch.
#include "epc/distributed/round_executor.hpp"

#include <gtest/gtest.h>

#include "epc/distributed/bytes.hpp"
#include "epc/distributed/run_records.hpp"
#include "epc/distributed/work_queue.hpp"

namespace epc::distributed {
namespace {

ClRrtBranch SomeBranch(int seed) {
  ClRrtBranch b;
  b.valid = true;
  b.start_controller = seed;
  ExperienceElement e;
  e.rows = {1, 4, seed};
  e.pair = {0, 2};
  e.sign = Eigen::VectorXd::LinSpaced(3, -1.0, 1.0 / 3.0);
  e.law_version = 7;
  e.Minv = Eigen::MatrixXd::Random(3, 3);
  e.R = Eigen::MatrixXd::Random(5, 3);
  e.inactive = {3, 5, 6};
  e.last_violated = 2;
  b.created.push_back(e);
  b.events = {{0, false}, {3, true}, {-1, false}, {-2, false}};
  b.end.x = Eigen::VectorXd::Random(2);
  b.end.u = Eigen::VectorXd::Random(1);
  b.end.flat.position = Eigen::Vector3d(0.1, -0.2, 1e-300);
  b.end.flat.velocity(0) = 0.1 + 0.2;  // not representable in decimal: travels bit for bit
  b.end.r = Eigen::VectorXd::Random(2);
  b.end.controller = 3;
  b.qp_solves = 11;
  b.truncated = true;
  return b;
}

TEST(RoundExecutor, BranchBytesRoundTripBitForBit) {
  const ClRrtBranch b = SomeBranch(9);
  ByteWriter w;
  EncodeBranch(b, &w);
  ByteReader r(w.bytes());
  const ClRrtBranch c = DecodeBranch(&r);
  EXPECT_EQ(r.left(), 0u);
  EXPECT_EQ(c.start_controller, 9);
  ASSERT_EQ(c.created.size(), 1u);
  EXPECT_EQ(c.created[0].rows, b.created[0].rows);
  EXPECT_EQ(c.created[0].Minv, b.created[0].Minv);
  EXPECT_EQ(c.created[0].R, b.created[0].R);
  EXPECT_EQ(c.created[0].sign, b.created[0].sign);
  EXPECT_EQ(c.created[0].last_violated, 2);
  ASSERT_EQ(c.events.size(), 4u);
  EXPECT_TRUE(c.events[1].created);
  EXPECT_EQ(c.events[3].entry, -2);
  EXPECT_EQ(c.end.x, b.end.x);
  EXPECT_EQ(c.end.r, b.end.r);
  EXPECT_EQ(c.end.flat.position, b.end.flat.position);
  EXPECT_EQ(c.end.flat.velocity(0), b.end.flat.velocity(0));
  EXPECT_TRUE(c.truncated);
  // A truncated message is an error, not a short branch.
  ByteReader cut(std::string_view(w.bytes()).substr(0, w.bytes().size() - 3));
  EXPECT_THROW(DecodeBranch(&cut), std::runtime_error);
}

TEST(RoundExecutor, RunReportBytesRoundTrip) {
  RunReport r;
  r.scenario = "s";
  r.variant = "v";
  r.seed = 42;
  r.duration_s = 1.0 / 3.0;
  r.metrics["position_rmse_m"] = 0.1 + 0.2;
  r.timing_us["epc_hit"] = {1.5, 2.5, 9.0, 1.7, 1234};
  r.out_dir = "/x";
  const RunReport s = DecodeRunReport(EncodeRunReport(r));
  EXPECT_EQ(s.metrics, r.metrics);
  EXPECT_EQ(s.duration_s, r.duration_s);
  EXPECT_EQ(s.timing_us.at("epc_hit").count, 1234);
  EXPECT_EQ(s.seed, 42u);
  EXPECT_THROW(DecodeRunReport(EncodeRunReport(r) + "x"), std::runtime_error);
}

TEST(RoundExecutor, OneRankRunsEveryBranchInSampleOrder) {
  Session session;  // not launched by mpirun: one rank, no MPI
  ASSERT_FALSE(session.distributed());
  MpiRoundExecutor executor(session, RoundJournalSettings{});
  const std::vector<ClRrtBranch> out =
      executor.RunRound(1, 3, [](int b, int) { return SomeBranch(b); });
  ASSERT_EQ(out.size(), 3u);
  for (int b = 0; b < 3; ++b) EXPECT_EQ(out[static_cast<std::size_t>(b)].start_controller, b);
  EXPECT_GT(executor.stats().bytes_gathered, 0);
}

TEST(RoundExecutor, AFailingBranchEndsTheRoundNamingRankRoundAndBranch) {
  Session session;
  MpiRoundExecutor executor(session, RoundJournalSettings{});
  try {
    executor.RunRound(4, 3, [](int b, int) -> ClRrtBranch {
      if (b == 1) throw std::runtime_error("state not finite");
      return SomeBranch(b);
    });
    FAIL() << "expected a JobError";
  } catch (const JobError& e) {
    EXPECT_STREQ(e.what(), "rank 0 of 1, round 4, branch 1: state not finite");
  }
}

TEST(WorkQueue, OneRankRunsJobsInOrderAndAFailureStaysAlone) {
  Session session;
  std::vector<int> order;
  JobList jobs;
  jobs.count = 4;
  jobs.depends_on = {-1, 0, -1, 1};
  jobs.run = [&](int j) {
    order.push_back(j);
    if (j == 2) throw std::runtime_error("run 2 failed");
    return std::to_string(10 * j);
  };
  const std::vector<JobOutcome> out = RunJobs(session, jobs);
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3}));
  ASSERT_EQ(out.size(), 4u);
  EXPECT_TRUE(out[3].ok);
  EXPECT_EQ(out[3].result, "30");
  EXPECT_FALSE(out[2].ok);
  EXPECT_EQ(out[2].error, "run 2 failed");
  jobs.depends_on = {-1, 2, -1, -1};
  EXPECT_THROW(RunJobs(session, jobs), std::invalid_argument);
}

}  // namespace
}  // namespace epc::distributed
