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
// indexed by projection (U, SXY, P, SXs) and the per-projection vectors are allocated for the
// maximum of num_inputs projections when the field is created, so updates never allocate.
// M, alpha, meta_b and meta_h are used in their upper triangle (full metric only).
struct Lwpr::ReceptiveField {
  int num_proj = 0;
  Eigen::VectorXd c;  // centre
  // Diagonal metric (diag_only): row k holds M_kk, D_kk, alpha_kk, log alpha_kk and the IDBD
  // trace h_kk side by side, and the n x n matrices below stay empty.
  Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> G;
  Eigen::MatrixXd M;       // D = M^T M, M upper triangular
  Eigen::MatrixXd D;       // distance metric
  Eigen::MatrixXd alpha;   // learning rate per entry of M
  Eigen::MatrixXd meta_b;  // log(alpha), meta-learning
  Eigen::MatrixXd meta_h;  // IDBD memory trace
  Eigen::VectorXd x0;      // weighted input mean
  double beta0 = 0.0;      // weighted output mean
  double sum_e2 = 0.0;     // sum_i w_i e_i^2, residual of the updated model (fit error)
  bool trustworthy = false;
  // PLS, per projection r: four columns [u_r/|u_r|, u_r, rho_r, sum w s_r z_res,r] side by side
  // in PLS, and its scalars in column r of S, so that one projection's data is contiguous.
  Eigen::MatrixXd PLS;                      // n x 4n
  Eigen::MatrixXd S;                        // kNumStats x n
  auto U(int r) { return PLS.col(4 * r); }  // unit projection direction
  auto U(int r) const { return PLS.col(4 * r); }
  auto SXY(int r) { return PLS.col(4 * r + 1); }  // u_r = sum w z_res,r y_res,r
  auto SXY(int r) const { return PLS.col(4 * r + 1); }
  auto P(int r) { return PLS.col(4 * r + 2); }  // loading rho_r = SXs_r / a_ss,r
  auto P(int r) const { return PLS.col(4 * r + 2); }
  auto SXs(int r) { return PLS.col(4 * r + 3); }  // sum w s_r z_res,r
  auto SXs(int r) const { return PLS.col(4 * r + 3); }
#define EPC_LWPR_STAT(name, row)            \
  double& name(int r) { return S(row, r); } \
  double name(int r) const { return S(row, r); }
  EPC_LWPR_STAT(a_ss, 0)      // sum w s_r^2
  EPC_LWPR_STAT(a_sy, 1)      // sum w s_r y_res,r
  EPC_LWPR_STAT(beta, 2)      // a_sy / a_ss
  EPC_LWPR_STAT(sum_w, 3)     // forgetting-weighted weight
  EPC_LWPR_STAT(n_data, 4)    // forgetting-weighted count of updates
  EPC_LWPR_STAT(lambda, 5)    // forgetting factor
  EPC_LWPR_STAT(sum_ecv2, 6)  // sum_i w_i e_cv,r,i^2 (leave-one-out error after r projections)
  EPC_LWPR_STAT(sum_wcv, 7)   // sum_i w_i over the same samples
  EPC_LWPR_STAT(H, 8)         // memory traces of paper Table 2
  EPC_LWPR_STAT(Rt, 9)
#undef EPC_LWPR_STAT
  static constexpr int kNumStats = 10;
};

// The fields of one output, with their centres and metrics also kept side by side (field i at
// c[i n], m[i stride]) so that the activation scan over all fields reads contiguous memory.
// The metric row holds diag(D) (diag_only) or the rows of M's upper triangle.
struct Lwpr::OutputModel {
  std::vector<ReceptiveField> rfs;
  std::vector<double> c;
  std::vector<double> m;
  std::vector<char> trusted;
  std::int64_t refused = 0;  // samples that found no field above w_gen while at the cap
};

struct Lwpr::Workspace {
  explicit Workspace(int n)
      : x(n),
        d(n),
        Md(n),
        xmz(n),
        xu(n),
        Xres(n, n),
        s(n),
        ecv(n),
        ytarget(n),
        t(n),
        dwdx(n),
        jw(n),
        jdw(n),
        jsdw(n),
        dJdM(n, n) {}
  Eigen::VectorXd x;                       // normalized query / sample input
  Eigen::VectorXd d;                       // x - c of the current field
  Eigen::VectorXd Md;                      // M d of the current field (full metric)
  Eigen::VectorXd xmz;                     // x - x0
  Eigen::VectorXd xu;                      // PLS input residual
  Eigen::MatrixXd Xres;                    // PLS input residual before each projection
  Eigen::VectorXd s, ecv, ytarget;         // per projection: score, LOO residual, regression target
  Eigen::VectorXd t, dwdx, jw, jdw, jsdw;  // Jacobian accumulators
  Eigen::MatrixXd dJdM;
};

namespace {

// Leverage h of a sample above which its leave-one-out terms are left out of the memory traces
// H_r, R_r (the traces only forget, by lambda_r): the library's factor 1 / (1 - h) would exceed
// 10 there, and h >= 1 (impossible in an exact leave-one-out fit) makes it infinite or flips
// its sign. Never reached on the library-checked streams of the tests (largest h 0.30).
constexpr double kMaxTraceLeverage = 0.9;
constexpr double kMaxRelativeMetricStep = 0.1;
constexpr double kMaxMetaStep = 0.1;
constexpr double kMaxLogAlpha = 10.0;
// Fraction of w_gen above which a new field copies the metric of the most activated one.
constexpr double kInheritFraction = 0.1;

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
  metric_stride_ = settings_.diag_only ? num_inputs : num_inputs * (num_inputs + 1) / 2;
  outputs_.resize(num_outputs);
  const int reserve = std::min(settings_.max_receptive_fields, 256);
  for (OutputModel& om : outputs_) {
    om.rfs.reserve(reserve);
    om.c.reserve(static_cast<std::size_t>(reserve) * num_inputs);
    om.m.reserve(static_cast<std::size_t>(reserve) * metric_stride_);
    om.trusted.reserve(reserve);
  }
  // A field activated at most this little is neither updated nor a candidate for creation,
  // inheritance or pruning: its distance scan stops as soon as q reaches -2 ln(w).
  const double w_min =
      std::min({settings_.w_cutoff, kInheritFraction * settings_.w_gen, settings_.w_prune});
  q_max_update_ = -2.0 * std::log(w_min);
  q_max_predict_ = -2.0 * std::log(settings_.w_cutoff);
  ws_ = std::make_unique<Workspace>(num_inputs);
}

