// UKF: equality with the Kalman filter on a linear-Gaussian model, NEES consistency on the
// skid-steer robot with time-varying localization noise, agreement with the EKF as P -> 0 on
// every shipped model, covariance repair, no allocation in Predict/Update, argument checks.
#define EIGEN_RUNTIME_NO_MALLOC  // every file of this test binary defines it (one Eigen ODR)
#include "epc/estimation/ukf.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <array>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <numbers>
#include <random>
#include <string>

#include "epc/core/linearize.hpp"
#include "epc/estimation/ekf.hpp"
#include "epc/sim/random.hpp"
#include "testing/allocation_counter.hpp"
#include "testing/matchers.hpp"
#include "testing/models.hpp"

namespace epc {
namespace {

using testing::MatrixNear;

// Double integrator driven through a first-order actuator: x = [p, v, b], p' = v,
// v' = b - d v, b' = k (u - b). Linear, so its RK4 discretization is exactly x+ = A x + B u.
struct LaggedDoubleIntegrator {
  static constexpr int kStateSize = 3;
  static constexpr int kInputSize = 1;
  static constexpr const char* kName = "lagged_double_integrator";
  double drag = 0.3;
  double lag_gain = 4.0;
  template <class T>
  Eigen::Matrix<T, 3, 1> Derivative(const Eigen::Matrix<T, 3, 1>& x,
                                    const Eigen::Matrix<T, 1, 1>& u) const {
    Eigen::Matrix<T, 3, 1> dx;
    dx << x(1), x(2) - T(drag) * x(1), T(lag_gain) * (u(0) - x(2));
    return dx;
  }
};

// Draws L z with z ~ N(0, I), i.e. a sample of N(0, L L^T).
template <int N>
Eigen::Matrix<double, N, 1> Sample(const Eigen::Matrix<double, N, N>& L, NormalSampler& normal) {
  Eigen::Matrix<double, N, 1> z;
  for (int i = 0; i < N; ++i) z(i) = normal();
  return L * z;
}

// The textbook Kalman filter of x+ = A x + B u + w, y = H x + v, on the model's discrete (A, B).
double WorstGapToTheKalmanFilter(const UkfSettings& settings, double* worst_mean_gap) {
  using Ukf = UnscentedKalmanFilter<LaggedDoubleIntegrator>;
  const LaggedDoubleIntegrator model;
  const double dt = 0.05;
  const int substeps = 3;
  const AffineModel lin = LinearizeDiscrete(model, Eigen::Vector3d::Zero(),
                                            Eigen::Matrix<double, 1, 1>::Zero(), dt, substeps);
  EXPECT_LE(lin.c.cwiseAbs().maxCoeff(), 1e-15);
  const Eigen::Matrix3d A = lin.A;
  const Eigen::Vector3d B = lin.B;
  Eigen::Matrix<double, 2, 3> H;
  H << 1.0, 0.0, 0.0, 0.0, 1.0, 0.5;
  const Eigen::Matrix3d Q = Eigen::Vector3d(1e-6, 4e-4, 1e-3).asDiagonal();
  const Eigen::Matrix3d P0 = Eigen::Vector3d(0.04, 0.01, 0.09).asDiagonal();
  const Eigen::Vector3d x0(0.5, -0.2, 0.1);

  Ukf ukf(model, H, Q, substeps, settings);
  ukf.Reset(x0, P0);
  Eigen::Vector3d x = x0;
  Eigen::Matrix3d P = P0;

  NormalSampler normal(11);
  const Eigen::Matrix3d Lq = Q.llt().matrixL();
  Eigen::Vector3d truth = x0 + Sample<3>(Eigen::Matrix3d(P0.llt().matrixL()), normal);
  double worst_cov_gap = 0.0;
  *worst_mean_gap = 0.0;
  auto record = [&] {
    worst_cov_gap = std::max(
        worst_cov_gap, (ukf.covariance() - P).cwiseAbs().maxCoeff() / P.cwiseAbs().maxCoeff());
    *worst_mean_gap = std::max(*worst_mean_gap, (ukf.mean() - x).cwiseAbs().maxCoeff());
  };
  for (int k = 0; k < 50; ++k) {
    const Eigen::Matrix<double, 1, 1> u(std::sin(0.3 * k) - 0.5 * truth(0));
    truth = A * truth + B * u + Sample<3>(Lq, normal);
    EXPECT_EQ(ukf.Predict(u, dt), UkfStatus::kOk);
    x = A * x + B * u;
    P = A * P * A.transpose() + Q;
    record();
    // Measurement noise that grows and shrinks, with a changing correlation.
    const double s = 0.05 * (1.0 + 0.9 * std::sin(0.4 * k)), rho = 0.6 * std::cos(0.25 * k);
    Eigen::Matrix2d R;
    R << s * s, rho * s * 0.1, rho * s * 0.1, 0.01;
    const Eigen::Vector2d y =
        H * truth + Eigen::Matrix2d(R.llt().matrixL()) * Eigen::Vector2d(normal(), normal());
    EXPECT_EQ(ukf.Update(y, R), UkfStatus::kOk);
    const Eigen::Matrix2d S = H * P * H.transpose() + R;
    const Eigen::Matrix<double, 3, 2> K = P * H.transpose() * S.inverse();
    x += K * (y - H * x);
    P -= K * S * K.transpose();
    P = 0.5 * (P + P.transpose()).eval();
    record();
  }
  return worst_cov_gap;
}

TEST(UnscentedKalmanFilter, EqualsTheKalmanFilterOnALinearGaussianModel) {
  // The unscented transform is exact for a linear map whatever its scaling; the default and the
  // "local" alpha = 1e-3 (weights of order 1e6, the hardest case for rounding) both match.
  UkfSettings local;
  local.alpha = 1e-3;
  UkfSettings wide;
  wide.alpha = 0.5;
  wide.kappa = 3.0 - LaggedDoubleIntegrator::kStateSize;  // Julier's n + kappa = 3
  for (const UkfSettings& settings : {UkfSettings{}, local, wide}) {
    SCOPED_TRACE(::testing::Message()
                 << "alpha " << settings.alpha << ", kappa " << settings.kappa);
    double mean_gap = 0.0;
    const double cov_gap = WorstGapToTheKalmanFilter(settings, &mean_gap);
    EXPECT_LE(cov_gap, 1e-9);
    EXPECT_LE(mean_gap, 1e-9);
  }
}

// Monte Carlo consistency on the robot of Ch. 5. Truth x_{k+1} = F(x_k, u_k) + w_k with the
// filter's own RK4 discretization F and w ~ N(0, Q); localization y = [x, y, theta] + v with a
// covariance R_k that grows and shrinks (as the laser's does along a corridor). For a consistent
// filter the NEES e_k' P_k^-1 e_k at a fixed step k is chi-square with n = 8 degrees of freedom,
// so its average over the 200 independent seeds lies in
// [chi2_inv(0.025, 200 n), chi2_inv(0.975, 200 n)] / 200 with 95% probability. That band is
// asserted once, at the last step: every further fixed-time check adds up to 5% of false failures
// of a consistent filter (over 21 seed streams, 6 of the 84 averages at steps 25, 50, 100 and 150
// fell outside it, this stream's step 50 among them at 7.18; with 2000 seeds the averages at every
// fifth step lie in [7.85, 8.27]). The other steps are recorded as properties; the time-and-seed
// average of correlated samples has no chi-square band and is only required to be near n.
//
// The rate states xdot, ydot, thetadot are redundant: nothing else depends on them, so they are
// unobservable and their variance grows, but Q > 0 on every state keeps P^- >= Q positive
// definite, so P^-1 e is a plain Cholesky solve; a failed factorization fails the test instead of
// being regularized away.
TEST(UnscentedKalmanFilter, NeesIsChiSquareConsistentOnTheSkidSteerRobot) {
  constexpr int kSeeds = 200, kSteps = 150, n = SkidSteer::kStateSize;
  constexpr std::array<int, 4> kCheckSteps = {25, 50, 100, 150};
  const double dt = 0.04;  // 25 Hz
  const int substeps = 2;
  const SkidSteer model;
  using Ukf = UnscentedKalmanFilter<SkidSteer>;
  using Matrix8 = Ukf::Matrix;

  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, n);
  H(0, SkidSteerIndex::kX) = H(1, SkidSteerIndex::kY) = H(2, SkidSteerIndex::kTheta) = 1.0;
  SkidSteer::State q;
  q << 1e-6, 1e-4, 1e-6, 1e-4, 1e-6, 1e-4, 4e-3, 4e-3;
  const Matrix8 Q = q.asDiagonal();
  SkidSteer::State p0;
  p0 << 1e-4, 2.5e-3, 1e-4, 2.5e-3, 4e-4, 2.5e-3, 0.09, 0.09;
  const Matrix8 P0 = p0.asDiagonal();
  const Matrix8 Lq = q.cwiseSqrt().asDiagonal(), L0 = p0.cwiseSqrt().asDiagonal();
  const SkidSteer::State x0 = model.ConsistentState(0.0, 0.0, 0.0, 0.5, 0.0);

