#pragma once
/// @file
/// Locally Weighted Projection Regression (S. Vijayakumar, A. D'Souza, S. Schaal, "Incremental
/// online learning in high dimensions", Neural Computation 17, 2005), the experience-based
/// perturbation learner of thesis Sect. 2.5 / 4.1.1.
///
/// Every output dimension i has its own set of N_i receptive fields (RFs). Field j is a Gaussian
/// kernel with centre c_j and distance metric D_j = M_j^T M_j (M_j upper triangular, or diagonal)
/// @f[ w_j(\mathbf{z}) = \exp\!\big(-\tfrac12 (\mathbf{z}-\mathbf{c}_j)^T \mathbf{D}_j
///     (\mathbf{z}-\mathbf{c}_j)\big) @f]
/// around a local linear model fitted by incremental partial least squares (PLS) with r_j
/// projections (thesis, the equation above (4.1))
/// @f[ \Psi_j(\mathbf{z}) = \beta_0 + \sum_{r=1}^{r_j} \beta_r s_r,\quad
///     s_r = \hat{\mathbf{u}}_r^T \mathbf{z}_{res,r},\quad
///     \mathbf{z}_{res,1} = \mathbf{z} - \mathbf{x}_0,\quad
///     \mathbf{z}_{res,r+1} = \mathbf{z}_{res,r} - s_r \boldsymbol{\rho}_r , @f]
/// and the prediction is the activation-weighted mean
/// @f[ p_i(\mathbf{z}) = \frac{1}{W}\sum_j w_j(\mathbf{z}) \Psi_j(\mathbf{z}),\qquad
///     W = \sum_j w_j(\mathbf{z}). @f]
///
/// The incremental algorithm (paper Tables 1-3), per sample and output, with the update rules
/// of the authors' C library (LWPR 1.2) wherever the paper leaves a detail open:
///  - every RF with w > w_cutoff updates its forgetting-weighted statistics (mean x_0, beta_0,
///    PLS directions u_r, loadings rho_r = a_xs,r / a_ss,r, slopes beta_r = a_sr,r / a_ss,r).
///    Each projection r has its own forgetting factor, annealed from init_lambda as
///    lambda_r <- tau_lambda lambda_r + (1 - tau_lambda) final_lambda, and its own count n_r
///    (n_r <- lambda_r n_r + 1); the directions u_r forget with 0.9 + 0.1 lambda_r;
///  - the leave-one-out residual e_cv,r of a sample is its residual after r projections under
///    the model before the sample enters it; the fit residual e is the one under the updated
///    model. A newest projection with n_r <= 2n is not used (in predictions or the cost);
///  - a projection r+1 is added when the last one still paid off:
///    MSE_r < add_threshold MSE_{r-1} (leave-one-out MSE after r projections), and that one has
///    seen nearly all the field's data (n_r > 0.99 n_1) and n_r (1 - lambda_r) > 0.5;
///  - the distance metric follows stochastic gradient descent on the leave-one-out cost of the
///    whole local model (the last used projection R):
///    @f[ J = \frac{1}{W}\sum_i \frac{w_i\, e_{cv,i}^2}{(1 - h_i)^2}
///        + \frac{\gamma}{n}\sum_{kl} D_{kl}^2 ,\qquad
///        h_i = w_i \sum_{r} s_{r,i}^2 / a_{ss,r},\qquad
///        \mathbf{M} \leftarrow \mathbf{M} - \kappa\,\boldsymbol{\alpha} \odot
///        \partial J/\partial\mathbf{M}, @f]
///    with the memory traces H_r, R_r, E of paper Table 2
///    @f[ H_r \leftarrow \lambda_r H_r + \frac{w\,s_r e_{cv}}{1-h}\,\kappa,\qquad
///        R_r \leftarrow \lambda_r R_r + \frac{w^2 s_r^2 e_{cv}^2}{1-h}\,\kappa , @f]
///    the scores s_r of the updated projections, and the damping kappa = min(1, (sum w e^2 / sum w
///    e_cv^2)^4), which slows a field down while its fit error is far below its leave-one-out
///    error. Adaptation starts once n_1 (1 - lambda_1) > 0.1 (about 0.1 / (1 - init_lambda)
///    updates), when the traces mean something. Deviation from the library, which divides by 1 - h
///    unguarded: a sample of leverage h >= 0.9 adds nothing to H_r and R_r (they only forget by
///    lambda_r). In an exact leave-one-out fit 0 <= h < 1, but the incremental h (scores of the
///    updated projections over a_ss,r, summed over projections) exceeds 1 when one sample dominates
///    a field's statistics, e.g. the first one off a point the field has seen only: then 1/(1-h) is
///    infinite or flips the sign of the sample's terms, and near 1 it amplifies them without bound.
///    (The former clamp 1 - h >= 1e-4 amplified every such sample 1e4-fold: a field fed 300 samples
///    at its centre, then samples around a curved function, narrowed its D 2199-fold, where the
///    library's division narrows it 1.09-fold and this rule 2.57-fold; see the test
///    LeverageNearOneLeavesTheMetricBounded.) Below 0.9 the factor is the library's and at most 10;
///    on the tests' library-checked streams (2-D cross diagonal, full and meta, 10-D, 9x6
///    trajectory) h never exceeds 0.30, so the rule never acts there. An entry whose widening step
///    kappa alpha_kl dJ/dM_kl (> 0, M_kl shrinks) would exceed a tenth of max |M| halves its
///    alpha_kl instead; narrowing steps are not limited, since only a widening step can drive M
///    through zero. Optionally alpha is meta-learned by incremental delta-bar-delta (meta,
///    meta_rate) with the library's limits
///    (|step of log alpha| <= 0.1, |log alpha| <= 10);
///  - a field is trustworthy, i.e. predicts, after more than 2n updates (n_1 > 2n; the paper's
///    and the library's count of samples, not of summed activation);
///  - a new RF is created at z when no RF is activated above w_gen. It copies the metric,
///    learning rates, number of projections and beta_0 of the most activated RF (the template)
///    if that one is trustworthy and activated above 0.1 w_gen, else starts from init_D,
///    init_alpha and beta_0 = y; its input mean x_0 starts at 0, not at its centre (the
///    library's lwpr_aux_init_rf: the field's storage is zeroed and only beta_0 is set). Both
///    means carry the weight sum_w = 1e-10 against the first update's w > w_cutoff, so that
///    update all but replaces them: on the tests' streams the former start (x_0 = centre,
///    beta_0 = y) gave the same field counts and nMSE within 1e-8 relative. The field is not
///    trained on the sample that created it. At most max_receptive_fields RFs per output are kept:
///    a sample that would create one beyond the cap is counted (num_fields_refused(),
///    receptive_field_cap_reached()) so the caller can report it;
///  - of two RFs both activated above w_prune the narrower one (larger trace of D) is removed,
///    as the paper describes; the C library removes the wider one (smaller trace). The default
///    w_prune = 1 never prunes. With pruning on, this rule keeps wide fields: on the 2-D cross
///    with w_prune = 0.35 it ends with 27 fields at nMSE 0.12 where the library's rule keeps 58
///    at 0.036.
///
/// Inputs and outputs are scaled by norm_in / norm_out before learning. Predictive standard
/// deviation per output (paper Sect. 3.4, in the C library's form, lwpr_aux_predict_conf_one):
/// @f[ \sigma^2 = \frac{1}{W^2}\sum_j w_j\Big(\sigma_j^2\big(1 + w_j\sum_r s_r^2/a_{ss,r}\big)
///     + (\Psi_j - p)^2\Big),\qquad \sigma_j^2 = E_{cv,j} / W_j , @f]
/// the local noise (mean leave-one-out error), the local parameter uncertainty and the spread of
/// the local predictions. Divided by W^2, the bound grows as the query leaves the fields (a
/// single field at activation w gives sigma_j / sqrt(w)), which is what the uncertainty gate of
/// Sect. 4.1.1 needs to hold the estimate in a new region. (An earlier form divided by W, a
/// weighted mean of the fields' noise that stays at their noise level however far the query is;
/// on the Ch. 5 line with the EKF's estimate it let predictions of 1-2 m/s per 10 ms step pass a
/// 0.05 gate.)
///
/// A field predicts once it is trustworthy (more than 2n updates, the library's rule). With
/// require_noise_estimate it must also have begun its leave-one-out statistics
/// (n_1 (1 - lambda_1) > 0.1, about 100 updates at lambda = 0.999): before that its noise
/// estimate is exactly 0, and so is the bound of a lone young field. Measured: on the Ch. 5 line
/// on the EKF's estimate, the library's rule lets young fields pass a 0.05 gate with predictions of
/// up to 2.2 m/s per step (position RMSE 0.44 m against 0.12 m with the setting, seed 1); on the
/// Ch. 4 fan line on the true state, waiting delays the learner (cross-track std 0.17 m against
/// 0.09 m without it). Where no field predicts above w_cutoff
/// the mean is 0 and the standard deviation +infinity.
///
/// Update() allocates only when a receptive field is created; Predict() never allocates.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "epc/learning/perturbation_learner.hpp"

