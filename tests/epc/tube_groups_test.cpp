// The belief tube's independent state groups (chance_constraint_tube.hpp, "Independent state
// groups"): the split recursion (5.3), (5.7)-(5.8) against the full one on block-structured
// problems whose groups interleave, the fallbacks to one group, and allocation-free Updates.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <initializer_list>
#include <numeric>
#include <random>
#include <vector>

#include "epc/controllers/epc/robust/chance_constraint_tube.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

// A random problem made of independent groups (sizes `sizes`, one input each), its states
// interleaved by a random permutation, with a sensor whose channels each read one group.
struct GroupedProblem {
  MpcProblem problem;
  Eigen::MatrixXd A, B, C, V, Sigma0;
  std::vector<int> group_of;  // of each state
};

GroupedProblem MakeGrouped(std::mt19937& rng, const std::vector<int>& sizes, int horizon) {
  std::normal_distribution<double> g(0.0, 1.0);
  const int n = std::accumulate(sizes.begin(), sizes.end(), 0);
  const int m = static_cast<int>(sizes.size());
  std::vector<int> perm(static_cast<std::size_t>(n));
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  GroupedProblem p;
  p.A = p.Sigma0 = Eigen::MatrixXd::Zero(n, n);
  p.B = Eigen::MatrixXd::Zero(n, m);
  p.C = Eigen::MatrixXd::Zero(m, n);
  p.V = Eigen::MatrixXd::Zero(m, m);
  p.group_of.assign(static_cast<std::size_t>(n), 0);
  int first = 0;
  for (int grp = 0; grp < m; ++grp) {
    const int s = sizes[static_cast<std::size_t>(grp)];
    Eigen::MatrixXd L(s, s);
    for (int i = 0; i < s; ++i) {
      for (int j = 0; j < s; ++j) L(i, j) = g(rng);
    }
    const Eigen::MatrixXd cov =
        1e-3 * (L * L.transpose() / s + 0.1 * Eigen::MatrixXd::Identity(s, s));
    for (int i = 0; i < s; ++i) {
      const int a = perm[static_cast<std::size_t>(first + i)];
      p.group_of[static_cast<std::size_t>(a)] = grp;
      p.B(a, grp) = 0.1 * g(rng);
      p.C(grp, a) = g(rng);
      for (int j = 0; j < s; ++j) {
        const int b = perm[static_cast<std::size_t>(first + j)];
        p.A(a, b) = (i == j ? 1.0 : 0.0) + 0.1 * g(rng);
        p.Sigma0(a, b) = cov(i, j);
      }
    }
    p.V(grp, grp) = 1e-4 * (1.0 + std::abs(g(rng)));
    first += s;
  }
  Eigen::VectorXd q(n);
  for (int i = 0; i < n; ++i) q(i) = 1.0 + std::abs(g(rng));
  p.problem =
      MpcProblem::Uniform(horizon, 0.1, q.asDiagonal().toDenseMatrix(),
                          0.1 * Eigen::MatrixXd::Identity(m, m), q.asDiagonal().toDenseMatrix());
  p.problem.state_size = n;
  p.problem.input_size = m;
  std::vector<int> all(static_cast<std::size_t>(n));
  std::iota(all.begin(), all.end(), 0);
  p.problem.SetStateBounds(all, Eigen::VectorXd::Constant(n, -1e3),
                           Eigen::VectorXd::Constant(n, 1e3));
  p.problem.SetInputBounds(Eigen::VectorXd::Constant(m, -1e3), Eigen::VectorXd::Constant(m, 1e3));
  return p;
}

TubeSettings Settings(int n, bool split, double reuse = 0.0) {
  TubeSettings t;
  t.process_noise_std = Eigen::VectorXd::Constant(n, 1e-2);
  t.split_groups = split;
  t.reuse_tolerance = reuse;
  return t;
}

// Every entry of `a` equals `b`'s to 1e-14 relative to the largest entry of `b`.
void ExpectSame(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const char* what) {
  ASSERT_EQ(a.rows(), b.rows()) << what;
  ASSERT_EQ(a.cols(), b.cols()) << what;
  const double scale = std::max(1e-300, b.cwiseAbs().maxCoeff());
  EXPECT_LE((a - b).cwiseAbs().maxCoeff(), 1e-14 * scale) << what << "\n" << a << "\nvs\n" << b;
}

void ExpectSameTube(const ChanceConstraintTube& split, const ChanceConstraintTube& full) {
  ExpectSame(split.state_delta(), full.state_delta(), "state deltas");
  ExpectSame(split.input_delta(), full.input_delta(), "input deltas");
  for (std::size_t k = 0; k < full.covariances().size(); ++k) {
    ExpectSame(split.covariances()[k], full.covariances()[k], "Sigma_k");
  }
}

