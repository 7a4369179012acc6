#include "epc/learning/issgpr.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <climits>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <nlopt.hpp>
#include <numbers>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "epc/core/check.hpp"
#include "serialization.hpp"

namespace epc {

struct Issgpr::Workspace {
  Workspace(int n_freq, int m, int n_out)
      : oz(n_freq), phi(m), x(m + n_out), v(m), column_squares(m + n_out) {}
  Eigen::VectorXd oz;              // Omega z
  Eigen::VectorXd phi;             // features
  Eigen::VectorXd x;               // rank-1 update row [phi; y]
  Eigen::VectorXd v;               // R^{-T} phi
  Eigen::VectorXd column_squares;  // the model's column_squares_ after the update being made
};

namespace {

// Standard normal draws from the raw 64-bit stream (Box-Muller), so that the frequencies are the
// same with every standard library: std::normal_distribution is implementation-defined.
Eigen::MatrixXd StandardNormalDraws(int rows, int cols, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto uniform = [&rng]() { return (static_cast<double>(rng() >> 11) + 0.5) * 0x1.0p-53; };
  Eigen::MatrixXd xi(rows, cols);
  bool have_spare = false;
  double spare = 0.0;
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      if (have_spare) {
        xi(i, j) = spare;
        have_spare = false;
        continue;
      }
      const double radius = std::sqrt(-2.0 * std::log(uniform()));
      const double angle = 2.0 * std::numbers::pi * uniform();
      xi(i, j) = radius * std::cos(angle);
      spare = radius * std::sin(angle);
      have_spare = true;
    }
  }
  return xi;
}

// The two O(D^2) kernels of the online step are compiled for AVX-512 and AVX2 + FMA too and picked
// at load time by the CPU they run on (GCC/Clang function multi-versioning).
// (Not in sanitizer builds, whose runtimes should see every call.)
#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define EPC_ISSGPR_SANITIZED 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define EPC_ISSGPR_SANITIZED 1
#endif
#if defined(__x86_64__) && defined(__GNUC__) && !defined(EPC_ISSGPR_SANITIZED)
#define EPC_ISSGPR_CLONES \
  __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define EPC_ISSGPR_CLONES
#endif

// sin and cos of one angle in one call where the C library offers it (same values as std::sin,
// std::cos).
inline void SinCos(double a, double* s, double* c) {
#if defined(__GLIBC__)
  ::sincos(a, s, c);
#else
  *s = std::sin(a);
  *c = std::cos(a);
#endif
}

// One Givens rotation (c^2 + s^2 = 1) of a row tail of [R V] with the update vector's tail
// (distinct arrays). Orthogonal: row_j^2 + x_j^2 is kept, so no entry outgrows its column.
EPC_ISSGPR_CLONES void RotateTail(double* __restrict row, double* __restrict x, int len, double c,
                                  double s) {
  for (int j = 0; j < len; ++j) {
    const double rj = row[j];
    const double xj = x[j];
    row[j] = c * rj + s * xj;
    x[j] = c * xj - s * rj;
  }
}

// Largest sum of squares a column of [R V] (or b's bound) may reach: its entries then stay
// below 1e150, so no square, product or sum of the rotations overflows.
constexpr double kMaxColumnSquare = 1e300;

// v <- R^{-T} v for the upper-triangular m x m block of the row-major [R V] (row stride
// `stride`): column-oriented forward substitution, one contiguous row tail per step.
EPC_ISSGPR_CLONES void SolveUpperTransposed(const double* __restrict R, int m, int stride,
                                            double* __restrict v) {
  for (int k = 0; k < m; ++k) {
    const double* row = R + static_cast<std::ptrdiff_t>(k) * stride;
    const double vk = v[k] / row[k];
    v[k] = vk;
    for (int j = k + 1; j < m; ++j) v[j] -= vk * row[j];
  }
}

Eigen::VectorXd LengthScales(const IssgprSettings& s, int n) {
  return s.length_scales.size() ? s.length_scales : Eigen::VectorXd::Ones(n);
}

}  // namespace

