// Wall map and laser scanner: ray casting against hand-computed hits, the shipped map's corridor,
// beam geometry, range noise, dropped returns, argument checks, no allocation in Scan.
#include "epc/localization/wall_map.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "epc/localization/laser_scanner.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

// The box [0, 4] x [0, 2], walls in the order south, east, north, west.
WallMap Box() {
  return WallMap({{{0, 0}, {4, 0}}, {{4, 0}, {4, 2}}, {{4, 2}, {0, 2}}, {{0, 2}, {0, 0}}});
}

TEST(WallMap, CastRayHitsTheNearestWall) {
  const WallMap map = Box();
  const Eigen::Vector2d o(1.0, 0.5);
  RayHit h = map.CastRay(o, {1, 0}, 30.0);
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.range, 3.0, 1e-12);
  EXPECT_EQ(h.segment, 1);
  h = map.CastRay(o, {0, -2}, 30.0);  // direction need not be unit
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.range, 0.5, 1e-12);
  EXPECT_EQ(h.segment, 0);
  // 45 degrees up: y = 2 at x = 2.5, range 1.5 sqrt(2).
  h = map.CastRay(o, {1, 1}, 30.0);
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.range, 1.5 * std::sqrt(2.0), 1e-12);
  EXPECT_EQ(h.segment, 2);
  // atan(1/3) up-left from (1, 0.5): hits the west wall x = 0 at y = 0.5 + 1/3.
  h = map.CastRay(o, {-3, 1}, 30.0);
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.range, std::sqrt(1.0 + 1.0 / 9.0), 1e-12);
  EXPECT_EQ(h.segment, 3);
}

TEST(WallMap, CastRayRespectsTheMaximumRangeAndMisses) {
  const WallMap map = Box();
  EXPECT_FALSE(map.CastRay({1.0, 0.5}, {1, 0}, 2.9).hit);
  EXPECT_TRUE(map.CastRay({1.0, 0.5}, {1, 0}, 3.0).hit);
  // From outside, pointing away.
  EXPECT_FALSE(map.CastRay({5.0, 1.0}, {1, 0}, 30.0).hit);
  // From outside, pointing in: the east wall first.
  const RayHit h = map.CastRay({6.0, 1.0}, {-1, 0}, 30.0);
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.range, 2.0, 1e-12);
  EXPECT_EQ(h.segment, 1);
  // Along a wall (parallel): the wall is not hit, the one at its end is.
  const RayHit along = map.CastRay({1.0, 0.0}, {1, 0}, 30.0);
  ASSERT_TRUE(along.hit);
  EXPECT_EQ(along.segment, 1);
  EXPECT_NEAR(along.range, 3.0, 1e-12);
  // A zero direction or a negative range: no hit.
  EXPECT_FALSE(map.CastRay({1.0, 0.5}, {0, 0}, 30.0).hit);
  EXPECT_FALSE(map.CastRay({1.0, 0.5}, {1, 0}, -1.0).hit);
}

TEST(WallMap, RoomCorridorEndIsBeyondTheScannerRange) {
  const WallMap map = ShippedWallMap("room_corridor");
  // 40 m from the corridor's far end (x = 60).
  EXPECT_FALSE(map.CastRay({20.0, 0.0}, {1, 0}, 30.0).hit);
  const RayHit far = map.CastRay({20.0, 0.0}, {1, 0}, 50.0);
  ASSERT_TRUE(far.hit);
  EXPECT_NEAR(far.range, 40.0, 1e-12);
  // Sideways: the walls at y = +-1.
  EXPECT_NEAR(map.CastRay({20.0, 0.25}, {0, 1}, 30.0).range, 0.75, 1e-12);
  EXPECT_NEAR(map.CastRay({20.0, 0.25}, {0, -1}, 30.0).range, 1.25, 1e-12);
  // Through the doorway into the room: the west wall at x = 0.
  EXPECT_NEAR(map.CastRay({20.0, 0.0}, {-1, 0}, 30.0).range, 20.0, 1e-12);
}

TEST(WallMap, RejectsBadSegmentsAndUnknownNames) {
  EXPECT_THROW(WallMap({{{0, 0}, {0, 0}}}), std::invalid_argument);
  EXPECT_THROW(WallMap({{{0, 0}, {1, 0}}, {{0, NAN}, {1, 0}}}), std::invalid_argument);
  try {
    ShippedWallMap("nowhere");
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("room_corridor"), std::string::npos) << e.what();
  }
}

