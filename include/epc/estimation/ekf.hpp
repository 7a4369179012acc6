#pragma once
/// @file
/// Extended Kalman filter on a DynamicsModel, producing the Gaussian belief
/// @f$ \mathcal N(\hat x, P) @f$ the robust controllers consume (Ch. 5, eq. (5.1)).
///
/// Predict (model discretized by RK4 over dt, Jacobian by AutoDiff, core/linearize.hpp):
/// @f[ \hat x^- = F(\hat x, u), \qquad P^- = A P A^T + Q, \qquad A = \partial F/\partial x. @f]
/// Update with a linear measurement @f$ y = H x + v @f$, @f$ v \sim \mathcal N(0, R_k) @f$, where
/// the current @f$ R_k @f$ is told to every update (Ch. 5: the sensor broadcasts its changing
/// uncertainty):
/// @f[ S = H P^- H^T + R_k, \quad K = P^- H^T S^{-1}, \quad \hat x = \hat x^- + K(y - H\hat x^-),
/// @f]
/// @f[ P = (I - KH) P^- (I - KH)^T + K R_k K^T \quad \text{(Joseph form)}. @f]
/// Predict and Update allocate nothing (workspaces are sized at construction).

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include "epc/core/check.hpp"
#include "epc/core/linearize.hpp"
#include "epc/models/shipped_models.hpp"

namespace epc {

/// Outcome of an EKF update.
enum class EkfStatus {
  kOk,
  kInnovationNotPositiveDefinite  ///< S was not positive definite; the belief is unchanged
};

const char* ToString(EkfStatus status);

template <DynamicsModel Model>
class ExtendedKalmanFilter {
 public:
  static constexpr int kN = Model::kStateSize;
  using State = StateOf<Model>;
  using Input = InputOf<Model>;
  using Matrix = Eigen::Matrix<double, kN, kN>;

  /// @param H measurement matrix (m x n); @param Q process-noise covariance per predict step;
  /// @param substeps RK4 substeps of the prediction.
  /// @throws std::invalid_argument for wrong sizes or a Q that is not symmetric PSD.
  ExtendedKalmanFilter(Model model, const Eigen::MatrixXd& H, const Matrix& Q, int substeps = 1)
      : model_(std::move(model)),
        H_(H),
        Q_(Q),
        substeps_(substeps),
        S_(H.rows(), H.rows()),
        PHt_(kN, H.rows()),
        Kt_(H.rows(), kN),
        innovation_(H.rows()),
        // Factored at its size here: computing a smaller default in place would free its
        // storage before allocating (a failed allocation left it at freed memory).
        llt_(Eigen::MatrixXd::Identity(H.rows(), H.rows())) {
    EPC_CHECK(H.rows() > 0 && H.cols() == kN, "ExtendedKalmanFilter: H must be m x "
                                                  << kN << ", got " << H.rows() << "x" << H.cols());
    EPC_CHECK(Q.allFinite() && (Q - Q.transpose()).cwiseAbs().maxCoeff() <= 1e-12 * (1 + Q.norm()),
              "ExtendedKalmanFilter: Q must be finite and symmetric");
    EPC_CHECK(Eigen::SelfAdjointEigenSolver<Matrix>(Q).eigenvalues().minCoeff() >=
                  -1e-12 * (1 + Q.norm()),
              "ExtendedKalmanFilter: Q must be positive semidefinite");
    EPC_CHECK(substeps >= 1, "ExtendedKalmanFilter: substeps must be >= 1, got " << substeps);
    affine_.A.resize(kN, kN);
    affine_.B.resize(kN, Model::kInputSize);
    affine_.c.resize(kN);
    Reset(State::Zero(), Matrix::Identity());
  }

  /// Sets the belief.
  void Reset(const State& mean, const Matrix& covariance) {
    EPC_CHECK(mean.allFinite() && covariance.allFinite(),
              "ExtendedKalmanFilter::Reset: mean and covariance must be finite");
    mean_ = mean;
    P_ = 0.5 * (covariance + covariance.transpose());
  }

  /// Propagates the belief through the model over dt with input u.
  void Predict(const Input& u, double dt) {
    LinearizeDiscrete(model_, mean_, u, dt, &affine_, substeps_);
    mean_ += affine_.c;  // c = F(x, u) - x
    AP_.noalias() = affine_.A * P_;
    P_.noalias() = AP_ * affine_.A.transpose();
    P_ += Q_;
  }

  /// Corrects the belief with measurement y (size m) of covariance R (m x m).
  /// @throws std::invalid_argument for wrong sizes or non-finite y or R.
  EkfStatus Update(const Eigen::Ref<const Eigen::VectorXd>& y,
                   const Eigen::Ref<const Eigen::MatrixXd>& R) {
    const Eigen::Index m = H_.rows();
    CheckSize(y, m, 1, "ExtendedKalmanFilter::Update: y");
    CheckSize(R, m, m, "ExtendedKalmanFilter::Update: R");
    EPC_CHECK(y.allFinite() && R.allFinite(),
              "ExtendedKalmanFilter::Update: y and R must be finite");
    PHt_.noalias() = P_ * H_.transpose();
    S_.noalias() = H_ * PHt_;
    S_ += R;
    llt_.compute(S_);
    if (llt_.info() != Eigen::Success) return EkfStatus::kInnovationNotPositiveDefinite;
    Kt_ = PHt_.transpose();
    llt_.solveInPlace(Kt_);  // K^T = S^-1 H P
    innovation_ = y;
    innovation_.noalias() -= H_ * mean_;
    mean_.noalias() += Kt_.transpose() * innovation_;
    IKH_.setIdentity();
    IKH_.noalias() -= Kt_.transpose() * H_;
    AP_.noalias() = IKH_ * P_;
    P_.noalias() = AP_ * IKH_.transpose();
    PHt_.noalias() = Kt_.transpose() * R;  // K R (reuses the n x m workspace)
    P_.noalias() += PHt_ * Kt_;
    P_ = 0.5 * (P_ + P_.transpose()).eval();
    return EkfStatus::kOk;
  }

  const State& mean() const { return mean_; }
  const Matrix& covariance() const { return P_; }
  const Eigen::MatrixXd& H() const { return H_; }
  const Model& model() const { return model_; }
  /// The linearization of the last Predict (A, B, c).
  const AffineModel& last_linearization() const { return affine_; }

 private:
  Model model_;
  Eigen::MatrixXd H_;
  Matrix Q_;
  int substeps_;
  State mean_;
  Matrix P_, AP_, IKH_;
  AffineModel affine_;
  Eigen::MatrixXd S_, PHt_, Kt_;
  Eigen::VectorXd innovation_;
  // Factored at construction (a default LLT leaves its status unset, and copying it is UB), at
  // the measurement's size: Update allocates nothing.
  Eigen::LLT<Eigen::MatrixXd> llt_;
};

extern template class ExtendedKalmanFilter<QuadrotorTranslation>;
extern template class ExtendedKalmanFilter<QuadrotorAttitude>;
extern template class ExtendedKalmanFilter<Quadrotor>;
extern template class ExtendedKalmanFilter<SkidSteer>;

}  // namespace epc
