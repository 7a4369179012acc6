// The parameterized KKT query against the full QP: every hit reproduces DenseQpSolver's solution,
// the setup and precomputed paths take the same decisions, dependent active sets are rejected.

#include "epc/controllers/epc/kkt_query.hpp"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "epc/controllers/epc/experience_database.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/mpc/unconstrained_optimum_map.hpp"
#include "epc/qp/dense_qp_solver.hpp"
#include "testing/matchers.hpp"

namespace epc {
namespace {

// Random step data of the attitude problem: attitudes anywhere inside the roll/pitch bounds with
// rates the horizon can stop from, a reference window ramping between two random attitudes that
// often lie beyond the bounds (so state bounds become active), random offsets c~ and
// compensating inputs u_p. `Perturb` draws a nearby sample (same reference, small changes).
struct Sample {
  Eigen::VectorXd x0, c, u_p;
  Eigen::MatrixXd reference;
};

struct Sampler {
  explicit Sampler(const StandardMpc& s, unsigned seed) : mpc(s), rng(seed) {}

  double U(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

  Sample Draw() {
    const int n = mpc.problem.state_size;
    const int N = mpc.problem.horizon;
    Sample s;
    s.x0.resize(n);
    s.x0 << U(-0.34, 0.34), U(-0.34, 0.34), U(-0.5, 0.5), U(-0.8, 0.8), U(-0.8, 0.8), U(-1, 1);
    Eigen::VectorXd ra = Eigen::VectorXd::Zero(n), rb = Eigen::VectorXd::Zero(n);
    ra.head(3) << U(-0.6, 0.6), U(-0.6, 0.6), U(-0.4, 0.4);
    rb.head(3) << U(-0.6, 0.6), U(-0.6, 0.6), U(-0.4, 0.4);
    if (U(0.0, 1.0) < 0.5) {
      // Near a roll or pitch bound, slowly, with the reference beyond it: the loop rides it.
      const int i = U(0.0, 1.0) < 0.5 ? 0 : 1;
      const double side = U(-1.0, 1.0) < 0.0 ? -1.0 : 1.0;
      s.x0[i] = side * U(0.25, 0.349);
      s.x0[i + 3] = U(-0.3, 0.3);
      ra[i] = side * U(0.36, 0.6);
      rb[i] = side * U(0.36, 0.6);
    }
    s.reference.resize(n, N);
    for (int k = 0; k < N; ++k) {
      const double a = static_cast<double>(k + 1) / N;
      s.reference.col(k) = (1.0 - a) * ra + a * rb;
    }
    s.c.resize(n);
    s.c << U(-1e-4, 1e-4), U(-1e-4, 1e-4), U(-1e-4, 1e-4), U(-5e-3, 5e-3), U(-5e-3, 5e-3),
        U(-2e-3, 2e-3);
    s.u_p.resize(mpc.problem.input_size);
    s.u_p << U(-0.02, 0.02), U(-0.02, 0.02), U(-0.005, 0.005);
    return s;
  }

  Sample Perturb(const Sample& base) {
    Sample s = base;
    for (int i = 0; i < 3; ++i) s.x0[i] += U(-2e-3, 2e-3);
    for (int i = 3; i < 6; ++i) s.x0[i] += U(-2e-2, 2e-2);
    for (int i = 3; i < 6; ++i) s.c[i] += U(-2e-4, 2e-4);
    for (int i = 0; i < 3; ++i) s.u_p[i] += U(-1e-3, 1e-3);
    return s;
  }

  static void Apply(const Sample& s, MpcStepData* data, AffineModel* model) {
    data->x0 = s.x0;
    data->reference = s.reference;
    model->c = s.c;
    data->u_compensation = s.u_p;
  }

  void Draw(MpcStepData* data, AffineModel* model) { Apply(Draw(), data, model); }

  const StandardMpc& mpc;
  std::mt19937 rng;
};

class KktQueryTest : public ::testing::Test {
 protected:
  KktQueryTest()
      : mpc_(MakeStandardMpc("attitude", 15, true)),
        builder_(mpc_.problem),
        layout_{mpc_.problem.num_state_rows(), mpc_.problem.num_variables()},
        solver_(layout_.num_variables, layout_.num_state_rows) {
    model_ = mpc_.model;
    data_.model = &model_;
    data_.x0 = mpc_.initial_state;
    data_.x_nominal = mpc_.x_nominal;
    data_.u_nominal = mpc_.u_nominal;
    data_.reference = mpc_.target_state.replicate(1, mpc_.problem.horizon);
    builder_.Build(data_, &qp_);
    solver_.SetHessian(qp_.H);
  }