// SetModel(A, B), then Update(Sigma0, C, V), on each tube.
void SetModelAndUpdate(std::initializer_list<ChanceConstraintTube*> tubes, const Eigen::MatrixXd& A,
                       const Eigen::MatrixXd& B, const Eigen::MatrixXd& Sigma0,
                       const Eigen::MatrixXd& C, const Eigen::MatrixXd& V) {
  for (ChanceConstraintTube* tube : tubes) {
    tube->SetModel(A, B);
    tube->Update(Sigma0, C, V);
  }
}

TEST(TubeGroups, InterleavedIndependentGroupsGiveTheFullRecursionsTube) {
  std::mt19937 rng(11);
  for (const std::vector<int>& sizes :
       {std::vector<int>{2, 2, 2}, std::vector<int>{3, 1, 2}, std::vector<int>{1, 4}}) {
    for (int trial = 0; trial < 5; ++trial) {
      const GroupedProblem p = MakeGrouped(rng, sizes, 12);
      const int n = p.problem.state_size;
      ChanceConstraintTube split(p.problem, Settings(n, true));
      ChanceConstraintTube full(p.problem, Settings(n, false));
      SetModelAndUpdate({&split, &full}, p.A, p.B, p.Sigma0, p.C, p.V);
      EXPECT_EQ(split.state_groups(), static_cast<int>(sizes.size()));
      EXPECT_EQ(full.state_groups(), 1);
      ExpectSameTube(split, full);
      // Without a sensor, and with a known state.
      for (ChanceConstraintTube* tube : {&split, &full}) {
        tube->Update(p.Sigma0, Eigen::MatrixXd(0, n), Eigen::MatrixXd(0, 0));
      }
      EXPECT_EQ(split.state_groups(), static_cast<int>(sizes.size()));
      ExpectSameTube(split, full);
      for (ChanceConstraintTube* tube : {&split, &full}) {
        tube->Update(Eigen::MatrixXd(), p.C, p.V);
      }
      ExpectSameTube(split, full);
    }
  }
}

// A belief that correlates two groups merges them (the tube is the full recursion's), and the
// groups come back when the belief no longer correlates them.
TEST(TubeGroups, ABeliefCouplingTwoGroupsMergesThem) {
  std::mt19937 rng(12);
  const GroupedProblem p = MakeGrouped(rng, {2, 2, 2}, 10);
  const int n = p.problem.state_size;
  ChanceConstraintTube split(p.problem, Settings(n, true));
  ChanceConstraintTube full(p.problem, Settings(n, false));
  Eigen::MatrixXd coupled = p.Sigma0;
  int a = 0, b = 1;
  while (p.group_of[static_cast<std::size_t>(a)] == p.group_of[static_cast<std::size_t>(b)]) ++b;
  coupled(a, b) = coupled(b, a) = 1e-5;
  SetModelAndUpdate({&split, &full}, p.A, p.B, coupled, p.C, p.V);
  EXPECT_EQ(split.state_groups(), 2);
  ExpectSameTube(split, full);
  for (ChanceConstraintTube* tube : {&split, &full}) tube->Update(p.Sigma0, p.C, p.V);
  EXPECT_EQ(split.state_groups(), 3);
  ExpectSameTube(split, full);
}

// A belief that correlates every state leaves one group, which still runs as a group (of six
// states, fixed at compile time, and of five, sized at run time) with the full recursion's tube.
TEST(TubeGroups, ABeliefCouplingEveryStateIsOneGroup) {
  for (const std::vector<int>& sizes : {std::vector<int>{2, 2, 2}, std::vector<int>{2, 3}}) {
    std::mt19937 rng(21);
    const GroupedProblem p = MakeGrouped(rng, sizes, 25);
    const int n = p.problem.state_size;
    ChanceConstraintTube split(p.problem, Settings(n, true));
    ChanceConstraintTube full(p.problem, Settings(n, false));
    Eigen::MatrixXd coupled = p.Sigma0;
    for (int i = 0; i + 1 < n; ++i) coupled(i, i + 1) = coupled(i + 1, i) = 1e-6;
    SetModelAndUpdate({&split, &full}, p.A, p.B, coupled, p.C, p.V);
    EXPECT_EQ(split.state_groups(), 1) << n << " states";
    ExpectSameTube(split, full);
  }
}

