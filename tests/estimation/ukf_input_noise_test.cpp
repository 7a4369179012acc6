// UKF input noise: on a linear model it is B Sigma_u B^T; on the skid-steer robot (A.2) driving
// down a corridor where only its heading and lateral position are measured, the unmeasured x-dot
// keeps a bounded variance under a velocity-loop disturbance, where a diagonal process noise on
// every state random-walks it; argument checks.
#define EIGEN_RUNTIME_NO_MALLOC  // every file of this test binary defines it (one Eigen ODR)
#include <gtest/gtest.h>

#include <cmath>

#include "epc/core/linearize.hpp"
#include "epc/estimation/ukf.hpp"
#include "testing/matchers.hpp"

namespace epc {
namespace {

using testing::MatrixNear;

// x = [p, v], p' = v, v' = k (u - v): linear, so the RK4 step is exactly x+ = A x + B u.
struct VelocityLoop {
  static constexpr int kStateSize = 2;
  static constexpr int kInputSize = 1;
  static constexpr const char* kName = "velocity_loop";
  template <class T>
  Eigen::Matrix<T, 2, 1> Derivative(const Eigen::Matrix<T, 2, 1>& x,
                                    const Eigen::Matrix<T, 1, 1>& u) const {
    return Eigen::Matrix<T, 2, 1>(x(1), T(6.0) * (u(0) - x(1)));
  }
};

TEST(UkfInputNoise, AddsBSigmaBTransposeOnALinearModel) {
  using Ukf = UnscentedKalmanFilter<VelocityLoop>;
  const double dt = 0.05;
  const AffineModel lin = LinearizeDiscrete(VelocityLoop{}, Eigen::Vector2d::Zero(),
                                            Eigen::Matrix<double, 1, 1>::Zero(), dt, 2);
  const Eigen::Matrix2d Q = Eigen::Vector2d(1e-6, 1e-5).asDiagonal();
  const Eigen::Matrix2d P0 = Eigen::Vector2d(0.01, 0.04).asDiagonal();
  const double input_variance = 0.09;
  Ukf ukf(VelocityLoop{}, Eigen::MatrixXd::Identity(1, 2), Q, 2);
  ukf.SetInputNoise(Ukf::InputMatrix::Constant(input_variance));
  ukf.Reset(Eigen::Vector2d(0.3, -0.1), P0);
  ASSERT_EQ(ukf.Predict(Eigen::Matrix<double, 1, 1>(0.4), dt), UkfStatus::kOk);
  const Eigen::Matrix2d expected =
      lin.A * P0 * lin.A.transpose() + Q + input_variance * lin.B * lin.B.transpose();
  EXPECT_TRUE(MatrixNear(ukf.covariance(), expected, 1e-12));

  ukf.SetInputNoise(Ukf::InputMatrix::Zero());  // zero: none
  ukf.Reset(Eigen::Vector2d(0.3, -0.1), P0);
  ASSERT_EQ(ukf.Predict(Eigen::Matrix<double, 1, 1>(0.4), dt), UkfStatus::kOk);
  EXPECT_TRUE(MatrixNear(ukf.covariance(), lin.A * P0 * lin.A.transpose() + Q, 1e-12));
}

// The corridor of ch5_ground_robot: the robot drives along x at 0.5 m/s, its commands known, and
// only y and theta are measured (both registrations are degenerate along the corridor's axis).
// Returns the filter's x-dot standard deviation after `seconds`.
double CorridorXDotStd(const Eigen::Matrix<double, 8, 1>& process_std,
                       const Eigen::Vector2d& input_std, double seconds) {
  using Ukf = UnscentedKalmanFilter<SkidSteer>;
  const SkidSteer model;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(2, 8);
  H(0, SkidSteerIndex::kY) = 1.0;
  H(1, SkidSteerIndex::kTheta) = 1.0;
  Ukf ukf(model, H, Ukf::Matrix(process_std.array().square().matrix().asDiagonal()));
  ukf.SetInputNoise(input_std.array().square().matrix().asDiagonal());
  const SkidSteer::State x0 = model.ConsistentState(8.0, 0.0, 0.0, 0.5, 0.0);
  ukf.Reset(x0, Ukf::Matrix(Eigen::Matrix<double, 8, 1>::Constant(0.027 * 0.027).asDiagonal()));
  const Eigen::Vector2d u(0.5, 0.0);
  const Eigen::Matrix2d R = Eigen::Vector2d(1e-4, 1e-5).asDiagonal();
  const double dt = 0.005;  // the 200 Hz control loop
  const int steps = static_cast<int>(std::lround(seconds / dt));
  SkidSteer::State truth = x0;
  for (int k = 1; k <= steps; ++k) {
    ukf.Predict(u, dt);
    truth = DiscreteStep<SkidSteer, double>(model, truth, u, dt, 1);
    if (k % 5 == 0) {  // the 40 Hz scans
      EXPECT_EQ(ukf.Update(Eigen::Vector2d(truth(2), truth(4)), R), UkfStatus::kOk);
    }
  }
  EXPECT_TRUE(ukf.mean().allFinite());
  return std::sqrt(ukf.covariance()(SkidSteerIndex::kXDot, SkidSteerIndex::kXDot));
}

TEST(UkfInputNoise, UnmeasuredXDotStaysBoundedUnderAVelocityLoopDisturbance) {
  // The diagonal process noise the skid-steer plant used to give its filter: every state,
  // rates and wheel speeds included, takes its own noise. x-dot - v cos(theta) is never restored
  // by (A.2), so x-dot's variance grows linearly with time.
  Eigen::Matrix<double, 8, 1> diagonal;
  diagonal << 1e-4, 1e-3, 1e-4, 1e-3, 1e-4, 1e-3, 1e-2, 1e-2;
  const double diagonal_10s = CorridorXDotStd(diagonal, Eigen::Vector2d::Zero(), 10.0);
  const double diagonal_40s = CorridorXDotStd(diagonal, Eigen::Vector2d::Zero(), 40.0);
  EXPECT_GT(diagonal_40s, 1.6 * diagonal_10s);  // sqrt(4) = 2 for a pure random walk

  // The same per-step wheel-speed disturbance entered as the velocity loop's (noise on the
  // commands; see ch5_ground_robot.yaml for the conversion), the pose keeping its own.
  Eigen::Matrix<double, 8, 1> pose_only;
  pose_only << 1e-4, 0, 1e-4, 0, 1e-4, 0, 0, 0;
  const Eigen::Vector2d input(0.024, 0.096);
  const double input_10s = CorridorXDotStd(pose_only, input, 10.0);
  const double input_40s = CorridorXDotStd(pose_only, input, 40.0);
  EXPECT_LT(input_40s, 1.05 * input_10s);  // bounded: it no longer grows
  EXPECT_LT(input_40s, 0.5 * diagonal_40s);
  EXPECT_LT(input_40s, 0.03);  // at most the 0.027 m/s the corridor starts from, plus the loop's
}

TEST(UkfInputNoise, RejectsACovarianceThatIsNotSymmetricPositiveSemidefinite) {
  using Ukf = UnscentedKalmanFilter<SkidSteer>;
  Ukf ukf(SkidSteer{}, Eigen::MatrixXd::Identity(8, 8), Ukf::Matrix::Identity() * 1e-6);
  Ukf::InputMatrix asymmetric;
  asymmetric << 1.0, 0.5, 0.0, 1.0;
  EXPECT_THROW(ukf.SetInputNoise(asymmetric), std::invalid_argument);
  EXPECT_THROW(ukf.SetInputNoise(-Ukf::InputMatrix::Identity()), std::invalid_argument);
  Ukf::InputMatrix nan = Ukf::InputMatrix::Identity();
  nan(0, 0) = std::nan("");
  EXPECT_THROW(ukf.SetInputNoise(nan), std::invalid_argument);
  EXPECT_NO_THROW(ukf.SetInputNoise(Ukf::InputMatrix::Zero()));
}

}  // namespace
}  // namespace epc
