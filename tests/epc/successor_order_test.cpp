// The successor-first search order (successor_order.hpp): the walk it gives from counted
// transitions, what eviction does to it, and Epc with it against Alg. 4.1's importance order
// on the same closed loop (the same commands; no more candidates per query).

#include "epc/controllers/epc/successor_order.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "epc/controllers/epc/epc.hpp"
#include "epc/mpc/closed_loop_qps.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

// A layout with room for distinct single-row active sets {0}, {1}, ... (one input, N = 8).
ConstraintLayout Layout() { return ConstraintLayout{0, 8}; }

int InsertRow(ExperienceDatabase* db, int row, double time) {
  const std::vector<int> rows{row};
  return db->Insert(rows, time).slot;
}

TEST(SuccessorOrder, WalksThePreviousElementThenItsSuccessorsByCountThenTheRestByImportance) {
  ExperienceDatabase db(Layout(), 6);
  const int a = InsertRow(&db, 0, 1.0), b = InsertRow(&db, 1, 2.0), c = InsertRow(&db, 2, 3.0),
            d = InsertRow(&db, 3, 4.0);
  SuccessorOrder order(6);
  EXPECT_TRUE(order.Prefix(db).empty());
  EXPECT_EQ(order.Walk(db), std::vector<int>(db.order().begin(), db.order().end()))
      << "with no previous element the walk is the importance order";
  // a -> b once, a -> c twice; the chain ends at a.
  for (int s : {a, b, a, c, a, c, a}) order.Observe(db, s);
  EXPECT_EQ(order.num_successors(db, a), 2);
  const std::vector<int> walk = order.Walk(db);
  ASSERT_EQ(walk.size(), 4u);
  EXPECT_EQ(walk[0], a);
  EXPECT_EQ(walk[1], c);
  EXPECT_EQ(walk[2], b);
  EXPECT_EQ(walk[3], d);  // the rest by importance (d is the most recent insertion)
  EXPECT_EQ(order.Prefix(db).size(), 3u);
}

TEST(SuccessorOrder, AnEvictedSuccessorLeavesTheWalkAndARefilledSlotStartsAfresh) {
  ExperienceDatabase db(Layout(), 3);
  const int a = InsertRow(&db, 0, 1.0), b = InsertRow(&db, 1, 2.0);
  InsertRow(&db, 2, 3.0);
  SuccessorOrder order(3);
  for (int s : {a, b, a}) order.Observe(db, s);
  EXPECT_EQ(order.num_successors(db, a), 1);
  // Touch a and the third element so that b is the least important, then evict it.
  db.Touch(db.PositionOf(a), 4.0);
  db.Touch(db.PositionOf(db.order()[1] == a ? db.order()[2] : db.order()[1]), 5.0);
  db.Touch(db.PositionOf(a), 6.0);
  const InsertResult r = db.Insert(std::vector<int>{3}, 7.0);
  ASSERT_EQ(r.evicted, b);
  EXPECT_EQ(r.slot, b) << "the new element reuses the freed slot";
  EXPECT_EQ(order.num_successors(db, a), 0) << "the slot's new element is not a's successor";
  const std::vector<int> walk = order.Walk(db);
  ASSERT_EQ(walk.size(), 3u);
  EXPECT_EQ(walk[0], a);
  EXPECT_EQ(walk[1], r.slot) << "then importance: the new element is the most recent";
}

TEST(SuccessorOrder, ObserveAndPrefixDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  ExperienceDatabase db(Layout(), 8);
  std::vector<int> slots;
  for (int r = 0; r < 8; ++r) slots.push_back(InsertRow(&db, r, r));
  SuccessorOrder order(8, 3);
  std::mt19937 rng(5);
  std::vector<int> sequence(200);
  for (int& s : sequence) s = slots[std::uniform_int_distribution<std::size_t>(0, 7)(rng)];
  std::size_t longest = 0;
  {
    testing::AllocationCounter counter;
    for (int s : sequence) {
      order.Observe(db, s);
      longest = std::max(longest, order.Prefix(db).size());
    }
    EXPECT_EQ(counter.Stop(), 0);
  }
  EXPECT_EQ(longest, 4u) << "the previous element and its 3 kept successors";
}

TEST(SuccessorOrder, EpcAppliesTheSameCommandsAsInImportanceOrderWithNoMoreCandidates) {
  // The attitude problem (N = 15, state bounds) regulated from its initial state: both orders
  // learn the same laws in the learning pass, and on the replays the KKT test certifies the same
  // optimum whichever element it reaches first.
  const int N = 15;
  const StandardMpc mpc = MakeStandardMpc("attitude", N, true);
  const QpSequence seq = RecordClosedLoopQps(mpc, 200);
  const EpcSetup setup{mpc.name, mpc.problem, mpc.model, mpc.x_nominal, mpc.u_nominal};
  EpcSettings importance;
  importance.worker.mode = WorkerMode::kDeterministic;
  importance.worker.latency_s = 0.0;
  importance.search_order = SearchOrder::kImportance;
  EpcSettings successors = importance;
  successors.search_order = SearchOrder::kSuccessors;
  Epc a(setup, importance), b(setup, successors);
  ControllerInput in;
  in.reference = mpc.target_state.replicate(1, N);
  long hits = 0, constrained = 0;
  for (int pass = 0; pass < 3; ++pass) {
    for (const RecordedQp& q : seq.steps) {
      in.x = q.x;
      in.time += 0.01;
      const Eigen::VectorXd ua = a.Compute(in).u;
      a.WaitForWorker();
      const ControllerOutput& ob = b.Compute(in);
      b.WaitForWorker();
      ASSERT_EQ(a.last_step().hit, b.last_step().hit) << "pass " << pass;
      EXPECT_LT((ua - ob.u).cwiseAbs().maxCoeff(), 1e-8) << "pass " << pass;
      if (pass > 0 && a.last_step().hit) {
        ++hits;
        if (!a.database().element(a.last_step().query.hit_slot).rows.empty()) ++constrained;
      }
    }
  }
  ASSERT_GT(hits, 0);
  ASSERT_GT(constrained, 0) << "the sequence must meet the constraints";
  EXPECT_LE(b.candidates_evaluated(), a.candidates_evaluated());
  EXPECT_EQ(a.queries(), b.queries());
}

TEST(SuccessorOrder, NamesParseAndUnknownNamesAreRefused) {
  EXPECT_EQ(EpcSettings{}.search_order, SearchOrder::kSuccessors) << "the default";
  EXPECT_EQ(ParseSearchOrder("importance"), SearchOrder::kImportance);
  EXPECT_EQ(ParseSearchOrder("successors"), SearchOrder::kSuccessors);
  EXPECT_STREQ(ToString(SearchOrder::kSuccessors), "successors");
  EXPECT_THROW(ParseSearchOrder("markov"), std::invalid_argument);
}

}  // namespace
}  // namespace epc
