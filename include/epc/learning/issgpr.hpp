#pragma once
/// @file
/// Incremental Sparse Spectrum Gaussian Process Regression (A. Gijsberts, G. Metta, "Real-time
/// model learning using Incremental Sparse Spectrum Gaussian Process Regression", Neural Networks
/// 41, 2013), the second perturbation learner of thesis Sect. 2.5 / 4.1.1.
///
/// The squared-exponential kernel is approximated by D random Fourier features
/// @f[ \boldsymbol{\phi}(\mathbf{z}) = \frac{\sigma_f}{\sqrt{D}}
///     \begin{bmatrix} \cos(\boldsymbol{\Omega}\mathbf{z}) \\ \sin(\boldsymbol{\Omega}\mathbf{z})
///     \end{bmatrix} \in \mathbb{R}^{2D}, \qquad
///     \boldsymbol{\Omega} = \boldsymbol{\Xi}\,\mathrm{diag}(1/\ell_1, \dots, 1/\ell_n),
///     \Xi_{ij} \sim \mathcal{N}(0, 1), @f]
/// (the thesis' omega ~ N(0, M), M = diag(1/l^2)), drawn once from a seeded std::mt19937_64.
/// Bayesian linear regression with prior w ~ N(0, I) and noise sigma_n^2 in this feature space:
/// @f[ \mathbf{A} = \sigma_n^2 \mathbf{I} + \boldsymbol{\Phi}^T\boldsymbol{\Phi}
///     = \mathbf{R}^T\mathbf{R},\quad \mathbf{b} = \boldsymbol{\Phi}^T\mathbf{y},\quad
///     \mathbf{w} = \mathbf{A}^{-1}\mathbf{b}, @f]
/// @f[ \mu(\mathbf{z}) = \mathbf{w}^T\boldsymbol{\phi}(\mathbf{z}),\qquad
///     \sigma^2(\mathbf{z}) = \sigma_n^2\big(1 + \boldsymbol{\phi}^T\mathbf{A}^{-1}
///     \boldsymbol{\phi}\big) = \sigma_n^2\big(1 + \|\mathbf{R}^{-T}\boldsymbol{\phi}\|^2\big). @f]
/// Update() applies a rank-1 Cholesky update R <- chol(R^T R + phi phi^T) and b += phi y^T:
/// O(D^2) per sample, independent of the number of samples. All outputs share the factor R (one
/// column of b per output); outputs are scaled by norm_out, so sigma_f and sigma_n are in
/// normalized output units and the standard deviation is rescaled per output. The same Givens
/// rotations carry V = R^{-T} b along with R, so that a prediction needs one triangular solve,
/// for all outputs and the variance together:
/// @f[ \mathbf{v} = \mathbf{R}^{-T}oldsymbol{\phi},\qquad \mu_o = \mathbf{v}^T\mathbf{V}_{:o},
///     \qquad \sigma^2 = \sigma_n^2 (1 + \|\mathbf{v}\|^2). @f]
/// The weights w = R^{-1} V are solved only when weights() asks for them.
///
/// FitIssgprHyperparameters() fits (l, sigma_f, sigma_n) offline by maximizing the log marginal
/// likelihood (summed over outputs; N samples, m = 2D)
/// @f[ \log p(\mathbf{y}) = -\frac{\mathbf{y}^T\mathbf{y} - \mathbf{b}^T\mathbf{A}^{-1}\mathbf{b}}
///     {2\sigma_n^2} - \frac12\log|\mathbf{A}| - \frac{N-m}{2}\log\sigma_n^2
///     - \frac{N}{2}\log 2\pi @f]
/// over log-parameters with NLopt (bound-constrained, derivative-free BOBYQA), with the
/// standard normal draws Xi held fixed (see IssgprFitSettings for the budget and the widening
/// of the search box).

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "epc/learning/perturbation_learner.hpp"

namespace epc {

struct IssgprSettings {
  /// Number D of random frequencies (2D features).
  int num_frequencies = 100;
  /// Length scales l per input. Empty: ones.
  Eigen::VectorXd length_scales;
  /// Signal standard deviation sigma_f (normalized output units).
  double signal_std = 1.0;
  /// Noise standard deviation sigma_n (normalized output units).
  double noise_std = 0.1;
  /// Output scaling: the learner fits p ./ norm_out. Empty: ones.
  Eigen::VectorXd norm_out;
  /// Seed of the frequency draws.
  std::uint64_t seed = 1;

