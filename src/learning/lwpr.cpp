#include "epc/learning/lwpr.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "epc/core/check.hpp"
#include "serialization.hpp"

namespace epc {

// All quantities of a field live in normalized input/output units. Matrices whose columns are
// indexed by projection (U, P, Axs) and the per-projection vectors are allocated for the maximum
// of num_inputs projections when the field is created, so updates never allocate.
struct Lwpr::ReceptiveField {
  int num_proj = 0;
  Eigen::VectorXd c;  // centre
  Eigen::MatrixXd M;  // D = M^T M, M upper triangular (diagonal if diag_only)
  Eigen::MatrixXd D;
  Eigen::MatrixXd alpha;   // learning rate per entry of M
  Eigen::MatrixXd meta_b;  // log(alpha), meta-learning
  Eigen::MatrixXd meta_h;  // IDBD memory trace
  Eigen::VectorXd x0;      // weighted input mean
  double beta0 = 0.0;      // weighted output mean
  double W = 0.0;          // forgetting-weighted sum of activations
  double n_data = 0.0;     // forgetting-weighted number of updates
  double lambda = 0.0;
  bool trustworthy = false;
  // Leave-one-out statistics, accumulated once the field is trustworthy.
  double Wt = 0.0;        // sum of activations
  double E = 0.0;         // sum_i w_i sum_r e_cv,r^2 (distance-metric cost)
  double sum_ecv2 = 0.0;  // sum_i w_i e_cv^2 of the full model (local noise estimate)
  // PLS, one column / entry per projection.
  Eigen::MatrixXd U;    // unnormalized projection directions u_r
  Eigen::MatrixXd P;    // input loadings rho_r
  Eigen::MatrixXd Axs;  // a_xs,r
  Eigen::VectorXd inv_u_norm;
  Eigen::VectorXd a_ss, a_sr, beta;
  Eigen::VectorXd mse, wsum, nproj;  // residual error trace, weight and count per projection
  Eigen::VectorXd H, Rt;             // memory traces of paper Table 2
};

struct Lwpr::Workspace {
  explicit Workspace(int n)
      : x(n),
        d(n),
        Md(n),
        xres(n),
        Xres(n, n),
        s(n),
        e(n),
        ecv(n),
        t(n),
        dwdx(n),
        jw(n),
        jdw(n),
        jsdw(n),
        grad(n, n),
        grad2(n, n),
        step(n, n) {}
  Eigen::VectorXd x;          // normalized query / sample input
  Eigen::VectorXd d;          // x - c of the current field
  Eigen::VectorXd Md;         // M d
  Eigen::VectorXd xres;       // PLS input residual
  Eigen::MatrixXd Xres;       // PLS input residual before each projection
  Eigen::VectorXd s, e, ecv;  // per projection: score, residual after r, LOO residual after r
  Eigen::VectorXd t, dwdx, jw, jdw, jsdw;  // Jacobian accumulators
  Eigen::MatrixXd grad, grad2, step;
};

namespace {

constexpr double kMinOneMinusLeverage = 1e-4;
constexpr double kMaxRelativeMetricStep = 0.1;
constexpr double kMinLogAlpha = -20.0;
constexpr double kMaxLogAlpha = 20.0;

}  // namespace

void LwprSettings::Validate(int num_inputs, int num_outputs) const {
  EPC_CHECK(num_inputs >= 1, "Lwpr: num_inputs must be >= 1, got " << num_inputs);
  EPC_CHECK(num_outputs >= 1, "Lwpr: num_outputs must be >= 1, got " << num_outputs);
  EPC_CHECK(
      norm_in.size() == 0 || norm_in.size() == num_inputs,
      "LwprSettings.norm_in must be empty or of size " << num_inputs << ", got " << norm_in.size());
  EPC_CHECK(norm_in.size() == 0 || ((norm_in.array() > 0).all() && norm_in.allFinite()),
            "LwprSettings.norm_in must be finite and > 0");
  EPC_CHECK(norm_out.size() == 0 || norm_out.size() == num_outputs,
            "LwprSettings.norm_out must be empty or of size " << num_outputs << ", got "
                                                              << norm_out.size());
  EPC_CHECK(norm_out.size() == 0 || ((norm_out.array() > 0).all() && norm_out.allFinite()),
            "LwprSettings.norm_out must be finite and > 0");
  EPC_CHECK(std::isfinite(init_D) && init_D > 0, "LwprSettings.init_D must be > 0, got " << init_D);
  if (init_D_matrix.size() != 0) {
    EPC_CHECK(init_D_matrix.rows() == num_inputs && init_D_matrix.cols() == num_inputs,
              "LwprSettings.init_D_matrix must be " << num_inputs << "x" << num_inputs);
    EPC_CHECK(init_D_matrix.allFinite() &&
                  (init_D_matrix - init_D_matrix.transpose()).cwiseAbs().maxCoeff() <=
                      1e-12 * init_D_matrix.cwiseAbs().maxCoeff(),
              "LwprSettings.init_D_matrix must be symmetric");
    EPC_CHECK(init_D_matrix.llt().info() == Eigen::Success,
              "LwprSettings.init_D_matrix must be positive definite");
  }
  EPC_CHECK(std::isfinite(init_alpha) && init_alpha > 0,
            "LwprSettings.init_alpha must be > 0, got " << init_alpha);
  EPC_CHECK(w_gen > 0 && w_gen < 1, "LwprSettings.w_gen must be in (0, 1), got " << w_gen);
  EPC_CHECK(w_prune > 0 && w_prune <= 1, "LwprSettings.w_prune must be in (0, 1], got " << w_prune);
  EPC_CHECK(w_cutoff > 0 && w_cutoff < w_gen,
            "LwprSettings.w_cutoff must be in (0, w_gen), got " << w_cutoff);
  EPC_CHECK(std::isfinite(penalty) && penalty >= 0,
            "LwprSettings.penalty must be >= 0, got " << penalty);
  EPC_CHECK(init_lambda > 0 && init_lambda <= 1,
            "LwprSettings.init_lambda must be in (0, 1], got " << init_lambda);
  EPC_CHECK(final_lambda > 0 && final_lambda <= 1,
            "LwprSettings.final_lambda must be in (0, 1], got " << final_lambda);
  EPC_CHECK(tau_lambda >= 0 && tau_lambda <= 1,
            "LwprSettings.tau_lambda must be in [0, 1], got " << tau_lambda);
  EPC_CHECK(std::isfinite(init_S2) && init_S2 > 0,
            "LwprSettings.init_S2 must be > 0, got " << init_S2);
  EPC_CHECK(add_threshold > 0 && add_threshold <= 1,
            "LwprSettings.add_threshold must be in (0, 1], got " << add_threshold);
  EPC_CHECK(std::isfinite(meta_rate) && meta_rate >= 0,
            "LwprSettings.meta_rate must be >= 0, got " << meta_rate);
  EPC_CHECK(max_receptive_fields >= 1,
            "LwprSettings.max_receptive_fields must be >= 1, got " << max_receptive_fields);
}

Lwpr::Lwpr(int num_inputs, int num_outputs, const LwprSettings& settings)
    : PerturbationLearner("lwpr", num_inputs, num_outputs), settings_(settings) {
  settings_.Validate(num_inputs, num_outputs);
  norm_in_ = settings_.norm_in.size() ? settings_.norm_in : Eigen::VectorXd::Ones(num_inputs);
  norm_out_ = settings_.norm_out.size() ? settings_.norm_out : Eigen::VectorXd::Ones(num_outputs);
  Eigen::MatrixXd D0 =
      settings_.init_D_matrix.size()
          ? settings_.init_D_matrix
          : Eigen::MatrixXd(settings_.init_D * Eigen::MatrixXd::Identity(num_inputs, num_inputs));
  if (settings_.diag_only) {
    init_M_ = D0.diagonal().cwiseSqrt().asDiagonal();
  } else {
    init_M_ = D0.llt().matrixU();
  }
  fields_.resize(num_outputs);
  const int reserve = std::min(settings_.max_receptive_fields, 256);
  for (auto& f : fields_) f.reserve(reserve);
  ws_ = std::make_unique<Workspace>(num_inputs);
}

Lwpr::~Lwpr() = default;

Lwpr::Lwpr(Lwpr&& other)
    : PerturbationLearner("lwpr", other.num_inputs(), other.num_outputs()),
      settings_(std::move(other.settings_)),
      norm_in_(std::move(other.norm_in_)),
      norm_out_(std::move(other.norm_out_)),
      init_M_(std::move(other.init_M_)),
      fields_(std::move(other.fields_)),
      num_samples_(other.num_samples_),
      ws_(std::move(other.ws_)) {}

int Lwpr::num_receptive_fields(int output) const {
  EPC_CHECK(output >= 0 && output < num_outputs(),
            "Lwpr: output must be in [0, " << num_outputs() << "), got " << output);
  return static_cast<int>(fields_[output].size());
}

int Lwpr::num_receptive_fields() const {
  int n = 0;
  for (const auto& f : fields_) n += static_cast<int>(f.size());
  return n;
}

LwprReceptiveFieldInfo Lwpr::receptive_field(int output, int index) const {
  EPC_CHECK(index >= 0 && index < num_receptive_fields(output),
            "Lwpr: receptive field index must be in [0, " << num_receptive_fields(output)
                                                          << "), got " << index);
  const ReceptiveField& rf = fields_[output][index];
  return {rf.c, rf.D, rf.alpha, rf.num_proj, rf.W, rf.lambda, rf.trustworthy};
}

namespace {

// out = M v for upper-triangular M.
void UpperTimes(const Eigen::MatrixXd& M, const Eigen::VectorXd& v, Eigen::VectorXd& out) {
  const Eigen::Index n = v.size();
  for (Eigen::Index k = 0; k < n; ++k) {
    double sum = 0.0;
    for (Eigen::Index j = k; j < n; ++j) sum += M(k, j) * v(j);
    out(k) = sum;
  }
}

// Activation of `rf` at ws.x; leaves d = x - c (and M d for a full metric) in the workspace.
template <class RF, class WS>
double Activation(const RF& rf, WS& ws, bool diag_only) {
  ws.d.noalias() = ws.x - rf.c;
  double q;
  if (diag_only) {
    q = 0.0;
    for (Eigen::Index k = 0; k < ws.d.size(); ++k) q += rf.D(k, k) * ws.d(k) * ws.d(k);
  } else {
    UpperTimes(rf.M, ws.d, ws.Md);
    q = ws.Md.squaredNorm();
  }
  return std::exp(-0.5 * q);
}

}  // namespace

void Lwpr::DoUpdate(const Eigen::Ref<const Eigen::VectorXd>& z,
                    const Eigen::Ref<const Eigen::VectorXd>& p) {
  ws_->x = z.cwiseQuotient(norm_in_);
  for (int o = 0; o < num_outputs(); ++o) UpdateOutput(o, p(o) / norm_out_(o));
  ++num_samples_;
}

void Lwpr::UpdateOutput(int output, double y) {
  std::vector<ReceptiveField>& rfs = fields_[output];
  Workspace& ws = *ws_;
  double w1 = 0.0, w2 = 0.0;  // the two largest activations
  int i1 = -1, i2 = -1;
  for (int i = 0; i < static_cast<int>(rfs.size()); ++i) {
    const double w = Activation(rfs[i], ws, settings_.diag_only);
    if (w > w1) {
      w2 = w1;
      i2 = i1;
      w1 = w;
      i1 = i;
    } else if (w > w2) {
      w2 = w;
      i2 = i;
    }
    if (w > settings_.w_cutoff) UpdateField(rfs[i], y, w);
  }
  if (w1 < settings_.w_gen) {
    if (static_cast<int>(rfs.size()) < settings_.max_receptive_fields) {
      const bool inherit = i1 >= 0 && w1 > settings_.w_cutoff && rfs[i1].trustworthy;
      CreateField(output, y, inherit ? &rfs[i1] : nullptr);
    }
  } else if (i2 >= 0 && w2 > settings_.w_prune) {
    // Both overlap too much: drop the narrower field (larger metric).
    const int drop = rfs[i1].D.squaredNorm() > rfs[i2].D.squaredNorm() ? i1 : i2;
    if (drop != static_cast<int>(rfs.size()) - 1) std::swap(rfs[drop], rfs.back());
    rfs.pop_back();
  }
}

void Lwpr::CreateField(int output, double y, const ReceptiveField* nearest) {
  const int n = num_inputs();
  ReceptiveField rf;
  rf.num_proj = std::min(2, n);
  rf.c = ws_->x;
  if (nearest != nullptr) {
    rf.M = nearest->M;
    rf.D = nearest->D;
    rf.alpha = nearest->alpha;
    rf.meta_b = nearest->meta_b;
  } else {
    rf.M = init_M_;
    rf.D = init_M_.transpose() * init_M_;
    rf.alpha = Eigen::MatrixXd::Constant(n, n, settings_.init_alpha);
    rf.meta_b = Eigen::MatrixXd::Constant(n, n, std::log(settings_.init_alpha));
  }
  rf.meta_h = Eigen::MatrixXd::Zero(n, n);
  rf.x0 = ws_->x;
  rf.beta0 = y;
  rf.lambda = settings_.init_lambda;
  rf.U = Eigen::MatrixXd::Zero(n, n);
  rf.P = Eigen::MatrixXd::Zero(n, n);
  rf.Axs = Eigen::MatrixXd::Zero(n, n);
  rf.inv_u_norm = Eigen::VectorXd::Zero(n);
  rf.a_ss = Eigen::VectorXd::Constant(n, settings_.init_S2);
  rf.a_sr = Eigen::VectorXd::Zero(n);
  rf.beta = Eigen::VectorXd::Zero(n);
  rf.mse = Eigen::VectorXd::Zero(n);
  rf.wsum = Eigen::VectorXd::Zero(n);
  rf.nproj = Eigen::VectorXd::Zero(n);
  rf.H = Eigen::VectorXd::Zero(n);
  rf.Rt = Eigen::VectorXd::Zero(n);
  ws_->d.setZero();
  UpdateField(rf, y, 1.0);
  fields_[output].push_back(std::move(rf));
}

void Lwpr::UpdateField(ReceptiveField& rf, double y, double w) {
  Workspace& ws = *ws_;
  const int R = rf.num_proj;
  const double lam = rf.lambda;

  // Weighted means (paper Table 1, step 1).
  rf.W = lam * rf.W + w;
  const double a = w / rf.W;
  rf.x0 += a * (ws.x - rf.x0);
  rf.beta0 += a * (y - rf.beta0);
  rf.n_data = lam * rf.n_data + 1.0;

  // Prediction pass with the current projections (paper Table 1, step 2b): scores s_r, input
  // residuals z_res,r and, with the mean already updated, the leave-one-out residuals e_cv,r.
  ws.Xres.col(0).noalias() = ws.x - rf.x0;
  double res = y - rf.beta0;
  for (int r = 0; r < R; ++r) {
    const double s = rf.inv_u_norm(r) * rf.U.col(r).dot(ws.Xres.col(r));
    ws.s(r) = s;
    res -= rf.beta(r) * s;
    ws.ecv(r) = res;
    if (r + 1 < R) ws.Xres.col(r + 1).noalias() = ws.Xres.col(r) - s * rf.P.col(r);
  }

  // Incremental PLS update (paper Table 1, step 2c).
  res = y - rf.beta0;
  for (int r = 0; r < R; ++r) {
    const double s = ws.s(r);
    const auto xres = ws.Xres.col(r);
    rf.a_ss(r) = lam * rf.a_ss(r) + w * s * s;
    rf.a_sr(r) = lam * rf.a_sr(r) + w * s * res;
    rf.beta(r) = rf.a_sr(r) / rf.a_ss(r);
    rf.Axs.col(r) = lam * rf.Axs.col(r) + (w * s) * xres;
    auto u = rf.U.col(r);
    u = lam * u + (w * res) * xres;
    const double norm = u.norm();
    rf.inv_u_norm(r) = norm > 0.0 ? 1.0 / norm : 0.0;
    rf.P.col(r) = rf.Axs.col(r) / rf.a_ss(r);
    res -= s * rf.beta(r);
    ws.e(r) = res;
    rf.mse(r) = lam * rf.mse(r) + w * res * res;
    rf.wsum(r) = lam * rf.wsum(r) + w;
    rf.nproj(r) = lam * rf.nproj(r) + 1.0;
  }

  if (rf.trustworthy) {
    rf.Wt = lam * rf.Wt + w;
    rf.sum_ecv2 = lam * rf.sum_ecv2 + w * ws.ecv(R - 1) * ws.ecv(R - 1);
    UpdateDistanceMetric(rf, w);
  } else if (rf.W > 2.0 * (num_inputs() + 1)) {
    rf.trustworthy = true;
  }
  MaybeAddProjection(rf);
  rf.lambda = settings_.tau_lambda * lam + (1.0 - settings_.tau_lambda) * settings_.final_lambda;
}

void Lwpr::UpdateDistanceMetric(ReceptiveField& rf, double w) {
  Workspace& ws = *ws_;
  const int n = num_inputs();
  const int R = rf.num_proj;
  const double lam = rf.lambda;
  // J1 is normalized by the field's total weight W^{n+1} (paper Table 2); the traces E, H, R
  // start when the field becomes trustworthy, so the first, unreliable residuals stay out.
  const double W = rf.W;

  // dJ1/dw for the newest sample (paper Table 2), from the memory traces before this sample.
  double sum_ecv2 = 0.0;
  double bracket = 0.0;
  for (int r = 0; r < R; ++r) {
    const double s = ws.s(r);
    const double p = 1.0 / rf.a_ss(r);
    sum_ecv2 += ws.ecv(r) * ws.ecv(r);
    bracket += -2.0 * p * s * ws.e(r) * rf.H(r) - 2.0 * p * p * s * s * rf.Rt(r);
  }
  bracket += sum_ecv2;
  rf.E = lam * rf.E + w * sum_ecv2;
  const double dJ1dw = -rf.E / (W * W) + bracket / W;
  for (int r = 0; r < R; ++r) {
    const double s = ws.s(r);
    const double h = std::max(1.0 - w * s * s / rf.a_ss(r), kMinOneMinusLeverage);
    const double ecv = ws.ecv(r);
    rf.H(r) = lam * rf.H(r) + w * s * ecv / h;
    rf.Rt(r) = lam * rf.Rt(r) + w * w * s * s * ecv * ecv / h;
  }
  if (!settings_.update_D) return;

  // dJ/dM = dJ1/dw dw/dM + (w / W) dJ2/dM, with dw/dM = -w (M d) d^T and
  // dJ2/dM = 4 gamma / n M D (upper triangle of M only).
  const double pen = (w / W) * 4.0 * settings_.penalty / n;
  const bool diag = settings_.diag_only;
  if (!diag) UpperTimes(rf.M, ws.d, ws.Md);
  const double d2J1dw2 = 2.0 * rf.E / (W * W * W) - 2.0 * sum_ecv2 / (W * W);
  double max_step = 0.0;
  double max_M = 0.0;
  for (int l = 0; l < n; ++l) {
    for (int k = diag ? l : 0; k <= l; ++k) {
      const double Mdk = diag ? rf.M(k, k) * ws.d(k) : ws.Md(k);
      const double dl = ws.d(l);
      const double dwdM = -w * Mdk * dl;
      double MD_kl = 0.0;
      for (int j = k; j < n; ++j) MD_kl += rf.M(k, j) * rf.D(j, l);
      ws.grad(k, l) = dJ1dw * dwdM + pen * MD_kl;
      if (settings_.meta) {
        double row_sq = 0.0;
        for (int j = k; j < n; ++j) row_sq += rf.M(k, j) * rf.M(k, j);
        const double d2wdM2 = w * Mdk * Mdk * dl * dl - w * dl * dl;
        // Curvature of J along M_kl; clipped at zero so the IDBD trace decays, never grows.
        ws.grad2(k, l) = std::max(0.0, d2J1dw2 * dwdM * dwdM + dJ1dw * d2wdM2 +
                                           pen * (rf.D(l, l) + rf.M(k, l) * rf.M(k, l) + row_sq));
      }
      max_M = std::max(max_M, std::abs(rf.M(k, l)));
    }
  }
  for (int l = 0; l < n; ++l) {
    for (int k = diag ? l : 0; k <= l; ++k) {
      if (settings_.meta) {
        double& b = rf.meta_b(k, l);
        b = std::clamp(b - settings_.meta_rate * ws.grad(k, l) * rf.meta_h(k, l), kMinLogAlpha,
                       kMaxLogAlpha);
        rf.alpha(k, l) = std::exp(b);
      }
      ws.step(k, l) = rf.alpha(k, l) * ws.grad(k, l);
      max_step = std::max(max_step, std::abs(ws.step(k, l)));
    }
  }
  if (!std::isfinite(max_step)) return;
  if (max_step > kMaxRelativeMetricStep * max_M) {
    // The step would change the metric too much: slow this field down instead.
    rf.alpha *= 0.5;
    rf.meta_b.array() -= std::log(2.0);
    return;
  }
  for (int l = 0; l < n; ++l) {
    for (int k = diag ? l : 0; k <= l; ++k) {
      rf.M(k, l) -= ws.step(k, l);
      if (settings_.meta) {
        const double decay = std::max(0.0, 1.0 - rf.alpha(k, l) * ws.grad2(k, l));
        rf.meta_h(k, l) = rf.meta_h(k, l) * decay - ws.step(k, l);
      }
    }
  }
  if (diag) {
    for (int k = 0; k < n; ++k) rf.D(k, k) = rf.M(k, k) * rf.M(k, k);
  } else {
    rf.D.noalias() = rf.M.transpose() * rf.M;  // M is kept upper triangular
  }
}

void Lwpr::MaybeAddProjection(ReceptiveField& rf) {
  const int R = rf.num_proj;
  if (R >= num_inputs() || R < 2) return;
  // The newest projection must have seen (nearly) all the data the first one has, and enough
  // for its statistics to have settled under the current forgetting factor.
  const bool mature =
      rf.nproj(R - 1) > 0.99 * rf.nproj(0) && rf.nproj(R - 1) * (1.0 - rf.lambda) > 0.5;
  if (!mature) return;
  const double mse_last = rf.mse(R - 1) / rf.wsum(R - 1) + 1e-10;
  const double mse_prev = rf.mse(R - 2) / rf.wsum(R - 2) + 1e-10;
  if (mse_last / mse_prev >= settings_.add_threshold) return;
  rf.U.col(R).setZero();
  rf.P.col(R).setZero();
  rf.Axs.col(R).setZero();
  rf.inv_u_norm(R) = 0.0;
  rf.a_ss(R) = settings_.init_S2;
  rf.a_sr(R) = rf.beta(R) = rf.mse(R) = rf.wsum(R) = rf.nproj(R) = rf.H(R) = rf.Rt(R) = 0.0;
  rf.num_proj = R + 1;
}

void Lwpr::DoPredict(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> mean,
                     Eigen::Ref<Eigen::VectorXd> stddev) const {
  PredictImpl(z, mean, stddev);
}

void Lwpr::PredictWithJacobian(const Eigen::Ref<const Eigen::VectorXd>& z,
                               Eigen::Ref<Eigen::VectorXd> mean, Eigen::Ref<Eigen::VectorXd> stddev,
                               Eigen::Ref<Eigen::MatrixXd> jacobian) const {
  CheckSize(z, num_inputs(), 1, "lwpr PredictWithJacobian: z");
  CheckSize(mean, num_outputs(), 1, "lwpr PredictWithJacobian: mean");
  CheckSize(stddev, num_outputs(), 1, "lwpr PredictWithJacobian: stddev");
  CheckSize(jacobian, num_outputs(), num_inputs(), "lwpr PredictWithJacobian: jacobian");
  EPC_CHECK(z.allFinite(), "lwpr PredictWithJacobian: z is not finite");
  PredictImpl(z, mean, stddev);
  // The Jacobian pass repeats the field loop with the slope accumulators.
  Workspace& ws = *ws_;
  ws.x = z.cwiseQuotient(norm_in_);
  const int n = num_inputs();
  for (int o = 0; o < num_outputs(); ++o) {
    if (!std::isfinite(stddev(o))) {
      jacobian.row(o).setZero();
      continue;
    }
    const double yhat = mean(o) / norm_out_(o);
    ws.jw.setZero();
    ws.jdw.setZero();
    ws.jsdw.setZero();
    double sum_w = 0.0;
    for (const ReceptiveField& rf : fields_[o]) {
      if (!rf.trustworthy) continue;
      const double w = Activation(rf, ws, settings_.diag_only);
      if (w <= settings_.w_cutoff) continue;
      ws.xres.noalias() = ws.x - rf.x0;
      double yk = rf.beta0;
      for (int r = 0; r < rf.num_proj; ++r) {
        const double s = rf.inv_u_norm(r) * rf.U.col(r).dot(ws.xres);
        yk += rf.beta(r) * s;
        ws.xres.noalias() -= s * rf.P.col(r);
      }
      // Slope of the local model: t = sum_r prod_{q<r}(I - u_q rho_q^T) u_r beta_r (Horner).
      ws.t.setZero();
      for (int r = rf.num_proj - 1; r >= 0; --r) {
        const double ptt = rf.P.col(r).dot(ws.t);
        ws.t.noalias() += (rf.beta(r) * rf.inv_u_norm(r) - ptt * rf.inv_u_norm(r)) * rf.U.col(r);
      }
      if (settings_.diag_only) {
        for (int k = 0; k < n; ++k) ws.dwdx(k) = -w * rf.D(k, k) * ws.d(k);
      } else {
        UpperTimes(rf.M, ws.d, ws.Md);
        for (int k = 0; k < n; ++k) {
          double sum = 0.0;
          for (int j = 0; j <= k; ++j) sum += rf.M(j, k) * ws.Md(j);
          ws.dwdx(k) = -w * sum;
        }
      }
      sum_w += w;
      ws.jw.noalias() += w * ws.t;
      ws.jdw.noalias() += yk * ws.dwdx;
      ws.jsdw += ws.dwdx;
    }
    jacobian.row(o) = (norm_out_(o) / sum_w) *
                      (ws.jw + ws.jdw - yhat * ws.jsdw).cwiseQuotient(norm_in_).transpose();
  }
}

void Lwpr::PredictImpl(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> mean,
                       Eigen::Ref<Eigen::VectorXd> stddev) const {
  Workspace& ws = *ws_;
  ws.x = z.cwiseQuotient(norm_in_);
  for (int o = 0; o < num_outputs(); ++o) {
    double sum_w = 0.0, sum_wy = 0.0, sum_wyy = 0.0, sum_wv = 0.0;
    for (const ReceptiveField& rf : fields_[o]) {
      if (!rf.trustworthy) continue;
      const double w = Activation(rf, ws, settings_.diag_only);
      if (w <= settings_.w_cutoff) continue;
      ws.xres.noalias() = ws.x - rf.x0;
      double yk = rf.beta0;
      double leverage = 0.0;
      for (int r = 0; r < rf.num_proj; ++r) {
        const double s = rf.inv_u_norm(r) * rf.U.col(r).dot(ws.xres);
        yk += rf.beta(r) * s;
        leverage += s * s / rf.a_ss(r);
        ws.xres.noalias() -= s * rf.P.col(r);
      }
      const double noise = rf.Wt > 0.0 ? rf.sum_ecv2 / rf.Wt : 0.0;
      sum_w += w;
      sum_wy += w * yk;
      sum_wyy += w * yk * yk;
      sum_wv += w * noise * (1.0 + leverage);
    }
    if (sum_w <= 0.0) {
      mean(o) = 0.0;
      stddev(o) = std::numeric_limits<double>::infinity();
      continue;
    }
    const double yhat = sum_wy / sum_w;
    const double var = std::max(0.0, (sum_wv + sum_wyy - sum_w * yhat * yhat) / sum_w);
    mean(o) = yhat * norm_out_(o);
    stddev(o) = std::sqrt(var) * norm_out_(o);
  }
}

// ---- serialization ----

namespace {

using learning_internal::BoolField;
using learning_internal::Field;
using learning_internal::IntegerField;
using learning_internal::Json;
using learning_internal::MatrixFromJson;
using learning_internal::MatrixToJson;
using learning_internal::NumberField;
using learning_internal::VectorFromJson;

constexpr const char* kLwprFormat = "epc.lwpr";
constexpr int kLwprVersion = 1;
// Most inputs a model file may declare (its n x n matrices then take 8 MB each).
constexpr std::int64_t kMaxFileInputs = 1000;

}  // namespace

std::string Lwpr::ToJson() const {
  const LwprSettings& s = settings_;
  Json settings{{"norm_in", MatrixToJson(norm_in_)},
                {"norm_out", MatrixToJson(norm_out_)},
                {"init_D", s.init_D},
                {"init_D_matrix", MatrixToJson(s.init_D_matrix)},
                {"init_alpha", s.init_alpha},
                {"w_gen", s.w_gen},
                {"w_prune", s.w_prune},
                {"w_cutoff", s.w_cutoff},
                {"penalty", s.penalty},
                {"init_lambda", s.init_lambda},
                {"final_lambda", s.final_lambda},
                {"tau_lambda", s.tau_lambda},
                {"init_S2", s.init_S2},
                {"add_threshold", s.add_threshold},
                {"diag_only", s.diag_only},
                {"update_D", s.update_D},
                {"meta", s.meta},
                {"meta_rate", s.meta_rate},
                {"max_receptive_fields", s.max_receptive_fields}};
  Json outputs = Json::array();
  for (const auto& rfs : fields_) {
    Json list = Json::array();
    for (const ReceptiveField& rf : rfs) {
      list.push_back(Json{{"num_proj", rf.num_proj},
                          {"c", MatrixToJson(rf.c)},
                          {"M", MatrixToJson(rf.M)},
                          {"alpha", MatrixToJson(rf.alpha)},
                          {"meta_b", MatrixToJson(rf.meta_b)},
                          {"meta_h", MatrixToJson(rf.meta_h)},
                          {"x0", MatrixToJson(rf.x0)},
                          {"beta0", rf.beta0},
                          {"W", rf.W},
                          {"n_data", rf.n_data},
                          {"lambda", rf.lambda},
                          {"trustworthy", rf.trustworthy},
                          {"Wt", rf.Wt},
                          {"E", rf.E},
                          {"sum_ecv2", rf.sum_ecv2},
                          {"U", MatrixToJson(rf.U)},
                          {"P", MatrixToJson(rf.P)},
                          {"Axs", MatrixToJson(rf.Axs)},
                          {"a_ss", MatrixToJson(rf.a_ss)},
                          {"a_sr", MatrixToJson(rf.a_sr)},
                          {"beta", MatrixToJson(rf.beta)},
                          {"mse", MatrixToJson(rf.mse)},
                          {"wsum", MatrixToJson(rf.wsum)},
                          {"nproj", MatrixToJson(rf.nproj)},
                          {"H", MatrixToJson(rf.H)},
                          {"Rt", MatrixToJson(rf.Rt)}});
    }
    outputs.push_back(std::move(list));
  }
  Json payload{{"num_inputs", num_inputs()},
               {"num_outputs", num_outputs()},
               {"num_samples", num_samples_},
               {"settings", std::move(settings)},
               {"outputs", std::move(outputs)}};
  return learning_internal::Seal(kLwprFormat, kLwprVersion, payload);
}

Lwpr Lwpr::FromJson(const std::string& text) {
  const Json payload = learning_internal::Unseal(text, kLwprFormat, kLwprVersion);
  const std::string ctx = "lwpr model";
  // Every size is checked against what the file holds before anything of that size is allocated
  // (the model allocates n x n work matrices and a list per output).
  const int n = static_cast<int>(IntegerField(payload, "num_inputs", ctx, 1, kMaxFileInputs));
  const int m = static_cast<int>(IntegerField(payload, "num_outputs", ctx, 1, INT_MAX));
  const Json& outputs = Field(payload, "outputs", ctx);
  if (!outputs.is_array() || outputs.size() != static_cast<std::size_t>(m)) {
    throw std::runtime_error(ctx + ": expected " + std::to_string(m) + " outputs");
  }
  const Json& js = Field(payload, "settings", ctx);
  const std::string sctx = ctx + " settings";
  LwprSettings s;
  s.norm_in = VectorFromJson(Field(js, "norm_in", sctx), "norm_in", n);
  s.norm_out = VectorFromJson(Field(js, "norm_out", sctx), "norm_out", m);
  s.init_D = NumberField(js, "init_D", sctx);
  s.init_D_matrix = MatrixFromJson(Field(js, "init_D_matrix", sctx), "init_D_matrix");
  s.init_alpha = NumberField(js, "init_alpha", sctx);
  s.w_gen = NumberField(js, "w_gen", sctx);
  s.w_prune = NumberField(js, "w_prune", sctx);
  s.w_cutoff = NumberField(js, "w_cutoff", sctx);
  s.penalty = NumberField(js, "penalty", sctx);
  s.init_lambda = NumberField(js, "init_lambda", sctx);
  s.final_lambda = NumberField(js, "final_lambda", sctx);
  s.tau_lambda = NumberField(js, "tau_lambda", sctx);
  s.init_S2 = NumberField(js, "init_S2", sctx);
  s.add_threshold = NumberField(js, "add_threshold", sctx);
  s.diag_only = BoolField(js, "diag_only", sctx);
  s.update_D = BoolField(js, "update_D", sctx);
  s.meta = BoolField(js, "meta", sctx);
  s.meta_rate = NumberField(js, "meta_rate", sctx);
  s.max_receptive_fields =
      static_cast<int>(IntegerField(js, "max_receptive_fields", sctx, 1, INT_MAX));
  std::optional<Lwpr> model;
  try {
    model.emplace(n, m, s);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(ctx + ": invalid settings: " + e.what());
  }
  model->num_samples_ = IntegerField(payload, "num_samples", ctx, 0, INT64_MAX);
  for (int o = 0; o < m; ++o) {
    const Json& list = outputs[static_cast<std::size_t>(o)];
    if (!list.is_array()) throw std::runtime_error(ctx + ": output list is not an array");
    if (list.size() > static_cast<std::size_t>(s.max_receptive_fields)) {
      throw std::runtime_error(ctx + ": output " + std::to_string(o) + " holds " +
                               std::to_string(list.size()) +
                               " receptive fields, more than max_receptive_fields = " +
                               std::to_string(s.max_receptive_fields));
    }
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Json& j = list[i];
      const std::string fctx = ctx + " output " + std::to_string(o) + " field " + std::to_string(i);
      ReceptiveField rf;
      rf.num_proj = static_cast<int>(IntegerField(j, "num_proj", fctx, 1, n));
      rf.c = VectorFromJson(Field(j, "c", fctx), fctx + " c", n);
      rf.M = MatrixFromJson(Field(j, "M", fctx), fctx + " M", n, n);
      rf.D = rf.M.transpose() * rf.M;
      rf.alpha = MatrixFromJson(Field(j, "alpha", fctx), fctx + " alpha", n, n);
      rf.meta_b = MatrixFromJson(Field(j, "meta_b", fctx), fctx + " meta_b", n, n);
      rf.meta_h = MatrixFromJson(Field(j, "meta_h", fctx), fctx + " meta_h", n, n);
      rf.x0 = VectorFromJson(Field(j, "x0", fctx), fctx + " x0", n);
      rf.beta0 = NumberField(j, "beta0", fctx);
      rf.W = NumberField(j, "W", fctx);
      rf.n_data = NumberField(j, "n_data", fctx);
      rf.lambda = NumberField(j, "lambda", fctx);
      rf.trustworthy = BoolField(j, "trustworthy", fctx);
      rf.Wt = NumberField(j, "Wt", fctx);
      rf.E = NumberField(j, "E", fctx);
      rf.sum_ecv2 = NumberField(j, "sum_ecv2", fctx);
      rf.U = MatrixFromJson(Field(j, "U", fctx), fctx + " U", n, n);
      rf.P = MatrixFromJson(Field(j, "P", fctx), fctx + " P", n, n);
      rf.Axs = MatrixFromJson(Field(j, "Axs", fctx), fctx + " Axs", n, n);
      rf.a_ss = VectorFromJson(Field(j, "a_ss", fctx), fctx + " a_ss", n);
      rf.a_sr = VectorFromJson(Field(j, "a_sr", fctx), fctx + " a_sr", n);
      rf.beta = VectorFromJson(Field(j, "beta", fctx), fctx + " beta", n);
      rf.mse = VectorFromJson(Field(j, "mse", fctx), fctx + " mse", n);
      rf.wsum = VectorFromJson(Field(j, "wsum", fctx), fctx + " wsum", n);
      rf.nproj = VectorFromJson(Field(j, "nproj", fctx), fctx + " nproj", n);
      rf.H = VectorFromJson(Field(j, "H", fctx), fctx + " H", n);
      rf.Rt = VectorFromJson(Field(j, "Rt", fctx), fctx + " Rt", n);
      rf.inv_u_norm.resize(n);
      for (int r = 0; r < n; ++r) {
        const double norm = rf.U.col(r).norm();
        rf.inv_u_norm(r) = norm > 0.0 ? 1.0 / norm : 0.0;
      }
      if ((rf.a_ss.head(rf.num_proj).array() <= 0.0).any() || rf.W < 0.0) {
        throw std::runtime_error(fctx + ": inconsistent statistics");
      }
      model->fields_[o].push_back(std::move(rf));
    }
  }
  return std::move(*model);
}

void Lwpr::Save(const std::string& path) const { learning_internal::WriteTextFile(path, ToJson()); }

Lwpr Lwpr::Load(const std::string& path) {
  try {
    return FromJson(learning_internal::ReadTextFile(path));
  } catch (const std::runtime_error& e) {
    throw std::runtime_error("Lwpr::Load('" + path + "'): " + e.what());
  }
}

}  // namespace epc