namespace epc {

struct LwprSettings {
  /// Input scaling: the learner sees z ./ norm_in. Empty: ones.
  Eigen::VectorXd norm_in;
  /// Output scaling: the learner fits p ./ norm_out. Empty: ones.
  Eigen::VectorXd norm_out;
  /// Initial distance metric of a new RF, init_D * I (in normalized input units) ...
  double init_D = 25.0;
  /// ... unless this full (symmetric positive definite) matrix is given.
  Eigen::MatrixXd init_D_matrix;
  /// Initial learning rate of every entry of M.
  double init_alpha = 50.0;
  /// Create a new RF when no RF is activated above w_gen.
  double w_gen = 0.1;
  /// Prune one of two RFs both activated above w_prune (1.0 practically disables pruning).
  double w_prune = 1.0;
  /// RFs activated below w_cutoff are neither updated nor used in predictions.
  double w_cutoff = 1e-3;
  /// Penalty gamma on the size of D (smoothness prior).
  double penalty = 1e-6;
  /// Forgetting factor: initial, final and annealing rate.
  double init_lambda = 0.999;
  double final_lambda = 0.99999;
  double tau_lambda = 0.9999;
  /// Initial value of the PLS statistics a_ss,r (keeps beta_r = a_sr/a_ss defined).
  double init_S2 = 1e-10;
  /// Add a projection when MSE_r / MSE_{r-1} < add_threshold.
  double add_threshold = 0.5;
  /// Diagonal distance metric (true) or full (false).
  bool diag_only = true;
  /// Adapt the distance metric.
  bool update_D = true;
  /// Meta-learning of the learning rates (incremental delta-bar-delta) and its rate.
  bool meta = false;
  double meta_rate = 250.0;
  /// A field predicts only once its leave-one-out statistics have begun (its noise estimate is
  /// not 0); false: from 2n updates, the library's rule (see the file comment).
  bool require_noise_estimate = false;
  /// Maximum number of RFs per output (a safety limit for the real-time path): new ones are not
  /// created beyond it, and every sample that would have created one is counted
  /// (Lwpr::num_fields_refused()).
  int max_receptive_fields = 1000;

