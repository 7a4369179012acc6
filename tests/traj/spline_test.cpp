// Minimum-snap spline: interpolation, rest at the ends, continuity to snap, bounded time
// allocation.
#define EIGEN_RUNTIME_NO_MALLOC  // every file of this test binary defines it (one Eigen ODR)
#include "epc/traj/spline.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

#include "epc/traj/shapes.hpp"
#include "smoothness.hpp"
#include "testing/matchers.hpp"

namespace epc {
namespace {

Eigen::Matrix3Xd SomeWaypoints() {
  Eigen::Matrix3Xd W(3, 5);
  W << 0.0, 1.0, 2.5, 1.5, -0.5,  //
      0.0, 1.0, 0.2, -1.0, -0.5,  //
      1.0, 1.2, 1.5, 0.8, 1.0;
  return W;
}

TEST(MinimumSnapSpline, InterpolatesAndRestsAtTheEnds) {
  const Eigen::Matrix3Xd W = SomeWaypoints();
  const Eigen::VectorXd yaw = Eigen::VectorXd::LinSpaced(5, 0.0, 1.0);
  const MinimumSnapSpline s(W, yaw, Eigen::Vector4d(1.0, 1.5, 0.8, 2.0));
  EXPECT_DOUBLE_EQ(s.duration(), 5.3);
  for (int i = 0; i <= 4; ++i) {
    const FlatState f = s.Evaluate(s.knot_time(i));
    EXPECT_TRUE(testing::MatrixNear(f.position, W.col(i), 1e-10)) << "knot " << i;
    EXPECT_NEAR(f.yaw, yaw(i), 1e-10);
  }
  for (double t : {0.0, s.duration()}) {
    const FlatState f = s.Evaluate(t);
    EXPECT_LE(f.velocity.norm() + f.acceleration.norm() + f.jerk.norm(), 1e-9) << "t = " << t;
  }
}

TEST(MinimumSnapSpline, IsContinuousToSnapAndConsistent) {
  const MinimumSnapSpline s(SomeWaypoints(), Eigen::VectorXd(),
                            Eigen::Vector4d(1.0, 1.5, 0.8, 2.0));
  std::vector<double> knots;
  for (int i = 1; i < s.segment_count(); ++i) knots.push_back(s.knot_time(i));
  testing::ExpectContinuousToSnap(s, knots, 1e-6);
  testing::ExpectDerivativesConsistent(s, 200, 1e-4);
}

TEST(MinimumSnapSpline, SegmentPeaksAreThoseOfEvaluateBitForBit) {
  // SegmentPeaks evaluates only velocity and acceleration; FitWithBounds' time allocation depends
  // on its values, so they must equal Evaluate's exactly (the last sample lies on the next knot).
  const MinimumSnapSpline s(SomeWaypoints(), Eigen::VectorXd::LinSpaced(5, 0.0, 1.0),
                            Eigen::Vector4d(1.0, 1.5, 0.8, 2.0));
  for (int samples : {1, 7, 64}) {
    for (int i = 0; i < s.segment_count(); ++i) {
      Eigen::Vector2d expected = Eigen::Vector2d::Zero();
      for (int k = 0; k <= samples; ++k) {
        const FlatState f = s.Evaluate(s.knot_time(i) + s.segment_times()(i) * k / samples);
        expected(0) = std::max(expected(0), f.velocity.norm());
        expected(1) = std::max(expected(1), f.acceleration.norm());
      }
      const Eigen::Vector2d peaks = s.SegmentPeaks(i, samples);
      EXPECT_EQ(peaks(0), expected(0)) << "segment " << i << ", " << samples << " samples";
      EXPECT_EQ(peaks(1), expected(1)) << "segment " << i << ", " << samples << " samples";
    }
  }
}

TEST(MinimumSnapSpline, TimeAllocationRespectsSpeedAndAccelerationBounds) {
  MinimumSnapSpline::BoundSettings bounds;
  bounds.max_speed = 1.7;
  bounds.max_acceleration = 5.1;
  const MinimumSnapSpline s =
      MinimumSnapSpline::FitWithBounds(SomeWaypoints(), Eigen::VectorXd(), bounds);
  double v = 0.0, a = 0.0;
  for (int k = 0; k <= 20000; ++k) {
    const FlatState f = s.Evaluate(s.duration() * k / 20000);
    v = std::max(v, f.velocity.norm());
    a = std::max(a, f.acceleration.norm());
  }
  EXPECT_LE(v, bounds.max_speed);
  EXPECT_LE(a, bounds.max_acceleration);
  // ... and is not needlessly slow: one bound is nearly reached.
  EXPECT_GE(std::max(v / bounds.max_speed, a / bounds.max_acceleration), 0.95);
}

// Segments of 0.8 to 2.5 m (3x apart) in a zigzag: every segment, not only the worst, is
// reallocated close to its own bound instead of being stretched by the worst one's ratio (before
// the fix: 0.00-0.12 of the bound except the worst). The 1.5x cap on neighbouring times keeps the
// 1 m segment between the 2.5 m and 2.2 m ones at ~0.74; the others measure 0.82-0.99.
TEST(MinimumSnapSpline, EachSegmentOfUnevenWaypointsIsNearItsBound) {
  Eigen::Matrix3Xd W(3, 6);
  W << 0.0, 0.8, 3.2, 3.9, 6.0, 6.5,  //
      0.0, 0.2, 0.9, 0.2, 0.8, 0.1,   //
      1.0, 1.0, 1.2, 1.0, 1.1, 1.0;
  MinimumSnapSpline::BoundSettings bounds;
  bounds.max_speed = 1.7;
  bounds.max_acceleration = 5.1;
  const MinimumSnapSpline s = MinimumSnapSpline::FitWithBounds(W, Eigen::VectorXd(), bounds);
  for (int i = 0; i < s.segment_count(); ++i) {
    const Eigen::Vector2d p = s.SegmentPeaks(i, 2000);
    const double r = std::max(p(0) / bounds.max_speed, std::sqrt(p(1) / bounds.max_acceleration));
    EXPECT_LE(r, 1.0) << "segment " << i;
    EXPECT_GE(r, 0.7) << "segment " << i << " (T = " << s.segment_times()(i) << " s)";
  }
}

TEST(MinimumSnapSpline, RejectsBadArguments) {
  const Eigen::Matrix3Xd one = Eigen::Matrix3Xd::Zero(3, 1);
  EXPECT_THROW(MinimumSnapSpline(one, Eigen::VectorXd(), Eigen::VectorXd()), std::invalid_argument);
  EXPECT_THROW(MinimumSnapSpline(SomeWaypoints(), Eigen::VectorXd(), Eigen::Vector3d(1, 1, 1)),
               std::invalid_argument);
  EXPECT_THROW(MinimumSnapSpline(SomeWaypoints(), Eigen::VectorXd(), Eigen::Vector4d(1, 1, 0, 1)),
               std::invalid_argument);
  MinimumSnapSpline::BoundSettings bounds;
  EXPECT_THROW(MinimumSnapSpline::FitWithBounds(SomeWaypoints(), Eigen::VectorXd(), bounds),
               std::invalid_argument);
}

TEST(RandomSmoothTrajectory, IsSeededBoundedAndLongEnough) {
  RandomTrajectorySettings settings;
  settings.duration = 300.0;
  settings.seed = 17;
  const MinimumSnapSpline a = MakeRandomSmoothTrajectory(settings);
  const MinimumSnapSpline b = MakeRandomSmoothTrajectory(settings);
  settings.seed = 18;
  const MinimumSnapSpline c = MakeRandomSmoothTrajectory(settings);
  EXPECT_GE(a.duration(), 300.0);
  double v = 0.0, acc = 0.0;
  for (int k = 0; k <= 60000; ++k) {
    const double t = a.duration() * k / 60000;
    const FlatState fa = a.Evaluate(t), fb = b.Evaluate(t);
    ASSERT_EQ(fa.position, fb.position) << "t = " << t;
    v = std::max(v, fa.velocity.norm());
    acc = std::max(acc, fa.acceleration.norm());
  }
  EXPECT_LE(v, settings.max_speed);
  EXPECT_LE(acc, settings.max_acceleration);
  EXPECT_GE(std::max(v / settings.max_speed, acc / settings.max_acceleration), 0.9);
  EXPECT_NE(a.Evaluate(10.0).position, c.Evaluate(10.0).position);
  std::vector<double> knots;
  for (int i = 1; i < a.segment_count(); i += 7) knots.push_back(a.knot_time(i));
  testing::ExpectContinuousToSnap(a, knots, 1e-6);
}

// Seen while fuzzing the scenario reader: a huge or infinite duration (or a tiny spacing) made the
// waypoint count an undefined float-to-int conversion, or hours of spline fitting before any
// resource limit was checked. Refused before any waypoint is placed.
TEST(RandomSmoothTrajectory, RefusesSettingsNeedingTooManyWaypoints) {
  const auto message = [](RandomTrajectorySettings settings) {
    try {
      MakeRandomSmoothTrajectory(settings);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  RandomTrajectorySettings settings;
  settings.duration = 1e6;
  EXPECT_NE(message(settings).find("more than 3000"), std::string::npos) << message(settings);
  settings.duration = 1e300;
  EXPECT_NE(message(settings).find("waypoints"), std::string::npos) << message(settings);
  settings.duration = std::numeric_limits<double>::infinity();
  EXPECT_NE(message(settings).find("duration must be finite"), std::string::npos);
  settings.duration = 100.0;
  settings.min_spacing = settings.max_spacing = 1e-300;
  EXPECT_NE(message(settings).find("more than 3000"), std::string::npos) << message(settings);
  settings.min_spacing = 0.8;
  settings.max_spacing = 2.5;
  settings.max_speed = std::numeric_limits<double>::infinity();
  EXPECT_NE(message(settings).find("max_speed must be finite"), std::string::npos);
}

// Regression: the per-segment reallocation used to diverge on these reversal-heavy waypoints and
// the final uniform rescale slowed the whole spline ~200x (ch4_random_1000s: 0.008 m/s peak in
// its first 1000 s, 4.7 m covered).
TEST(RandomSmoothTrajectory, ReachesItsBoundsAndCoversTheDistanceTheyImply) {
  for (std::uint64_t seed : {1, 2, 3, 4}) {
    RandomTrajectorySettings settings;  // ch4_random_1000s: 1.7 m/s, 5.1 m/s^2, default box
    settings.duration = 60.0;
    settings.seed = seed;
    const MinimumSnapSpline s = MakeRandomSmoothTrajectory(settings);
    EXPECT_GE(s.duration(), settings.duration);
    EXPECT_LE(s.duration(), 2.0 * settings.duration) << "seed " << seed;
    double v = 0.0, acc = 0.0, length = 0.0;
    Eigen::Vector3d previous = s.Evaluate(0.0).position;
    constexpr int kSamples = 30000;
    for (int k = 1; k <= kSamples; ++k) {
      const FlatState f = s.Evaluate(s.duration() * k / kSamples);
      v = std::max(v, f.velocity.norm());
      acc = std::max(acc, f.acceleration.norm());
      length += (f.position - previous).norm();
      previous = f.position;
    }
    EXPECT_LE(v, settings.max_speed) << "seed " << seed;
    EXPECT_GE(v, 0.85 * settings.max_speed) << "seed " << seed;
    EXPECT_LE(acc, settings.max_acceleration) << "seed " << seed;
    // Speed binds: waypoints 0.8-2.5 m apart need d/v_max > sqrt(d/a_max) for d > 0.57 m, and
    // the accelerations come from the turns (measured 0.56-0.81 a_max at 60 s, ~0.86 at 1000 s).
    EXPECT_GE(acc, 0.5 * settings.max_acceleration) << "seed " << seed;
    // Waypoints 0.8-2.5 m apart in a 3 x 3 x 1.1 m box make most knots sharp turns or reversals,
    // where the spline nearly stops: a rest-to-rest degree-7 segment peaking at v_max averages
    // 16/35 = 0.46 v_max, and knots passed with speed only raise it (measured 0.60-0.65).
    EXPECT_GE(length / s.duration(), 0.45 * settings.max_speed) << "seed " << seed;
  }
}

}  // namespace
}  // namespace epc
