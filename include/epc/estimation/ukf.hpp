#pragma once
/// @file
/// Unscented Kalman filter on a DynamicsModel: the estimator the thesis runs on the skid-steer
/// robot of Ch. 5 (Sect. 5.2.1, App. A.3.2) to turn noisy localization, whose covariance changes
/// every step, into the Gaussian belief @f$ \mathcal N(\hat x, P) @f$ of eq. (5.1). Drop-in
/// replacement for ExtendedKalmanFilter (estimation/ekf.hpp): same constructor, Reset, Predict,
/// Update and accessors.
///
/// Scaled unscented transform (Wan & van der Merwe, 2000), n = `kStateSize`, with
/// @f$ \lambda = \alpha^2 (n + \kappa) - n @f$, @f$ \gamma = \sqrt{n + \lambda} @f$ and the
/// Cholesky factor @f$ P = L L^T @f$ (column @f$ L_i @f$):
/// @f[ \chi_0 = \hat x, \qquad \chi_i = \hat x + \gamma L_i, \qquad
///     \chi_{n+i} = \hat x - \gamma L_i, \qquad i = 1, \dots, n, @f]
/// @f[ W^m_0 = \frac{\lambda}{n + \lambda}, \qquad
///     W^c_0 = \frac{\lambda}{n + \lambda} + 1 - \alpha^2 + \beta, \qquad
///     W^m_i = W^c_i = \frac{1}{2(n + \lambda)}, \quad i = 1, \dots, 2n. @f]
///
/// Predict (each sigma point through the RK4 discretization F over dt with `substeps`,
/// core/integrators.hpp; additive process noise Q):
/// @f[ \chi_i^- = F(\chi_i, u), \qquad \hat x^- = \sum_{i=0}^{2n} W^m_i \chi_i^-, \qquad
///     P^- = \sum_{i=0}^{2n} W^c_i (\chi_i^- - \hat x^-)(\chi_i^- - \hat x^-)^T + Q. @f]
/// Input noise (optional, `SetInputNoise`): a disturbance @f$ w \sim \mathcal N(0, \Sigma_u) @f$ on
/// the input, held over the step, enters where the input does. With @f$ \Sigma_u = L_u L_u^T @f$
/// (column @f$ L_{u,j} @f$), its covariance per step is, to second order in @f$ L_u @f$ (exactly
/// for a model affine in u, such as the skid-steer robot of eq. (A.2)),
/// @f[ Q_u = \sum_{j=1}^{m} g_j g_j^T, \qquad
///     g_j = \tfrac12\bigl(F(\hat x, u + L_{u,j}) - F(\hat x, u - L_{u,j})\bigr), @f]
/// added to @f$ P^- @f$ with Q. Unlike a diagonal Q on every state, it respects the model's
/// structure: in (A.2) the rates @f$ \dot x, \dot y, \dot\theta @f$ duplicate the wheel speeds,
/// the invariant @f$ \dot x - v\cos\theta @f$ is never restored, and any noise that moves a rate
/// without its wheels random-walks that invariant, so an unmeasured rate's variance grows without
/// bound. A velocity-loop disturbance moves both together, and the loop's gain restores it.
/// (The mean is accumulated as @f$ \chi_0^- + \sum_{i \ge 1} W^m_i (\chi_i^- - \chi_0^-) @f$, which
/// is the same sum with less cancellation when the weights are large.)
/// If the Cholesky factorization of P fails (P indefinite or singular by rounding, or a zero
/// covariance given to Reset), P is symmetrized and @f$ \epsilon I @f$ is added, @f$ \epsilon @f$
/// starting at `UkfSettings::repair_jitter` times @f$ \max_{ij} |P_{ij}| @f$ and growing tenfold
/// until the factorization succeeds; Predict then returns kCovarianceNotPositiveDefinite and
/// `covariance_repairs()` counts it.
///
/// Update with a linear measurement @f$ y = H x + v @f$, @f$ v \sim \mathcal N(0, R_k) @f$, the
/// current @f$ R_k @f$ told to every update (Ch. 5). The unscented transform of a linear map is
/// exact: sigma points drawn from @f$ (\hat x^-, P^-) @f$ give @f$ \hat y = H \hat x^- @f$,
/// @f$ P_{yy} = H P^- H^T + R_k @f$ and @f$ P_{xy} = P^- H^T @f$ for every
/// @f$ (\alpha, \beta, \kappa) @f$, so the update uses these closed forms (identical to the
/// sigma-point update, without its rounding or a second factorization):
/// @f[ S = H P^- H^T + R_k, \quad K = P^- H^T S^{-1}, \quad \hat x = \hat x^- + K(y - H\hat x^-),
/// @f]
/// @f[ P = (I - KH) P^- (I - KH)^T + K R_k K^T \quad \text{(Joseph form, kept symmetric)}. @f]
/// On a linear model the filter therefore equals the Kalman filter of the RK4 transition.
///
/// Predict and Update allocate nothing: sigma points, weights and factorizations are fixed-size
/// members, the measurement workspaces (dynamic m) are sized at construction.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <utility>