Lwpr::~Lwpr() = default;

Lwpr::Lwpr(Lwpr&& other)
    : PerturbationLearner("lwpr", other.num_inputs(), other.num_outputs()),
      settings_(std::move(other.settings_)),
      norm_in_(std::move(other.norm_in_)),
      norm_out_(std::move(other.norm_out_)),
      init_M_(std::move(other.init_M_)),
      metric_stride_(other.metric_stride_),
      q_max_update_(other.q_max_update_),
      q_max_predict_(other.q_max_predict_),
      outputs_(std::move(other.outputs_)),
      num_samples_(other.num_samples_),
      num_samples_refused_(other.num_samples_refused_),
      num_fields_dropped_(other.num_fields_dropped_),
      ws_(std::move(other.ws_)) {}

int Lwpr::num_receptive_fields(int output) const {
  EPC_CHECK(output >= 0 && output < num_outputs(),
            "Lwpr: output must be in [0, " << num_outputs() << "), got " << output);
  return static_cast<int>(outputs_[output].rfs.size());
}

int Lwpr::num_receptive_fields() const {
  int n = 0;
  for (const OutputModel& om : outputs_) n += static_cast<int>(om.rfs.size());
  return n;
}

int Lwpr::num_trustworthy_fields() const {
  int n = 0;
  for (const OutputModel& om : outputs_) {
    for (const char t : om.trusted) n += t != 0;
  }
  return n;
}

std::int64_t Lwpr::num_fields_refused(int output) const {
  EPC_CHECK(output >= 0 && output < num_outputs(),
            "Lwpr: output must be in [0, " << num_outputs() << "), got " << output);
  return outputs_[output].refused;
}

std::int64_t Lwpr::num_fields_refused() const {
  std::int64_t n = 0;
  for (const OutputModel& om : outputs_) n += om.refused;
  return n;
}

bool Lwpr::receptive_field_cap_reached() const {
  for (const OutputModel& om : outputs_) {
    if (static_cast<int>(om.rfs.size()) >= settings_.max_receptive_fields) return true;
  }
  return false;
}

LwprReceptiveFieldInfo Lwpr::receptive_field(int output, int index) const {
  EPC_CHECK(index >= 0 && index < num_receptive_fields(output),
            "Lwpr: receptive field index must be in [0, " << num_receptive_fields(output)
                                                          << "), got " << index);
  const ReceptiveField& rf = outputs_[output].rfs[index];
  if (settings_.diag_only) {
    return {rf.c,
            Eigen::MatrixXd(rf.G.col(1).asDiagonal()),
            Eigen::MatrixXd(rf.G.col(2).asDiagonal()),
            rf.num_proj,
            rf.sum_w(0),
            rf.n_data(0),
            rf.lambda(0),
            rf.trustworthy,
            rf.x0,
            rf.beta0};
  }
  return {rf.c,         rf.D,         rf.alpha,       rf.num_proj, rf.sum_w(0),
          rf.n_data(0), rf.lambda(0), rf.trustworthy, rf.x0,       rf.beta0};
}

namespace {

// q = (x - c)^T D (x - c) of one field from its packed centre and metric, or +infinity as soon
// as a partial sum (each term is >= 0) reaches q_max. Leaves d = x - c and, for a full metric,
// Md = M d in the workspace. N > 0 fixes n at compile time (small inputs, where loop overhead
// would dominate); N = 0 reads it from `n_runtime`.
template <int N, class WS>
double DistanceN(const double* c, const double* m, int n_runtime, bool diag, double q_max, WS& ws) {
  const int n = N > 0 ? N : n_runtime;
  const double* x = ws.x.data();
  double* d = ws.d.data();
  double q = 0.0;
  if (diag) {
    // Four terms at a time, summed pairwise, so the running sum's latency does not serialize
    // every term; the test against q_max once per block.
    int k = 0;
    for (; k + 4 <= n; k += 4) {
      const double d0 = x[k] - c[k], d1 = x[k + 1] - c[k + 1];
      const double d2 = x[k + 2] - c[k + 2], d3 = x[k + 3] - c[k + 3];
      d[k] = d0;
      d[k + 1] = d1;
      d[k + 2] = d2;
      d[k + 3] = d3;
      q += (m[k] * d0 * d0 + m[k + 1] * d1 * d1) + (m[k + 2] * d2 * d2 + m[k + 3] * d3 * d3);
      if (q >= q_max) return std::numeric_limits<double>::infinity();
    }
    for (; k < n; ++k) {
      const double dk = x[k] - c[k];
      d[k] = dk;
      q += m[k] * dk * dk;
    }
    return q >= q_max ? std::numeric_limits<double>::infinity() : q;
  }
  for (int k = 0; k < n; ++k) d[k] = x[k] - c[k];
  double* Md = ws.Md.data();
  for (int k = 0; k < n; ++k) {
    double sum = 0.0;
    for (int j = k; j < n; ++j) sum += m[j - k] * d[j];
    m += n - k;
    Md[k] = sum;
    q += sum * sum;
    if (N == 0 && q >= q_max) return std::numeric_limits<double>::infinity();
  }
  return q >= q_max ? std::numeric_limits<double>::infinity() : q;
}

template <class WS>
double Distance(const double* c, const double* m, int n, bool diag, double q_max, WS& ws) {
  switch (n) {
    case 1:
      return DistanceN<1>(c, m, n, diag, q_max, ws);
    case 2:
      return DistanceN<2>(c, m, n, diag, q_max, ws);
    case 3:
      return DistanceN<3>(c, m, n, diag, q_max, ws);
    case 4:
      return DistanceN<4>(c, m, n, diag, q_max, ws);
    default:
      return DistanceN<0>(c, m, n, diag, q_max, ws);
  }
}

// True when a[0..n) holds no infinity or NaN: 0 * v is 0 for every finite v and NaN otherwise
// (not folded away without -ffast-math). Four partial sums, so that the pass vectorizes without
// reassociating; epc::AllFinite (Eigen's allFinite) tests element by element, which made the
// per-field check of an update cost 20-27% of it instead of 4-13%.
bool FiniteValues(const double* a, Eigen::Index n) {
  double acc0 = 0.0, acc1 = 0.0, acc2 = 0.0, acc3 = 0.0;
  Eigen::Index i = 0;
  for (; i + 4 <= n; i += 4) {
    acc0 += a[i] * 0.0;
    acc1 += a[i + 1] * 0.0;
    acc2 += a[i + 2] * 0.0;
    acc3 += a[i + 3] * 0.0;
  }
  for (; i < n; ++i) acc0 += a[i] * 0.0;
  return (acc0 + acc1) + (acc2 + acc3) == 0.0;
}

// The first `cols` columns of a column-major matrix (all of a row-major n x 5 one with cols = 5)
// are one contiguous block.
template <class Matrix>
bool LeadingColumnsFinite(const Matrix& m, Eigen::Index cols) {
  return FiniteValues(m.data(), m.rows() * cols);
}

double Dot(const double* a, const double* b, int n) {
  double sum = 0.0;
  for (int i = 0; i < n; ++i) sum += a[i] * b[i];
  return sum;
}

}  // namespace