void IssgprSettings::Validate(int num_inputs, int num_outputs) const {
  EPC_CHECK(num_inputs >= 1, "Issgpr: num_inputs must be >= 1, got " << num_inputs);
  EPC_CHECK(num_outputs >= 1, "Issgpr: num_outputs must be >= 1, got " << num_outputs);
  EPC_CHECK(num_frequencies >= 1 && num_frequencies <= 100000,
            "IssgprSettings.num_frequencies must be in [1, 100000], got " << num_frequencies);
  EPC_CHECK(length_scales.size() == 0 || length_scales.size() == num_inputs,
            "IssgprSettings.length_scales must be empty or of size " << num_inputs << ", got "
                                                                     << length_scales.size());
  EPC_CHECK(
      length_scales.size() == 0 || ((length_scales.array() > 0).all() && length_scales.allFinite()),
      "IssgprSettings.length_scales must be finite and > 0");
  EPC_CHECK(std::isfinite(signal_std) && signal_std > 0,
            "IssgprSettings.signal_std must be > 0, got " << signal_std);
  EPC_CHECK(std::isfinite(noise_std) && noise_std > 0,
            "IssgprSettings.noise_std must be > 0, got " << noise_std);
  EPC_CHECK(norm_out.size() == 0 || norm_out.size() == num_outputs,
            "IssgprSettings.norm_out must be empty or of size " << num_outputs << ", got "
                                                                << norm_out.size());
  EPC_CHECK(norm_out.size() == 0 || ((norm_out.array() > 0).all() && norm_out.allFinite()),
            "IssgprSettings.norm_out must be finite and > 0");
}

Issgpr::Issgpr(int num_inputs, int num_outputs, const IssgprSettings& settings)
    : PerturbationLearner("issgpr", num_inputs, num_outputs), settings_(settings) {
  settings_.Validate(num_inputs, num_outputs);
  norm_out_ = settings_.norm_out.size() ? settings_.norm_out : Eigen::VectorXd::Ones(num_outputs);
  const int D = settings_.num_frequencies;
  const int m = 2 * D;
  xi_ = StandardNormalDraws(D, num_inputs, settings_.seed);
  omega_ = xi_ * LengthScales(settings_, num_inputs).cwiseInverse().asDiagonal();
  RV_.resize(m, m + num_outputs);
  b_.resize(m, num_outputs);
  w_.resize(m, num_outputs);
  ws_ = std::make_unique<Workspace>(D, m, num_outputs);
  Reset();
}

Issgpr::~Issgpr() = default;

Issgpr::Issgpr(Issgpr&& other)
    : PerturbationLearner("issgpr", other.num_inputs(), other.num_outputs()),
      settings_(std::move(other.settings_)),
      norm_out_(std::move(other.norm_out_)),
      xi_(std::move(other.xi_)),
      omega_(std::move(other.omega_)),
      RV_(std::move(other.RV_)),
      b_(std::move(other.b_)),
      num_samples_(other.num_samples_),
      num_samples_refused_(other.num_samples_refused_),
      column_squares_(std::move(other.column_squares_)),
      b_bound_(other.b_bound_),
      w_(std::move(other.w_)),
      weights_valid_(other.weights_valid_),
      ws_(std::move(other.ws_)) {}

void Issgpr::Reset() {
  RV_.setZero();
  RV_.diagonal().setConstant(settings_.noise_std);
  b_.setZero();
  w_.setZero();
  weights_valid_ = true;
  num_samples_ = 0;
  num_samples_refused_ = 0;
  RecomputeBounds();
}

void Issgpr::Features(const Eigen::Ref<const Eigen::VectorXd>& z,
                      Eigen::Ref<Eigen::VectorXd> phi) const {
  CheckSize(z, num_inputs(), 1, "issgpr Features: z");
  CheckSize(phi, num_features(), 1, "issgpr Features: phi");
  const int D = settings_.num_frequencies;
  const double scale = settings_.signal_std / std::sqrt(static_cast<double>(D));
  ws_->oz.noalias() = omega_ * z;
  for (int i = 0; i < D; ++i) {
    double sin_i, cos_i;
    SinCos(ws_->oz(i), &sin_i, &cos_i);
    phi(i) = scale * cos_i;
    phi(D + i) = scale * sin_i;
  }
}