  std::array<double, kCheckSteps.size()> nees{};
  double time_and_seed_average = 0.0;
  for (int seed = 0; seed < kSeeds; ++seed) {
    NormalSampler normal(DeriveSeed(2024, static_cast<std::uint64_t>(seed)));
    Ukf ukf(model, H, Q, substeps);
    ukf.Reset(x0, P0);
    SkidSteer::State truth = x0 + Sample<n>(L0, normal);
    std::size_t check = 0;
    for (int k = 1; k <= kSteps; ++k) {
      const double t = (k - 1) * dt;
      const SkidSteer::Input u(0.8 + 0.2 * std::sin(0.4 * t), 0.7 * std::sin(0.5 * t));
      truth =
          DiscreteStep<SkidSteer, double>(model, truth, u, dt, substeps) + Sample<n>(Lq, normal);
      ASSERT_EQ(ukf.Predict(u, dt), UkfStatus::kOk);
      const double s_pos =
          0.05 * (1.0 + 0.8 * std::sin(2.0 * std::numbers::pi * t / 2.0));  // 1 to 9 cm
      const double s_theta = 0.02 * (1.0 + 0.8 * std::cos(2.0 * std::numbers::pi * t / 3.0));
      const double rho = 0.4 * std::sin(t);
      Eigen::Matrix3d R =
          Eigen::Vector3d(s_pos * s_pos, s_pos * s_pos, s_theta * s_theta).asDiagonal();
      R(0, 1) = R(1, 0) = rho * s_pos * s_pos;
      const Eigen::Matrix3d Lr = R.llt().matrixL();
      const Eigen::Vector3d y = H * truth + Lr * Eigen::Vector3d(normal(), normal(), normal());
      ASSERT_EQ(ukf.Update(y, R), UkfStatus::kOk);
      const Eigen::LLT<Matrix8> llt(ukf.covariance());
      ASSERT_EQ(llt.info(), Eigen::Success) << "seed " << seed << ", step " << k;
      const SkidSteer::State e = truth - ukf.mean();
      const double nees_k = e.dot(llt.solve(e));
      time_and_seed_average += nees_k / (kSeeds * kSteps);
      if (check < kCheckSteps.size() && k == kCheckSteps[check]) nees[check++] += nees_k / kSeeds;
    }
  }
  const boost::math::chi_squared chi2(n * kSeeds);
  const double lo = boost::math::quantile(chi2, 0.025) / kSeeds;
  const double hi = boost::math::quantile(chi2, 0.975) / kSeeds;
  for (std::size_t i = 0; i < kCheckSteps.size(); ++i) {
    RecordProperty("nees_step_" + std::to_string(kCheckSteps[i]), std::to_string(nees[i]));
  }
  static_assert(kCheckSteps.back() == kSteps);
  EXPECT_GE(nees.back(), lo);
  EXPECT_LE(nees.back(), hi);
  RecordProperty("nees_band", std::to_string(lo) + " " + std::to_string(hi));
  RecordProperty("nees_time_and_seed_average", std::to_string(time_and_seed_average));
  EXPECT_NEAR(time_and_seed_average, n, 0.5);
}

// As P -> 0 the sigma points span the linearization: the UKF's prediction tends to the EKF's
// (mean F(x, u), covariance A P A^T + Q) on every shipped model, and Update is the EKF's.
template <class Model>
class UnscentedKalmanFilterContract : public ::testing::Test {};
TYPED_TEST_SUITE(UnscentedKalmanFilterContract, testing::ShippedModels);

TYPED_TEST(UnscentedKalmanFilterContract, TendsToTheEkfForASmallCovariance) {
  using Model = TypeParam;
  constexpr int n = Model::kStateSize;
  using Matrix = typename UnscentedKalmanFilter<Model>::Matrix;
  const Model model = testing::ModelFixture<Model>::Make();
  std::mt19937_64 rng(5);
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(1, n);
  const Matrix Q = Matrix::Identity() * 1e-6;
  const Matrix P0 = Matrix::Identity() * 1e-8;
  const double dt = 0.01;
  for (int trial = 0; trial < 5; ++trial) {
    const StateOf<Model> x = testing::ModelFixture<Model>::RandomState(rng);
    const InputOf<Model> u = testing::ModelFixture<Model>::RandomInput(rng);
    UnscentedKalmanFilter<Model> ukf(model, H, Q, 2);
    ExtendedKalmanFilter<Model> ekf(model, H, Q, 2);
    ukf.Reset(x, P0);
    ekf.Reset(x, P0);
    ASSERT_EQ(ukf.Predict(u, dt), UkfStatus::kOk);
    ekf.Predict(u, dt);
    EXPECT_TRUE(MatrixNear(ukf.mean(), ekf.mean(), 1e-9, 1e-9));
    EXPECT_TRUE(MatrixNear(ukf.covariance(), ekf.covariance(), 1e-13, 1e-6));
    const Eigen::VectorXd y = Eigen::VectorXd::Constant(1, x(0) + 1e-3);
    const Eigen::MatrixXd R = Eigen::MatrixXd::Constant(1, 1, 1e-6);
    ASSERT_EQ(ukf.Update(y, R), UkfStatus::kOk);
    ASSERT_EQ(ekf.Update(y, R), EkfStatus::kOk);
    EXPECT_TRUE(MatrixNear(ukf.mean(), ekf.mean(), 1e-9, 1e-9));
    EXPECT_TRUE(MatrixNear(ukf.covariance(), ekf.covariance(), 1e-13, 1e-6));
  }
}

TEST(UnscentedKalmanFilter, RepairsAnIndefiniteCovarianceInsteadOfEmittingNaN) {
  const SkidSteer model;
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(3, 8);
  UnscentedKalmanFilter<SkidSteer> ukf(model, H,
                                       UnscentedKalmanFilter<SkidSteer>::Matrix::Identity() * 1e-6);
  UnscentedKalmanFilter<SkidSteer>::Matrix P =
      UnscentedKalmanFilter<SkidSteer>::Matrix::Identity() * 1e-2;
  P(0, 1) = P(1, 0) = 2e-2;  // eigenvalues -1e-2 and 3e-2 in the (0, 1) block
  const SkidSteer::State x = model.ConsistentState(1.0, 2.0, 0.3, 0.5, 0.1);
  ukf.Reset(x, P);
  EXPECT_EQ(ukf.Predict(SkidSteer::Input(0.5, 0.1), 0.02),
            UkfStatus::kCovarianceNotPositiveDefinite);
  EXPECT_EQ(ukf.covariance_repairs(), 1);
  EXPECT_TRUE(ukf.mean().allFinite());
  EXPECT_TRUE(ukf.covariance().allFinite());
  EXPECT_EQ(Eigen::LLT<UnscentedKalmanFilter<SkidSteer>::Matrix>(ukf.covariance()).info(),
            Eigen::Success);
  // A zero covariance (a known state) is singular: repaired with a jitter of 1e-9.
  ukf.Reset(x, UnscentedKalmanFilter<SkidSteer>::Matrix::Zero());
  EXPECT_EQ(ukf.Predict(SkidSteer::Input(0.5, 0.1), 0.02),
            UkfStatus::kCovarianceNotPositiveDefinite);
  EXPECT_EQ(ukf.covariance_repairs(), 2);
  EXPECT_TRUE(MatrixNear(
      ukf.mean(), DiscreteStep<SkidSteer, double>(model, x, SkidSteer::Input(0.5, 0.1), 0.02),
      1e-6));
  EXPECT_EQ(ukf.Predict(SkidSteer::Input(0.5, 0.1), 0.02), UkfStatus::kOk);  // P >= Q now
  EXPECT_EQ(ukf.covariance_repairs(), 2);
  EXPECT_STREQ(ToString(UkfStatus::kOk), "ok");
  EXPECT_STRNE(ToString(UkfStatus::kCovarianceNotPositiveDefinite), "unknown");
}

TEST(UnscentedKalmanFilter, RejectsBadArgumentsAndReportsIndefiniteInnovation) {
  using Ukf = UnscentedKalmanFilter<LaggedDoubleIntegrator>;
  const LaggedDoubleIntegrator model;
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(2, 3);
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  EXPECT_THROW(Ukf(model, Eigen::MatrixXd::Identity(2, 4), I), std::invalid_argument);
  EXPECT_THROW(Ukf(model, Eigen::MatrixXd::Zero(0, 3), I), std::invalid_argument);
  EXPECT_THROW(Ukf(model, H, -I), std::invalid_argument);
  Eigen::Matrix3d asymmetric = I;
  asymmetric(0, 1) = 0.5;
  EXPECT_THROW(Ukf(model, H, asymmetric), std::invalid_argument);
  EXPECT_THROW(Ukf(model, H, I, 0), std::invalid_argument);
  for (double alpha : {0.0, -1.0, 1.5, std::nan("")}) {
    UkfSettings s;
    s.alpha = alpha;
    EXPECT_THROW(Ukf(model, H, I, 1, s), std::invalid_argument) << "alpha " << alpha;
  }
  UkfSettings bad_beta;
  bad_beta.beta = -1.0;
  EXPECT_THROW(Ukf(model, H, I, 1, bad_beta), std::invalid_argument);
  UkfSettings bad_kappa;
  bad_kappa.kappa = -3.0;  // n + kappa = 0
  EXPECT_THROW(Ukf(model, H, I, 1, bad_kappa), std::invalid_argument);
  UkfSettings bad_jitter;
  bad_jitter.repair_jitter = 0.0;
  EXPECT_THROW(Ukf(model, H, I, 1, bad_jitter), std::invalid_argument);

  Ukf ukf(model, H, I * 1e-4);
  EXPECT_THROW(ukf.Update(Eigen::Vector3d::Zero(), Eigen::Matrix2d::Identity()),
               std::invalid_argument);
  EXPECT_THROW(ukf.Update(Eigen::Vector2d::Zero(), Eigen::Matrix3d::Identity()),
               std::invalid_argument);
  EXPECT_THROW(ukf.Update(Eigen::Vector2d(NAN, 0.0), Eigen::Matrix2d::Identity()),
               std::invalid_argument);
  EXPECT_THROW(ukf.Update(Eigen::Vector2d::Zero(), Eigen::Matrix2d::Constant(INFINITY)),
               std::invalid_argument);
  const Eigen::Matrix<double, 1, 1> u(0.1);
  EXPECT_THROW(ukf.Predict(Eigen::Matrix<double, 1, 1>(NAN), 0.01), std::invalid_argument);
  EXPECT_THROW(ukf.Predict(u, 0.0), std::invalid_argument);
  EXPECT_THROW(ukf.Predict(u, INFINITY), std::invalid_argument);
  EXPECT_THROW(ukf.Reset(Eigen::Vector3d(NAN, 0.0, 0.0), I), std::invalid_argument);
  EXPECT_THROW(ukf.Reset(Eigen::Vector3d::Zero(), I * INFINITY), std::invalid_argument);

  ukf.Reset(Eigen::Vector3d(1.0, 2.0, 3.0), I);
  EXPECT_EQ(ukf.Update(Eigen::Vector2d::Zero(), -2.0 * Eigen::Matrix2d::Identity()),
            UkfStatus::kInnovationNotPositiveDefinite);
  EXPECT_TRUE(MatrixNear(ukf.mean(), Eigen::Vector3d(1.0, 2.0, 3.0), 0.0));  // unchanged
  EXPECT_TRUE(MatrixNear(ukf.covariance(), I, 0.0));
  EXPECT_STREQ(ToString(UkfStatus::kInnovationNotPositiveDefinite),
               "innovation covariance not positive definite");
}

// Predict (including the repair path) and Update allocate nothing: the C allocator is counted
// (tests/testing/allocation_counter.hpp) and Eigen's own guard is off while they run.
template <class Model>
long AllocationsOfPredictAndUpdate() {
  using Ukf = UnscentedKalmanFilter<Model>;
  constexpr int n = Model::kStateSize;
  const Model model = testing::ModelFixture<Model>::Make();
  std::mt19937_64 rng(3);
  const StateOf<Model> x = testing::ModelFixture<Model>::RandomState(rng);
  const InputOf<Model> u = testing::ModelFixture<Model>::RandomInput(rng);
  const int m = n >= 3 ? 3 : 1;
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(m, n);
  Ukf ukf(model, H, Ukf::Matrix::Identity() * 1e-4, 2);
  ukf.Reset(x, Ukf::Matrix::Identity() * 1e-3);
  ukf.SetInputNoise(Ukf::InputMatrix::Identity() * 1e-4);  // its Predict allocates nothing too
  const Eigen::VectorXd y = H * x + Eigen::VectorXd::Constant(m, 0.01);
  const Eigen::MatrixXd R = Eigen::MatrixXd::Identity(m, m) * 1e-4;
  const Eigen::MatrixXd bad_R = -R;
  const typename Ukf::Matrix zero = Ukf::Matrix::Zero();
  UkfStatus s[5];
  long count = 0;
  {
    testing::AllocationCounter counter;
    Eigen::internal::set_is_malloc_allowed(false);
    s[0] = ukf.Predict(u, 0.01);
    s[1] = ukf.Update(y, R);
    s[2] = ukf.Update(y, bad_R);
    ukf.Reset(x, zero);
    s[3] = ukf.Predict(u, 0.01);
    s[4] = ukf.Update(y, R);
    Eigen::internal::set_is_malloc_allowed(true);
    count = counter.Stop();
  }
  EXPECT_EQ(s[0], UkfStatus::kOk);
  EXPECT_EQ(s[1], UkfStatus::kOk);
  EXPECT_EQ(s[2], UkfStatus::kInnovationNotPositiveDefinite);
  EXPECT_EQ(s[3], UkfStatus::kCovarianceNotPositiveDefinite);
  EXPECT_EQ(s[4], UkfStatus::kOk);
  EXPECT_TRUE(ukf.mean().allFinite());
  return count;
}

TEST(UkfNoMalloc, PredictAndUpdateDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  EXPECT_EQ(AllocationsOfPredictAndUpdate<SkidSteer>(), 0);
  EXPECT_EQ(AllocationsOfPredictAndUpdate<Quadrotor>(), 0);
  EXPECT_EQ(AllocationsOfPredictAndUpdate<QuadrotorAttitude>(), 0);
  EXPECT_EQ(AllocationsOfPredictAndUpdate<QuadrotorTranslation>(), 0);
  EXPECT_EQ(AllocationsOfPredictAndUpdate<Pendulum>(), 0);
}

}  // namespace
}  // namespace epc