void Lwpr::StoreMetric(OutputModel& om, int index) const {
  const ReceptiveField& rf = om.rfs[index];
  const int n = num_inputs();
  double* m = om.m.data() + static_cast<std::ptrdiff_t>(index) * metric_stride_;
  if (settings_.diag_only) {
    for (int k = 0; k < n; ++k) m[k] = rf.G(k, 1);
  } else {
    for (int k = 0; k < n; ++k) {
      for (int j = k; j < n; ++j) *m++ = rf.M(k, j);
    }
  }
}

void Lwpr::DoUpdate(const Eigen::Ref<const Eigen::VectorXd>& z,
                    const Eigen::Ref<const Eigen::VectorXd>& p) {
  ws_->x = z.cwiseQuotient(norm_in_);
  // A sample whose scaled input or output overflows cannot enter any statistic.
  if (!ws_->x.allFinite() || !p.cwiseQuotient(norm_out_).allFinite()) {
    ++num_samples_refused_;
    return;
  }
  for (int o = 0; o < num_outputs(); ++o) UpdateOutput(o, p(o) / norm_out_(o));
  ++num_samples_;
}

bool Lwpr::FieldIsFinite(const ReceptiveField& rf) const {
  // The blocks an update writes, each contiguous: the projections in use (PLS, S column-major),
  // the means and the metric.
  const int R = rf.num_proj;
  if (!std::isfinite(rf.beta0) || !std::isfinite(rf.sum_e2) || !LeadingColumnsFinite(rf.x0, 1) ||
      !LeadingColumnsFinite(rf.PLS, 4 * R) || !LeadingColumnsFinite(rf.S, R)) {
    return false;
  }
  if (!settings_.update_D) return true;
  if (settings_.diag_only) return LeadingColumnsFinite(rf.G, 5);
  const auto n = rf.M.cols();
  return LeadingColumnsFinite(rf.M, n) && LeadingColumnsFinite(rf.D, n) &&
         LeadingColumnsFinite(rf.alpha, n) &&
         (!settings_.meta ||
          (LeadingColumnsFinite(rf.meta_b, n) && LeadingColumnsFinite(rf.meta_h, n)));
}

void Lwpr::UpdateOutput(int output, double y) {
  OutputModel& om = outputs_[output];
  Workspace& ws = *ws_;
  const int n = num_inputs();
  const bool diag = settings_.diag_only;
  double w1 = 0.0, w2 = 0.0;  // the two largest activations
  int i1 = -1, i2 = -1;
  int count = static_cast<int>(om.rfs.size());
  for (int i = 0; i < count; ++i) {
    const double q = Distance(om.c.data() + static_cast<std::ptrdiff_t>(i) * n,
                              om.m.data() + static_cast<std::ptrdiff_t>(i) * metric_stride_, n,
                              diag, q_max_update_, ws);
    if (q >= q_max_update_) continue;
    const double w = std::exp(-0.5 * q);
    if (w > settings_.w_cutoff) {
      ReceptiveField& rf = om.rfs[i];
      const bool metric_changed = UpdateField(rf, y, w);
      if (!FieldIsFinite(rf)) {
        // The sample overflowed this field's statistics: the field is dropped (and counted),
        // and the last field, not yet visited, takes its index.
        RemoveField(om, i);
        ++num_fields_dropped_;
        --count;
        --i;
        continue;
      }
      if (metric_changed) StoreMetric(om, i);
      om.trusted[i] = rf.trustworthy;
    }
    if (w > w1) {
      w2 = w1;
      i2 = i1;
      w1 = w;
      i1 = i;
    } else if (w > w2) {
      w2 = w;
      i2 = i;
    }
  }
  if (w1 <= settings_.w_gen) {
    if (count < settings_.max_receptive_fields) {
      const bool inherit =
          i1 >= 0 && w1 > kInheritFraction * settings_.w_gen && om.rfs[i1].trustworthy;
      CreateField(output, y, inherit ? i1 : -1);
    } else {
      ++om.refused;
    }
  } else if (i2 >= 0 && w2 > settings_.w_prune) {
    // Both overlap too much: drop the narrower field (larger trace of D), as the paper does.
    const int drop = TraceD(om.rfs[i1]) > TraceD(om.rfs[i2]) ? i1 : i2;
    RemoveField(om, drop);
  }
}

double Lwpr::TraceD(const ReceptiveField& rf) const {
  return settings_.diag_only ? rf.G.col(1).sum() : rf.D.trace();
}

void Lwpr::RemoveField(OutputModel& om, int index) {
  const int last = static_cast<int>(om.rfs.size()) - 1;
  const int n = num_inputs();
  if (index != last) {
    std::swap(om.rfs[index], om.rfs[last]);
    std::copy_n(om.c.data() + static_cast<std::ptrdiff_t>(last) * n, n,
                om.c.data() + static_cast<std::ptrdiff_t>(index) * n);
    std::copy_n(om.m.data() + static_cast<std::ptrdiff_t>(last) * metric_stride_, metric_stride_,
                om.m.data() + static_cast<std::ptrdiff_t>(index) * metric_stride_);
    om.trusted[index] = om.trusted[last];
  }
  om.rfs.pop_back();
  om.c.resize(static_cast<std::size_t>(last) * n);
  om.m.resize(static_cast<std::size_t>(last) * metric_stride_);
  om.trusted.pop_back();
}