  /// @throws std::invalid_argument naming the first invalid field.
  void Validate(int num_inputs, int num_outputs) const;
};

/// Read-only view of one receptive field, for inspection and tests.
struct LwprReceptiveFieldInfo {
  Eigen::VectorXd center;  ///< normalized input units
  Eigen::MatrixXd D;       ///< distance metric, normalized input units
  Eigen::MatrixXd alpha;   ///< current learning rates of the entries of M
  int num_projections = 0;
  double sum_weights = 0.0;  ///< forgetting-weighted W of the field
  double num_updates = 0.0;  ///< forgetting-weighted number of updates n_1
  double lambda = 0.0;       ///< forgetting factor of the first projection
  bool trustworthy = false;
  Eigen::VectorXd mean;  ///< weighted input mean x_0, normalized input units
  double beta0 = 0.0;    ///< weighted output mean beta_0, normalized output units
};

class Lwpr final : public PerturbationLearner {
 public:
  /// @throws std::invalid_argument if the dimensions or the settings are invalid.
  Lwpr(int num_inputs, int num_outputs, const LwprSettings& settings = {});
  ~Lwpr() override;

  const LwprSettings& settings() const { return settings_; }

  /// Number of receptive fields of output `output`.
  int num_receptive_fields(int output) const;
  /// Total number of receptive fields over all outputs.
  int num_receptive_fields() const;
  /// Number of trustworthy (predicting) receptive fields over all outputs.
  int num_trustworthy_fields() const;
  /// Samples for which output `output` found no field above w_gen but could not create one
  /// because it holds max_receptive_fields; 0 while the cap has not stopped growth.
  std::int64_t num_fields_refused(int output) const;
  /// Sum of num_fields_refused(output) over the outputs.
  std::int64_t num_fields_refused() const;
  /// True when some output holds max_receptive_fields fields.
  bool receptive_field_cap_reached() const;
  LwprReceptiveFieldInfo receptive_field(int output, int index) const;
  /// Number of samples incorporated by Update().
  std::int64_t num_samples() const { return num_samples_; }
  /// Samples Update() refused because z ./ norm_in or p ./ norm_out overflowed (not saved).
  std::int64_t num_samples_refused() const { return num_samples_refused_; }
  /// Receptive fields removed because a sample overflowed their statistics (entries no longer
  /// finite); the model keeps only finite fields, so it always predicts and saves. Not saved.
  std::int64_t num_fields_dropped() const { return num_fields_dropped_; }