#include "epc/core/check.hpp"
#include "epc/core/integrators.hpp"
#include "epc/models/shipped_models.hpp"

namespace epc {

/// Outcome of a UKF predict or update.
enum class UkfStatus {
  kOk,
  kInnovationNotPositiveDefinite,  ///< Update: S was not positive definite; the belief is unchanged
  kCovarianceNotPositiveDefinite   ///< Predict: P could not be factored; it was symmetrized and
                                   ///< regularized with jitter before the sigma points were drawn
};

const char* ToString(UkfStatus status);

/// Parameters of the scaled unscented transform.
///
/// The default @f$ \alpha = 1, \beta = 2, \kappa = 0 @f$ gives @f$ \lambda = 0 @f$: sigma points
/// at @f$ \pm\sqrt n @f$ standard deviations, @f$ W^m_0 = 0 @f$, @f$ W^c_0 = 2 @f$ and
/// @f$ W_i = 1/(2n) @f$. Every covariance weight is nonnegative, so @f$ P^- @f$ is positive
/// semidefinite by construction, and no digits are lost to cancellation. The robot's belief
/// (centimetres, hundredths of a radian) is small against the scale of its nonlinearity (the
/// heading through cos and sin), so the wider spread costs no accuracy there. The often quoted
/// @f$ \alpha = 10^{-3} @f$ keeps the points local for strongly nonlinear models, but gives
/// @f$ W^c_0 \approx -1/\alpha^2 = -10^6 @f$: P^- can then lose definiteness (repaired by the
/// jitter of Predict) and about six digits of precision.
struct UkfSettings {
  double alpha = 1.0;           ///< spread of the sigma points, in (0, 1]
  double beta = 2.0;            ///< prior knowledge of the distribution, >= 0 (2 for a Gaussian)
  double kappa = 0.0;           ///< secondary scaling; n + kappa must be > 0
  double repair_jitter = 1e-9;  ///< first jitter of a covariance repair, relative to max |P_ij|
  void Validate() const;
};

template <DynamicsModel Model>
class UnscentedKalmanFilter {
 public:
  static constexpr int kN = Model::kStateSize;
  static constexpr int kSigmaPoints = 2 * kN + 1;
  using State = StateOf<Model>;
  using Input = InputOf<Model>;
  using Matrix = Eigen::Matrix<double, kN, kN>;
  using SigmaPoints = Eigen::Matrix<double, kN, kSigmaPoints>;
  using Weights = Eigen::Matrix<double, kSigmaPoints, 1>;
  using InputMatrix = Eigen::Matrix<double, Model::kInputSize, Model::kInputSize>;

  /// @param H measurement matrix (m x n); @param Q process-noise covariance per predict step;
  /// @param substeps RK4 substeps of the prediction; @param settings unscented-transform scaling.
  /// @throws std::invalid_argument for wrong sizes, a Q that is not symmetric PSD, or invalid
  /// settings (including n + kappa <= 0).
  UnscentedKalmanFilter(Model model, const Eigen::MatrixXd& H, const Matrix& Q, int substeps = 1,
                        UkfSettings settings = {})
      : model_(std::move(model)),
        H_(H),
        Q_(Q),
        substeps_(substeps),
        settings_(settings),
        S_(H.rows(), H.rows()),
        PHt_(kN, H.rows()),
        Kt_(H.rows(), kN),
        innovation_(H.rows()),
        // Factored at its size here: computing a smaller default in place would free its
        // storage before allocating (a failed allocation left it at freed memory).
        llt_S_(Eigen::MatrixXd::Identity(H.rows(), H.rows())) {
    EPC_CHECK(H.rows() > 0 && H.cols() == kN, "UnscentedKalmanFilter: H must be m x "
                                                  << kN << ", got " << H.rows() << "x" << H.cols());
    EPC_CHECK(H.allFinite(), "UnscentedKalmanFilter: H must be finite");
    EPC_CHECK(Q.allFinite() && (Q - Q.transpose()).cwiseAbs().maxCoeff() <= 1e-12 * (1 + Q.norm()),
              "UnscentedKalmanFilter: Q must be finite and symmetric");
    EPC_CHECK(Eigen::SelfAdjointEigenSolver<Matrix>(Q).eigenvalues().minCoeff() >=
                  -1e-12 * (1 + Q.norm()),
              "UnscentedKalmanFilter: Q must be positive semidefinite");
    EPC_CHECK(substeps >= 1, "UnscentedKalmanFilter: substeps must be >= 1, got " << substeps);
    settings_.Validate();
    EPC_CHECK(kN + settings_.kappa > 0.0,
              "UkfSettings.kappa must be > -n = " << -kN << ", got " << settings_.kappa);
    const double a2 = settings_.alpha * settings_.alpha;
    const double n_plus_lambda = a2 * (kN + settings_.kappa);
    const double lambda = n_plus_lambda - kN;
    gamma_ = std::sqrt(n_plus_lambda);
    wm_.setConstant(0.5 / n_plus_lambda);
    wc_ = wm_;
    wm_(0) = lambda / n_plus_lambda;
    wc_(0) = lambda / n_plus_lambda + 1.0 - a2 + settings_.beta;
    Reset(State::Zero(), Matrix::Identity());
    sigma_.setZero();
    deviations_.setZero();
    weighted_.setZero();
  }