void Lwpr::InitProjection(ReceptiveField& rf, int r) const {
  rf.U(r).setZero();
  rf.U(r)(r) = 1.0;
  rf.P(r).setZero();
  rf.P(r)(r) = 1.0;
  rf.SXY(r).setZero();
  rf.SXs(r).setZero();
  rf.a_ss(r) = settings_.init_S2;
  rf.a_sy(r) = rf.beta(r) = rf.n_data(r) = rf.sum_ecv2(r) = rf.sum_wcv(r) = 0.0;
  rf.H(r) = rf.Rt(r) = 0.0;
  rf.sum_w(r) = 1e-10;
  rf.lambda(r) = settings_.init_lambda;
}

void Lwpr::CreateField(int output, double y, int nearest) {
  OutputModel& om = outputs_[output];
  const int n = num_inputs();
  ReceptiveField rf;
  rf.c = ws_->x;
  const bool diag = settings_.diag_only;
  if (nearest >= 0) {
    const ReceptiveField& t = om.rfs[nearest];
    rf.num_proj = t.num_proj;
    if (diag) {
      rf.G = t.G;
    } else {
      rf.M = t.M;
      rf.D = t.D;
      rf.alpha = t.alpha;
    }
  } else {
    rf.num_proj = std::min(2, n);
    if (diag) {
      rf.G.resize(n, 5);
      rf.G.col(0) = init_M_.diagonal();
      rf.G.col(1) = init_M_.diagonal().cwiseAbs2();
      rf.G.col(2).setConstant(settings_.init_alpha);
    } else {
      rf.M = init_M_;
      rf.D = init_M_.transpose() * init_M_;
      rf.alpha = Eigen::MatrixXd::Constant(n, n, settings_.init_alpha);
    }
  }
  if (diag) {
    rf.G.col(3) = (rf.G.col(2).array() + 1e-10).log();
    rf.G.col(4).setZero();
  } else {
    rf.meta_b = (rf.alpha.array() + 1e-10).log();
    rf.meta_h = Eigen::MatrixXd::Zero(n, n);
  }
  // As the library: the input mean starts at 0 (not at the centre) and beta_0 at y, or at the
  // template's beta_0. Both carry the weight 1e-10 of sum_w, so the first update replaces them.
  rf.x0 = Eigen::VectorXd::Zero(n);
  rf.beta0 = nearest >= 0 ? om.rfs[nearest].beta0 : y;
  rf.PLS.resize(n, 4 * n);
  rf.S = Eigen::MatrixXd::Zero(ReceptiveField::kNumStats, n);
  for (int r = 0; r < n; ++r) InitProjection(rf, r);
  for (int r = 0; r < rf.num_proj; ++r) rf.n_data(r) = 1e-10;
  om.rfs.push_back(std::move(rf));
  om.c.insert(om.c.end(), ws_->x.data(), ws_->x.data() + n);
  om.m.resize(om.m.size() + static_cast<std::size_t>(metric_stride_));
  om.trusted.push_back(0);
  StoreMetric(om, static_cast<int>(om.rfs.size()) - 1);
}

int Lwpr::UsedProjections(const ReceptiveField& rf) const {
  const int R = rf.num_proj;
  return R > 1 && rf.n_data(R - 1) <= 2.0 * num_inputs() ? R - 1 : R;
}

bool Lwpr::UpdateField(ReceptiveField& rf, double y, double w) {
  Workspace& ws = *ws_;
  const int n = num_inputs();
  const int R = rf.num_proj;

  // Weighted means (paper Table 1, step 1).
  const double swl = rf.sum_w(0) * rf.lambda(0);
  const double inv = 1.0 / (swl + w);
  for (int i = 0; i < n; ++i) {
    rf.x0(i) = (swl * rf.x0(i) + w * ws.x(i)) * inv;
    ws.xmz(i) = ws.x(i) - rf.x0(i);
  }
  rf.beta0 = (swl * rf.beta0 + w * y) * inv;
  const double ymz = y - rf.beta0;

  // Prediction pass with the current projections: scores s_r, input residuals z_res,r and the
  // residuals e_cv,r of the model before this sample enters it (its leave-one-out errors).
  double* Xres = ws.Xres.data();
  std::copy_n(ws.xmz.data(), n, Xres);
  double yres = 0.0;
  for (int r = 0; r < R; ++r) {
    const double* xr = Xres + static_cast<std::ptrdiff_t>(r) * n;
    const double s = Dot(rf.U(r).data(), xr, n);
    ws.s(r) = s;
    if (r + 1 < R) {
      double* next = Xres + static_cast<std::ptrdiff_t>(r + 1) * n;
      const double* p = rf.P(r).data();
      for (int i = 0; i < n; ++i) next[i] = xr[i] - s * p[i];
    }
    yres += rf.beta(r) * s;
    rf.sum_w(r) = rf.sum_w(r) * rf.lambda(r) + w;
    ws.ecv(r) = ymz - yres;
    ws.ytarget(r) = r == 0 ? ymz : ws.ecv(r - 1);
  }

  // Incremental PLS (paper Table 1, step 2c). The directions forget faster than the other
  // statistics (0.9 + 0.1 lambda), so they follow a changing local gradient.
  for (int r = 0; r < R; ++r) {
    const double lam = rf.lambda(r);
    const double lam_slow = 0.9 + 0.1 * lam;
    const double s = ws.s(r);
    const double wy = w * ws.ytarget(r);
    const double ws_r = w * s;
    const double* xr = Xres + static_cast<std::ptrdiff_t>(r) * n;
    double* sxy = rf.SXY(r).data();
    double* sxs = rf.SXs(r).data();
    double norm2 = 0.0;
    for (int i = 0; i < n; ++i) {
      sxy[i] = lam_slow * sxy[i] + wy * xr[i];
      norm2 += sxy[i] * sxy[i];
      sxs[i] = lam * sxs[i] + ws_r * xr[i];
    }
    if (norm2 > 1e-24) {
      const double inv_norm = 1.0 / std::sqrt(norm2);
      double* u = rf.U(r).data();
      for (int i = 0; i < n; ++i) u[i] = inv_norm * sxy[i];
    }
    rf.a_ss(r) = lam * rf.a_ss(r) + ws_r * s;
    rf.a_sy(r) = lam * rf.a_sy(r) + ws_r * ws.ytarget(r);
    const double inv_ss = 1.0 / rf.a_ss(r);
    rf.beta(r) = rf.a_sy(r) * inv_ss;
    double* p = rf.P(r).data();
    for (int i = 0; i < n; ++i) p[i] = sxs[i] * inv_ss;
  }

  // Scores of the sample under the updated projections, and the residual e of the updated
  // model (its fit error); a newest projection not yet trusted stays out.
  std::copy_n(ws.xmz.data(), n, ws.xu.data());
  for (int r = 0; r < R; ++r) {
    const double s = Dot(rf.U(r).data(), ws.xu.data(), n);
    ws.s(r) = s;
    if (r + 1 < R) {
      const double* p = rf.P(r).data();
      for (int i = 0; i < n; ++i) ws.xu(i) -= s * p[i];
    }
  }
  const int R_used = UsedProjections(rf);
  double ypred = 0.0;
  for (int r = 0; r < R_used; ++r) ypred += rf.beta(r) * ws.s(r);
  const double e = ymz - ypred;
  const double e_cv = ws.ecv(R_used - 1);
  if (rf.n_data(0) * (1.0 - rf.lambda(0)) > 0.1) {
    rf.sum_e2 = rf.sum_e2 * rf.lambda(R - 1) + w * e * e;
    for (int r = 0; r < R; ++r) {
      rf.sum_ecv2(r) = rf.sum_ecv2(r) * rf.lambda(r) + w * ws.ecv(r) * ws.ecv(r);
      rf.sum_wcv(r) = rf.sum_wcv(r) * rf.lambda(r) + w;
    }
  }
  // Trustworthy after more than 2n updates: the local model has then seen enough samples to
  // be determined (paper Sect. 3.4; the original library's rule).
  if (rf.n_data(0) > 2.0 * n) rf.trustworthy = true;

  const bool metric_changed = settings_.update_D && UpdateDistanceMetric(rf, w, e_cv, e, R_used);
  MaybeAddProjection(rf);
  const double tau = settings_.tau_lambda;
  for (int r = 0; r < rf.num_proj; ++r) {
    rf.n_data(r) = rf.n_data(r) * rf.lambda(r) + 1.0;
    rf.lambda(r) = tau * rf.lambda(r) + (1.0 - tau) * settings_.final_lambda;
  }
  return metric_changed;
}

