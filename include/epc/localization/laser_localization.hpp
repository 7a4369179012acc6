#pragma once
/// @file
/// Laser localization of the skid-steer robot (App. A.3.2, Sect. 5.2.1): a UKF on the 8-state
/// model (A.2) that fuses, at every scan, an absolute pose from registering the scan against the
/// known map and laser odometry from registering it against the previous scan. Its measurement
/// covariance is not scripted: it is ICP's own covariance (localization/icp.hpp), so it grows where
/// the geometry makes registration poor (along a featureless corridor) and shrinks where walls of
/// every orientation are in view. The thesis localizes with a histogram filter against a map; here
/// the map is known and ICP against it from the predicted pose plays that part.
///
/// At scan k (every 1 / `scanner.scan_rate_hz` of simulated time; Correct is called every control
/// step and does nothing between scans, so only Predict runs there), with the scan simulated from
/// the *true* pose and the filter's predicted pose @f$ \hat\xi^-_k = (\hat x, \hat y,
/// \hat\theta) @f$:
///  - scan-to-map ICP from @f$ \hat\xi^-_k @f$ gives the pose @f$ \xi^{map}_k @f$ and its
///    covariance @f$ \Sigma^{map}_k @f$;
///  - scan-to-scan ICP against scan k-1, started from the predicted increment, gives the scan's
///    pose @f$ (\Delta t, \Delta\theta) @f$ in the frame of scan k-1 with covariance
///    @f$ \Sigma^{\Delta} @f$; over the elapsed time @f$ T_k @f$ it measures the world-frame rates
///    (the model's rate states)
/// @f[ \rho_k = \frac{1}{T_k} \begin{bmatrix} R(\hat\theta_{k-1}) \Delta t \\ \Delta\theta
///     \end{bmatrix}, \qquad \Sigma^{\rho}_k = G \Sigma^{\Delta} G^T, \quad
///     G = \frac{1}{T_k}\,\mathrm{diag}\big(R(\hat\theta_{k-1}), 1\big), @f]
///    (the mean rate over the interval, taken as the rate at its end: a lag of @f$ T_k / 2 @f$);
///  - one UKF update with @f$ y_k = [\xi^{map}_k; \rho_k] @f$ on the channels
///    @f$ \{0, 2, 4, 1, 3, 5\} @f$ of @f$ x = [x, \dot x, y, \dot y, \theta, \dot\theta, w_l, w_r]
///    @f$, i.e. @f$ y = C x + v @f$, @f$ v \sim \mathcal N(0, V_k) @f$ with
///    @f$ V_k = \mathrm{blkdiag}(\Sigma^{map}_k, \Sigma^{\rho}_k) @f$.
///
/// A registration that fails (too few correspondences, iteration cap, or the first scan without a
/// previous one) measures the predicted value with the variances `failed_pose_std` /
/// `failed_rate_std`; a degenerate one keeps ICP's covariance, which is `unobserved_std_m`^2 along
/// the unobservable direction. So the belief never takes NaN and is kept on a failure. Failed and
/// degenerate registrations and rejected filter updates are counted in `failed_updates()`.
/// `measurement_covariance()` is the V of the last update, kept between scans.
///
/// Neglected, and so a source of overconfidence: the correlation between the pose and rate
/// channels of one update (both use scan k's noise) and between successive rate measurements
/// (they share a scan); the error of the reference lines' normals in scan-to-scan ICP; the motion
/// of the robot during a sweep.
///
/// Allocation: the scan, scan-to-map ICP and the UKF update reuse preallocated storage; turning the
/// new scan into the next scan-to-scan reference rebuilds a k-d tree, which allocates.

#include <Eigen/Core>
#include <cstdint>
#include <memory>

#include "epc/estimation/ukf.hpp"
#include "epc/localization/icp.hpp"
#include "epc/localization/laser_scanner.hpp"
#include "epc/localization/wall_map.hpp"
#include "epc/models/skid_steer.hpp"
#include "epc/runner/state_estimator.hpp"

