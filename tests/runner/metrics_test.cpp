#include "epc/runner/metrics.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <stdexcept>

#include "epc/runner/run_metrics.hpp"

namespace epc {
namespace {

TEST(Metrics, TrackingErrorOfKnownSeries) {
  Eigen::MatrixXd e(3, 2);
  e << 3, 0, 4, 0, 0, 0;  // norms 5 and 0
  const ErrorStats s = TrackingError(e);
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(12.5));
  EXPECT_DOUBLE_EQ(s.max, 5.0);
}

TEST(Metrics, CrossTrackAlongAndPerpendicular) {
  Eigen::MatrixXd e(3, 2), v(3, 2);
  e << 0.1, -0.2, 0.5, 0.0, 0.0, 0.0;
  v << 0.0, 0.0, 1.0, 1.0, 0.0, 0.0;  // moving along y
  const auto along = CrossTrackAlong(e, Eigen::Vector3d::UnitX());
  EXPECT_DOUBLE_EQ(along[0], 0.1);
  EXPECT_DOUBLE_EQ(along[1], -0.2);
  const auto perp = CrossTrackPerpendicular(e, v);
  EXPECT_NEAR(perp[0], 0.1, 1e-15);  // the 0.5 m along-track lag is not cross-track
  EXPECT_NEAR(perp[1], 0.2, 1e-15);
}

TEST(Metrics, MeanStdAndPerLap) {
  const MeanStd s = ComputeMeanStd({1, 2, 3, 4});
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.std, std::sqrt(1.25));
  const auto laps = PerLap({1, 3, 10, 20, 99}, {0, 0, 1, 1, -1});
  ASSERT_EQ(laps.size(), 2u);
  EXPECT_DOUBLE_EQ(laps.at(0).mean, 2.0);
  EXPECT_DOUBLE_EQ(laps.at(1).mean, 15.0);
}

TEST(Metrics, Violations) {
  const ViolationStats s = Violations({0.5, 1.2, -1.5, 0.0}, -1.0, 1.0);
  EXPECT_EQ(s.count, 2);
  EXPECT_DOUBLE_EQ(s.max, 0.5);
  EXPECT_DOUBLE_EQ(s.fraction, 0.5);
  EXPECT_EQ(Violations({1.0 + 1e-12}, -1.0, 1.0).count, 0);
}

TEST(Metrics, ClampedStepsAndTheirFraction) {
  const std::vector<char> c = ClampedSteps({0.5, 1.3, -2.0, 1.0}, {0.5, 1.0, -1.0, 1.0 + 1e-12});
  EXPECT_EQ(c, (std::vector<char>{0, 1, 1, 0}));
  EXPECT_DOUBLE_EQ(ClampFraction(c), 0.5);
  EXPECT_EQ(ClampFraction({}), 0.0);
  EXPECT_THROW(ClampedSteps({1.0}, {}), std::invalid_argument);
}

TEST(Metrics, RiseTimeOfAFirstOrderEstimate) {
  // Truth steps to 2 at t = 1 s; the estimate is a first-order lag with tau = 0.5 s, whose 90%
  // rise time is tau ln 10.
  std::vector<double> t, truth, est;
  double e = 0.0;
  const double dt = 1e-3, tau = 0.5;
  for (int k = 0; k <= 5000; ++k) {
    t.push_back(k * dt);
    const double d = k * dt >= 1.0 ? 2.0 : 0.0;
    truth.push_back(d);
    est.push_back(e);
    e += dt / tau * (d - e);
  }
  const auto r = RiseTimes(t, truth, est, 2.0);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_NEAR(r[0], tau * std::log(10.0), 3e-3);
}