TEST(LaserScanner, BeamGeometryAndNoiseFreeReturnsLieOnTheWalls) {
  LaserScannerSettings s;
  s.range_noise_std_m = 0.0;
  LaserScanner scanner(s);
  EXPECT_NEAR(scanner.bearing(0), -0.75 * std::numbers::pi, 1e-12);
  EXPECT_NEAR(scanner.bearing(540), 0.0, 1e-12);
  EXPECT_NEAR(scanner.bearing(1080), 0.75 * std::numbers::pi, 1e-12);
  EXPECT_NEAR(scanner.period(), 0.025, 1e-15);
  const WallMap map = Box();
  LaserScan scan = scanner.MakeScan();
  const Eigen::Vector3d pose(1.0, 0.5, 0.3);
  scanner.Scan(map, pose, &scan);
  ASSERT_EQ(scan.size(), 1081u);  // a closed box: every beam returns
  const Eigen::Rotation2Dd R(pose(2));
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const Eigen::Vector2d w = R * scan.point[i] + pose.head<2>();
    const double to_wall =
        std::min({std::abs(w.x()), std::abs(w.x() - 4.0), std::abs(w.y()), std::abs(w.y() - 2.0)});
    ASSERT_LT(to_wall, 1e-9) << "return " << i << " at " << w.transpose();
  }
  // The forward beam (540) hits the east wall: (4 - 1) / cos(0.3).
  EXPECT_EQ(scan.beam[540], 540);
  EXPECT_NEAR(scan.range[540], 3.0 / std::cos(0.3), 1e-9);
}

TEST(LaserScanner, RangeNoiseHasTheConfiguredSpreadAndIsSeeded) {
  LaserScannerSettings s;
  s.seed = 3;
  LaserScanner a(s), b(s), truth([] {
    LaserScannerSettings t;
    t.range_noise_std_m = 0.0;
    return t;
  }());
  const WallMap map = Box();
  LaserScan sa = a.MakeScan(), sb = b.MakeScan(), st = truth.MakeScan();
  const Eigen::Vector3d pose(2.0, 1.0, 0.0);
  a.Scan(map, pose, &sa);
  b.Scan(map, pose, &sb);
  truth.Scan(map, pose, &st);
  ASSERT_EQ(sa.size(), st.size());
  double sum2 = 0.0;
  for (std::size_t i = 0; i < sa.size(); ++i) {
    EXPECT_EQ(sa.range[i], sb.range[i]);
    sum2 += (sa.range[i] - st.range[i]) * (sa.range[i] - st.range[i]);
  }
  const double std_dev = std::sqrt(sum2 / static_cast<double>(sa.size()));
  // 1081 samples: the sample std is within 3 x 0.01 / sqrt(2 x 1081) of 0.01.
  EXPECT_NEAR(std_dev, 0.01, 3.0 * 0.01 / std::sqrt(2.0 * 1081.0));
}

TEST(LaserScanner, DropsReturnsBeyondRange) {
  LaserScannerSettings s;
  s.max_range_m = 2.5;
  s.range_noise_std_m = 0.0;
  LaserScanner scanner(s);
  LaserScan scan = scanner.MakeScan();
  scanner.Scan(Box(), Eigen::Vector3d(0.5, 1.0, 0.0), &scan);
  EXPECT_GT(scan.size(), 0u);
  for (double r : scan.range) EXPECT_LE(r, 2.5);
  // Nothing in range at all: an empty scan.
  const WallMap far({{{100, -1}, {100, 1}}});
  scanner.Scan(far, Eigen::Vector3d::Zero(), &scan);
  EXPECT_EQ(scan.size(), 0u);
  // A non-finite pose: an empty scan, not NaN points.
  scanner.Scan(Box(), Eigen::Vector3d(NAN, 1.0, 0.0), &scan);
  EXPECT_EQ(scan.size(), 0u);
}

TEST(LaserScanner, SettingsAreValidated) {
  LaserScannerSettings s;
  s.beams = 1;
  EXPECT_THROW(LaserScanner{s}, std::invalid_argument);
  s = {};
  s.field_of_view_deg = 400;
  EXPECT_THROW(LaserScanner{s}, std::invalid_argument);
  s = {};
  s.range_noise_std_m = -1;
  EXPECT_THROW(LaserScanner{s}, std::invalid_argument);
  s = {};
  s.scan_rate_hz = 0;
  EXPECT_THROW(LaserScanner{s}, std::invalid_argument);
}

TEST(LocalizationNoMalloc, ScanDoesNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  const WallMap map = ShippedWallMap("room_corridor");
  LaserScanner scanner;
  LaserScan scan = scanner.MakeScan();
  testing::AllocationCounter counter;
  scanner.Scan(map, Eigen::Vector3d(2.0, 0.5, 0.3), &scan);
  EXPECT_EQ(counter.Stop(), 0);
}

}  // namespace
}  // namespace epc
