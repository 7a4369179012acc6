// Point-to-line ICP: recovers a known transform against the map and between two scans, its
// covariance is degenerate along the corridor and well conditioned in the room, it matches the
// empirical spread of the solutions over noisy scans, degenerate inputs give finite results.
#include "epc/localization/icp.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <cstdio>
#include <vector>

#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

Eigen::Vector3d Compose(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Rotation2Dd R(a(2));
  Eigen::Vector3d c;
  c.head<2>() = a.head<2>() + R * b.head<2>();
  c(2) = a(2) + b(2);
  return c;
}

double Nees(const Eigen::Vector3d& e, const Eigen::Matrix3d& P) { return e.dot(P.llt().solve(e)); }

class IcpTest : public ::testing::Test {
 protected:
  IcpTest() : map_(ShippedWallMap("room_corridor")), scanner_(Seeded(11)) {
    a_ = scanner_.MakeScan();
    b_ = scanner_.MakeScan();
    map_icp_.SetReference(map_);
  }
  static LaserScannerSettings Seeded(std::uint64_t seed) {
    LaserScannerSettings s;
    s.seed = seed;
    return s;
  }
  WallMap map_;
  LaserScanner scanner_;
  LaserScan a_, b_;
  PointToLineIcp map_icp_;
};

// In the room, from 10 cm / 3 deg off: the solution is within 4 sigma of the truth on every axis
// (sigma from its own covariance), and sigma is below a millimetre / a tenth of a milliradian.
TEST_F(IcpTest, ScanToMapRecoversTheTrueRoomPose) {
  for (const Eigen::Vector3d& truth :
       {Eigen::Vector3d(2.0, 0.0, 0.0), Eigen::Vector3d(4.0, 1.0, 0.5),
        Eigen::Vector3d(6.5, -1.0, 2.5)}) {
    scanner_.Scan(map_, truth, &a_);
    const IcpResult r = map_icp_.Align(a_, truth + Eigen::Vector3d(0.1, -0.08, 0.05));
    ASSERT_EQ(r.status, IcpStatus::kConverged) << ToString(r.status);
    EXPECT_GT(r.correspondences, 1000);
    const Eigen::Vector3d sigma = r.covariance.diagonal().cwiseSqrt();
    EXPECT_LT(sigma.head<2>().maxCoeff(), 1e-3);
    EXPECT_LT(sigma(2), 1e-4);
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT(std::abs(r.pose(k) - truth(k)), 4.0 * sigma(k)) << "axis " << k;
    }
    EXPECT_LT(r.rms_residual_m, 0.02);
  }
}

// Scan-to-scan, a 3 cm / 2 deg step between scans started from zero: within 4 sigma.
TEST_F(IcpTest, ScanToScanRecoversTheIncrement) {
  const Eigen::Vector3d first(3.0, -0.5, 0.4), step(0.03, 0.01, 0.035);
  scanner_.Scan(map_, first, &a_);
  scanner_.Scan(map_, Compose(first, step), &b_);
  PointToLineIcp odometry;
  odometry.SetReference(a_);
  EXPECT_GT(odometry.reference_size(), 800u);
  const IcpResult r = odometry.Align(b_, Eigen::Vector3d::Zero());
  ASSERT_EQ(r.status, IcpStatus::kConverged) << ToString(r.status);
  const Eigen::Vector3d sigma = r.covariance.diagonal().cwiseSqrt();
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(std::abs(r.pose(k) - step(k)), 4.0 * sigma(k)) << "axis " << k;
  }
}