void Issgpr::DoUpdate(const Eigen::Ref<const Eigen::VectorXd>& z,
                      const Eigen::Ref<const Eigen::VectorXd>& p) {
  Workspace& ws = *ws_;
  const int m = num_features();
  const int n_out = num_outputs();
  Features(z, ws.phi);
  ws.x.head(m) = ws.phi;
  for (int o = 0; o < n_out; ++o) ws.x(m + o) = p(o) / norm_out_(o);
  // The rotations below are orthogonal, so column j of [R V] ends with at most its sum of
  // squares plus x_j^2 (exactly that, for R: diag(A) grows by phi^2). A sample that could take
  // a column beyond kMaxColumnSquare is refused before anything changes; the model stays finite.
  // |phi_j| <= sigma_f / sqrt(D), so |b| grows by at most that times max |y|.
  const double phi_max = settings_.signal_std / std::sqrt(static_cast<double>(m / 2));
  const double b_bound = b_bound_ + ws.x.tail(n_out).cwiseAbs().maxCoeff() * phi_max;
  ws.column_squares = column_squares_ + ws.x.cwiseAbs2();
  if (!(ws.column_squares.maxCoeff() <= kMaxColumnSquare) || !(b_bound <= kMaxColumnSquare)) {
    ++num_samples_refused_;
    return;
  }
  column_squares_.swap(ws.column_squares);
  b_bound_ = b_bound;
  for (int o = 0; o < n_out; ++o) b_.col(o) += ws.x(m + o) * ws.phi;
  // Givens rotations of [R V; phi^T y^T] onto [R' V'; 0 *], row by row: R'^T R' = R^T R +
  // phi phi^T and R'^T V' = R^T V + phi y^T = b', so V' = R'^{-T} b' without a solve. Each row k
  // is one contiguous sweep over its tail of R and its V entries.
  const int cols = m + n_out;
  double* const x = ws.x.data();
  for (int k = 0; k < m; ++k) {
    double* const row = RV_.row(k).data();
    const double rkk = row[k];
    const double xk = x[k];
    const double r = std::sqrt(rkk * rkk + xk * xk);
    const double inv_r = 1.0 / r;
    row[k] = r;
    RotateTail(row + k + 1, x + k + 1, cols - k - 1, rkk * inv_r, xk * inv_r);
  }
  weights_valid_ = false;
  ++num_samples_;
}

void Issgpr::RecomputeBounds() {
  column_squares_ = RV_.colwise().squaredNorm().transpose();
  b_bound_ = b_.cwiseAbs().maxCoeff();
}

void Issgpr::SolveWeights() const {
  const int m = num_features();
  w_ = RV_.rightCols(num_outputs());
  RV_.leftCols(m).triangularView<Eigen::Upper>().solveInPlace(w_);
  weights_valid_ = true;
}

const Eigen::MatrixXd& Issgpr::weights() const {
  if (!weights_valid_) SolveWeights();
  return w_;
}

void Issgpr::DoPredict(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> mean,
                       Eigen::Ref<Eigen::VectorXd> stddev) const {
  Workspace& ws = *ws_;
  const int m = num_features();
  Features(z, ws.phi);
  // mu = phi^T R^{-1} V = (R^{-T} phi)^T V: one triangular solve serves mean and variance.
  ws.v = ws.phi;
  SolveUpperTransposed(RV_.data(), m, static_cast<int>(RV_.cols()), ws.v.data());
  const double sd = settings_.noise_std * std::sqrt(1.0 + ws.v.squaredNorm());
  for (int o = 0; o < num_outputs(); ++o) {
    mean(o) = norm_out_(o) * RV_.col(m + o).dot(ws.v);
    stddev(o) = norm_out_(o) * sd;
  }
}

// ---- hyper-parameter fit ----

std::string ToString(IssgprFitStatus status) {
  switch (status) {
    case IssgprFitStatus::kConverged:
      return "converged";
    case IssgprFitStatus::kMaxEvaluations:
      return "max_evaluations";
    case IssgprFitStatus::kAtBound:
      return "at_bound";
    case IssgprFitStatus::kFailed:
      return "failed";
  }
  return "unknown";
}