bool Lwpr::UpdateDistanceMetric(ReceptiveField& rf, double w, double e_cv, double e, int R_used) {
  Workspace& ws = *ws_;
  const int n = num_inputs();
  const int R = rf.num_proj;
  const double lam0 = rf.lambda(0);
  // A projection's statistics enter the gradient once it has seen about 0.1 / (1 - lambda)
  // samples; before the first has, the metric stays.
  if (!(rf.n_data(0) * (1.0 - lam0) > 0.1)) return false;
  int R_ok = 0;
  while (R_ok < R && rf.n_data(R_ok) * (1.0 - lam0) > 0.1) ++R_ok;

  // Leverage of the sample in the whole local model (paper: h = w s^T P s).
  double h = 0.0;
  for (int r = 0; r < R_ok; ++r) h += ws.s(r) * ws.s(r) / rf.a_ss(r);
  h *= w;
  const double W = rf.sum_w(0);
  const double E = rf.sum_ecv2(R_used - 1);
  // Damping of the step while the fit error is much smaller than the leave-one-out error
  // (a field that still overfits): (sum e^2 / sum e_cv^2)^4, at most 1.
  double damp = rf.sum_e2 / (E + 1e-10);
  damp *= damp;
  damp *= damp;
  damp = std::min(damp, 1.0);

  // dJ1/dw (paper Table 2), from the traces before this sample.
  double dJ1dw = -E / W + e_cv * e_cv;
  double sPse = 0.0;
  for (int r = 0; r < R_ok; ++r) {
    const double Ps = ws.s(r) / rf.a_ss(r);
    const double Pse = e * Ps;
    dJ1dw -= 2.0 * Pse * rf.H(r) + 2.0 * Ps * Ps * rf.Rt(r);
    sPse += ws.s(r) * Pse;
  }
  dJ1dw /= W;
  const double wW = w / W;
  const double pen4 = 4.0 * settings_.penalty / n;
  const bool diag = settings_.diag_only;
  const bool meta = settings_.meta;
  double ddJ1dwdw = 0.0;
  if (meta) {
    ddJ1dwdw = 2.0 * (e * e * h / w - e_cv * e_cv / W) + E / (W * W);
    for (int r = 0; r < R_ok; ++r) {
      const double Ps = ws.s(r) / rf.a_ss(r);
      ddJ1dwdw += 4.0 * (e * Ps / W + Ps * sPse) * rf.H(r);
    }
    ddJ1dwdw /= W;
  }

  // dJ/dM = dJ1/dw dw/dM + (w / W) dJ2/dM over the upper triangle of M (its diagonal if
  // diag_only, kept in G), with dw/dM_kl = -w (M d)_k d_l and dJ2/dM = 4 gamma / n (M D).
  const double* d = ws.d.data();
  bool changed = false;
  if (diag) {
    changed = StepDiagonalMetric(rf, w, wW * pen4, dJ1dw, ddJ1dwdw, damp);
  } else {
    double max_M = 0.0;
    double sum_dJdM = 0.0;  // non-finite if any entry is
    for (int l = 0; l < n; ++l) {
      for (int k = 0; k <= l; ++k) {
        const double Mdk = ws.Md(k);
        const double dwdM = -w * Mdk * d[l];
        double MD_kl = 0.0;
        for (int j = k; j < n; ++j) MD_kl += rf.M(k, j) * rf.D(j, l);
        const double dJdM = wW * pen4 * MD_kl + dwdM * dJ1dw;
        ws.dJdM(k, l) = dJdM;
        sum_dJdM += dJdM;
        max_M = std::max(max_M, std::abs(rf.M(k, l)));
        if (meta) {
          // Incremental delta-bar-delta (Sutton 1992) on log alpha, with the original library's
          // safety limits on the step of log alpha and on log alpha itself.
          double row_sq = 0.0;
          for (int j = k; j < n; ++j) row_sq += rf.M(k, j) * rf.M(k, j);
          const double ddwdMdM = w * d[l] * d[l] * (Mdk * Mdk - 1.0);
          const double ddJ2dMdM = pen4 * (rf.D(l, l) + row_sq + rf.M(k, l) * rf.M(k, l));
          const double ddJdMdM = wW * ddJ2dMdM + ddwdMdM * dJ1dw + dwdM * dwdM * ddJ1dwdw;
          const double step_b = std::clamp(settings_.meta_rate * damp * dJdM * rf.meta_h(k, l),
                                           -kMaxMetaStep, kMaxMetaStep);
          double& b = rf.meta_b(k, l);
          b = std::clamp(b - step_b, -kMaxLogAlpha, kMaxLogAlpha);
          const double alpha = std::exp(b);
          rf.alpha(k, l) = alpha;
          const double decay = std::max(0.0, 1.0 - alpha * ddJdMdM * damp);
          rf.meta_h(k, l) = rf.meta_h(k, l) * decay - alpha * damp * dJdM;
        }
      }
    }
    if (!std::isfinite(max_M) || !std::isfinite(sum_dJdM)) return false;
    // Gradient step per entry; an entry whose step would shrink M_kl (widen the field) by more
    // than a tenth of max |M| halves its learning rate instead. Only widening steps are limited:
    // they could drive M through zero (an unbounded field), narrowing steps cannot.
    for (int l = 0; l < n; ++l) {
      for (int k = 0; k <= l; ++k) {
        const double step = rf.alpha(k, l) * damp * ws.dJdM(k, l);
        if (step > kMaxRelativeMetricStep * max_M) {
          rf.alpha(k, l) *= 0.5;
        } else if (step != 0.0) {
          rf.M(k, l) -= step;
          changed = true;
        }
      }
    }
    if (changed) {
      for (int j = 0; j < n; ++j) {
        for (int i = j; i < n; ++i) {
          double sum = 0.0;
          for (int k = 0; k <= j; ++k) sum += rf.M(k, i) * rf.M(k, j);
          rf.D(i, j) = rf.D(j, i) = sum;
        }
      }
    }
  }

  // Memory traces of paper Table 2, after the gradient that used them. A sample of leverage
  // h >= kMaxTraceLeverage adds nothing to them (see there): they only forget.
  if (!(h < kMaxTraceLeverage)) {
    for (int r = 0; r < R_ok; ++r) {
      rf.H(r) *= rf.lambda(r);
      rf.Rt(r) *= rf.lambda(r);
    }
    return changed;
  }
  const double one_minus_h = 1.0 - h;
  for (int r = 0; r < R_ok; ++r) {
    const double s = ws.s(r);
    rf.H(r) = rf.lambda(r) * rf.H(r) + (w / one_minus_h) * s * e_cv * damp;
    rf.Rt(r) = rf.lambda(r) * rf.Rt(r) + (w * w * e_cv * e_cv / one_minus_h) * s * s * damp;
  }
  return changed;
}