// The corridor (x in [8, 60], y in [-1, 1]) seen from x = 20 heading along it: only the side
// walls, so x is unobservable; across it and in heading the solution is as good as in the room.
TEST_F(IcpTest, CorridorCovarianceIsDegenerateAlongItsAxis) {
  const Eigen::Vector3d truth(20.0, 0.2, 0.02);
  scanner_.Scan(map_, truth, &a_);
  const IcpResult r = map_icp_.Align(a_, truth + Eigen::Vector3d(0.05, 0.03, 0.01));
  EXPECT_EQ(r.status, IcpStatus::kDegenerate) << ToString(r.status);
  EXPECT_TRUE(r.covariance.allFinite());
  EXPECT_GT(r.covariance(0, 0) / r.covariance(1, 1), 1e6);
  EXPECT_LT(std::sqrt(r.covariance(1, 1)), 1e-3);
  EXPECT_NEAR(r.pose(1), truth(1), 4.0 * std::sqrt(r.covariance(1, 1)));
  EXPECT_NEAR(r.pose(2), truth(2), 4.0 * std::sqrt(r.covariance(2, 2)));
  // Along the axis the pose stays at the initial guess.
  EXPECT_NEAR(r.pose(0), truth(0) + 0.05, 1e-6);

  // Scan-to-scan in the corridor: the reference lines' normals are noisy, so the axis is not
  // exactly unobservable, but its variance is still orders of magnitude above the lateral one.
  scanner_.Scan(map_, Compose(truth, Eigen::Vector3d(0.015, 0.0, 0.002)), &b_);
  PointToLineIcp odometry;
  odometry.SetReference(a_);
  const IcpResult o = odometry.Align(b_, Eigen::Vector3d::Zero());
  EXPECT_TRUE(o.status == IcpStatus::kDegenerate || o.status == IcpStatus::kConverged)
      << ToString(o.status);
  EXPECT_GT(o.covariance(0, 0) / o.covariance(1, 1), 1e3);
}

// In the room the translational covariance is well conditioned: its axes within a factor 3.
TEST_F(IcpTest, RoomCovarianceIsWellConditioned) {
  for (const Eigen::Vector3d& truth :
       {Eigen::Vector3d(2.0, 0.0, 0.0), Eigen::Vector3d(4.0, 1.0, 0.5),
        Eigen::Vector3d(6.5, -1.0, 2.5), Eigen::Vector3d(1.5, 2.5, -0.8)}) {
    scanner_.Scan(map_, truth, &a_);
    const IcpResult r = map_icp_.Align(a_, truth);
    ASSERT_EQ(r.status, IcpStatus::kConverged) << ToString(r.status);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(r.covariance.topLeftCorner<2, 2>());
    EXPECT_LT(eig.eigenvalues()(1) / eig.eigenvalues()(0), 3.0) << "at " << truth.transpose();
  }
}

// Over K noisy scans from one pose, the solutions' spread matches the predicted covariance: the
// mean NEES lies in the two-sided 99.9% interval of chi-square(3K) / K, and each axis's sample
// variance is within 30% of the predicted one (its sampling error is sqrt(2 / K) = 8% at K = 300).
TEST_F(IcpTest, CovarianceMatchesTheEmpiricalSpread) {
  constexpr int kScans = 300;
  const Eigen::Vector3d truth(4.0, 1.0, 0.5);
  Eigen::Matrix3d predicted = Eigen::Matrix3d::Zero(), empirical = Eigen::Matrix3d::Zero();
  double nees = 0.0;
  for (int k = 0; k < kScans; ++k) {
    scanner_.Scan(map_, truth, &a_);
    const IcpResult r = map_icp_.Align(a_, truth + Eigen::Vector3d(0.03, -0.02, 0.01));
    ASSERT_EQ(r.status, IcpStatus::kConverged);
    const Eigen::Vector3d e = r.pose - truth;
    empirical += e * e.transpose() / kScans;
    predicted += r.covariance / kScans;
    nees += Nees(e, r.covariance) / kScans;
  }
  const boost::math::chi_squared chi2(3 * kScans);
  EXPECT_GT(nees, boost::math::quantile(chi2, 0.0005) / kScans);
  EXPECT_LT(nees, boost::math::quantile(chi2, 0.9995) / kScans);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(empirical(k, k) / predicted(k, k), 1.0, 0.3) << "axis " << k;
  }
}

