#pragma once
/// @file
/// Measurement models with state- and time-dependent Gaussian noise (Ch. 5). A sensor observes
/// selected states, @f$ y = H x + v @f$, @f$ v \sim \mathcal N(0, R(x, t)) @f$, with
/// @f$ R = \mathrm{diag}(\sigma_i^2) @f$ and
/// @f[ \sigma_i^2(x, t) = \sigma_{0,i}^2 + \sum_{z \ni (p(x), t)} \big(\sigma_z +
/// g_z\,d_z(p)\big)^2
/// @f]
/// where each noise zone @f$ z @f$ is an axis-aligned box of positions and a time window,
/// @f$ d_z @f$ the depth of the position inside the box (distance to its nearest finite face) and
/// @f$ g_z @f$ a growth rate. This covers:
///  - the motion-capture default (low noise everywhere, App. A.2);
///  - Ch. 5.2.2: "Gaussian noise with a standard deviation of 0.03 ... when the position of the
///    vehicle along the y-axis is between -0.5 meters and 0.5 meters", and "below 1 meter";
///  - a laser-localization-like sensor for the ground robot (Ch. 5.2.1) whose noise grows in
///    feature-sparse regions of the map (rectangles, deeper inside = worse registration).
/// The noise depends on the *true* state; `Measure` also returns R so the estimator and the
/// robust controller are told the current measurement covariance, as in Ch. 5.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <vector>

#include "epc/sim/random.hpp"

namespace epc {

/// A region of extra measurement noise.
struct NoiseZone {
  /// Box of positions (use +-infinity for unbounded axes); default: everywhere.
  Eigen::AlignedBox3d region{Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity()),
                             Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity())};
  double t_begin = -std::numeric_limits<double>::infinity();  ///< s
  double t_end = std::numeric_limits<double>::infinity();     ///< s
  double sigma = 0.03;        ///< std added in quadrature inside the zone
  double growth = 0.0;        ///< extra std per metre of depth inside the box
  std::vector<int> channels;  ///< measurement channels affected (empty: all)
};

struct MeasurementSettings {
  int state_size = 6;
  std::vector<int> measured{0, 1, 2};  ///< state indices observed, one channel each
  Eigen::VectorXd sigma = Eigen::VectorXd::Constant(3, 1e-3);  ///< base std per channel
  /// State indices of the position (x, y, z) used by the zones; -1 for an absent axis (taken 0).
  Eigen::Vector3i position_indices{0, 1, 2};
  std::vector<NoiseZone> zones;
  std::uint64_t seed = 0;

  /// @throws std::invalid_argument naming the field.
  void Validate() const;

  /// Motion capture on the translational sub-model [p; v]: position, 1 mm (App. A.2).
  static MeasurementSettings MotionCaptureTranslation();
  /// Motion capture on the full quadrotor state: position (1 mm) and attitude (2 mrad).
  static MeasurementSettings MotionCaptureQuadrotor();
  /// Motion capture fused with the autopilot's gyroscope, as the thesis's vehicles estimate their
  /// state (App. A.3.1: "odometry from the motion capture system ... combined with IMU data"):
  /// MotionCaptureQuadrotor() plus the body rates at 5 mrad/s, a MEMS gyro's white noise over a
  /// 100 Hz bandwidth (bias is not modelled).
  static MeasurementSettings MotionCaptureWithGyroQuadrotor();
  /// Ch. 5.2.2 line experiment: adds sigma = 0.03 m on the position channels where |y| < 0.5 m.
  static MeasurementSettings Chapter5LineNoise(MeasurementSettings base);
  /// Ch. 5.2.2 vertical-circle experiment: adds sigma = 0.03 m on position below 1 m height.
  static MeasurementSettings Chapter5HeightNoise(MeasurementSettings base);
  /// Laser localization of the skid-steer robot: measures [x, y, theta] (indices 0, 2, 4) with
  /// 1 cm / 5 mrad noise, plus `sigma` (on all channels) growing by `growth` per metre inside each
  /// feature-sparse rectangle of the map.
  static MeasurementSettings LaserLocalization(const std::vector<Eigen::AlignedBox2d>& sparse,
                                               double sigma = 0.03, double growth = 0.1);
};

/// A sensor with the noise model above; owns its seeded random stream.
class GaussianMeasurement {
 public:
  explicit GaussianMeasurement(MeasurementSettings settings);

  int size() const { return static_cast<int>(settings_.measured.size()); }
  int state_size() const { return settings_.state_size; }
  /// The selection matrix H (size x state_size).
  const Eigen::MatrixXd& H() const { return H_; }
  const MeasurementSettings& settings() const { return settings_; }

  /// Per-channel standard deviation at true state x and time t (writes `sigma`, size()).
  void StandardDeviation(const Eigen::Ref<const Eigen::VectorXd>& x, double t,
                         Eigen::Ref<Eigen::VectorXd> sigma) const;
  /// Writes R(x, t) (size() x size()).
  void Covariance(const Eigen::Ref<const Eigen::VectorXd>& x, double t,
                  Eigen::Ref<Eigen::MatrixXd> R) const;
  /// Samples y = H x + v and writes the covariance R it was drawn with (no allocation).
  /// @throws std::invalid_argument for wrong sizes.
  void Measure(const Eigen::Ref<const Eigen::VectorXd>& x, double t, Eigen::Ref<Eigen::VectorXd> y,
               Eigen::Ref<Eigen::MatrixXd> R);
  /// Restarts the random stream.
  void Reset(std::uint64_t seed) { normal_.Seed(seed); }

 private:
  using StridedVector = Eigen::Ref<Eigen::VectorXd, 0, Eigen::InnerStride<>>;
  void Variances(const Eigen::Ref<const Eigen::VectorXd>& x, double t,
                 StridedVector variance) const;

  MeasurementSettings settings_;
  Eigen::MatrixXd H_;
  NormalSampler normal_;
};

}  // namespace epc