void IssgprFitSettings::Validate() const {
  EPC_CHECK(max_evaluations >= 0,
            "IssgprFitSettings.max_evaluations must be >= 0, got " << max_evaluations);
  EPC_CHECK(evaluations_per_parameter >= 1,
            "IssgprFitSettings.evaluations_per_parameter must be >= 1, got "
                << evaluations_per_parameter);
  EPC_CHECK(xtol_rel > 0, "IssgprFitSettings.xtol_rel must be > 0, got " << xtol_rel);
  EPC_CHECK(ftol_abs >= 0, "IssgprFitSettings.ftol_abs must be >= 0, got " << ftol_abs);
  EPC_CHECK(min_widening_gain >= 0,
            "IssgprFitSettings.min_widening_gain must be >= 0, got " << min_widening_gain);
  EPC_CHECK(log_range > 0, "IssgprFitSettings.log_range must be > 0, got " << log_range);
  EPC_CHECK(max_widenings >= 0,
            "IssgprFitSettings.max_widenings must be >= 0, got " << max_widenings);
}

namespace {

// Largest outward step (log units) with which the fit probes a parameter on its box's edge.
constexpr double kProbeStep = 0.5;

// Log marginal likelihood for frequencies xi diag(1/l), with normalized targets Y (N x outputs).
double LogMarginal(const Eigen::MatrixXd& Zt, const Eigen::MatrixXd& Y, const Eigen::MatrixXd& xi,
                   const Eigen::VectorXd& l, double sf, double sn) {
  const Eigen::Index N = Zt.rows();
  const Eigen::Index D = xi.rows();
  const Eigen::Index m = 2 * D;
  const Eigen::MatrixXd omega = xi * l.cwiseInverse().asDiagonal();
  const Eigen::MatrixXd arg = Zt * omega.transpose();  // N x D
  Eigen::MatrixXd Phi(N, m);
  const double scale = sf / std::sqrt(static_cast<double>(D));
  Phi.leftCols(D) = scale * arg.array().cos();
  Phi.rightCols(D) = scale * arg.array().sin();
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(m, m) * (sn * sn);
  A.selfadjointView<Eigen::Lower>().rankUpdate(Phi.transpose());
  const Eigen::LLT<Eigen::MatrixXd> llt(A);
  if (llt.info() != Eigen::Success) return -std::numeric_limits<double>::infinity();
  double log_det = 0.0;
  for (Eigen::Index i = 0; i < m; ++i) log_det += 2.0 * std::log(llt.matrixL()(i, i));
  const Eigen::MatrixXd B = Phi.transpose() * Y;
  const Eigen::MatrixXd alpha = llt.matrixL().solve(B);
  const double n2 = sn * sn;
  double total = 0.0;
  for (Eigen::Index o = 0; o < Y.cols(); ++o) {
    const double quad = Y.col(o).squaredNorm() - alpha.col(o).squaredNorm();
    total += -quad / (2.0 * n2) - 0.5 * log_det - 0.5 * static_cast<double>(N - m) * std::log(n2) -
             0.5 * static_cast<double>(N) * std::log(2.0 * std::numbers::pi);
  }
  return total;
}

struct FitProblem {
  Eigen::MatrixXd Zt;
  Eigen::MatrixXd Y;
  Eigen::MatrixXd xi;
  IssgprSettings base;
  const IssgprFitSettings* fit = nullptr;
  int n = 0;
  int evaluations = 0;