bool Lwpr::StepDiagonalMetric(ReceptiveField& rf, double w, double pen, double dJ1dw,
                              double ddJ1dwdw, double damp) {
  // Row k of G: M_kk, D_kk, alpha_kk, log alpha_kk, IDBD trace h_kk. pen = (w / W) 4 gamma / n.
  Workspace& ws = *ws_;
  const int n = num_inputs();
  const double* d = ws.d.data();
  double* g = ws.dJdM.data();  // first n entries: dJ/dM_kk
  double max_M = 0.0;
  double sum = 0.0;
  for (int k = 0; k < n; ++k) {
    double* G = rf.G.row(k).data();
    const double Mk = G[0];
    const double Mdk = Mk * d[k];
    const double dwdM = -w * Mdk * d[k];
    const double dJdM = pen * Mk * G[1] + dwdM * dJ1dw;
    g[k] = dJdM;
    sum += dJdM;
    max_M = std::max(max_M, std::abs(Mk));
    if (settings_.meta) {
      const double ddwdMdM = w * d[k] * d[k] * (Mdk * Mdk - 1.0);
      const double ddJdMdM = 3.0 * pen * G[1] + ddwdMdM * dJ1dw + dwdM * dwdM * ddJ1dwdw;
      const double step_b =
          std::clamp(settings_.meta_rate * damp * dJdM * G[4], -kMaxMetaStep, kMaxMetaStep);
      G[3] = std::clamp(G[3] - step_b, -kMaxLogAlpha, kMaxLogAlpha);
      G[2] = std::exp(G[3]);
      const double decay = std::max(0.0, 1.0 - G[2] * ddJdMdM * damp);
      G[4] = G[4] * decay - G[2] * damp * dJdM;
    }
  }
  if (!std::isfinite(max_M) || !std::isfinite(sum)) return false;
  bool changed = false;
  for (int k = 0; k < n; ++k) {
    double* G = rf.G.row(k).data();
    const double step = G[2] * damp * g[k];
    if (step > kMaxRelativeMetricStep * max_M) {
      G[2] *= 0.5;
    } else if (step != 0.0) {
      G[0] -= step;
      G[1] = G[0] * G[0];
      changed = true;
    }
  }
  return changed;
}

void Lwpr::MaybeAddProjection(ReceptiveField& rf) {
  const int R = rf.num_proj;
  if (R >= num_inputs() || R < 2) return;
  // The newest projection must have seen (nearly) all the data the first one has, and enough
  // for its statistics to have settled under its forgetting factor; then it is kept growing
  // while it lowers the leave-one-out error enough.
  if (!(rf.n_data(R - 1) > 0.99 * rf.n_data(0)) ||
      !(rf.n_data(R - 1) * (1.0 - rf.lambda(R - 1)) > 0.5)) {
    return;
  }
  const double mse_last = rf.sum_ecv2(R - 1) / rf.sum_w(R - 1) + 1e-10;
  const double mse_prev = rf.sum_ecv2(R - 2) / rf.sum_w(R - 2) + 1e-10;
  if (!(mse_last < settings_.add_threshold * mse_prev)) return;
  InitProjection(rf, R);
  rf.num_proj = R + 1;
}

void Lwpr::DoPredict(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> mean,
                     Eigen::Ref<Eigen::VectorXd> stddev) const {
  PredictImpl(z, mean, stddev);
}

bool Lwpr::HasNoiseEstimate(const ReceptiveField& rf, int r) { return rf.sum_wcv(r) > 0.0; }

