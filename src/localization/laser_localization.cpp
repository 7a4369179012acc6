#include "epc/localization/laser_localization.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "epc/core/check.hpp"

namespace epc {
namespace {

Eigen::Matrix<double, 8, 8> ProcessNoise(const Eigen::VectorXd& std_dev) {
  EPC_CHECK(std_dev.size() == SkidSteer::kStateSize,
            "LaserLocalizationEstimator: process_noise_std must have "
                << SkidSteer::kStateSize << " entries, got " << std_dev.size());
  EPC_CHECK(std_dev.allFinite() && (std_dev.array() >= 0.0).all(),
            "LaserLocalizationEstimator: process_noise_std must be finite and >= 0");
  return std_dev.array().square().matrix().asDiagonal();
}

// The selection of [x, y, theta, x_dot, y_dot, theta_dot] from the 8 states.
Eigen::MatrixXd Selection() {
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(LaserLocalizationEstimator::kChannels, 8);
  const int channel_state[6] = {SkidSteerIndex::kX,     SkidSteerIndex::kY,
                                SkidSteerIndex::kTheta, SkidSteerIndex::kXDot,
                                SkidSteerIndex::kYDot,  SkidSteerIndex::kThetaDot};
  for (int c = 0; c < 6; ++c) C(c, channel_state[c]) = 1.0;
  return C;
}

bool Usable(const IcpResult& r) {
  return (r.status == IcpStatus::kConverged || r.status == IcpStatus::kDegenerate) &&
         r.pose.allFinite() && r.covariance.allFinite();
}

Eigen::Matrix2d Rotation(double theta) {
  Eigen::Matrix2d R;
  R << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  return R;
}

}  // namespace

void LaserLocalizationSettings::UseScannerNoise() {
  map_icp.range_noise_std_m = scanner.range_noise_std_m;
  odometry_icp.range_noise_std_m = scanner.range_noise_std_m;
  // A straight wall's returns scatter about their line by the range noise: the corner test
  // (RMS off the fitted line) must sit above it, or noisier scans keep no reference line at all
  // and scan-to-scan odometry fails (measured with 3 cm noise: every registration, and a
  // y-dot estimate 0.38 m/s RMS off in the room). 1.5 sigma_r, the default's ratio at 1 cm.
  for (IcpSettings* icp : {&map_icp, &odometry_icp}) {
    icp->normal_max_rms_m = std::max(icp->normal_max_rms_m, 1.5 * scanner.range_noise_std_m);
  }
}

void LaserLocalizationSettings::Validate() const {
  scanner.Validate();
  map_icp.Validate();
  odometry_icp.Validate();
  EPC_CHECK(failed_pose_std.allFinite() && (failed_pose_std.array() > 0.0).all(),
            "LaserLocalizationSettings.failed_pose_std must be finite and > 0");
  EPC_CHECK(failed_rate_std.allFinite() && (failed_rate_std.array() > 0.0).all(),
            "LaserLocalizationSettings.failed_rate_std must be finite and > 0");
}

LaserLocalizationEstimator::LaserLocalizationEstimator(const SkidSteer& model, WallMap map,
                                                       LaserLocalizationSettings settings,
                                                       const Eigen::VectorXd& process_noise_std,
                                                       std::uint64_t seed,
                                                       const Eigen::VectorXd& input_noise_std)
    : settings_((settings.Validate(), std::move(settings))),
      map_(std::move(map)),
      scanner_(settings_.scanner),
      map_icp_(settings_.map_icp),
      odometry_icp_(settings_.odometry_icp),
      C_(Selection()),
      filter_(model, C_, ProcessNoise(process_noise_std)),
      scan_(scanner_.MakeScan()),
      y_(Eigen::VectorXd::Zero(kChannels)),
      mean_(filter_.mean()),
      V_(Eigen::MatrixXd::Zero(kChannels, kChannels)),
      covariance_(filter_.covariance()) {
  EPC_CHECK(!map_.empty(), "LaserLocalizationEstimator: the map has no walls");
  if (input_noise_std.size() != 0) {
    EPC_CHECK(input_noise_std.size() == SkidSteer::kInputSize && input_noise_std.allFinite() &&
                  (input_noise_std.array() >= 0.0).all(),
              "LaserLocalizationEstimator: input_noise_std must have " << SkidSteer::kInputSize
                                                                       << " finite entries >= 0");
    filter_.SetInputNoise(input_noise_std.array().square().matrix().asDiagonal());
  }
  map_icp_.SetReference(map_);
  scanner_.Reset(seed);
  FailedPose();
  FailedRates();
}

void LaserLocalizationEstimator::Reset(const Eigen::VectorXd& mean,
                                       const Eigen::MatrixXd& covariance) {
  CheckSize(mean, 8, 1, "LaserLocalizationEstimator::Reset: mean");
  CheckSize(covariance, 8, 8, "LaserLocalizationEstimator::Reset: covariance");
  filter_.Reset(mean, covariance);
  scanned_ = false;
  counts_ = {};
  map_result_ = odometry_result_ = IcpResult{};
  FailedPose();
  FailedRates();
  Cache();
}

void LaserLocalizationEstimator::FailedPose() {
  V_.topLeftCorner<3, 3>() = settings_.failed_pose_std.array().square().matrix().asDiagonal();
  y_.head<3>() = Eigen::Vector3d(filter_.mean()(0), filter_.mean()(2), filter_.mean()(4));
}

void LaserLocalizationEstimator::FailedRates() {
  V_.bottomRightCorner<3, 3>() = settings_.failed_rate_std.array().square().matrix().asDiagonal();
  y_.tail<3>() = Eigen::Vector3d(filter_.mean()(1), filter_.mean()(3), filter_.mean()(5));
}

void LaserLocalizationEstimator::Correct(const Eigen::VectorXd& x_true, double t) {
  CheckSize(x_true, 8, 1, "LaserLocalizationEstimator::Correct: x_true");
  EPC_CHECK(x_true.allFinite() && std::isfinite(t),
            "LaserLocalizationEstimator::Correct: x_true and t must be finite");
  const double period = scanner_.period();
  if (scanned_ && t < last_scan_t_ + period * (1.0 - 1e-6)) return;

  scanner_.Scan(map_, Eigen::Vector3d(x_true(0), x_true(2), x_true(4)), &scan_);
  ++counts_.scans;
  const Ukf::State& prior = filter_.mean();
  const Eigen::Vector3d predicted(prior(0), prior(2), prior(4));

  map_result_ = map_icp_.Align(scan_, predicted);
  if (Usable(map_result_)) {
    y_.head<3>() = map_result_.pose;
    V_.topLeftCorner<3, 3>() = map_result_.covariance;
    if (map_result_.status == IcpStatus::kDegenerate) ++counts_.map_degenerate;
  } else {
    FailedPose();
    ++counts_.map_failed;
  }
  V_.topRightCorner<3, 3>().setZero();
  V_.bottomLeftCorner<3, 3>().setZero();

  const double elapsed = t - last_scan_t_;
  if (scanned_ && elapsed > 0.0) {
    // The predicted increment, in the frame of the last scan, starts the registration.
    const Eigen::Matrix2d R_last = Rotation(last_scan_pose_(2));
    Eigen::Vector3d guess;
    guess.head<2>() = R_last.transpose() * (predicted.head<2>() - last_scan_pose_.head<2>());
    guess(2) = predicted(2) - last_scan_pose_(2);
    odometry_result_ = odometry_icp_.Align(scan_, guess);
    if (Usable(odometry_result_)) {
      Eigen::Matrix3d G = Eigen::Matrix3d::Zero();
      G.topLeftCorner<2, 2>() = R_last / elapsed;
      G(2, 2) = 1.0 / elapsed;
      y_.tail<3>() = G * odometry_result_.pose;
      Eigen::Matrix3d V_rate = G * odometry_result_.covariance * G.transpose();
      V_.bottomRightCorner<3, 3>() = 0.5 * (V_rate + V_rate.transpose());
      if (odometry_result_.status == IcpStatus::kDegenerate) ++counts_.odometry_degenerate;
    } else {
      FailedRates();
      ++counts_.odometry_failed;
    }
  } else {
    odometry_result_ = IcpResult{};
    FailedRates();
  }
  odometry_icp_.SetReference(scan_);

  if (filter_.Update(y_, V_) != UkfStatus::kOk) ++counts_.filter_rejected;
  scanned_ = true;
  last_scan_t_ = t;
  last_scan_pose_ = Eigen::Vector3d(filter_.mean()(0), filter_.mean()(2), filter_.mean()(4));
  Cache();
}

void LaserLocalizationEstimator::Predict(const Eigen::VectorXd& u, double dt) {
  CheckSize(u, 2, 1, "LaserLocalizationEstimator::Predict: u");
  filter_.Predict(Ukf::Input(u), dt);
  Cache();
}

long LaserLocalizationEstimator::failed_updates() const {
  return counts_.map_failed + counts_.map_degenerate + counts_.odometry_failed +
         counts_.odometry_degenerate + counts_.filter_rejected;
}

void LaserLocalizationEstimator::Cache() {
  mean_ = filter_.mean();
  covariance_ = filter_.covariance();
}

}  // namespace epc
