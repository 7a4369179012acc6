// The laser-localization UKF: scans at 40 Hz while corrected at 200 Hz, its measurement model,
// NEES consistency of the pose over seeds on a drive through the room, growth of the belief along
// the corridor, no NaN when nothing is in range, argument checks.
#include "epc/localization/laser_localization.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <vector>

#include "epc/core/integrators.hpp"
#include "epc/sim/random.hpp"

namespace epc {
namespace {

Eigen::VectorXd DefaultProcessNoise() {
  Eigen::VectorXd q(8);
  q << 1e-4, 1e-3, 1e-4, 1e-3, 1e-4, 1e-3, 1e-2, 1e-2;  // the skid_steer plant's default
  return q;
}

constexpr double kDt = 0.005;  // 200 Hz

struct Drive {
  Eigen::Vector2d u{0.4, 0.3};  // v, omega commands
  double duration_s = 1.0;
  /// Standard deviations of the truth's process noise per step (none when empty): the filter's
  /// own, so that its model is exact.
  Eigen::VectorXd process_noise_std;
};

// Runs the estimator along a drive of the (model-exact) robot from `start`, with an initial
// belief error drawn from the initial covariance P0. Calls `at_scan(x_true)` after each update.
template <class F>
void RunDrive(LaserLocalizationEstimator& est, const SkidSteer& model,
              const SkidSteer::State& start, const Drive& drive, std::uint64_t seed, F at_scan) {
  const double p0 = 1e-4;
  NormalSampler normal(DeriveSeed(seed, 99));
  SkidSteer::State mean = start;
  for (int i = 0; i < 8; ++i) mean(i) += std::sqrt(p0) * normal();
  est.Reset(mean, Eigen::MatrixXd::Identity(8, 8) * p0);
  SkidSteer::State x = start;
  const int steps = static_cast<int>(std::round(drive.duration_s / kDt));
  long scans = 0;
  for (int k = 0; k < steps; ++k) {
    est.Correct(x, k * kDt);
    if (est.counts().scans != scans) {
      scans = est.counts().scans;
      at_scan(x);
    }
    est.Predict(drive.u, kDt);
    x = DiscreteStep<SkidSteer, double>(model, x, drive.u, kDt, 1);
    for (int i = 0; i < drive.process_noise_std.size(); ++i) {
      x(i) += drive.process_noise_std(i) * normal();
    }
  }
}

double PoseNees(const LaserLocalizationEstimator& est, const SkidSteer::State& x) {
  const int idx[3] = {0, 2, 4};
  Eigen::Vector3d e;
  Eigen::Matrix3d P;
  for (int i = 0; i < 3; ++i) {
    e(i) = est.mean()(idx[i]) - x(idx[i]);
    for (int j = 0; j < 3; ++j) P(i, j) = est.covariance()(idx[i], idx[j]);
  }
  return e.dot(P.llt().solve(e));
}

TEST(LaserLocalization, ScansAtTheScanRateAndReportsItsMeasurementModel) {
  const SkidSteer model;
  LaserLocalizationEstimator est(model, ShippedWallMap("room_corridor"), {}, DefaultProcessNoise(),
                                 1);
  const Eigen::MatrixXd& C = est.measurement_matrix();
  ASSERT_EQ(C.rows(), 6);
  ASSERT_EQ(C.cols(), 8);
  const int channel_state[6] = {0, 2, 4, 1, 3, 5};
  for (int c = 0; c < 6; ++c) {
    for (int s = 0; s < 8; ++s) EXPECT_EQ(C(c, s), s == channel_state[c] ? 1.0 : 0.0);
  }
  const SkidSteer::State start = model.ConsistentState(2.0, 0.0, 0.0, 0.3, 0.0);
  Drive drive;
  std::vector<Eigen::MatrixXd> V;
  RunDrive(est, model, start, drive, 1,
           [&](const SkidSteer::State&) { V.push_back(est.measurement_covariance()); });
  EXPECT_EQ(est.counts().scans, 40);  // 1 s at 40 Hz, Correct called at 200 Hz
  EXPECT_EQ(est.failed_updates(), 0);
  ASSERT_EQ(V.size(), 40u);
  // The first scan has no predecessor: its rates are not measured (failed_rate_std).
  EXPECT_NEAR(V[0](3, 3), 100.0, 1e-9);
  // Afterwards: millimetre poses and centimetre-per-second rates, block diagonal.
  for (std::size_t k = 1; k < V.size(); ++k) {
    EXPECT_LT(V[k].diagonal().head<2>().maxCoeff(), 1e-6);
    EXPECT_LT(V[k].diagonal().segment<2>(3).maxCoeff(), 1e-3);
    EXPECT_EQ((V[k].topRightCorner<3, 3>().norm()), 0.0);
  }
  // The V of the last update is kept between scans.
  EXPECT_EQ(est.measurement_covariance(), V.back());
}

// NEES of the pose [x, y, theta] over S seeds at every scan after the first half second of a
// curved drive through the room: at each scan, the seed-average is chi-square(3 S) / S if the
// filter is consistent. We require the average over all those scans to lie in the two-sided 99%
// interval of chi-square(3 S) / S and no single scan's seed-average to exceed its 99.9% quantile.
// (The time-average of correlated scans has a narrower spread than one scan's, so the interval
// used for it is conservative.)
TEST(LaserLocalization, PoseNeesIsConsistentOverSeeds) {
  constexpr int kSeeds = 20;
  const SkidSteer model;
  LaserLocalizationSettings settings;
  settings.scanner.beams = 541;  // half the beams: the same geometry at half the test time
  Drive drive;
  drive.duration_s = 1.0;
  drive.process_noise_std = DefaultProcessNoise();
  const SkidSteer::State start = model.ConsistentState(2.0, -0.5, 0.2, 0.4, 0.3);
  std::vector<double> per_scan;  // seed-sum per scan
  for (int seed = 0; seed < kSeeds; ++seed) {
    settings.scanner.seed = static_cast<std::uint64_t>(seed);
    LaserLocalizationEstimator est(model, ShippedWallMap("room_corridor"), settings,
                                   DefaultProcessNoise(), DeriveSeed(seed, 1));
    std::size_t k = 0;
    RunDrive(est, model, start, drive, static_cast<std::uint64_t>(seed),
             [&](const SkidSteer::State& x) {
               if (per_scan.size() <= k) per_scan.push_back(0.0);
               per_scan[k++] += PoseNees(est, x);
             });
    EXPECT_EQ(est.failed_updates(), 0);
  }
  const boost::math::chi_squared chi2(3 * kSeeds);
  const double lo = boost::math::quantile(chi2, 0.005) / kSeeds;
  const double hi = boost::math::quantile(chi2, 0.995) / kSeeds;
  const double worst_allowed = boost::math::quantile(chi2, 0.999) / kSeeds;
  double mean = 0.0;
  int counted = 0;
  for (std::size_t k = per_scan.size() / 2; k < per_scan.size(); ++k) {
    const double avg = per_scan[k] / kSeeds;
    EXPECT_LT(avg, worst_allowed) << "scan " << k;
    mean += avg;
    ++counted;
  }
  mean /= counted;
  EXPECT_GT(mean, lo);
  EXPECT_LT(mean, hi);
  RecordProperty("pose_nees_mean", std::to_string(mean));
}

// Along the corridor the map pins y and theta but not x: the belief's x variance grows while
// y's stays at millimetres; the degenerate registrations are counted.
TEST(LaserLocalization, BeliefGrowsAlongTheCorridorAxis) {
  const SkidSteer model;
  LaserLocalizationEstimator est(model, ShippedWallMap("room_corridor"), {}, DefaultProcessNoise(),
                                 3);
  const SkidSteer::State start = model.ConsistentState(20.0, 0.1, 0.0, 0.5, 0.0);
  Drive drive;
  drive.u = Eigen::Vector2d(0.5, 0.0);
  drive.duration_s = 1.0;
  RunDrive(est, model, start, drive, 3, [](const SkidSteer::State&) {});
  const Eigen::MatrixXd& P = est.covariance();
  EXPECT_GT(P(0, 0), 100.0 * P(2, 2));
  EXPECT_LT(std::sqrt(P(2, 2)), 2e-3);
  EXPECT_GT(est.counts().map_degenerate, 35);
  EXPECT_EQ(est.failed_updates(), est.counts().map_degenerate + est.counts().odometry_degenerate);
  EXPECT_TRUE(est.mean().allFinite());
  EXPECT_GT(est.measurement_covariance()(0, 0), 1.0);
}

// Nothing within range: every registration fails, the belief is kept (it only predicts) and
// stays finite; the failures are counted and V carries the failed variances.
TEST(LaserLocalization, NoReturnsNeverGiveNaN) {
  const SkidSteer model;
  const WallMap far({{{500, -1}, {500, 1}}});
  LaserLocalizationEstimator est(model, far, {}, DefaultProcessNoise(), 4);
  const SkidSteer::State start = model.ConsistentState(0.0, 0.0, 0.0, 0.3, 0.0);
  Drive drive;
  drive.duration_s = 0.5;
  RunDrive(est, model, start, drive, 4, [&](const SkidSteer::State&) {
    EXPECT_EQ(est.last_scan().size(), 0u);
    EXPECT_EQ(est.last_map_registration().status, IcpStatus::kTooFewPoints);
  });
  EXPECT_TRUE(est.mean().allFinite());
  EXPECT_TRUE(est.covariance().allFinite());
  EXPECT_TRUE(est.measurement_covariance().allFinite());
  EXPECT_EQ(est.counts().scans, 20);
  EXPECT_EQ(est.counts().map_failed, 20);
  EXPECT_EQ(est.counts().odometry_failed, 19);
  EXPECT_EQ(est.failed_updates(), 39);
  EXPECT_NEAR(est.measurement_covariance()(0, 0), 100.0, 1e-9);
  // The prediction alone, from a belief 1 cm off: the error stays at its initial size.
  EXPECT_LT(std::abs(est.mean()(0) - (start(0) + 0.15)), 0.1);
}

TEST(LaserLocalization, ChecksItsArguments) {
  const SkidSteer model;
  const WallMap map = ShippedWallMap("room_corridor");
  EXPECT_THROW(LaserLocalizationEstimator(model, WallMap(), {}, DefaultProcessNoise(), 0),
               std::invalid_argument);
  EXPECT_THROW(LaserLocalizationEstimator(model, map, {}, Eigen::VectorXd::Ones(3), 0),
               std::invalid_argument);
  LaserLocalizationSettings bad;
  bad.failed_pose_std(1) = 0.0;
  EXPECT_THROW(LaserLocalizationEstimator(model, map, bad, DefaultProcessNoise(), 0),
               std::invalid_argument);
  LaserLocalizationEstimator est(model, map, {}, DefaultProcessNoise(), 0);
  EXPECT_THROW(est.Correct(Eigen::VectorXd::Zero(3), 0.0), std::invalid_argument);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(8);
  x(0) = NAN;
  EXPECT_THROW(est.Correct(x, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace epc