namespace epc {

struct LaserLocalizationSettings {
  LaserScannerSettings scanner;
  IcpSettings map_icp;  ///< scan-to-map registration
  /// Scan-to-scan registration; its start (the predicted increment) is good to millimetres, so a
  /// tighter outlier gate than the map's keeps occlusion edges out.
  IcpSettings odometry_icp = [] {
    IcpSettings s;
    s.max_correspondence_distance_m = 0.1;
    return s;
  }();
  /// Standard deviations of a failed registration's measurement: [x, y] m, theta rad.
  Eigen::Vector3d failed_pose_std{10.0, 10.0, 3.0};
  /// The same for the rates: [x_dot, y_dot] m/s, theta_dot rad/s.
  Eigen::Vector3d failed_rate_std{10.0, 10.0, 10.0};
  /// Sets both ICPs' noise model to the scanner's range noise.
  void UseScannerNoise();
  /// @throws std::invalid_argument naming the field.
  void Validate() const;
};

/// How the registrations went since the last Reset.
struct LaserLocalizationCounts {
  long scans = 0;
  long map_failed = 0;  ///< not converged or too few points
  long map_degenerate = 0;
  long odometry_failed = 0;  ///< not converged or too few points (not the first scan)
  long odometry_degenerate = 0;
  long filter_rejected = 0;  ///< UKF updates refused (innovation not positive definite)
};

/// The UKF with ICP-based laser localization, behind the runner's StateEstimator seam.
class LaserLocalizationEstimator final : public StateEstimator {
 public:
  static constexpr int kChannels = 6;
  /// @param model the filter's model (the controllers' nominal model)
  /// @param map the walls the scanner sees and the localization registers against
  /// @param process_noise_std UKF process noise, per predict step (8)
  /// @param seed the scanner's noise stream
  /// @param input_noise_std UKF input noise on [v_des, omega_des], per predict step (2; empty:
  /// none), the velocity-loop disturbance (estimation/ukf.hpp)
  /// @throws std::invalid_argument for invalid settings, an empty map or wrong sizes.
  LaserLocalizationEstimator(const SkidSteer& model, WallMap map,
                             LaserLocalizationSettings settings,
                             const Eigen::VectorXd& process_noise_std, std::uint64_t seed,
                             const Eigen::VectorXd& input_noise_std = {});

  void Reset(const Eigen::VectorXd& mean, const Eigen::MatrixXd& covariance) override;
  /// Scans and updates when a scan period has passed since the last scan (or none was taken).
  /// @throws std::invalid_argument for a wrong size or non-finite x_true or t.
  void Correct(const Eigen::VectorXd& x_true, double t) override;
  void Predict(const Eigen::VectorXd& u, double dt) override;
  const Eigen::VectorXd& mean() const override { return mean_; }
  const Eigen::MatrixXd& covariance() const override { return covariance_; }
  const Eigen::MatrixXd& measurement_covariance() const override { return V_; }
  const Eigen::MatrixXd& measurement_matrix() const override { return C_; }
  long failed_updates() const override;

  const LaserLocalizationCounts& counts() const { return counts_; }
  const IcpResult& last_map_registration() const { return map_result_; }
  const IcpResult& last_odometry_registration() const { return odometry_result_; }
  const LaserScan& last_scan() const { return scan_; }
  /// The measurement y of the last update (6).
  const Eigen::VectorXd& last_measurement() const { return y_; }
  const WallMap& map() const { return map_; }
  const LaserLocalizationSettings& settings() const { return settings_; }

 private:
  using Ukf = UnscentedKalmanFilter<SkidSteer>;
  void Cache();
  void FailedPose();
  void FailedRates();

  LaserLocalizationSettings settings_;
  WallMap map_;
  LaserScanner scanner_;
  PointToLineIcp map_icp_, odometry_icp_;
  Eigen::MatrixXd C_;
  Ukf filter_;
  LaserScan scan_;
  IcpResult map_result_, odometry_result_;
  Eigen::VectorXd y_, mean_;
  Eigen::MatrixXd V_, covariance_;
  bool scanned_ = false;  // a scan since Reset (its time and pose below)
  double last_scan_t_ = 0.0;
  Eigen::Vector3d last_scan_pose_ = Eigen::Vector3d::Zero();  // the belief's, after its update
  LaserLocalizationCounts counts_;
};

}  // namespace epc