double Lwpr::LocalPrediction(const ReceptiveField& rf, int R_used, double* leverage) const {
  Workspace& ws = *ws_;
  const int n = num_inputs();
  for (int i = 0; i < n; ++i) ws.xu(i) = ws.x(i) - rf.x0(i);
  double yk = rf.beta0;
  double lev = 0.0;
  for (int r = 0; r < R_used; ++r) {
    const double s = Dot(rf.U(r).data(), ws.xu.data(), n);
    yk += rf.beta(r) * s;
    lev += s * s / rf.a_ss(r);
    if (r + 1 < R_used) {
      const double* p = rf.P(r).data();
      for (int i = 0; i < n; ++i) ws.xu(i) -= s * p[i];
    }
  }
  *leverage = lev;
  return yk;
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
  const bool diag = settings_.diag_only;
  for (int o = 0; o < num_outputs(); ++o) {
    if (!std::isfinite(stddev(o))) {
      jacobian.row(o).setZero();
      continue;
    }
    const OutputModel& om = outputs_[o];
    const double yhat = mean(o) / norm_out_(o);
    ws.jw.setZero();
    ws.jdw.setZero();
    ws.jsdw.setZero();
    double sum_w = 0.0;
    const int count = static_cast<int>(om.rfs.size());
    for (int i = 0; i < count; ++i) {
      if (!om.trusted[i]) continue;
      const double* m = om.m.data() + static_cast<std::ptrdiff_t>(i) * metric_stride_;
      const double q = Distance(om.c.data() + static_cast<std::ptrdiff_t>(i) * n, m, n, diag,
                                q_max_predict_, ws);
      if (q >= q_max_predict_) continue;
      const double w = std::exp(-0.5 * q);
      const ReceptiveField& rf = om.rfs[i];
      const int R_used = UsedProjections(rf);
      if (settings_.require_noise_estimate && !HasNoiseEstimate(rf, R_used - 1)) continue;
      double leverage;
      const double yk = LocalPrediction(rf, R_used, &leverage);
      // Slope of the local model: t = sum_r prod_{q<r}(I - u_q rho_q^T) u_r beta_r (Horner).
      ws.t.setZero();
      for (int r = R_used - 1; r >= 0; --r) {
        const double ptt = rf.P(r).dot(ws.t);
        ws.t.noalias() += (rf.beta(r) - ptt) * rf.U(r);
      }
      if (diag) {
        for (int k = 0; k < n; ++k) ws.dwdx(k) = -w * m[k] * ws.d(k);
      } else {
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
  const int n = num_inputs();
  const bool diag = settings_.diag_only;
  for (int o = 0; o < num_outputs(); ++o) {
    const OutputModel& om = outputs_[o];
    double sum_w = 0.0, sum_wy = 0.0, sum_wyy = 0.0, sum_wv = 0.0;
    const int count = static_cast<int>(om.rfs.size());
    for (int i = 0; i < count; ++i) {
      if (!om.trusted[i]) continue;
      const double q = Distance(om.c.data() + static_cast<std::ptrdiff_t>(i) * n,
                                om.m.data() + static_cast<std::ptrdiff_t>(i) * metric_stride_, n,
                                diag, q_max_predict_, ws);
      if (q >= q_max_predict_) continue;
      const double w = std::exp(-0.5 * q);
      const ReceptiveField& rf = om.rfs[i];
      const int R_used = UsedProjections(rf);
      double leverage;
      const double yk = LocalPrediction(rf, R_used, &leverage);
      const int r = R_used - 1;
      const bool has_noise = HasNoiseEstimate(rf, r);
      if (settings_.require_noise_estimate && !has_noise) continue;
      const double noise = has_noise ? rf.sum_ecv2(r) / rf.sum_wcv(r) : 0.0;
      sum_w += w;
      sum_wy += w * yk;
      sum_wyy += w * yk * yk;
      sum_wv += w * noise * (1.0 + w * leverage);
    }
    if (sum_w <= 0.0) {
      mean(o) = 0.0;
      stddev(o) = std::numeric_limits<double>::infinity();
      continue;
    }
    const double yhat = sum_wy / sum_w;
    // The library's bound: divided by W outside the square root, so it grows as the query
    // leaves the fields (W -> 0) instead of staying at the fields' own noise level.
    const double var = std::max(0.0, sum_wv + sum_wyy - sum_w * yhat * yhat) / (sum_w * sum_w);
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
// Version 2: per-projection forgetting, counts and leave-one-out statistics (the update rules
// of the original library); version 1 files are refused.
constexpr int kLwprVersion = 2;
// Most inputs a model file may declare (its n x n matrices then take 8 MB each).
constexpr std::int64_t kMaxFileInputs = 1000;

}  // namespace

// diag(G.col(k)) as an n x n matrix (the file holds the full metric matrices either way).
Eigen::MatrixXd Diagonal(const Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor>& G,
                         int k) {
  return G.col(k).asDiagonal();
}

// The n x n matrix of one kind of PLS column (0: U, 1: SXY, 2: P, 3: SXs), by projection.
Eigen::MatrixXd Lwpr::PlsBlock(const ReceptiveField& rf, int kind) {
  const Eigen::Index n = rf.PLS.rows();
  Eigen::MatrixXd out(n, n);
  for (Eigen::Index r = 0; r < n; ++r) out.col(r) = rf.PLS.col(4 * r + kind);
  return out;
}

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
                {"require_noise_estimate", s.require_noise_estimate},
                {"max_receptive_fields", s.max_receptive_fields}};
  const bool diag = s.diag_only;
  Json outputs = Json::array();
  Json refused = Json::array();
  for (const OutputModel& om : outputs_) {
    Json list = Json::array();
    for (const ReceptiveField& rf : om.rfs) {
      list.push_back(Json{{"num_proj", rf.num_proj},
                          {"c", MatrixToJson(rf.c)},
                          {"M", MatrixToJson(diag ? Diagonal(rf.G, 0) : rf.M)},
                          {"alpha", MatrixToJson(diag ? Diagonal(rf.G, 2) : rf.alpha)},
                          {"meta_b", MatrixToJson(diag ? Diagonal(rf.G, 3) : rf.meta_b)},
                          {"meta_h", MatrixToJson(diag ? Diagonal(rf.G, 4) : rf.meta_h)},
                          {"x0", MatrixToJson(rf.x0)},
                          {"beta0", rf.beta0},
                          {"sum_e2", rf.sum_e2},
                          {"trustworthy", rf.trustworthy},
                          {"U", MatrixToJson(PlsBlock(rf, 0))},
                          {"SXY", MatrixToJson(PlsBlock(rf, 1))},
                          {"P", MatrixToJson(PlsBlock(rf, 2))},
                          {"SXs", MatrixToJson(PlsBlock(rf, 3))},
                          {"a_ss", MatrixToJson(rf.S.row(0).transpose())},
                          {"a_sy", MatrixToJson(rf.S.row(1).transpose())},
                          {"beta", MatrixToJson(rf.S.row(2).transpose())},
                          {"sum_w", MatrixToJson(rf.S.row(3).transpose())},
                          {"n_data", MatrixToJson(rf.S.row(4).transpose())},
                          {"lambda", MatrixToJson(rf.S.row(5).transpose())},
                          {"sum_ecv2", MatrixToJson(rf.S.row(6).transpose())},
                          {"sum_wcv", MatrixToJson(rf.S.row(7).transpose())},
                          {"H", MatrixToJson(rf.S.row(8).transpose())},
                          {"Rt", MatrixToJson(rf.S.row(9).transpose())}});
    }
    outputs.push_back(std::move(list));
    refused.push_back(om.refused);
  }
  Json payload{{"num_inputs", num_inputs()},    {"num_outputs", num_outputs()},
               {"num_samples", num_samples_},   {"settings", std::move(settings)},
               {"outputs", std::move(outputs)}, {"refused", std::move(refused)}};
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
  const Json& refused = Field(payload, "refused", ctx);
  if (!refused.is_array() || refused.size() != static_cast<std::size_t>(m)) {
    throw std::runtime_error(ctx + ": expected " + std::to_string(m) + " 'refused' counts");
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
  // Absent from files written before the setting existed: the library's rule.
  s.require_noise_estimate =
      js.contains("require_noise_estimate") && BoolField(js, "require_noise_estimate", sctx);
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
    const std::string octx = ctx + " output " + std::to_string(o);
    if (!list.is_array()) throw std::runtime_error(ctx + ": output list is not an array");
    if (list.size() > static_cast<std::size_t>(s.max_receptive_fields)) {
      throw std::runtime_error(ctx + ": output " + std::to_string(o) + " holds " +
                               std::to_string(list.size()) +
                               " receptive fields, more than max_receptive_fields = " +
                               std::to_string(s.max_receptive_fields));
    }
    OutputModel& om = model->outputs_[o];
    const Json& r = refused[static_cast<std::size_t>(o)];
    const bool count = r.is_number_unsigned()
                           ? r.get<std::uint64_t>() <= static_cast<std::uint64_t>(INT64_MAX)
                           : r.is_number_integer() && r.get<std::int64_t>() >= 0;
    if (!count) throw std::runtime_error(octx + ": 'refused' is not a count");
    om.refused = r.get<std::int64_t>();
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Json& j = list[i];
      const std::string fctx = octx + " field " + std::to_string(i);
      ReceptiveField rf;
      rf.num_proj = static_cast<int>(IntegerField(j, "num_proj", fctx, 1, n));
      rf.c = VectorFromJson(Field(j, "c", fctx), fctx + " c", n);
      rf.M = MatrixFromJson(Field(j, "M", fctx), fctx + " M", n, n);
      rf.alpha = MatrixFromJson(Field(j, "alpha", fctx), fctx + " alpha", n, n);
      rf.meta_b = MatrixFromJson(Field(j, "meta_b", fctx), fctx + " meta_b", n, n);
      rf.meta_h = MatrixFromJson(Field(j, "meta_h", fctx), fctx + " meta_h", n, n);
      if (s.diag_only) {
        rf.G.resize(n, 5);
        rf.G.col(0) = rf.M.diagonal();
        rf.G.col(1) = rf.M.diagonal().cwiseAbs2();
        rf.G.col(2) = rf.alpha.diagonal();
        rf.G.col(3) = rf.meta_b.diagonal();
        rf.G.col(4) = rf.meta_h.diagonal();
        rf.M.resize(0, 0);
        rf.alpha.resize(0, 0);
        rf.meta_b.resize(0, 0);
        rf.meta_h.resize(0, 0);
      } else {
        rf.D = rf.M.transpose() * rf.M;
      }
      rf.x0 = VectorFromJson(Field(j, "x0", fctx), fctx + " x0", n);
      rf.beta0 = NumberField(j, "beta0", fctx);
      rf.sum_e2 = NumberField(j, "sum_e2", fctx);
      rf.trustworthy = BoolField(j, "trustworthy", fctx);
      rf.PLS.resize(n, 4 * n);
      const char* const pls_names[4] = {"U", "SXY", "P", "SXs"};
      for (int kind = 0; kind < 4; ++kind) {
        const Eigen::MatrixXd block =
            MatrixFromJson(Field(j, pls_names[kind], fctx), fctx + " " + pls_names[kind], n, n);
        for (int r = 0; r < n; ++r) rf.PLS.col(4 * r + kind) = block.col(r);
      }
      rf.S.resize(ReceptiveField::kNumStats, n);
      const char* const stat_names[ReceptiveField::kNumStats] = {
          "a_ss", "a_sy", "beta", "sum_w", "n_data", "lambda", "sum_ecv2", "sum_wcv", "H", "Rt"};
      for (int k = 0; k < ReceptiveField::kNumStats; ++k) {
        rf.S.row(k) = VectorFromJson(Field(j, stat_names[k], fctx), fctx + " " + stat_names[k], n)
                          .transpose();
      }
      const auto R = rf.num_proj;
      const auto stat = [&](int k) { return rf.S.row(k).head(R).array(); };
      if ((stat(0) <= 0.0).any() || (stat(3) <= 0.0).any() || (stat(4) < 0.0).any() ||
          (stat(5) <= 0.0).any() || (stat(5) > 1.0).any()) {
        throw std::runtime_error(fctx + ": inconsistent statistics");
      }
      const bool trusted = rf.trustworthy;
      om.rfs.push_back(std::move(rf));
      om.c.insert(om.c.end(), om.rfs.back().c.data(), om.rfs.back().c.data() + n);
      om.m.resize(om.m.size() + static_cast<std::size_t>(model->metric_stride_));
      om.trusted.push_back(trusted);
      model->StoreMetric(om, static_cast<int>(om.rfs.size()) - 1);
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