TEST(TubeGroups, ASensorOrNoiseCouplingTwoGroupsMergesThem) {
  std::mt19937 rng(13);
  const GroupedProblem p = MakeGrouped(rng, {2, 2, 2}, 10);
  const int n = p.problem.state_size;
  ChanceConstraintTube split(p.problem, Settings(n, true));
  ChanceConstraintTube full(p.problem, Settings(n, false));
  Eigen::MatrixXd C = p.C;  // channel 0 also reads a state of group 1
  for (int i = 0; i < n; ++i) {
    if (p.group_of[static_cast<std::size_t>(i)] == 1) C(0, i) = 0.5;
  }
  Eigen::MatrixXd V = p.V;  // channels 1 and 2 correlated
  V(1, 2) = V(2, 1) = 2e-5;
  SetModelAndUpdate({&split, &full}, p.A, p.B, p.Sigma0, C, p.V);
  EXPECT_EQ(split.state_groups(), 2);
  ExpectSameTube(split, full);
  for (ChanceConstraintTube* tube : {&split, &full}) tube->Update(p.Sigma0, p.C, V);
  EXPECT_EQ(split.state_groups(), 2);
  ExpectSameTube(split, full);
  for (ChanceConstraintTube* tube : {&split, &full}) tube->Update(p.Sigma0, C, V);
  EXPECT_EQ(split.state_groups(), 1);
  ExpectSameTube(split, full);
}

// A ground robot-like model: the heading couples both positions (x' = x + dt v cos(theta), ...
// linearized), so all states form one group.
TEST(TubeGroups, ACoupledModelIsOneGroup) {
  const int n = 5;  // [x, y, theta, v, omega]
  const double dt = 0.1, theta = 0.3, v = 1.0;
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(n, n);
  A(0, 2) = -dt * v * std::sin(theta);
  A(0, 3) = dt * std::cos(theta);
  A(1, 2) = dt * v * std::cos(theta);
  A(1, 3) = dt * std::sin(theta);
  A(2, 4) = dt;
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(n, 2);
  B(3, 0) = dt;
  B(4, 1) = dt;
  MpcProblem problem =
      MpcProblem::Uniform(10, dt, Eigen::MatrixXd::Identity(n, n),
                          0.1 * Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Identity(n, n));
  problem.state_size = n;
  problem.input_size = 2;
  problem.SetInputBounds(Eigen::Vector2d(-1.0, -1.0), Eigen::Vector2d(1.0, 1.0));
  ChanceConstraintTube tube(problem, Settings(n, true));
  tube.SetModel(A, B);
  tube.Update(1e-4 * Eigen::MatrixXd::Identity(n, n), Eigen::MatrixXd::Identity(n, n).topRows(2),
              1e-4 * Eigen::MatrixXd::Identity(2, 2));
  EXPECT_EQ(tube.state_groups(), 1);
}

// The Ch. 5 translational problem (three decoupled double-integrator axes, position sensor):
// its LQR gains keep the axes apart, so the tube runs as three 2 x 2 recursions.
TEST(TubeGroups, TheTranslationalProblemSplitsIntoItsThreeAxes) {
  const int n = 6;
  const double dt = 0.01;
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(n, n), B = Eigen::MatrixXd::Zero(n, 3);
  for (int a = 0; a < 3; ++a) {
    A(a, 3 + a) = dt;
    B(a, a) = 0.5 * dt * dt;
    B(3 + a, a) = dt;
  }
  Eigen::VectorXd q(n);
  q << 30.0, 30.0, 30.0, 4.0, 4.0, 4.0;
  MpcProblem problem =
      MpcProblem::Uniform(25, dt, q.asDiagonal().toDenseMatrix(),
                          0.5 * Eigen::MatrixXd::Identity(3, 3), q.asDiagonal().toDenseMatrix());
  problem.state_size = n;
  problem.input_size = 3;
  problem.SetStateBounds({4}, Eigen::VectorXd::Constant(1, -1.0),
                         Eigen::VectorXd::Constant(1, 1.0));
  problem.SetInputBounds(Eigen::VectorXd::Constant(3, -8.0), Eigen::VectorXd::Constant(3, 8.0));
  ChanceConstraintTube split(problem, Settings(n, true)), full(problem, Settings(n, false));
  Eigen::MatrixXd Sigma0 = 1e-5 * Eigen::MatrixXd::Identity(n, n);
  Sigma0.topLeftCorner(3, 3) *= 2.0;
  SetModelAndUpdate({&split, &full}, A, B, Sigma0, Eigen::MatrixXd::Identity(n, n).topRows(3),
                    1e-4 * Eigen::MatrixXd::Identity(3, 3));
  EXPECT_EQ(split.state_groups(), 3);
  ExpectSameTube(split, full);
}