TEST(Metrics, ControllerUsagePerLap) {
  const auto u = ControllerUsage({0, 1, 1, -1, 2}, {0, 0, 1, 1, 1}, 0.5);
  EXPECT_DOUBLE_EQ(u.at(0).at(0), 0.5);
  EXPECT_DOUBLE_EQ(u.at(0).at(1), 0.5);
  EXPECT_DOUBLE_EQ(u.at(1).at(0), 0.5);  // -1 counts as the intermediate controller
  EXPECT_DOUBLE_EQ(u.at(1).at(2), 0.5);
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

// An input limit checked on the applied command and on the loop's command before its clamp: the
// applied one stays in the box the clamp enforces, the pre-clamp one shows the excess.
TEST(Metrics, PreClampViolationsOfAnInputLimit) {
  RunLog log;
  log.AddColumns({"lap", "x", "ref_x", "tau", "loop_status", "loop_raw_tau"});
  const double raw[] = {0.5, 2.5, -1.0, -2.1, 1.999, 2.0};
  for (double r : raw) {
    double* row = log.BeginRow();
    row[0] = 0;
    row[1] = row[2] = 0.0;
    row[3] = std::clamp(r, -2.0, 2.0);  // what the controller sent
    row[4] = 0.0;
    row[5] = r;
  }
  RunMetricsSpec spec;
  spec.tracked = {"x"};
  spec.references = {"ref_x"};
  spec.quantity = "angle";
  spec.unit = "rad";
  spec.primary_loop = "loop";
  spec.limits = {ColumnLimit{"tau", -2.0, 2.0}, ColumnLimit{"x", -1.0, 1.0}};
  std::map<std::string, double> m;
  ComputeRunMetrics(log, spec, &m);
  EXPECT_EQ(m.at("violation_count_tau"), 0.0);  // the check that cannot fail
  EXPECT_EQ(m.at("preclamp_violation_count_tau"), 2.0);
  EXPECT_NEAR(m.at("preclamp_max_violation_tau"), 0.5, 1e-12);
  EXPECT_NEAR(m.at("preclamp_violation_fraction_tau"), 2.0 / 6.0, 1e-12);
  EXPECT_NEAR(m.at("clamp_fraction_tau"), 2.0 / 6.0, 1e-12);
  // A state bound has no pre-clamp command.
  EXPECT_EQ(m.count("preclamp_violation_count_x"), 0u);
  EXPECT_EQ(m.count("clamp_fraction_x"), 0u);
}

// The final error is the distance to the reference at the last step: a run that stalls behind
// the reference ends far from it even when its RMSE is modest.
TEST(Metrics, TheFinalErrorIsTheDistanceAtTheLastStep) {
  RunLog log;
  log.AddColumns({"lap", "x", "y", "ref_x", "ref_y", "loop_status"});
  const double rows[][4] = {{0.0, 0.0, 0.0, 0.0}, {1.0, 0.0, 1.5, 0.0}, {1.0, 1.0, 4.0, 5.0}};
  for (const auto& r : rows) {
    double* row = log.BeginRow();
    row[0] = 0;
    row[1] = r[0];
    row[2] = r[1];
    row[3] = r[2];
    row[4] = r[3];
    row[5] = 0.0;
  }
  RunMetricsSpec spec;
  spec.tracked = {"x", "y"};
  spec.references = {"ref_x", "ref_y"};
  spec.primary_loop = "loop";
  std::map<std::string, double> m;
  ComputeRunMetrics(log, spec, &m);
  EXPECT_NEAR(m.at("position_final_error_m"), 5.0, 1e-12);  // |(1, 1) - (4, 5)|
  EXPECT_NEAR(m.at("position_max_error_m"), 5.0, 1e-12);
}

// A slower loop's raw column serves when the primary loop does not command the input.
TEST(Metrics, RawCommandColumnOfTheLoopThatCommandsTheInput) {
  RunLog log;
  log.AddColumns({"inner_raw_tau", "outer_raw_f"});
  RunMetricsSpec spec;
  spec.primary_loop = "inner";
  spec.other_loops = {"outer"};
  EXPECT_EQ(RawCommandColumn(log, spec, "tau"), "inner_raw_tau");
  EXPECT_EQ(RawCommandColumn(log, spec, "f"), "outer_raw_f");
  EXPECT_EQ(RawCommandColumn(log, spec, "thrust"), "");
}

// Two laps, each with one sample inside the region and one outside: the peaks are kept apart.
TEST(Metrics, PeaksInsideAndOutsideARegion) {
  RunLog log;
  log.AddColumns({"lap", "x", "y", "ref_x", "ref_y", "loop_status"});
  struct Sample {
    int lap;
    double x, y, error;
  };
  const Sample samples[] = {{0, -1.0, 0.0, 0.3},
                            {0, 1.0, 0.0, 0.1},  // lap 1: in 0.3, out 0.1
                            {1, -1.0, 0.1, 0.2},
                            {1, 1.0, 0.0, 0.5}};  // lap 2: in 0.2, out 0.5
  for (const Sample& s : samples) {
    double* row = log.BeginRow();
    row[0] = s.lap;
    row[1] = s.x;
    row[2] = s.y;
    row[3] = s.x + s.error;  // the reference, `error` away along x
    row[4] = s.y;
    row[5] = 0.0;
  }
  RunMetricsSpec spec;
  spec.tracked = {"x", "y"};
  spec.references = {"ref_x", "ref_y"};
  spec.primary_loop = "loop";
  spec.region_min = Eigen::Vector2d(-1.5, -0.5);
  spec.region_max = Eigen::Vector2d(-0.5, 0.5);
  std::map<std::string, double> m;
  ComputeRunMetrics(log, spec, &m);
  EXPECT_NEAR(m.at("region_position_error_peak_m_lap1"), 0.3, 1e-12);
  EXPECT_NEAR(m.at("region_position_error_peak_m_lap2"), 0.2, 1e-12);
  EXPECT_NEAR(m.at("region_position_error_peak_mean_m"), 0.25, 1e-12);
  EXPECT_NEAR(m.at("region_position_error_peak_mean_second_half_m"), 0.2, 1e-12);
  EXPECT_NEAR(m.at("outside_region_position_error_peak_mean_m"), 0.3, 1e-12);
  EXPECT_NEAR(m.at("outside_region_position_error_peak_mean_second_half_m"), 0.5, 1e-12);
  EXPECT_NEAR(m.at("position_error_peak_mean_second_half_m"), 0.5, 1e-12);
}

}  // namespace
}  // namespace epc
