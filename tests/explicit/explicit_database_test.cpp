// The explicit database's Markov chain (Sect. 6.1.3): counts, orders, simplifications, merging
// and files.
#include "epc/controllers/explicit/explicit_database.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace epc {
namespace {

ExplicitProblemSignature Signature(int horizon = 4) {
  MpcProblem p =
      MpcProblem::Uniform(horizon, 0.1, Eigen::MatrixXd::Identity(2, 2),
                          Eigen::MatrixXd::Identity(1, 1), Eigen::MatrixXd::Identity(2, 2));
  p.state_size = 2;
  p.input_size = 1;
  p.SetInputBounds(Eigen::VectorXd::Constant(1, -1.0), Eigen::VectorXd::Constant(1, 1.0));
  AffineModel m{Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Ones(2, 1),
                Eigen::VectorXd::Zero(2)};
  return ExplicitProblemSignature::Of("toy", p, m, 0.1);
}

// Input-bound rows of a 4-step, 1-input problem without state rows: upper 0..3, lower 4..7.
ExplicitDatabase Chain() {
  ExplicitDatabase db(Signature());
  db.Add(std::vector<int>{});      // 0
  db.Add(std::vector<int>{0});     // 1
  db.Add(std::vector<int>{0, 1});  // 2
  db.Add(std::vector<int>{4});     // 3
  db.CountTransition(-1, 0, 1);
  db.CountTransition(0, 0, 90);
  db.CountTransition(0, 1, 6);
  db.CountTransition(0, 3, 4);
  db.CountTransition(1, 2, 5);
  db.CountTransition(2, 1, 5);
  return db;
}

TEST(ExplicitDatabase, SuccessorsAreOrderedByTransitionProbability) {
  const ExplicitDatabase db = Chain();
  EXPECT_EQ(db.Successors(0), (std::vector<int>{0, 1, 3}));
  EXPECT_EQ(db.Successors(1), (std::vector<int>{2}));
  EXPECT_TRUE(db.Successors(3).empty());
  EXPECT_EQ(db.outgoing(0), 100);
  EXPECT_EQ(db.usage(0), 91);  // 90 self-loops + the initial count
  EXPECT_EQ(db.usage(1), 11);
  EXPECT_EQ(db.usage_order(), (std::vector<int>{0, 1, 2, 3}));
  EXPECT_EQ(db.Successors(-1), db.usage_order());
}

TEST(ExplicitDatabase, TheSimplifiedChainKeepsTheShortestPrefixCoveringRho) {
  const ExplicitDatabase db = Chain();
  EXPECT_EQ(db.SuccessorsCovering(0, 0.9), (std::vector<int>{0}));
  EXPECT_EQ(db.SuccessorsCovering(0, 0.95), (std::vector<int>{0, 1}));
  EXPECT_EQ(db.SuccessorsCovering(0, 0.99), (std::vector<int>{0, 1, 3}));
  EXPECT_EQ(db.SuccessorsCovering(0, 1.0), (std::vector<int>{0, 1, 3}));
  EXPECT_THROW(db.SuccessorsCovering(0, 0.0), std::invalid_argument);
}

TEST(ExplicitDatabase, KeepingTheMostUsedEntriesKeepsTheirTransitions) {
  const ExplicitDatabase small = Chain().KeepMostUsed(2);
  ASSERT_EQ(small.size(), 2);
  EXPECT_EQ(small.active_set(0), std::vector<int>{});
  EXPECT_EQ(small.active_set(1), std::vector<int>{0});
  EXPECT_EQ(small.transitions(0, 0), 90);
  EXPECT_EQ(small.transitions(0, 1), 6);
  EXPECT_EQ(small.transitions(-1, 0), 1);
  EXPECT_EQ(small.outgoing(1), 0);  // 1 -> 2 went with entry 2
}

TEST(ExplicitDatabase, AMergeEqualsOneDatabaseOfTheConcatenatedTransitions) {
  // Two runs that found the same sets in another order, and the run of both transition streams.
  const std::vector<std::vector<int>> sets = {{}, {0}, {4}, {0, 1}, {4, 5}};
  const std::vector<std::pair<int, int>> a = {{-1, 0}, {0, 0}, {0, 1}, {1, 3}, {3, 1}, {1, 0}};
  const std::vector<std::pair<int, int>> b = {{-1, 2}, {2, 4}, {4, 4}, {4, 2}, {2, 0}, {0, 1}};
  const auto build = [&](const std::vector<int>& order,
                         const std::vector<std::vector<std::pair<int, int>>>& streams) {
    ExplicitDatabase db(Signature());
    for (int i : order) db.Add(sets[i]);
    for (const auto& s : streams) {
      for (auto [from, to] : s) {
        db.CountTransition(from < 0 ? -1 : db.Find(sets[from]), db.Find(sets[to]));
      }
    }
    return db;
  };
  ExplicitDatabase merged = build({0, 1, 3}, {a});
  merged.Merge(build({2, 4, 0, 1}, {b}));
  const ExplicitDatabase both = build({0, 1, 3, 2, 4}, {a, b});
  ASSERT_EQ(merged.size(), both.size());
  for (int i = 0; i < both.size(); ++i) EXPECT_EQ(merged.active_set(i), both.active_set(i));
  for (int from = -1; from < both.size(); ++from) {
    for (int to = 0; to < both.size(); ++to) {
      EXPECT_EQ(merged.transitions(from, to), both.transitions(from, to)) << from << "->" << to;
    }
  }
  EXPECT_EQ(merged.stats().runs, 2);
  EXPECT_THROW(merged.Merge(ExplicitDatabase(Signature(5))), std::invalid_argument);
}

TEST(ExplicitDatabase, FilesRoundTripAndBadOnesAreRefused) {
  const std::filesystem::path dir = std::filesystem::path(EPC_BINARY_DIR) / "explicit_tests";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "chain.json").string();
  ExplicitDatabase db = Chain();
  db.stats().branches = 7;
  db.stats().growth = {{1, 2}, {5, 4}};
  db.Save(path);
  const ExplicitDatabase back = ExplicitDatabase::Load(path);
  EXPECT_TRUE(back.signature().Difference(db.signature()).empty());
  ASSERT_EQ(back.size(), db.size());
  for (int from = -1; from < db.size(); ++from) {
    for (int to = 0; to < db.size(); ++to) {
      EXPECT_EQ(back.transitions(from, to), db.transitions(from, to));
    }
  }
  EXPECT_EQ(back.stats().branches, 7);
  EXPECT_EQ(back.stats().growth, db.stats().growth);

  std::ifstream in(path);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto at = text.find("\"transitions\"");
  ASSERT_NE(at, std::string::npos);
  const auto digit = text.find_first_of("123456789", at);
  text[digit] = text[digit] == '9' ? '8' : static_cast<char>(text[digit] + 1);
  const std::string bad = (dir / "chain_bad.json").string();
  std::ofstream(bad) << text;
  try {
    ExplicitDatabase::Load(bad);
    FAIL() << "a corrupted file loaded";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("checksum"), std::string::npos) << e.what();
  }
  EXPECT_NE(Signature(4).Difference(Signature(5)).find("horizon"), std::string::npos);
}

}  // namespace
}  // namespace epc