// A channel that reads no state and has no noise makes L singular at every step: the full
// recursion then skips the measurement update of every group, and so must the split one.
TEST(TubeGroups, AFailedMeasurementUpdateFallsBackToTheFullRecursion) {
  std::mt19937 rng(16);
  const GroupedProblem p = MakeGrouped(rng, {2, 2, 2}, 10);
  const int n = p.problem.state_size;
  Eigen::MatrixXd C = p.C, V = p.V;
  C.row(1).setZero();
  V(1, 1) = 0.0;
  ChanceConstraintTube split(p.problem, Settings(n, true));
  ChanceConstraintTube full(p.problem, Settings(n, false));
  SetModelAndUpdate({&split, &full}, p.A, p.B, p.Sigma0, C, V);
  EXPECT_EQ(split.state_groups(), 1);
  EXPECT_EQ(split.state_delta(), full.state_delta());
  EXPECT_EQ(split.input_delta(), full.input_delta());
  for (std::size_t k = 0; k < full.covariances().size(); ++k) {
    EXPECT_EQ(split.covariances()[k], full.covariances()[k]) << k;
  }
  // The working sensor again: split, and the entries between groups zero as before.
  for (ChanceConstraintTube* tube : {&split, &full}) tube->Update(p.Sigma0, p.C, p.V);
  EXPECT_EQ(split.state_groups(), 3);
  ExpectSameTube(split, full);
}

// A group above kMaxSplitGroup states runs the full recursion; groups of 4 to 12 states run the
// split one with sizes known only at run time.
TEST(TubeGroups, GroupsAboveTheSplitLimitRunTheFullRecursion) {
  std::mt19937 rng(17);
  for (const std::vector<int>& sizes :
       {std::vector<int>{ChanceConstraintTube::kMaxSplitGroup + 1, 1},
        std::vector<int>{ChanceConstraintTube::kMaxSplitGroup, 5, 1}}) {
    const GroupedProblem p = MakeGrouped(rng, sizes, 8);
    const int n = p.problem.state_size;
    ChanceConstraintTube split(p.problem, Settings(n, true));
    ChanceConstraintTube full(p.problem, Settings(n, false));
    SetModelAndUpdate({&split, &full}, p.A, p.B, p.Sigma0, p.C, p.V);
    const bool fits = sizes[0] <= ChanceConstraintTube::kMaxSplitGroup;
    EXPECT_EQ(split.state_groups(), fits ? static_cast<int>(sizes.size()) : 1);
    ExpectSameTube(split, full);
  }
}

TEST(TubeGroups, ReuseWorksOnTopOfTheGroups) {
  std::mt19937 rng(14);
  const GroupedProblem p = MakeGrouped(rng, {2, 2, 2}, 10);
  const int n = p.problem.state_size;
  ChanceConstraintTube split(p.problem, Settings(n, true, 0.05));
  ChanceConstraintTube full(p.problem, Settings(n, false, 0.05));
  for (ChanceConstraintTube* tube : {&split, &full}) tube->SetModel(p.A, p.B);
  for (int step = 0; step < 6; ++step) {
    const Eigen::MatrixXd Sigma0 = (1.0 + 0.01 * step) * p.Sigma0;
    for (ChanceConstraintTube* tube : {&split, &full}) tube->Update(Sigma0, p.C, p.V);
    EXPECT_EQ(split.last_update_reused(), full.last_update_reused()) << step;
    ExpectSameTube(split, full);
  }
  EXPECT_GT(split.reused_updates(), 0);
  EXPECT_EQ(split.state_groups(), 3);
}

// Every Update regroups (after SetModel, and for a belief that couples every state on every
// other step), without allocating.
TEST(TubeGroups, SplitUpdatesDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counting unavailable (sanitizer or non-glibc build)";
  }
  std::mt19937 rng(15);
  const GroupedProblem p = MakeGrouped(rng, {2, 2, 2}, 25);
  const int n = p.problem.state_size;
  ChanceConstraintTube tube(p.problem, Settings(n, true));
  tube.SetModel(p.A, p.B);
  tube.Update(p.Sigma0, p.C, p.V);
  std::vector<Eigen::MatrixXd> beliefs, noises;
  for (int step = 0; step < 20; ++step) {
    beliefs.push_back((1.0 + 0.01 * step) * p.Sigma0);
    if (step % 2) {
      for (int i = 0; i + 1 < n; ++i) beliefs.back()(i, i + 1) = beliefs.back()(i + 1, i) = 1e-6;
    }
    noises.push_back((1.0 + 0.02 * step) * p.V);
  }
  std::vector<int> groups;
  groups.reserve(20);
  long allocations = 0;
  {
    testing::AllocationCounter counter;
    for (int step = 0; step < 20; ++step) {
      if (step % 2 == 0) tube.SetModel(p.A, p.B);  // regrouped after a model, or for the belief
      tube.Update(beliefs[static_cast<std::size_t>(step)], p.C,
                  noises[static_cast<std::size_t>(step)]);
      groups.push_back(tube.state_groups());
    }
    allocations = counter.Stop();
  }
  for (int step = 0; step < 20; ++step) {
    EXPECT_EQ(groups[static_cast<std::size_t>(step)], step % 2 ? 1 : 3) << "step " << step;
  }
  EXPECT_EQ(allocations, 0);
}

}  // namespace
}  // namespace epc