  const QpResult& Solve() {
    return solver_.Solve(qp_.h, qp_.SB, qp_.state_lower, qp_.state_upper, qp_.input_lower,
                         qp_.input_upper);
  }

  StandardMpc mpc_;
  CondensedQpBuilder builder_;
  ConstraintLayout layout_;
  DenseQpSolver solver_;
  AffineModel model_;
  MpcStepData data_;
  CondensedQp qp_;
};

TEST_F(KktQueryTest, LayoutMapsRowsAndPairs) {
  const ConstraintLayout& L = layout_;
  EXPECT_EQ(L.num_rows(), 2 * (30 + 45));
  for (int r = 0; r < L.num_rows(); ++r) {
    EXPECT_EQ(L.RowOf(L.PairOf(r), L.IsUpper(r)), r);
  }
  EXPECT_EQ(L.PairOf(0), 0);
  EXPECT_TRUE(L.IsUpper(0));
  EXPECT_EQ(L.PairOf(30), 0);
  EXPECT_FALSE(L.IsUpper(30));
  EXPECT_EQ(L.PairOf(60), 30);
  EXPECT_TRUE(L.IsUpper(60));
  EXPECT_EQ(L.PairOf(105), 30);
  EXPECT_FALSE(L.IsUpper(105));
  EXPECT_TRUE(L.Check(std::vector<int>{0, 31, 60}).empty());
  EXPECT_NE(L.Check(std::vector<int>{0, 30}).find("both sides"), std::string::npos);
  EXPECT_NE(L.Check(std::vector<int>{5, 3}).find("increasing"), std::string::npos);
  EXPECT_NE(L.Check(std::vector<int>{150}).find("outside"), std::string::npos);
}

TEST_F(KktQueryTest, OneSidedRowsFollowGammaOrder) {
  // Gamma()/gamma() of CondensedQp use the same row order: an active row satisfies its equation.
  Sampler sampler(mpc_, 3);
  const Eigen::MatrixXd Gamma = qp_.Gamma();
  std::vector<int> rows;
  int checked = 0;
  for (int trial = 0; trial < 50; ++trial) {
    sampler.Draw(&data_, &model_);
    builder_.UpdateOffsets(data_, &qp_);
    const QpResult& r = Solve();
    if (r.status != QpStatus::kSolved) continue;
    ToOneSidedRows(r.active_set, layout_, &rows);
    const Eigen::VectorXd gamma = qp_.gamma();
    for (int row : rows) {
      EXPECT_NEAR(Gamma.row(row).dot(r.z), gamma[row], 1e-9) << "row " << row;
      ++checked;
    }
  }
  EXPECT_GT(checked, 50);
}

// 10,000 random states, references and offsets: a hit is the QP's solution. Half the queries
// are fresh draws, half are draws near a stored sample (where hits are likely). The setup and
// precomputed paths are compared on the first 1,000 queries (every element of every walk).
TEST_F(KktQueryTest, HitsEqualFullQpSolutionAndPathsAgree) {
  ExperienceDatabase db(layout_, 2000);
  KktQuery query(layout_);
  ASSERT_TRUE(query.SetStructure(qp_));
  Sampler sampler(mpc_, 11);
  std::vector<Sample> stored;
  std::vector<int> rows;
  int with_state_rows = 0, with_input_rows = 0;
  for (int i = 0; i < 600; ++i) {
    const Sample s = sampler.Draw();
    Sampler::Apply(s, &data_, &model_);
    builder_.UpdateOffsets(data_, &qp_);
    const QpResult& r = Solve();
    if (r.status != QpStatus::kSolved) continue;
    stored.push_back(s);
    ToOneSidedRows(r.active_set, layout_, &rows);
    const InsertResult ins = db.Insert(rows, static_cast<double>(i));
    ASSERT_TRUE(ins.rejected.empty()) << ins.rejected;
    if (!ins.merged) {
      EXPECT_TRUE(query.ComputeLaw(&db.mutable_element(ins.slot)));
      with_state_rows += !rows.empty() && rows.front() < 2 * layout_.num_state_rows;
      with_input_rows += !rows.empty() && rows.back() >= 2 * layout_.num_state_rows;
    }
  }
  ASSERT_GT(db.size(), 100);
  EXPECT_GT(with_state_rows, 50);
  EXPECT_GT(with_input_rows, 50);

  int hits = 0, hits_with_state_rows = 0, disagreements = 0, compared = 0, infeasible = 0;
  const std::vector<int> order(db.order().begin(), db.order().end());
  for (int i = 0; i < 10000; ++i) {
    const Sample s = i % 2 ? sampler.Draw() : sampler.Perturb(stored[i / 2 % stored.size()]);
    Sampler::Apply(s, &data_, &model_);
    builder_.UpdateOffsets(data_, &qp_);
    query.SetOffsets(qp_);
    KktQueryInfo fast;
    const int pos = query.FindFirst(&db, order, true, &fast);
    EXPECT_EQ(fast.precomputed, fast.candidates);
    const Eigen::VectorXd u_fast = query.solution();
    if (i < 1000) {
      KktQueryInfo setup;
      const int pos_setup = query.FindFirst(&db, order, false, &setup);
      EXPECT_EQ(setup.precomputed, 0);
      ++compared;
      if (pos != pos_setup) {
        ++disagreements;
      } else if (pos >= 0) {
        EXPECT_TRUE(testing::MatrixNear(query.solution(), u_fast, 1e-9)) << "sample " << i;
      }
    }
    const QpResult& r = Solve();
    if (r.status != QpStatus::kSolved) {
      ++infeasible;
      EXPECT_LT(pos, 0) << "a KKT hit on a QP the solver finds " << ToString(r.status);
      continue;
    }
    if (pos < 0) continue;
    ++hits;
    const ExperienceElement& e = db.element(fast.hit_slot);
    hits_with_state_rows += !e.rows.empty() && e.rows.front() < 2 * layout_.num_state_rows;
    EXPECT_TRUE(testing::MatrixNear(u_fast, r.z, 1e-8)) << "sample " << i;
  }
  EXPECT_EQ(compared, 1000);
  EXPECT_EQ(disagreements, 0);
  EXPECT_GT(hits, 2000);
  EXPECT_GT(hits_with_state_rows, 200);
  EXPECT_LT(infeasible, 5000);
}

// The per-step data from the UnconstrainedOptimumMap (set-point windows) give the decisions and
// solutions of the condensed offsets on 10,000 random states, offsets and set points.
TEST_F(KktQueryTest, OptimumMapGivesTheDecisionsOfTheCondensedOffsets) {
  const auto set_point = [](Sample s) {
    s.reference = s.reference.col(s.reference.cols() - 1).replicate(1, s.reference.cols());
    return s;
  };
  ExperienceDatabase db(layout_, 2000);
  KktQuery query(layout_);
  ASSERT_TRUE(query.SetStructure(qp_));
  UnconstrainedOptimumMap map(mpc_.problem);
  map.Build(&builder_, qp_, query.factorization(), data_);
  Eigen::VectorXd lower, upper;
  UnconstrainedOptimumMap::Bounds(mpc_.problem, mpc_.x_nominal, mpc_.u_nominal, &lower, &upper);
  Sampler sampler(mpc_, 23);
  std::vector<Sample> stored;
  std::vector<int> rows;
  for (int i = 0; i < 400; ++i) {
    const Sample s = set_point(sampler.Draw());
    Sampler::Apply(s, &data_, &model_);
    builder_.UpdateOffsets(data_, &qp_);
    const QpResult& r = Solve();
    if (r.status != QpStatus::kSolved) continue;
    stored.push_back(s);
    ToOneSidedRows(r.active_set, layout_, &rows);
    const InsertResult ins = db.Insert(rows, static_cast<double>(i));
    if (!ins.merged && ins.slot >= 0) query.ComputeLaw(&db.mutable_element(ins.slot));
  }
  ASSERT_GT(db.size(), 50);
  const std::vector<int> order(db.order().begin(), db.order().end());
  int hits = 0;
  for (int i = 0; i < 10000; ++i) {
    const Sample s =
        set_point(i % 2 ? sampler.Draw() : sampler.Perturb(stored[i / 2 % stored.size()]));
    Sampler::Apply(s, &data_, &model_);
    ASSERT_TRUE(map.Applies(data_));
    builder_.UpdateOffsets(data_, &qp_);
    query.SetOffsets(qp_);
    const int pos = query.FindFirst(&db, order, true, nullptr);
    const Eigen::VectorXd u_offsets = query.solution();
    const Eigen::VectorXd u0_offsets = query.unconstrained();
    query.SetConstraintBounds(lower, upper);
    query.SetConstraintValues(map.Evaluate(data_));
    EXPECT_TRUE(testing::MatrixNear(query.unconstrained(), u0_offsets, 1e-9)) << "sample " << i;
    ASSERT_EQ(query.FindFirst(&db, order, true, nullptr), pos) << "sample " << i;
    if (pos < 0) continue;
    ++hits;
    EXPECT_TRUE(testing::MatrixNear(query.solution(), u_offsets, 1e-9)) << "sample " << i;
  }
  EXPECT_GT(hits, 2000);
}

TEST_F(KktQueryTest, DependentActiveSetIsRejected) {
  // The roll bound at x_1 depends on u_0 only, so with all three u_0 bounds it is dependent.
  const int ns = layout_.num_state_rows;
  const std::vector<int> rows = {0, 2 * ns + 0, 2 * ns + 1, 2 * ns + 2};
  ExperienceDatabase db(layout_, 4);
  const InsertResult ins = db.Insert(rows, 0.0);
  ASSERT_TRUE(ins.rejected.empty());
  KktQuery query(layout_);
  ASSERT_TRUE(query.SetStructure(qp_));
  query.SetOffsets(qp_);
  bool dependent = false;
  EXPECT_FALSE(query.Evaluate(&db.mutable_element(ins.slot), false, nullptr, &dependent));
  EXPECT_TRUE(dependent);
  EXPECT_FALSE(query.ComputeLaw(&db.mutable_element(ins.slot)));
  EXPECT_EQ(db.element(ins.slot).law_version, -1);
  KktQueryInfo info;
  EXPECT_EQ(query.FindFirst(&db, db.order(), true, &info), -1);
  EXPECT_EQ(info.dependent, 1);
}

TEST_F(KktQueryTest, EmptyActiveSetIsTheUnconstrainedOptimum) {
  ExperienceDatabase db(layout_, 4);
  const InsertResult ins = db.Insert(std::vector<int>{}, 0.0);
  KktQuery query(layout_);
  ASSERT_TRUE(query.SetStructure(qp_));
  // At the nominal point with a zero reference, nothing is active.
  data_.x0 = mpc_.x_nominal;
  data_.reference.setZero();
  model_.c.setZero();
  data_.u_compensation.setZero(3);
  builder_.UpdateOffsets(data_, &qp_);
  query.SetOffsets(qp_);
  EXPECT_TRUE(query.Evaluate(&db.mutable_element(ins.slot), true));
  EXPECT_TRUE(testing::MatrixNear(query.solution(), Solve().z, 1e-10));
  // Far from it, the unconstrained optimum violates the torque limits.
  data_.x0 = mpc_.initial_state;
  builder_.UpdateOffsets(data_, &qp_);
  query.SetOffsets(qp_);
  EXPECT_FALSE(query.Evaluate(&db.mutable_element(ins.slot), true));
}

TEST_F(KktQueryTest, StaleLawFallsBackToSetupPath) {
  Sampler s(mpc_, 5);
  std::vector<int> rows;
  ExperienceDatabase db(layout_, 8);
  KktQuery query(layout_);
  ASSERT_TRUE(query.SetStructure(qp_));
  const QpResult* r = nullptr;
  do {
    s.Draw(&data_, &model_);
    builder_.UpdateOffsets(data_, &qp_);
    r = &Solve();
  } while (r->status != QpStatus::kSolved || r->active_set.size() < 3);
  ToOneSidedRows(r->active_set, layout_, &rows);
  const InsertResult ins = db.Insert(rows, 0.0);
  ASSERT_TRUE(query.ComputeLaw(&db.mutable_element(ins.slot)));
  // A new (A, B): the law is stale, the setup path decides with the new structure.
  model_.A *= 1.0001;
  builder_.Build(data_, &qp_);
  ASSERT_TRUE(query.SetStructure(qp_));
  query.SetOffsets(qp_);
  KktPath path = KktPath::kPrecomputed;
  const bool hit = query.Evaluate(&db.mutable_element(ins.slot), true, &path);
  EXPECT_EQ(path, KktPath::kSetup);
  solver_.SetHessian(qp_.H);
  const QpResult& fresh = Solve();
  ASSERT_EQ(fresh.status, QpStatus::kSolved);
  std::vector<int> fresh_rows;
  ToOneSidedRows(fresh.active_set, layout_, &fresh_rows);
  if (hit) {
    EXPECT_TRUE(testing::MatrixNear(query.solution(), fresh.z, 1e-8));
  }
  if (fresh_rows == rows) {
    EXPECT_TRUE(hit);
  }
}

TEST(KktQuerySettingsTest, ValidateNamesTheField) {
  KktQuerySettings s;
  s.primal_tolerance = 0.0;
  try {
    s.Validate();
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("primal_tolerance"), std::string::npos);
  }
  s = KktQuerySettings{};
  s.dependency_tolerance = 2.0;
  EXPECT_THROW(s.Validate(), std::invalid_argument);
}

}  // namespace
}  // namespace epc