// The same for scan-to-scan odometry, less tightly: the reference lines come from a noisy scan
// and the two scans sample the walls at different places, which the covariance only
// approximates (icp.hpp). The mean NEES stays below 2.5 times its expectation of 3.
TEST_F(IcpTest, ScanToScanCovarianceRoughlyMatchesTheEmpiricalSpread) {
  constexpr int kPairs = 150;
  const Eigen::Vector3d first(2.0, 0.0, 0.0), step(0.012, 0.004, 0.01);
  double nees = 0.0;
  PointToLineIcp odometry;
  for (int k = 0; k < kPairs; ++k) {
    scanner_.Scan(map_, first, &a_);
    scanner_.Scan(map_, Compose(first, step), &b_);
    odometry.SetReference(a_);
    const IcpResult r = odometry.Align(b_, Eigen::Vector3d::Zero());
    ASSERT_EQ(r.status, IcpStatus::kConverged);
    nees += Nees(r.pose - step, r.covariance) / kPairs;
  }
  EXPECT_GT(nees, 0.5 * 3.0);
  EXPECT_LT(nees, 2.5 * 3.0);
}

// Scan-to-scan odometry with the 3 cm range noise of ch5_ground_robot's scanner, over seeded
// pairs of scans. In the room its covariance is consistent: the mean NEES lies in the two-sided
// 99.9% chi-square band. In the corridor the side walls' noise-fitted normals fake information
// along the axis (before this was counted, 11 mm reported against 82 mm measured): every pair is
// degenerate, and the error is not larger than the covariance says (NEES below the band's top).
TEST(ScanToScanConsistency, NeesInItsChiSquareBandInTheRoomAndCorridor) {
  constexpr int kPairs = 120;
  const WallMap map = ShippedWallMap("room_corridor");
  LaserScannerSettings noisy;
  noisy.range_noise_std_m = 0.03;
  IcpSettings icp_settings;
  icp_settings.range_noise_std_m = noisy.range_noise_std_m;
  icp_settings.max_correspondence_distance_m = 0.1;  // the localization's odometry gate
  icp_settings.normal_max_rms_m = 1.5 * noisy.range_noise_std_m;
  const boost::math::chi_squared chi2(3 * kPairs);
  const double low = boost::math::quantile(chi2, 0.0005) / kPairs;
  const double high = boost::math::quantile(chi2, 0.9995) / kPairs;
  const Eigen::Vector3d step(0.015, 0.0, 0.0);  // 0.6 m/s over a 40 Hz scan period
  struct Place {
    const char* name;
    Eigen::Vector3d pose;
    bool corridor;
  };
  for (const Place& place :
       {Place{"room", {3.0, 0.0, 0.0}, false}, Place{"room, turned", {4.5, -1.2, 1.2}, false},
        Place{"corridor", {12.0, 0.0, 0.0}, true}}) {
    LaserScanner scanner(noisy);
    LaserScan a = scanner.MakeScan(), b = scanner.MakeScan();
    PointToLineIcp odometry(icp_settings);
    double nees = 0.0;
    int degenerate = 0;
    for (int k = 0; k < kPairs; ++k) {
      scanner.Reset(100 + static_cast<std::uint64_t>(k));
      scanner.Scan(map, place.pose, &a);
      scanner.Scan(map, Compose(place.pose, step), &b);
      odometry.SetReference(a);
      const IcpResult r = odometry.Align(b, step + Eigen::Vector3d(0.004, -0.003, 0.002));
      ASSERT_TRUE(r.status == IcpStatus::kConverged || r.status == IcpStatus::kDegenerate)
          << place.name << ": " << ToString(r.status);
      degenerate += r.status == IcpStatus::kDegenerate ? 1 : 0;
      nees += Nees(r.pose - step, r.covariance) / kPairs;
    }
    EXPECT_LT(nees, high) << place.name;
    if (place.corridor) {
      EXPECT_EQ(degenerate, kPairs) << place.name;
    } else {
      EXPECT_GT(nees, low) << place.name;
      EXPECT_EQ(degenerate, 0) << place.name;
    }
    std::printf("%s: mean NEES %.2f (band %.2f-%.2f), %d of %d degenerate\n", place.name, nees, low,
                high, degenerate, kPairs);
  }
}

