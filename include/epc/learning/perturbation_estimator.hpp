#pragma once
/// @file
/// The EPC perturbation estimate p_hat of thesis Sect. 4.1.1 and Eq. (4.1):
/// @f[ \bar{\mathbf{x}}_{k+1} = \mathbf{A}\bar{\mathbf{x}}_k + \mathbf{B}\bar{\mathbf{u}}_k
///     + \mathbf{c} + \hat{\mathbf{p}} . @f]
/// A PerturbationLearner fits, element-wise, p = x_{k+1} - x_{k+1}^nom as a function of
/// z = [x_k; u_k] (Observe()); at each control step the estimate at the query z (Estimate()) is
///  1. the learner's prediction (mean mu, standard deviation sigma per element),
///  2. gated: elements with sigma_i > threshold_i hold their previous value (UncertaintyGate),
///  3. low-pass filtered at the control step (FirstOrderLowPass),
/// and an optional compensation map turns p_hat into the compensating input u_p (e.g. the force
/// m a_p of an acceleration disturbance a_p; LinearCompensation()).
///
/// Typical loop, with f_nom the nominal one-step model:
/// @code
///   estimator.Observe(StackQuery(x_prev, u_prev), x, f_nom(x_prev, u_prev));
///   const Eigen::VectorXd& p_hat = estimator.Estimate(StackQuery(x, u_prev));
///   // predict with x_next = f_nom(x, u) + p_hat
/// @endcode
/// Observe() and Estimate() do not allocate beyond what the learner's Update() does.

#include <Eigen/Core>
#include <functional>
#include <limits>
#include <memory>

#include "epc/learning/filters.hpp"
#include "epc/learning/perturbation_learner.hpp"

namespace epc {

struct PerturbationEstimatorSettings {
  /// Low-pass filter on the gated estimate (default: none).
  LowPassSettings filter;
  /// Gate threshold on the predictive standard deviation, per element ...
  Eigen::VectorXd gate_thresholds;
  /// ... or one for every element when gate_thresholds is empty (+inf: never gate).
  double gate_threshold = std::numeric_limits<double>::infinity();
  /// Observe() updates the learner (false: frozen model).
  bool learn = true;

  /// @throws std::invalid_argument naming the field.
  void Validate(int state_size) const;
};

/// u_p = map(p_hat, z); writes into u_p (size fixed by SetCompensation()).
using CompensationMap = std::function<void(const Eigen::Ref<const Eigen::VectorXd>& p_hat,
                                           const Eigen::Ref<const Eigen::VectorXd>& z,
                                           Eigen::Ref<Eigen::VectorXd> u_p)>;

/// u_p = G p_hat.
CompensationMap LinearCompensation(const Eigen::MatrixXd& G);

/// z = [x; u].
Eigen::VectorXd StackQuery(const Eigen::Ref<const Eigen::VectorXd>& x,
                           const Eigen::Ref<const Eigen::VectorXd>& u);
/// Not allocating form; z must have size x.size() + u.size().
void StackQuery(const Eigen::Ref<const Eigen::VectorXd>& x,
                const Eigen::Ref<const Eigen::VectorXd>& u, Eigen::Ref<Eigen::VectorXd> z);

class PerturbationEstimator {
 public:
  /// @throws std::invalid_argument if `learner` is null or the settings are invalid.
  explicit PerturbationEstimator(std::unique_ptr<PerturbationLearner> learner,
                                 const PerturbationEstimatorSettings& settings = {});

  /// Size of p_hat (the learner's num_outputs).
  int state_size() const { return learner_->num_outputs(); }
  /// Size of z (the learner's num_inputs).
  int query_size() const { return learner_->num_inputs(); }

  /// Learning step: fits p = x_next - x_next_nominal at z.
  /// @throws std::invalid_argument on wrong sizes or non-finite values.
  void Observe(const Eigen::Ref<const Eigen::VectorXd>& z,
               const Eigen::Ref<const Eigen::VectorXd>& x_next,
               const Eigen::Ref<const Eigen::VectorXd>& x_next_nominal);

  /// Estimation step at z: predict, gate, filter. Returns p_hat (valid until the next call).
  const Eigen::VectorXd& Estimate(const Eigen::Ref<const Eigen::VectorXd>& z);

  const Eigen::VectorXd& p_hat() const { return filter_.output(); }
  /// The learner's last raw prediction.
  const Eigen::VectorXd& raw_mean() const { return mean_; }
  const Eigen::VectorXd& raw_stddev() const { return stddev_; }
  /// The gate's threshold per element (+infinity: never gated).
  const Eigen::VectorXd& gate_thresholds() const { return gate_.threshold(); }
  /// Per element, whether the last Estimate() held the previous value.
  const Eigen::Array<bool, Eigen::Dynamic, 1>& gated() const { return gate_.held(); }

  /// Installs the map p_hat -> u_p with output size `input_size`.
  void SetCompensation(int input_size, CompensationMap map);
  bool has_compensation() const { return static_cast<bool>(compensation_); }
  /// u_p for the current p_hat at z. @throws std::logic_error without a compensation map.
  const Eigen::VectorXd& Compensation(const Eigen::Ref<const Eigen::VectorXd>& z);

  PerturbationLearner& learner() { return *learner_; }
  const PerturbationLearner& learner() const { return *learner_; }
  const PerturbationEstimatorSettings& settings() const { return settings_; }

  /// Clears the gate and filter state (not the learner).
  void Reset();

 private:
  std::unique_ptr<PerturbationLearner> learner_;
  PerturbationEstimatorSettings settings_;
  UncertaintyGate gate_;
  FirstOrderLowPass filter_;
  Eigen::VectorXd p_;  // observed perturbation (workspace)
  Eigen::VectorXd mean_;
  Eigen::VectorXd stddev_;
  CompensationMap compensation_;
  Eigen::VectorXd u_p_;
};

}  // namespace epc