  /// @throws std::invalid_argument naming the first invalid field.
  void Validate(int num_inputs, int num_outputs) const;
};

class Issgpr final : public PerturbationLearner {
 public:
  /// @throws std::invalid_argument if the dimensions or the settings are invalid.
  Issgpr(int num_inputs, int num_outputs, const IssgprSettings& settings = {});
  ~Issgpr() override;
  Issgpr(Issgpr&& other);

  const IssgprSettings& settings() const { return settings_; }
  int num_features() const { return 2 * settings_.num_frequencies; }
  /// Number of samples incorporated by Update().
  std::int64_t num_samples() const { return num_samples_; }
  /// Samples Update() refused because incorporating them could have overflowed the factor or
  /// the statistics (a column of [R V] or of b with a sum of squares beyond 1e300); the model is
  /// left as it was before such a sample.
  /// Counted since construction, loading or Reset() (not saved).
  std::int64_t num_samples_refused() const { return num_samples_refused_; }

  /// The frequency matrix Omega (D x num_inputs).
  const Eigen::MatrixXd& frequencies() const { return omega_; }

  /// Writes phi(z) (num_features()) into `phi`; not allocating.
  void Features(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> phi) const;

  /// The weights w = A^{-1} b (num_features() x num_outputs), in normalized output units.
  const Eigen::MatrixXd& weights() const;

  /// Discards all samples (keeps the frequencies and hyper-parameters).
  void Reset();

  /// Serializes the model (settings, frequencies, factor and statistics) as JSON with a checksum.
  std::string ToJson() const;
  /// @throws std::runtime_error if the text is not a valid, intact ISSGPR model.
  static Issgpr FromJson(const std::string& text);
  void Save(const std::string& path) const;
  /// @throws std::runtime_error if the file cannot be read, is truncated or corrupted.
  static Issgpr Load(const std::string& path);

  struct Workspace;

 private:
  void DoUpdate(const Eigen::Ref<const Eigen::VectorXd>& z,
                const Eigen::Ref<const Eigen::VectorXd>& p) override;
  void DoPredict(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> mean,
                 Eigen::Ref<Eigen::VectorXd> stddev) const override;
  void SolveWeights() const;
  // column_squares_ and b_bound_ from RV_ and b_ (after a reset or a load).
  void RecomputeBounds();