  void Unpack(const std::vector<double>& x, Eigen::VectorXd* l, double* sf, double* sn) const {
    std::size_t k = 0;
    *l = LengthScales(base, n);
    if (fit->fit_length_scales) {
      for (int i = 0; i < n; ++i) (*l)(i) = std::exp(x[k++]);
    }
    *sf = fit->fit_signal_std ? std::exp(x[k++]) : base.signal_std;
    *sn = fit->fit_noise_std ? std::exp(x[k++]) : base.noise_std;
  }
};

double FitObjective(const std::vector<double>& x, std::vector<double>& /*grad*/, void* data) {
  auto* problem = static_cast<FitProblem*>(data);
  ++problem->evaluations;
  Eigen::VectorXd l;
  double sf, sn;
  problem->Unpack(x, &l, &sf, &sn);
  const double value = LogMarginal(problem->Zt, problem->Y, problem->xi, l, sf, sn);
  return std::isfinite(value) ? value : -1e300;
}

void CheckSamples(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                  const Eigen::Ref<const Eigen::MatrixXd>& P) {
  EPC_CHECK(Z.cols() == P.cols() && Z.cols() >= 1,
            "Issgpr fit: Z and P must have the same number (>= 1) of columns, got "
                << Z.cols() << " and " << P.cols());
  EPC_CHECK(Z.allFinite() && P.allFinite(), "Issgpr fit: samples must be finite");
}

}  // namespace

double IssgprLogMarginalLikelihood(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                                   const Eigen::Ref<const Eigen::MatrixXd>& P,
                                   const IssgprSettings& settings) {
  CheckSamples(Z, P);
  const int n = static_cast<int>(Z.rows());
  settings.Validate(n, static_cast<int>(P.rows()));
  const Eigen::VectorXd norm_out =
      settings.norm_out.size() ? settings.norm_out : Eigen::VectorXd::Ones(P.rows());
  const Eigen::MatrixXd Y = (norm_out.cwiseInverse().asDiagonal() * P).transpose();
  return LogMarginal(Z.transpose(), Y,
                     StandardNormalDraws(settings.num_frequencies, n, settings.seed),
                     LengthScales(settings, n), settings.signal_std, settings.noise_std);
}

