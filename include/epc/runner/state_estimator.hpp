#pragma once
/// @file
/// What the controllers see in a run: a Gaussian belief @f$ \mathcal N(\hat x, P) @f$ from a
/// Kalman filter (EKF or UKF) on the plant's nominal model, fed by a noisy sensor whose
/// measurement covariance @f$ R_k @f$ changes with the true state and time and is reported with
/// every measurement (Ch. 5, Sect. 5.2.1; estimation/measurement.hpp). The controllers receive the
/// mean and the covariance. One interface for every model, so the stepping loop is plant-generic.
///
/// Scenario block:
/// @code
/// estimator: {type: ekf | ukf, measurement: NAME,      # NAME: one the plant offers
///             process_noise_std: [n values],           # per control step; default: the plant's
///             input_noise_std: [m values],             # noise on the inputs, per control step
///                                                      # (laser_icp only; estimation/ukf.hpp)
///             dropouts: [{begin_s: 5, end_s: 6}]}      # no measurements: the filter predicts
/// @endcode

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>

#include "epc/core/dynamics_model.hpp"
#include "epc/estimation/ekf.hpp"
#include "epc/estimation/measurement.hpp"
#include "epc/estimation/ukf.hpp"

namespace epc {

/// A filter and its sensor behind one type-erased seam.
class StateEstimator {
 public:
  virtual ~StateEstimator() = default;
  /// Sets the belief.
  virtual void Reset(const Eigen::VectorXd& mean, const Eigen::MatrixXd& covariance) = 0;
  /// Measures the true state at time t with the sensor and corrects the belief.
  virtual void Correct(const Eigen::VectorXd& x_true, double t) = 0;
  /// Propagates the belief over dt with the applied input.
  virtual void Predict(const Eigen::VectorXd& u, double dt) = 0;
  virtual const Eigen::VectorXd& mean() const = 0;
  virtual const Eigen::MatrixXd& covariance() const = 0;
  /// The covariance V the sensor reported with its last measurement (channels x channels).
  virtual const Eigen::MatrixXd& measurement_covariance() const = 0;
  /// The sensor's measurement matrix C (channels x n): what the belief propagation of Robust
  /// EPC (5.3) assumes future measurements observe, with covariance measurement_covariance().
  virtual const Eigen::MatrixXd& measurement_matrix() const = 0;
  /// Updates whose innovation covariance was not positive definite (the belief was kept).
  virtual long failed_updates() const = 0;
};

/// What to build: filter type, sensor and process noise.
struct EstimatorSpec {
  std::string type = "ekf";           ///< "ekf" or "ukf"
  MeasurementSettings measurement;    ///< the sensor (its seed is replaced by `seed`)
  Eigen::VectorXd process_noise_std;  ///< size n, per predict step
  Eigen::VectorXd input_noise_std;    ///< size m or empty (none), per predict step
  std::uint64_t seed = 0;
};

/// The filter types EstimatorSpec::type accepts.
inline bool IsKnownEstimatorType(const std::string& type) { return type == "ekf" || type == "ukf"; }

namespace internal {

template <DynamicsModel Model, class Filter>
class FilterEstimator final : public StateEstimator {
 public:
  FilterEstimator(const Model& model, const EstimatorSpec& spec)
      : sensor_(spec.measurement),
        filter_(model, sensor_.H(),
                StateMatrix(spec.process_noise_std.array().square().matrix().asDiagonal())),
        y_(sensor_.size()),
        R_(Eigen::MatrixXd::Zero(sensor_.size(), sensor_.size())),
        mean_(filter_.mean()),
        covariance_(filter_.covariance()) {
    sensor_.Reset(spec.seed);
  }
  void Reset(const Eigen::VectorXd& mean, const Eigen::MatrixXd& covariance) override {
    filter_.Reset(mean, covariance);
    Cache();
  }
  void Correct(const Eigen::VectorXd& x_true, double t) override {
    sensor_.Measure(x_true, t, y_, R_);
    // Both filters' status enums have kOk = 0; the belief is kept on a failed update.
    if (static_cast<int>(filter_.Update(y_, R_)) != 0) ++failed_;
    Cache();
  }
  void Predict(const Eigen::VectorXd& u, double dt) override {
    filter_.Predict(InputOf<Model>(u), dt);
    Cache();
  }
  const Eigen::VectorXd& mean() const override { return mean_; }
  const Eigen::MatrixXd& covariance() const override { return covariance_; }
  const Eigen::MatrixXd& measurement_covariance() const override { return R_; }
  const Eigen::MatrixXd& measurement_matrix() const override { return sensor_.H(); }
  long failed_updates() const override { return failed_; }

 private:
  using StateMatrix = Eigen::Matrix<double, Model::kStateSize, Model::kStateSize>;
  void Cache() {
    mean_ = filter_.mean();
    covariance_ = filter_.covariance();
  }
  GaussianMeasurement sensor_;
  Filter filter_;
  Eigen::VectorXd y_;
  Eigen::MatrixXd R_;
  Eigen::VectorXd mean_;
  Eigen::MatrixXd covariance_;
  long failed_ = 0;
};

}  // namespace internal

/// An EKF or UKF on `model` (the controllers' nominal model) with the sensor of `spec`.
/// @throws std::invalid_argument for an unknown type or sizes that do not match the model.
template <DynamicsModel Model>
std::unique_ptr<StateEstimator> MakeModelEstimator(const Model& model, const EstimatorSpec& spec) {
  EPC_CHECK(spec.process_noise_std.size() == Model::kStateSize,
            "estimator: process_noise_std must have " << Model::kStateSize << " entries, got "
                                                      << spec.process_noise_std.size());
  EPC_CHECK(spec.measurement.state_size == Model::kStateSize,
            "estimator: the measurement model is for "
                << spec.measurement.state_size << " states, the model has " << Model::kStateSize);
  EPC_CHECK(spec.input_noise_std.size() == 0,
            "estimator.input_noise_std: this sensor's filter takes no input noise (the skid-steer "
            "robot's laser_icp does)");
  if (spec.type == "ekf") {
    return std::make_unique<internal::FilterEstimator<Model, ExtendedKalmanFilter<Model>>>(model,
                                                                                           spec);
  }
  if (spec.type == "ukf") {
    return std::make_unique<internal::FilterEstimator<Model, UnscentedKalmanFilter<Model>>>(model,
                                                                                            spec);
  }
  EPC_CHECK(false, "estimator: type must be 'ekf' or 'ukf', got '" << spec.type << "'");
  return nullptr;
}

}  // namespace epc