  IssgprSettings settings_;
  Eigen::VectorXd norm_out_;
  Eigen::MatrixXd xi_;     // standard normal draws (D x n)
  Eigen::MatrixXd omega_;  // xi_ diag(1/l)
  // [R V]: R the upper-triangular factor of A (m x m), V = R^{-T} b (m x num_outputs); row-major
  // so a rank-1 update sweeps one contiguous row tail of both.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> RV_;
  Eigen::MatrixXd b_;  // Phi^T Y (m x num_outputs)
  std::int64_t num_samples_ = 0;
  std::int64_t num_samples_refused_ = 0;
  // Sums of squares of the columns of [R V] (an upper bound for V's) and a bound on |b|: a sample
  // that would take either past 1e300 is refused (DoUpdate).
  Eigen::VectorXd column_squares_;
  double b_bound_ = 0.0;
  mutable Eigen::MatrixXd w_;
  mutable bool weights_valid_ = true;
  std::unique_ptr<Workspace> ws_;
};

/// kConverged: the search met its tolerance (xtol_rel or ftol_abs) with no parameter limited by
/// its box's edge (see IssgprFitSettings::min_widening_gain). kAtBound: a parameter was still
/// limited by the edge after max_widenings re-centred searches (the optimum may lie outside;
/// IssgprFitResult::at_bound names the parameters on the edge). kMaxEvaluations: the budget of
/// the last search ran out with no parameter limited by the edge. kFailed: the optimizer failed.
enum class IssgprFitStatus { kConverged, kMaxEvaluations, kAtBound, kFailed };
std::string ToString(IssgprFitStatus status);

/// The fit searches the logarithms of the parameters with BOBYQA in a box of +-log_range around
/// the initial values. After a search, a parameter on the box's edge is probed by one likelihood
/// evaluation a step min(0.5, log_range) further out: if that raises the log marginal likelihood
/// by min_widening_gain or more, the edge limits it, and the search is repeated with that
/// parameter's box (same size) centred on the value found, whether the search converged or used
/// its budget. A parameter on the edge that the probe does not lift barely moves the likelihood
/// there (e.g. the length scale of an irrelevant input, whose optimum is infinite): widening
/// cannot pay, and it stays listed in at_bound.
///
/// The budget scales with the number of fitted parameters (n + 2 for n inputs). A fixed 300
/// evaluations was always exhausted in 12-D (14 parameters; BOBYQA alone spends 2 * 14 + 1 on
/// its first model), and the search then ended without widening: on the 12-D test problem
/// (3 relevant inputs, initial length scales 3 in a box of exp(+-1.5)) the former fit stopped
/// at 300 evaluations with 10 length scales on the edge (log marginal likelihood -101, the
/// shortest length scale stuck at the edge 0.67, true 0.3); now it converges in 1084
/// evaluations over 4 searches (3 widenings; 1400 per search) at 103.7, with that length scale
/// at 0.27 (the same problem from length scales 1 in the default box: 610 evaluations, 1
/// widening, 104.2; formerly 300, exhausted, 96.2). Its tolerance on the log-parameters was
/// also relative (NLopt's xtol_rel), which a log-parameter near 0 could not meet; it is
/// absolute now, and ftol_abs ends a search in the flat directions of irrelevant inputs: given
/// 1400 evaluations per search and 5 widenings, the former tolerances still ran out of budget
/// (4421 evaluations) for 2.5 more nats (relevant length scales within 2%, signal std 1.58
/// against 1.39).
struct IssgprFitSettings {
  /// Evaluations of the likelihood per search; 0: evaluations_per_parameter times the number
  /// of fitted parameters.
  int max_evaluations = 0;
  int evaluations_per_parameter = 100;
  /// Relative tolerance on the parameters (absolute on their logarithms, which are searched).
  double xtol_rel = 1e-4;
  /// A search also ends when a step changes the log marginal likelihood by less than this.
  double ftol_abs = 1e-4;
  /// Gain of the log marginal likelihood from the probe step outward above which a parameter on
  /// the box's edge counts as limited by it (and its box is widened).
  double min_widening_gain = 1e-2;
  /// Search box for each parameter, as a factor around its initial value (exp(+-log_range)).
  double log_range = 5.0;
  /// Re-centred searches at most (see above); still limited by an edge after them: kAtBound.
  int max_widenings = 5;
  bool fit_length_scales = true;
  bool fit_signal_std = true;
  bool fit_noise_std = true;

  /// @throws std::invalid_argument naming the first invalid field.
  void Validate() const;
};

struct IssgprFitResult {
  IssgprFitStatus status = IssgprFitStatus::kFailed;
  /// `initial` with the fitted length scales, signal_std and noise_std.
  IssgprSettings settings;
  double log_marginal_likelihood = 0.0;
  int evaluations = 0;
  /// Searches repeated in a re-centred box (see IssgprFitSettings::max_widenings).
  int widenings = 0;
  /// Parameters on the edge of the last search box ("length_scales[i]", "signal_std",
  /// "noise_std"), limited by it or not; empty when none is.
  std::vector<std::string> at_bound;
};

/// Fits the hyper-parameters of `initial` (its num_frequencies, seed and norm_out are kept) to the
/// samples Z (num_inputs x N) and P (num_outputs x N) by maximizing the marginal likelihood.
/// @throws std::invalid_argument on inconsistent sizes or settings.
IssgprFitResult FitIssgprHyperparameters(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                                         const Eigen::Ref<const Eigen::MatrixXd>& P,
                                         const IssgprSettings& initial,
                                         const IssgprFitSettings& fit = {});

/// Log marginal likelihood of the samples under `settings` (summed over outputs).
double IssgprLogMarginalLikelihood(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                                   const Eigen::Ref<const Eigen::MatrixXd>& P,
                                   const IssgprSettings& settings);

}  // namespace epc