TEST_F(IcpTest, DegenerateInputsGiveFiniteResults) {
  const Eigen::Vector3d guess(2.0, 0.5, 0.1);
  // An empty scan.
  a_.Clear();
  IcpResult r = map_icp_.Align(a_, guess);
  EXPECT_EQ(r.status, IcpStatus::kTooFewPoints);
  EXPECT_EQ(r.pose, guess);
  EXPECT_TRUE(r.covariance.allFinite());
  EXPECT_GT(r.covariance.diagonal().minCoeff(), 1.0);
  // An empty reference.
  PointToLineIcp nothing;
  nothing.SetReference(a_);
  EXPECT_EQ(nothing.reference_size(), 0u);
  scanner_.Scan(map_, guess, &b_);
  r = nothing.Align(b_, Eigen::Vector3d::Zero());
  EXPECT_EQ(r.status, IcpStatus::kTooFewPoints);
  EXPECT_TRUE(r.pose.allFinite() && r.covariance.allFinite());
  // A scan far from every wall (all beyond the gate): too few points.
  r = map_icp_.Align(b_, guess + Eigen::Vector3d(3.0, 3.0, 0.0));
  EXPECT_TRUE(r.pose.allFinite() && r.covariance.allFinite());
  // A non-finite guess.
  r = map_icp_.Align(b_, Eigen::Vector3d(NAN, 0.0, 0.0));
  EXPECT_EQ(r.status, IcpStatus::kTooFewPoints);
  EXPECT_TRUE(r.pose.allFinite() && r.covariance.allFinite());
  // Noise-free returns: the covariance is still positive definite.
  LaserScannerSettings exact;
  exact.range_noise_std_m = 0.0;
  LaserScanner perfect(exact);
  perfect.Scan(map_, guess, &b_);
  IcpSettings no_noise;
  no_noise.range_noise_std_m = 0.0;
  PointToLineIcp icp(no_noise);
  icp.SetReference(map_);
  r = icp.Align(b_, guess);
  EXPECT_EQ(r.status, IcpStatus::kConverged);
  EXPECT_EQ(r.covariance.llt().info(), Eigen::Success);
  EXPECT_LT((r.pose - guess).norm(), 1e-9);
}

TEST(IcpSettings, AreValidated) {
  IcpSettings s;
  s.max_iterations = 0;
  EXPECT_THROW(PointToLineIcp{s}, std::invalid_argument);
  s = {};
  s.degeneracy_ratio = 1.5;
  EXPECT_THROW(PointToLineIcp{s}, std::invalid_argument);
  s = {};
  s.max_correspondence_distance_m = -0.1;
  EXPECT_THROW(PointToLineIcp{s}, std::invalid_argument);
  EXPECT_STREQ(ToString(IcpStatus::kDegenerate),
               "degenerate (a direction of the pose is unobservable)");
}

TEST(LocalizationNoMalloc, AlignDoesNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  const WallMap map = ShippedWallMap("room_corridor");
  LaserScanner scanner;
  LaserScan a = scanner.MakeScan(), b = scanner.MakeScan();
  scanner.Scan(map, Eigen::Vector3d(2.0, 0.5, 0.3), &a);
  scanner.Scan(map, Eigen::Vector3d(2.01, 0.5, 0.31), &b);
  PointToLineIcp to_map, to_scan;
  to_map.SetReference(map);
  to_scan.SetReference(a);
  testing::AllocationCounter counter;
  const IcpResult r1 = to_map.Align(b, Eigen::Vector3d(2.0, 0.5, 0.3));
  const IcpResult r2 = to_scan.Align(b, Eigen::Vector3d::Zero());
  EXPECT_EQ(counter.Stop(), 0);
  EXPECT_EQ(r1.status, IcpStatus::kConverged);
  EXPECT_EQ(r2.status, IcpStatus::kConverged);
}

}  // namespace
}  // namespace epc
