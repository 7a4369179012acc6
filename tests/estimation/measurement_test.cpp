// Measurement models: noise zones (Ch. 5), laser localization, seeding, validation.
#define EIGEN_RUNTIME_NO_MALLOC  // every file of this test binary defines it (one Eigen ODR)
#include "epc/estimation/measurement.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace epc {
namespace {

TEST(GaussianMeasurement, Chapter5LineNoiseActsOnlyWhereYIsInTheBand) {
  GaussianMeasurement sensor(
      MeasurementSettings::Chapter5LineNoise(MeasurementSettings::MotionCaptureTranslation()));
  EXPECT_EQ(sensor.size(), 3);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(6), sigma(3);
  x(1) = 0.2;
  sensor.StandardDeviation(x, 0.0, sigma);
  EXPECT_NEAR(sigma(0), std::hypot(1e-3, 0.03), 1e-15);
  x(1) = -0.7;
  sensor.StandardDeviation(x, 0.0, sigma);
  EXPECT_DOUBLE_EQ(sigma(2), 1e-3);
}

TEST(GaussianMeasurement, Chapter5HeightNoiseActsBelowOneMetre) {
  GaussianMeasurement sensor(
      MeasurementSettings::Chapter5HeightNoise(MeasurementSettings::MotionCaptureQuadrotor()));
  Eigen::VectorXd x = Eigen::VectorXd::Zero(12), sigma(6);
  x(2) = 0.8;
  sensor.StandardDeviation(x, 0.0, sigma);
  EXPECT_NEAR(sigma(2), std::hypot(1e-3, 0.03), 1e-15);
  EXPECT_DOUBLE_EQ(sigma(3), 2e-3);  // attitude channels are not affected
  x(2) = 1.2;
  sensor.StandardDeviation(x, 0.0, sigma);
  EXPECT_DOUBLE_EQ(sigma(2), 1e-3);
}

TEST(GaussianMeasurement, MotionCaptureWithGyroAlsoObservesTheBodyRates) {
  const MeasurementSettings s = MeasurementSettings::MotionCaptureWithGyroQuadrotor();
  GaussianMeasurement sensor(s);
  EXPECT_EQ(sensor.size(), 9);
  EXPECT_EQ(s.measured, (std::vector<int>{0, 1, 2, 6, 7, 8, 9, 10, 11}));
  Eigen::VectorXd x = Eigen::VectorXd::Zero(12), sigma(9);
  sensor.StandardDeviation(x, 0.0, sigma);
  EXPECT_DOUBLE_EQ(sigma(0), 1e-3);  // position, as motion capture alone
  EXPECT_DOUBLE_EQ(sigma(3), 2e-3);  // attitude
  EXPECT_DOUBLE_EQ(sigma(6), 5e-3);  // the gyro
}

TEST(GaussianMeasurement, SampleStatisticsMatchTheReportedCovariance) {
  MeasurementSettings s =
      MeasurementSettings::Chapter5LineNoise(MeasurementSettings::MotionCaptureTranslation());
  s.seed = 11;
  GaussianMeasurement sensor(s);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(6), y(3);
  x.head<3>() << 1.0, 0.0, 1.5;
  Eigen::MatrixXd R(3, 3);
  const int n = 20000;
  Eigen::Vector3d sq = Eigen::Vector3d::Zero();
  for (int k = 0; k < n; ++k) {
    sensor.Measure(x, 0.0, y, R);
    sq += (y - x.head<3>()).cwiseAbs2();
  }
  EXPECT_TRUE(R.isDiagonal());
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(sq(i) / n / R(i, i), 1.0, 0.04);
}

TEST(GaussianMeasurement, LaserNoiseGrowsDeeperInsideSparseRegions) {
  GaussianMeasurement laser(MeasurementSettings::LaserLocalization(
      {Eigen::AlignedBox2d(Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(4.0, 4.0))}, 0.03, 0.1));
  EXPECT_EQ(laser.size(), 3);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(8), sigma(3);
  x(0) = -1.0;
  x(2) = 2.0;
  laser.StandardDeviation(x, 0.0, sigma);
  EXPECT_DOUBLE_EQ(sigma(0), 0.01);
  x(0) = 0.5;  // 0.5 m inside
  laser.StandardDeviation(x, 0.0, sigma);
  EXPECT_NEAR(sigma(0), std::hypot(0.01, 0.03 + 0.05), 1e-15);
  x(0) = 2.0;  // 2 m inside (the centre)
  laser.StandardDeviation(x, 0.0, sigma);
  EXPECT_NEAR(sigma(1), std::hypot(0.01, 0.03 + 0.2), 1e-15);
  EXPECT_NEAR(sigma(2), std::hypot(0.005, 0.03 + 0.2), 1e-15);
}

TEST(GaussianMeasurement, TimeWindowsAndSeeds) {
  MeasurementSettings s = MeasurementSettings::MotionCaptureTranslation();
  NoiseZone zone;
  zone.t_begin = 1.0;
  zone.t_end = 2.0;
  zone.sigma = 0.1;
  s.zones = {zone};
  s.seed = 3;
  GaussianMeasurement a(s), b(s);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(6), sigma(3), ya(3), yb(3);
  a.StandardDeviation(x, 1.5, sigma);
  EXPECT_NEAR(sigma(0), std::hypot(1e-3, 0.1), 1e-15);
  a.StandardDeviation(x, 2.0, sigma);
  EXPECT_DOUBLE_EQ(sigma(0), 1e-3);
  Eigen::MatrixXd R(3, 3);
  a.Measure(x, 0.0, ya, R);
  b.Measure(x, 0.0, yb, R);
  EXPECT_EQ(ya, yb);
  Eigen::internal::set_is_malloc_allowed(false);
  a.Measure(x, 0.0, ya, R);
  Eigen::internal::set_is_malloc_allowed(true);
}

TEST(MeasurementSettings, RejectsBadValues) {
  MeasurementSettings s;
  s.measured = {0, 7};
  s.sigma = Eigen::Vector2d(1e-3, 1e-3);
  EXPECT_THROW(GaussianMeasurement{s}, std::invalid_argument);
  s = {};
  s.sigma = Eigen::Vector2d(1e-3, 1e-3);
  EXPECT_THROW(GaussianMeasurement{s}, std::invalid_argument);
  s = {};
  s.sigma(0) = 0.0;
  EXPECT_THROW(GaussianMeasurement{s}, std::invalid_argument);
}

}  // namespace
}  // namespace epc