  /// Sets the belief.
  void Reset(const State& mean, const Matrix& covariance) {
    EPC_CHECK(mean.allFinite() && covariance.allFinite(),
              "UnscentedKalmanFilter::Reset: mean and covariance must be finite");
    mean_ = mean;
    P_ = 0.5 * (covariance + covariance.transpose());
  }

  /// Propagates the belief through the model over dt with input u (the callers of the EKF's
  /// `void Predict` may ignore the status).
  /// @returns kOk, or kCovarianceNotPositiveDefinite when P had to be repaired first.
  /// @throws std::invalid_argument for a non-finite u or a dt that is not positive and finite.
  UkfStatus Predict(const Input& u, double dt) {
    EPC_CHECK(u.allFinite(), "UnscentedKalmanFilter::Predict: u must be finite");
    EPC_CHECK(dt > 0.0 && std::isfinite(dt),
              "UnscentedKalmanFilter::Predict: dt must be positive and finite, got " << dt);
    const UkfStatus status = FactorCovariance();
    prior_mean_ = mean_;
    sigma_.col(0) = mean_;
    for (int i = 0; i < kN; ++i) {
      sigma_.col(1 + i) = mean_ + gamma_ * L_.col(i);
      sigma_.col(1 + kN + i) = mean_ - gamma_ * L_.col(i);
    }
    for (int j = 0; j < kSigmaPoints; ++j) {
      point_ = sigma_.col(j);
      sigma_.col(j) = DiscreteStep<Model, double>(model_, point_, u, dt, substeps_);
    }
    deviations_ = sigma_.colwise() - sigma_.col(0);
    mean_ = sigma_.col(0);
    mean_.noalias() += deviations_ * wm_;  // column 0 of the deviations is zero
    deviations_ = sigma_.colwise() - mean_;
    weighted_ = deviations_ * wc_.asDiagonal();
    P_.noalias() = weighted_ * deviations_.transpose();
    P_ += Q_;
    if (has_input_noise_) AddInputNoise(u, dt);
    P_ = 0.5 * (P_ + P_.transpose()).eval();
    return status;
  }

  /// Sets the input-noise covariance @f$ \Sigma_u @f$ (m x m, per predict step; zero: none).
  /// @throws std::invalid_argument for a matrix that is not finite, symmetric and PSD.
  void SetInputNoise(const InputMatrix& input_covariance) {
    EPC_CHECK(input_covariance.allFinite() &&
                  (input_covariance - input_covariance.transpose()).cwiseAbs().maxCoeff() <=
                      1e-12 * (1 + input_covariance.norm()),
              "UnscentedKalmanFilter::SetInputNoise: the covariance must be finite and symmetric");
    const Eigen::SelfAdjointEigenSolver<InputMatrix> eig(input_covariance);
    EPC_CHECK(eig.eigenvalues().minCoeff() >= -1e-12 * (1 + input_covariance.norm()),
              "UnscentedKalmanFilter::SetInputNoise: the covariance must be positive semidefinite");
    // A symmetric square root (an LLT fails on a singular PSD matrix): Q_u = G G^T for any
    // factor with L_u L_u^T = Sigma_u.
    L_u_ = eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() *
           eig.eigenvectors().transpose();
    has_input_noise_ = !input_covariance.isZero(0.0);
  }

  /// Corrects the belief with measurement y (size m) of covariance R (m x m).
  /// @returns kOk, or kInnovationNotPositiveDefinite (belief unchanged).
  /// @throws std::invalid_argument for wrong sizes or non-finite y or R.
  UkfStatus Update(const Eigen::Ref<const Eigen::VectorXd>& y,
                   const Eigen::Ref<const Eigen::MatrixXd>& R) {
    const Eigen::Index m = H_.rows();
    CheckSize(y, m, 1, "UnscentedKalmanFilter::Update: y");
    CheckSize(R, m, m, "UnscentedKalmanFilter::Update: R");
    EPC_CHECK(y.allFinite() && R.allFinite(),
              "UnscentedKalmanFilter::Update: y and R must be finite");
    PHt_.noalias() = P_ * H_.transpose();  // P_xy
    S_.noalias() = H_ * PHt_;
    S_ += R;  // P_yy
    llt_S_.compute(S_);
    if (llt_S_.info() != Eigen::Success) return UkfStatus::kInnovationNotPositiveDefinite;
    Kt_ = PHt_.transpose();
    llt_S_.solveInPlace(Kt_);  // K^T = S^-1 P_xy^T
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
    return UkfStatus::kOk;
  }