IssgprFitResult FitIssgprHyperparameters(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                                         const Eigen::Ref<const Eigen::MatrixXd>& P,
                                         const IssgprSettings& initial,
                                         const IssgprFitSettings& fit) {
  CheckSamples(Z, P);
  fit.Validate();
  const int n = static_cast<int>(Z.rows());
  initial.Validate(n, static_cast<int>(P.rows()));
  FitProblem problem;
  problem.Zt = Z.transpose();
  const Eigen::VectorXd norm_out =
      initial.norm_out.size() ? initial.norm_out : Eigen::VectorXd::Ones(P.rows());
  problem.Y = (norm_out.cwiseInverse().asDiagonal() * P).transpose();
  problem.xi = StandardNormalDraws(initial.num_frequencies, n, initial.seed);
  problem.base = initial;
  problem.fit = &fit;
  problem.n = n;

  std::vector<double> x;
  const Eigen::VectorXd l0 = LengthScales(initial, n);
  if (fit.fit_length_scales) {
    for (int i = 0; i < n; ++i) x.push_back(std::log(l0(i)));
  }
  if (fit.fit_signal_std) x.push_back(std::log(initial.signal_std));
  if (fit.fit_noise_std) x.push_back(std::log(initial.noise_std));

  IssgprFitResult result;
  result.settings = initial;
  if (x.empty()) {
    result.status = IssgprFitStatus::kConverged;
    result.log_marginal_likelihood = IssgprLogMarginalLikelihood(Z, P, initial);
    return result;
  }
  // Names of the parameters, in the order of x, for the at-bound report.
  std::vector<std::string> names;
  if (fit.fit_length_scales) {
    for (int i = 0; i < n; ++i) names.push_back("length_scales[" + std::to_string(i) + "]");
  }
  if (fit.fit_signal_std) names.push_back("signal_std");
  if (fit.fit_noise_std) names.push_back("noise_std");
  // A parameter within this distance (in log units) of its bound is taken to sit on it.
  const double at_bound_tol = std::max(1e-6, 10.0 * fit.xtol_rel * fit.log_range);
  // Step outward from an edge that probes whether the bound limits the likelihood.
  const double probe_step = std::min(kProbeStep, fit.log_range);
  const int budget = fit.max_evaluations > 0
                         ? fit.max_evaluations
                         : fit.evaluations_per_parameter * static_cast<int>(x.size());
  std::vector<double> lower(x.size()), upper(x.size());
  for (std::size_t k = 0; k < x.size(); ++k) {
    lower[k] = x[k] - fit.log_range;
    upper[k] = x[k] + fit.log_range;
  }
  double best = -std::numeric_limits<double>::infinity();
  std::vector<double> grad_unused;
  for (int round = 0;; ++round) {
    nlopt::opt opt(nlopt::LN_BOBYQA, static_cast<unsigned>(x.size()));
    opt.set_max_objective(FitObjective, &problem);
    opt.set_lower_bounds(lower);
    opt.set_upper_bounds(upper);
    // Absolute on the log-parameters, i.e. relative on the parameters (NLopt's relative
    // tolerance on a log-parameter near 0, a parameter near 1, could never be met).
    opt.set_xtol_abs(fit.xtol_rel);
    opt.set_ftol_abs(fit.ftol_abs);
    opt.set_maxeval(budget);
    nlopt::result r;
    try {
      r = opt.optimize(x, best);
    } catch (const std::exception&) {
      result.status = IssgprFitStatus::kFailed;
      best = opt.last_optimum_value();
      break;
    }
    result.status = r == nlopt::MAXEVAL_REACHED ? IssgprFitStatus::kMaxEvaluations
                                                : IssgprFitStatus::kConverged;
    // Parameters on the edge, and which of them the edge limits: a step probe_step outward
    // raises the likelihood by at least min_widening_gain. (One that does not barely moves
    // the likelihood there, e.g. the length scale of an irrelevant input, whose optimum is
    // infinite: widening its box cannot pay.)
    result.at_bound.clear();
    std::vector<std::size_t> limiting;
    for (std::size_t k = 0; k < x.size(); ++k) {
      const bool at_lower = x[k] - lower[k] <= at_bound_tol;
      if (!at_lower && upper[k] - x[k] > at_bound_tol) continue;
      result.at_bound.push_back(names[k]);
      std::vector<double> probe = x;
      probe[k] += at_lower ? -probe_step : probe_step;
      if (FitObjective(probe, grad_unused, &problem) - best >= fit.min_widening_gain) {
        limiting.push_back(k);
      }
    }
    if (limiting.empty()) break;
    // The optimum may lie outside the box, whether the search converged or used its budget on
    // its edge: search again with each limiting parameter's box (of the same size) centred on
    // the value found, at most max_widenings times.
    if (round == fit.max_widenings) {
      result.status = IssgprFitStatus::kAtBound;
      break;
    }
    for (const std::size_t k : limiting) {
      lower[k] = x[k] - fit.log_range;
      upper[k] = x[k] + fit.log_range;
    }
    ++result.widenings;
  }
  Eigen::VectorXd l;
  double sf, sn;
  problem.Unpack(x, &l, &sf, &sn);
  result.settings.length_scales = l;
  result.settings.signal_std = sf;
  result.settings.noise_std = sn;
  result.log_marginal_likelihood = best;
  result.evaluations = problem.evaluations;
  return result;
}

// ---- serialization ----

namespace {

using learning_internal::Field;
using learning_internal::IntegerField;
using learning_internal::Json;
using learning_internal::MatrixFromJson;
using learning_internal::MatrixToJson;
using learning_internal::NumberField;
using learning_internal::VectorFromJson;

constexpr const char* kIssgprFormat = "epc.issgpr";
constexpr int kIssgprVersion = 1;

}  // namespace

std::string Issgpr::ToJson() const {
  const Eigen::MatrixXd R = RV_.leftCols(num_features());
  Json payload{{"num_inputs", num_inputs()},
               {"num_outputs", num_outputs()},
               {"num_samples", num_samples_},
               {"num_frequencies", settings_.num_frequencies},
               {"length_scales", MatrixToJson(LengthScales(settings_, num_inputs()))},
               {"signal_std", settings_.signal_std},
               {"noise_std", settings_.noise_std},
               {"norm_out", MatrixToJson(norm_out_)},
               {"seed", std::to_string(settings_.seed)},
               {"xi", MatrixToJson(xi_)},
               {"R", MatrixToJson(R)},
               {"b", MatrixToJson(b_)},
               {"V", MatrixToJson(Eigen::MatrixXd(RV_.rightCols(num_outputs())))}};
  return learning_internal::Seal(kIssgprFormat, kIssgprVersion, payload);
}