  /// Prediction and its Jacobian dp/dz (num_outputs x num_inputs) at z; not allocating. Where
  /// the standard deviation is infinite the Jacobian row is zero.
  void PredictWithJacobian(const Eigen::Ref<const Eigen::VectorXd>& z,
                           Eigen::Ref<Eigen::VectorXd> mean, Eigen::Ref<Eigen::VectorXd> stddev,
                           Eigen::Ref<Eigen::MatrixXd> jacobian) const;

  /// Serializes the trained model (settings and every field) as JSON text with a checksum.
  std::string ToJson() const;
  /// @throws std::runtime_error if the text is not a valid, intact LWPR model.
  static Lwpr FromJson(const std::string& text);
  /// Writes ToJson() to `path`. @throws std::runtime_error if the file cannot be written.
  void Save(const std::string& path) const;
  /// @throws std::runtime_error if the file cannot be read, is truncated or corrupted.
  static Lwpr Load(const std::string& path);

  Lwpr(Lwpr&& other);

  struct ReceptiveField;
  struct OutputModel;
  struct Workspace;

 private:
  void DoUpdate(const Eigen::Ref<const Eigen::VectorXd>& z,
                const Eigen::Ref<const Eigen::VectorXd>& p) override;
  void DoPredict(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> mean,
                 Eigen::Ref<Eigen::VectorXd> stddev) const override;

  void PredictImpl(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> mean,
                   Eigen::Ref<Eigen::VectorXd> stddev) const;
  double LocalPrediction(const ReceptiveField& rf, int R_used, double* leverage) const;
  /// Whether projection r of `rf` has begun its leave-one-out statistics (the local noise
  /// sigma_j^2 of the predictive bound); a field predicts only then.
  static bool HasNoiseEstimate(const ReceptiveField& rf, int r);
  int UsedProjections(const ReceptiveField& rf) const;
  void UpdateOutput(int output, double y);
  bool FieldIsFinite(const ReceptiveField& rf) const;
  bool UpdateField(ReceptiveField& rf, double y, double w);
  bool UpdateDistanceMetric(ReceptiveField& rf, double w, double e_cv, double e, int R_used);
  void MaybeAddProjection(ReceptiveField& rf);
  void InitProjection(ReceptiveField& rf, int r) const;
  void CreateField(int output, double y, int nearest);
  void RemoveField(OutputModel& om, int index);
  void StoreMetric(OutputModel& om, int index) const;
  bool StepDiagonalMetric(ReceptiveField& rf, double w, double pen, double dJ1dw, double ddJ1dwdw,
                          double damp);
  double TraceD(const ReceptiveField& rf) const;
  static Eigen::MatrixXd PlsBlock(const ReceptiveField& rf, int kind);

  LwprSettings settings_;
  Eigen::VectorXd norm_in_;
  Eigen::VectorXd norm_out_;
  Eigen::MatrixXd init_M_;  // upper-triangular factor of the initial metric
  int metric_stride_ = 0;   // doubles per field in OutputModel::m
  double q_max_update_ = 0.0;
  double q_max_predict_ = 0.0;
  std::vector<OutputModel> outputs_;
  std::int64_t num_samples_ = 0;
  std::int64_t num_samples_refused_ = 0;
  std::int64_t num_fields_dropped_ = 0;
  std::unique_ptr<Workspace> ws_;  // scratch vectors, mutable through the pointer
};

}  // namespace epc