  const State& mean() const { return mean_; }
  const Matrix& covariance() const { return P_; }
  const Eigen::MatrixXd& H() const { return H_; }
  const Model& model() const { return model_; }
  const UkfSettings& settings() const { return settings_; }
  /// The propagated sigma points @f$ \chi_i^- @f$ of the last Predict (columns).
  const SigmaPoints& sigma_points() const { return sigma_; }
  /// @f$ W^m @f$ and @f$ W^c @f$.
  const Weights& mean_weights() const { return wm_; }
  const Weights& covariance_weights() const { return wc_; }
  /// How many Predict calls had to repair P since construction.
  long covariance_repairs() const { return covariance_repairs_; }

 private:
  static constexpr int kMaxRepairAttempts = 16;  // jitter up to 1e6 max|P_ij| from 1e-9

  /// L_ with P_ = L_ L_^T; repairs P_ (symmetrize, add jitter) when the factorization fails.
  UkfStatus FactorCovariance() {
    llt_P_.compute(P_);
    if (llt_P_.info() == Eigen::Success) {
      L_ = llt_P_.matrixL();
      return UkfStatus::kOk;
    }
    ++covariance_repairs_;
    P_ = 0.5 * (P_ + P_.transpose()).eval();
    const double scale = P_.cwiseAbs().maxCoeff();
    double jitter = settings_.repair_jitter * (scale > 0.0 ? scale : 1.0);
    for (int attempt = 0; attempt < kMaxRepairAttempts; ++attempt, jitter *= 10.0) {
      P_.diagonal().array() += jitter;
      llt_P_.compute(P_);
      if (llt_P_.info() == Eigen::Success) {
        L_ = llt_P_.matrixL();
        return UkfStatus::kCovarianceNotPositiveDefinite;
      }
    }
    // Unreachable for a finite P (the jitter exceeds n max|P_ij| >= -lambda_min(P)); a non-finite
    // P (a diverging model) keeps its NaN, which then shows in the belief.
    L_ = P_.diagonal().cwiseMax(0.0).cwiseSqrt().asDiagonal();
    return UkfStatus::kCovarianceNotPositiveDefinite;
  }

  /// P_ += Q_u: the input noise pushed through the step at the prior mean (the header's g_j).
  void AddInputNoise(const Input& u, double dt) {
    for (int j = 0; j < Model::kInputSize; ++j) {
      const Input u_plus = u + L_u_.col(j), u_minus = u - L_u_.col(j);
      g_ = DiscreteStep<Model, double>(model_, prior_mean_, u_plus, dt, substeps_);
      g_ -= DiscreteStep<Model, double>(model_, prior_mean_, u_minus, dt, substeps_);
      g_ *= 0.5;
      P_.noalias() += g_ * g_.transpose();
    }
  }

  Model model_;
  Eigen::MatrixXd H_;
  Matrix Q_;
  int substeps_;
  UkfSettings settings_;
  double gamma_ = 1.0;
  Weights wm_, wc_;
  State mean_, point_, prior_mean_, g_;
  InputMatrix L_u_ = InputMatrix::Zero();
  bool has_input_noise_ = false;
  Matrix P_, L_, AP_, IKH_;
  SigmaPoints sigma_, deviations_, weighted_;
  long covariance_repairs_ = 0;
  Eigen::LLT<Matrix> llt_P_{Matrix::Identity()};
  Eigen::MatrixXd S_;
  Eigen::Matrix<double, kN, Eigen::Dynamic> PHt_;
  Eigen::Matrix<double, Eigen::Dynamic, kN> Kt_;
  Eigen::VectorXd innovation_;
  // Factored at construction (a default LLT leaves its status unset, and copying it is UB), at
  // the measurement's size: Update allocates nothing.
  Eigen::LLT<Eigen::MatrixXd> llt_S_;
};

extern template class UnscentedKalmanFilter<QuadrotorTranslation>;
extern template class UnscentedKalmanFilter<QuadrotorAttitude>;
extern template class UnscentedKalmanFilter<Quadrotor>;
extern template class UnscentedKalmanFilter<SkidSteer>;
extern template class UnscentedKalmanFilter<Pendulum>;

}  // namespace epc