Issgpr Issgpr::FromJson(const std::string& text) {
  const Json payload = learning_internal::Unseal(text, kIssgprFormat, kIssgprVersion);
  const std::string ctx = "issgpr model";
  const int n = static_cast<int>(IntegerField(payload, "num_inputs", ctx, 1, INT_MAX));
  const int n_out = static_cast<int>(IntegerField(payload, "num_outputs", ctx, 1, INT_MAX));
  const int D = static_cast<int>(IntegerField(payload, "num_frequencies", ctx, 1, 100000));
  const int m = 2 * D;
  IssgprSettings s;
  s.num_frequencies = D;
  s.length_scales = VectorFromJson(Field(payload, "length_scales", ctx), "length_scales", n);
  s.signal_std = NumberField(payload, "signal_std", ctx);
  s.noise_std = NumberField(payload, "noise_std", ctx);
  s.norm_out = VectorFromJson(Field(payload, "norm_out", ctx), "norm_out", n_out);
  const Json& seed = Field(payload, "seed", ctx);
  if (!seed.is_string()) throw std::runtime_error(ctx + ": field 'seed' is not a string");
  try {
    s.seed = std::stoull(seed.get<std::string>());
  } catch (const std::exception&) {
    throw std::runtime_error(ctx + ": invalid seed");
  }
  // The matrices are read before the model is built, so that every size the model allocates
  // (D x n, m x m, m x n_out) is one the file actually holds.
  Eigen::MatrixXd xi = MatrixFromJson(Field(payload, "xi", ctx), "xi", D, n);
  const Eigen::MatrixXd R = MatrixFromJson(Field(payload, "R", ctx), "R", m, m);
  if (!R.triangularView<Eigen::StrictlyLower>().toDenseMatrix().isZero(0.0) ||
      (R.diagonal().array() <= 0.0).any()) {
    throw std::runtime_error(ctx + ": R is not an upper-triangular factor");
  }
  // R^T R = sigma_n^2 I + Phi^T Phi, so no pivot of R is below sigma_n (the updates never lower
  // one); a smaller pivot is a damaged file, and would make V = R^{-T} b overflow.
  if (s.noise_std > 0.0 && (R.diagonal().array() < s.noise_std * (1.0 - 1e-9)).any()) {
    throw std::runtime_error(ctx +
                             ": R has a pivot below noise_std = " + std::to_string(s.noise_std));
  }
  Eigen::MatrixXd b = MatrixFromJson(Field(payload, "b", ctx), "b", m, n_out);
  const std::int64_t num_samples = IntegerField(payload, "num_samples", ctx, 0, INT64_MAX);
  std::optional<Issgpr> model;
  try {
    model.emplace(n, n_out, s);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(ctx + ": invalid settings: " + e.what());
  }
  model->xi_ = std::move(xi);
  model->omega_ = model->xi_ * s.length_scales.cwiseInverse().asDiagonal();
  model->RV_.leftCols(m) = R;
  if (payload.contains("V")) {
    // V = R^{-T} b as the updates carried it, so that a loaded model predicts bit for bit as the
    // saved one; files written before V was stored get it from a solve.
    model->RV_.rightCols(n_out) = MatrixFromJson(Field(payload, "V", ctx), "V", m, n_out);
  } else {
    model->RV_.rightCols(n_out) = b;
    model->RV_.leftCols(m).triangularView<Eigen::Upper>().transpose().solveInPlace(
        model->RV_.rightCols(n_out));
  }
  if (!model->RV_.rightCols(n_out).allFinite()) {
    throw std::runtime_error(ctx + ": V = R^{-T} b is not finite");
  }
  model->b_ = std::move(b);
  model->RecomputeBounds();
  model->num_samples_ = num_samples;
  model->weights_valid_ = false;
  return std::move(*model);
}

void Issgpr::Save(const std::string& path) const {
  learning_internal::WriteTextFile(path, ToJson());
}

Issgpr Issgpr::Load(const std::string& path) {
  try {
    return FromJson(learning_internal::ReadTextFile(path));
  } catch (const std::runtime_error& e) {
    throw std::runtime_error("Issgpr::Load('" + path + "'): " + e.what());
  }
}

}  // namespace epc
