#include "epc/controllers/epc/robust/chance_constraint_tube.hpp"

#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <limits>
#include <utility>

#include "epc/core/check.hpp"
#include "epc/core/failsafe_eigen.hpp"
#include "epc/mpc/riccati.hpp"

namespace epc {

const char* ToString(TubeType type) {
  switch (type) {
    case TubeType::kBelief:
      return "belief";
    case TubeType::kFixed:
      return "fixed";
    case TubeType::kSetPropagation:
      return "set_propagation";
  }
  return "unknown";
}

const char* ToString(InputMargin margin) {
  switch (margin) {
    case InputMargin::kBelief:
      return "belief";
    case InputMargin::kEstimate:
      return "estimate";
  }
  return "unknown";
}

InputMargin ParseInputMargin(const std::string& name) {
  for (InputMargin m : {InputMargin::kBelief, InputMargin::kEstimate}) {
    if (name == ToString(m)) return m;
  }
  EPC_CHECK(false, "input margin must be 'belief' or 'estimate', got '" << name << "'");
  return InputMargin::kBelief;
}

TubeType ParseTubeType(const std::string& name) {
  for (TubeType t : {TubeType::kBelief, TubeType::kFixed, TubeType::kSetPropagation}) {
    if (name == ToString(t)) return t;
  }
  EPC_CHECK(false,
            "tube type must be 'belief', 'fixed' or 'set_propagation', got '" << name << "'");
  return TubeType::kBelief;
}

void TubeSettings::Validate(int n, int m, int nb) const {
  EPC_CHECK(std::isfinite(alpha) && alpha > 0.0 && alpha < 1.0,
            "TubeSettings.alpha must lie in (0, 1), got " << alpha);
  EPC_CHECK(std::isfinite(reuse_tolerance) && reuse_tolerance >= 0.0 && reuse_tolerance < 1.0,
            "TubeSettings.reuse_tolerance must lie in [0, 1), got " << reuse_tolerance);
  EPC_CHECK(chi_square_dof >= 0,
            "TubeSettings.chi_square_dof must be >= 0, got " << chi_square_dof);
  EPC_CHECK(process_noise_std.size() == 0 || process_noise_std.size() == n,
            "TubeSettings.process_noise_std must be empty or have " << n << " entries, got "
                                                                    << process_noise_std.size());
  EPC_CHECK(process_noise_std.allFinite() && (process_noise_std.array() >= 0.0).all(),
            "TubeSettings.process_noise_std must be finite and >= 0");
  if (type == TubeType::kFixed) {
    EPC_CHECK(fixed_state_delta.size() == nb,
              "TubeSettings.fixed_state_delta must have one entry per bounded state ("
                  << nb << "), got " << fixed_state_delta.size());
    EPC_CHECK(fixed_input_delta.size() == m, "TubeSettings.fixed_input_delta must have "
                                                 << m << " entries, got "
                                                 << fixed_input_delta.size());
    EPC_CHECK(fixed_state_delta.allFinite() && (fixed_state_delta.array() >= 0.0).all() &&
                  fixed_input_delta.allFinite() && (fixed_input_delta.array() >= 0.0).all(),
              "TubeSettings: the fixed deltas must be finite and >= 0");
  }
}

ChanceConstraintTube::ChanceConstraintTube(MpcProblem problem, TubeSettings settings)
    : problem_(std::move(problem)), settings_(std::move(settings)) {
  problem_.Validate();
  const int n = problem_.state_size;
  const int m = problem_.input_size;
  const int N = problem_.horizon;
  const int nb = problem_.num_bounded_states();
  settings_.Validate(n, m, nb);
  const int dof = settings_.chi_square_dof > 0 ? settings_.chi_square_dof : n;
  chi_square_ = boost::math::quantile(
      boost::math::complement(boost::math::chi_squared_distribution<double>(dof), settings_.alpha));
  w_fixed_ = Eigen::VectorXd::Zero(n);
  if (settings_.process_noise_std.size() == n) {
    w_fixed_ = settings_.process_noise_std.array().square().matrix();
  }
  w_learn_ = Eigen::VectorXd::Zero(n);
  w_diag_ = w_fixed_;
  S_.assign(static_cast<std::size_t>(N), Eigen::MatrixXd::Zero(m, n));
  Acl_.assign(static_cast<std::size_t>(N), Eigen::MatrixXd::Zero(n, n));
  Sigma_.assign(static_cast<std::size_t>(N + 1), Eigen::MatrixXd::Zero(n, n));
  delta_x_ = Eigen::MatrixXd::Zero(nb, N);
  delta_u_ = Eigen::MatrixXd::Zero(m, N);
  delta_0_ = Eigen::VectorXd::Zero(nb);
  half_x_ = 0.5 * (problem_.state_upper - problem_.state_lower);
  half_u_ = 0.5 * (problem_.input_upper - problem_.input_lower);
  P_ = M_ = Phi_ = Phi_next_ = E_ = gain_ = Eigen::MatrixXd::Zero(n, n);
  Sn_ = Eigen::MatrixXd::Zero(m, n);
  box_ = sum_ = Eigen::VectorXd::Zero(n);
  riccati_P_ = Eigen::MatrixXd::Zero(n, n);
  difference_ = Eigen::MatrixXd::Zero(n, n);
  parent_ = group_of_ = order_ = group_run_ = Eigen::VectorXi::Zero(n);
  belief_ = Eigen::MatrixXd::Zero(n, n);
  input_group_ = group_inputs_ = Eigen::VectorXi::Zero(m);
  group_begin_ = channel_begin_ = input_begin_ = Eigen::VectorXi::Zero(n + 1);
  acl_offset_ = gain_offset_ = Eigen::Matrix<std::ptrdiff_t, Eigen::Dynamic, 1>::Zero(n);
  // The groups' blocks fill at most the full matrices: sum_g s_g^2 <= n^2, sum_g m_g s_g <= m n.
  acl_blocks_.assign(static_cast<std::size_t>(N) * n * n, 0.0);
  gain_blocks_.assign(static_cast<std::size_t>(N) * m * n, 0.0);
}

void ChanceConstraintTube::SetModel(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  const int n = problem_.state_size;
  const int m = problem_.input_size;
  const int N = problem_.horizon;
  CheckSize(A, n, n, "ChanceConstraintTube::SetModel: A");
  CheckSize(B, n, m, "ChanceConstraintTube::SetModel: B");
  // S_k = -K_k of the unconstrained finite-horizon problem (5.16); allocation-free after the
  // first call (a relinearized loop calls this every step).
  cache_valid_ = false;
  groups_valid_ = false;
  EPC_CHECK(FiniteHorizonLqrGains(problem_, A, B, &S_, &riccati_P_, &riccati_),
            "ChanceConstraintTube::SetModel: some R_k + B'PB is not positive definite");
  for (int k = 0; k < N; ++k) {
    const auto K = static_cast<std::size_t>(k);
    S_[K] = -S_[K];
    Acl_[K] = A;
    Acl_[K].noalias() += B * S_[K];
  }
}

void ChanceConstraintTube::SetLearnedProcessVariance(
    const Eigen::Ref<const Eigen::VectorXd>& variance) {
  const int n = problem_.state_size;
  if (variance.size() == 0) {
    w_learn_.setZero();
  } else {
    EPC_CHECK(variance.size() == n,
              "ChanceConstraintTube::SetLearnedProcessVariance: variance must be empty or have "
                  << n << " entries, got " << variance.size());
    for (int i = 0; i < n; ++i) {
      EPC_CHECK(std::isfinite(variance(i)) && variance(i) >= 0.0,
                "ChanceConstraintTube::SetLearnedProcessVariance: variance("
                    << i << ") must be finite and >= 0, got " << variance(i));
    }
    w_learn_ = variance;
  }
  const bool changed = ((w_fixed_ + w_learn_).array() != w_diag_.array()).any();
  if (changed) cache_valid_ = false;
  w_diag_ = w_fixed_ + w_learn_;
}

bool ChanceConstraintTube::Dominates(const Eigen::MatrixXd& upper, const Eigen::MatrixXd& lower,
                                     double scale, Eigen::MatrixXd* difference,
                                     Eigen::LDLT<Eigen::MatrixXd>* ldlt) {
  // To rounding relative to the entries; a failed allocation is a "no" (the tube is recomputed).
  FailsafeResize(difference, upper.rows(), upper.cols());
  *difference = upper;
  *difference -= scale * lower;
  const double size = std::max(upper.cwiseAbs().maxCoeff(), scale * lower.cwiseAbs().maxCoeff());
  FailsafeCompute(ldlt, *difference);
  if (ldlt->info() != Eigen::Success) return false;
  return ldlt->vectorD().minCoeff() >= -1e-12 * size;
}

bool ChanceConstraintTube::CachedTubeCovers(const Eigen::MatrixXd& Sigma0, const Eigen::MatrixXd& C,
                                            const Eigen::MatrixXd& V) {
  if (!cache_valid_ || C.rows() != cache_C_.rows() || C != cache_C_) return false;
  const double grow = (1.0 + settings_.reuse_tolerance) * (1.0 + settings_.reuse_tolerance);
  const Eigen::MatrixXd& cached = Sigma_[0];
  // Sigma0 <= cached <= (1 + tau)^2 Sigma0, and the same for V.
  if (!Dominates(cached, Sigma0, 1.0, &difference_, &ldlt_)) return false;
  if (!Dominates(Sigma0, cached, 1.0 / grow, &difference_, &ldlt_)) return false;
  if (V.rows() > 0) {
    if (!Dominates(cache_V_, V, 1.0, &difference_v_, &ldlt_v_)) return false;
    if (!Dominates(V, cache_V_, 1.0 / grow, &difference_v_, &ldlt_v_)) return false;
  }
  return true;
}

void ChanceConstraintTube::CacheInflated(const Eigen::MatrixXd& C, const Eigen::MatrixXd& V) {
  const double inflate = 1.0 + settings_.reuse_tolerance;
  Sigma_[0] *= inflate;
  FailsafeResize(&cache_C_, C.rows(), C.cols());
  FailsafeResize(&cache_V_, V.rows(), V.cols());
  cache_C_ = C;
  cache_V_ = inflate * V;
  cache_valid_ = true;
}

int ChanceConstraintTube::Root(int i) {
  while (parent_(i) != i) i = parent_(i) = parent_(parent_(i));
  return i;
}

void ChanceConstraintTube::Join(int a, int b) {
  a = Root(a);
  b = Root(b);
  if (a != b) parent_(std::max(a, b)) = std::min(a, b);
}

bool ChanceConstraintTube::SensorPatternChanged(const Eigen::MatrixXd& C,
                                                const Eigen::MatrixXd& V) const {
  if (C.rows() != sensor_C_.rows() || C.cols() != sensor_C_.cols()) return true;
  for (Eigen::Index c = 0; c < C.size(); ++c) {
    if ((C.data()[c] != 0.0) != (sensor_C_.data()[c] != 0.0)) return true;
  }
  for (Eigen::Index c = 0; c < V.size(); ++c) {
    if ((V.data()[c] != 0.0) != (sensor_V_.data()[c] != 0.0)) return true;
  }
  return false;
}

bool ChanceConstraintTube::BeliefPatternChanged(const Eigen::MatrixXd& Sigma0) const {
  for (Eigen::Index c = 0; c < Sigma0.size(); ++c) {
    if ((Sigma0.data()[c] != 0.0) != (belief_.data()[c] != 0.0)) return true;
  }
  return false;
}

void ChanceConstraintTube::Regroup(const Eigen::MatrixXd& C, const Eigen::MatrixXd& V,
                                   const Eigen::MatrixXd& Sigma0) {
  const int n = problem_.state_size;
  const int m = problem_.input_size;
  const int N = problem_.horizon;
  const Eigen::Index channels = C.rows();
  groups_valid_ = false;  // until every stage below succeeded (an allocation may fail)
  FailsafeResize(&sensor_C_, C.rows(), C.cols());
  FailsafeResize(&sensor_V_, V.rows(), V.cols());
  FailsafeResize(&channel_order_, channels);
  FailsafeResize(&channel_rep_, channels);
  for (int i = 0; i < n; ++i) parent_(i) = i;
  // States coupled by a closed-loop matrix, by one input's gain row or by one sensor channel.
  for (int k = 0; k < N; ++k) {
    const auto K = static_cast<std::size_t>(k);
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        if (Acl_[K](i, j) != 0.0) Join(i, j);
      }
    }
    for (int j = 0; j < m; ++j) {
      int first = -1;
      for (int i = 0; i < n; ++i) {
        if (S_[K](j, i) == 0.0) continue;
        if (first < 0) first = i;
        Join(first, i);
      }
    }
  }
  // A channel belongs to the group of the states it reads (a channel reading none, to state 0's:
  // it changes no covariance, but its L entry decides whether the update succeeds).
  for (Eigen::Index c = 0; c < channels; ++c) {
    int first = -1;
    for (int i = 0; i < n; ++i) {
      if (C(c, i) == 0.0) continue;
      if (first < 0) first = i;
      Join(first, i);
    }
    channel_rep_(c) = first < 0 ? 0 : first;
  }
  for (Eigen::Index c = 0; c < channels; ++c) {
    for (Eigen::Index d = 0; d < channels; ++d) {
      if (c != d && V(c, d) != 0.0) Join(channel_rep_(c), channel_rep_(d));
    }
  }
  // States the initial belief correlates.
  belief_ = Sigma0;  // n x n: no allocation
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      if (i != j && Sigma0(i, j) != 0.0) Join(i, j);
    }
  }
  // Number the groups by their first state; list states (and channels) group by group, each
  // group in ascending order so its sums keep the full recursion's order.
  num_groups_ = 0;
  for (int i = 0; i < n; ++i) {
    if (Root(i) == i) group_of_(i) = num_groups_++;
  }
  for (int i = 0; i < n; ++i) group_of_(i) = group_of_(Root(i));
  // An input's gain rows read one group only (joined above); -1: a zero gain at every step.
  for (int j = 0; j < m; ++j) {
    input_group_(j) = -1;
    for (int k = 0; k < N; ++k) {
      for (int i = 0; i < n; ++i) {
        if (S_[static_cast<std::size_t>(k)](j, i) != 0.0) input_group_(j) = group_of_(i);
      }
    }
  }
  int p = 0, q = 0, r = 0;
  groups_fit_ = true;
  for (int g = 0; g < num_groups_; ++g) {
    group_begin_(g) = p;
    channel_begin_(g) = q;
    input_begin_(g) = r;
    for (int i = 0; i < n; ++i) {
      if (group_of_(i) == g) order_(p++) = i;
    }
    for (Eigen::Index c = 0; c < channels; ++c) {
      if (group_of_(channel_rep_(c)) == g) channel_order_(q++) = static_cast<int>(c);
    }
    for (int j = 0; j < m; ++j) {
      if (input_group_(j) == g) group_inputs_(r++) = j;
    }
    if (p - group_begin_(g) > kMaxSplitGroup || q - channel_begin_(g) > kMaxSplitGroup) {
      groups_fit_ = false;
    }
  }
  group_begin_(num_groups_) = p;
  channel_begin_(num_groups_) = q;
  input_begin_(num_groups_) = r;
  // The groups ordered by class (states, then channels), so equal ones run side by side.
  const auto class_of = [&](int g) {
    return std::pair{group_begin_(g + 1) - group_begin_(g),
                     channel_begin_(g + 1) - channel_begin_(g)};
  };
  for (int g = 0; g < num_groups_; ++g) {
    int at = g;
    for (; at > 0 && class_of(g) < class_of(group_run_(at - 1)); --at) {
      group_run_(at) = group_run_(at - 1);
    }
    group_run_(at) = g;
  }
  // Each group's closed-loop blocks and gain rows, step by step, in its own contiguous slice.
  std::size_t acl_at = 0, gain_at = 0;
  for (int g = 0; g < num_groups_; ++g) {
    const int b = group_begin_(g), s = group_begin_(g + 1) - b;
    const int ib = input_begin_(g), ni = input_begin_(g + 1) - ib;
    acl_offset_(g) = static_cast<std::ptrdiff_t>(acl_at);
    gain_offset_(g) = static_cast<std::ptrdiff_t>(gain_at);
    for (int k = 0; k < N; ++k) {
      const auto K = static_cast<std::size_t>(k);
      for (int c = 0; c < s; ++c) {
        for (int a = 0; a < s; ++a) acl_blocks_[acl_at++] = Acl_[K](order_(b + a), order_(b + c));
      }
      for (int i = 0; i < ni; ++i) {
        for (int c = 0; c < s; ++c)
          gain_blocks_[gain_at++] = S_[K](group_inputs_(ib + i), order_(b + c));
      }
    }
  }
  off_group_zero_ = false;
  sensor_C_ = C;
  sensor_V_ = V;
  groups_valid_ = true;
}

namespace {

// The half-width sqrt(chi^2 var) of the chance constraint (5.7)-(5.8) for a variance (a rounding
// below zero counts as zero).
double HalfWidth(double chi2, double variance) { return std::sqrt(chi2 * std::max(0.0, variance)); }

// Eigen's storage for a group dimension: fixed when known at compile time, else dynamic on the
// stack up to the largest split group (no heap allocation either way).
template <int Size>
constexpr int kMaxOf = Size == Eigen::Dynamic ? ChanceConstraintTube::kMaxSplitGroup : Size;
template <int Rows, int Cols>
using GroupMatrix =
    Eigen::Matrix<double, Rows, Cols, (Rows == 1 && Cols != 1) ? Eigen::RowMajor : Eigen::ColMajor,
                  kMaxOf<Rows>, kMaxOf<Cols>>;

// One group of the split recursion: where its states, channels, inputs and per-step blocks are.
struct GroupSlices {
  const int* states;  // ascending state indices, `size` of them
  int size;
  const int* channels;  // sensor channels (rows of C), `num_channels` of them
  int num_channels;
  const int* inputs;  // inputs whose gain rows read this group, `num_inputs` of them
  int num_inputs;
  const double* acl;   // N blocks of size x size (column-major) of A + B S_k
  const double* gain;  // N blocks of num_inputs rows of `size` entries (row-major) of S_k
};

// L = F D F' (F unit lower triangular) of the q x q matrix L, in place: F below the diagonal,
// 1 / D on it; false if L is not numerically positive definite (a pivot d <= 0). Plain loops
// without square roots: Eigen's LLT dispatches to blocked kernels even at 1 x 1, and every
// square root and division lies on the recursion's critical path (one division per pivot here).
template <class Matrix>
[[gnu::always_inline]] inline bool LdltInPlace(Matrix& L, int q) {
  double d[ChanceConstraintTube::kMaxSplitGroup];
  for (int j = 0; j < q; ++j) {
    double pivot = L(j, j);
    for (int t = 0; t < j; ++t) pivot -= L(j, t) * L(j, t) * d[t];
    if (!(pivot > 0.0)) return false;
    d[j] = pivot;
    const double inv = 1.0 / pivot;
    for (int i = j + 1; i < q; ++i) {
      double x = L(i, j);
      for (int t = 0; t < j; ++t) x -= L(i, t) * L(j, t) * d[t];
      L(i, j) = x * inv;
    }
    L(j, j) = inv;
  }
  return true;
}

// X <- L^-1 X for L factored by LdltInPlace (q x q) and X q x s.
template <class Factor, class Rhs>
[[gnu::always_inline]] inline void LdltSolveInPlace(const Factor& L, int q, int s, Rhs& X) {
  for (int c = 0; c < s; ++c) {
    for (int r = 1; r < q; ++r) {
      for (int t = 0; t < r; ++t) X(r, c) -= L(r, t) * X(t, c);
    }
    for (int r = 0; r < q; ++r) X(r, c) *= L(r, r);
    for (int r = q - 2; r >= 0; --r) {
      for (int t = r + 1; t < q; ++t) X(r, c) -= L(t, r) * X(t, c);
    }
  }
}

// The recursion (5.3), (5.7)-(5.8) of one group: Start gathers its blocks of Sigma_0, C, V and
// W; Step(k) takes Sigma_k to Sigma_{k+1}, written into the group's block of sigma[k + 1]
// (entries outside it untouched), and the input deltas of its inputs into column k of delta_u.
// S and Q fix the group's state and channel counts at compile time (Eigen::Dynamic: on the
// stack, up to kMaxSplitGroup).
template <int S, int Q>
class GroupRecursion {
 public:
  void Start(const GroupSlices& g, const Eigen::MatrixXd& Sigma0, const Eigen::MatrixXd& C,
             const Eigen::MatrixXd& V, const Eigen::VectorXd& w) {
    g_ = &g;
    s_ = S == Eigen::Dynamic ? g.size : S;  // g.size == S, g.num_channels == Q when fixed
    q_ = Q == Eigen::Dynamic ? g.num_channels : Q;
    const int s = s_, q = q_;
    Sig_.resize(s, s);
    C_.resize(q, s);
    V_.resize(q, q);
    w_.resize(s);
    for (int b = 0; b < s; ++b) {
      for (int a = 0; a < s; ++a) Sig_(a, b) = Sigma0(g.states[a], g.states[b]);
      for (int c = 0; c < q; ++c) C_(c, b) = C(g.channels[c], g.states[b]);
      w_(b) = w(g.states[b]);
    }
    for (int d = 0; d < q; ++d) {
      for (int c = 0; c < q; ++c) V_(c, d) = V(g.channels[c], g.channels[d]);
    }
  }

  // False if L = C P C' + V is not positive definite at step k (Sigma_{k+1} then unwritten).
  bool Step(int k, double chi2, std::vector<Eigen::MatrixXd>* sigma, Eigen::MatrixXd* delta_u) {
    const GroupSlices& g = *g_;
    const int s = S == Eigen::Dynamic ? s_ : S, q = Q == Eigen::Dynamic ? q_ : Q;
    using Block = Eigen::Map<const GroupMatrix<S, S>>;
    using GainRow = Eigen::Map<const Eigen::Matrix<double, 1, S, Eigen::RowMajor, 1, kMaxOf<S>>>;
    const Block Acl(g.acl + static_cast<std::ptrdiff_t>(k) * s * s, s, s);
    for (int i = 0; i < g.num_inputs; ++i) {  // S_k Sigma_k S_k' on the input's own group
      const GainRow row(g.gain + (static_cast<std::ptrdiff_t>(k) * g.num_inputs + i) * s, 1, s);
      const double variance = row.lazyProduct(Sig_).dot(row);
      (*delta_u)(g.inputs[i], k) = HalfWidth(chi2, variance);
    }
    GroupMatrix<S, S> M(s, s), P(s, s);  // P = Acl Sigma Acl' + W
    M.noalias() = Acl.lazyProduct(Sig_);
    P.noalias() = M.lazyProduct(Acl.transpose());
    P.diagonal() += w_;
    if constexpr (Q == 0) {
      Sig_ = P;
    } else if (q == 0) {
      Sig_ = P;
    } else {  // Sigma_{k+1} = P - P C' L^-1 C P
      const GroupMatrix<S, Q> PCt = P.lazyProduct(C_.transpose());
      GroupMatrix<Q, Q> L = C_.lazyProduct(PCt);
      L += V_;
      if (!LdltInPlace(L, q)) return false;
      GroupMatrix<Q, S> T = PCt.transpose();
      LdltSolveInPlace(L, q, s, T);
      Sig_.noalias() = P - PCt.lazyProduct(T);
    }
    Eigen::MatrixXd& full = (*sigma)[static_cast<std::size_t>(k) + 1];
    for (int b = 0; b < s; ++b) {  // symmetrized, as the full recursion does
      for (int a = b + 1; a < s; ++a) Sig_(a, b) = Sig_(b, a) = 0.5 * (Sig_(a, b) + Sig_(b, a));
      for (int a = 0; a < s; ++a) full(g.states[a], g.states[b]) = Sig_(a, b);
    }
    return true;
  }

 private:
  const GroupSlices* g_ = nullptr;
  int s_ = 0, q_ = 0;
  GroupMatrix<S, S> Sig_;
  GroupMatrix<Q, S> C_;
  GroupMatrix<Q, Q> V_;
  GroupMatrix<S, 1> w_;
};

// Up to kBatch groups of one class (S states, Q channels) step by step in lockstep: their
// recursions are independent chains of short dependent operations, so interleaving them keeps
// the processor busy where one group alone waits on each result. False if at some step some
// group's L was not positive definite (the full recursion then skips the measurement update of
// every group at that step: the caller reruns it whole).
constexpr int kBatch = 4;
template <int S, int Q>
bool PropagateBatch(const GroupSlices* groups, int count, const Eigen::MatrixXd& Sigma0,
                    const Eigen::MatrixXd& C, const Eigen::MatrixXd& V, const Eigen::VectorXd& w,
                    double chi2, std::vector<Eigen::MatrixXd>* sigma, Eigen::MatrixXd* delta_u) {
  const int N = static_cast<int>(sigma->size()) - 1;
  GroupRecursion<S, Q> rec[kBatch];
  for (int j = 0; j < count; ++j) rec[j].Start(groups[j], Sigma0, C, V, w);
  for (int k = 0; k < N; ++k) {
    bool ok = true;
    for (int j = 0; j < count; ++j) ok &= rec[j].Step(k, chi2, sigma, delta_u);
    if (!ok) return false;
  }
  return true;
}

// PropagateBatch with the class's state count (1-3) and channel count (0-3) fixed at compile
// time where they are small, so the 2 x 2 products unroll; dynamic (on the stack) otherwise.
template <int S>
bool PropagateBatchWithChannels(const GroupSlices* groups, int count, const Eigen::MatrixXd& Sigma0,
                                const Eigen::MatrixXd& C, const Eigen::MatrixXd& V,
                                const Eigen::VectorXd& w, double chi2,
                                std::vector<Eigen::MatrixXd>* sigma, Eigen::MatrixXd* delta_u) {
  switch (groups[0].num_channels) {
    case 0:
      return PropagateBatch<S, 0>(groups, count, Sigma0, C, V, w, chi2, sigma, delta_u);
    case 1:
      return PropagateBatch<S, 1>(groups, count, Sigma0, C, V, w, chi2, sigma, delta_u);
    case 2:
      return PropagateBatch<S, 2>(groups, count, Sigma0, C, V, w, chi2, sigma, delta_u);
    case 3:
      return PropagateBatch<S, 3>(groups, count, Sigma0, C, V, w, chi2, sigma, delta_u);
    default:
      return PropagateBatch<S, Eigen::Dynamic>(groups, count, Sigma0, C, V, w, chi2, sigma,
                                               delta_u);
  }
}

bool PropagateAnyBatch(const GroupSlices* groups, int count, const Eigen::MatrixXd& Sigma0,
                       const Eigen::MatrixXd& C, const Eigen::MatrixXd& V, const Eigen::VectorXd& w,
                       double chi2, std::vector<Eigen::MatrixXd>* sigma, Eigen::MatrixXd* delta_u) {
  switch (groups[0].size) {
    case 1:
      return PropagateBatchWithChannels<1>(groups, count, Sigma0, C, V, w, chi2, sigma, delta_u);
    case 2:
      return PropagateBatchWithChannels<2>(groups, count, Sigma0, C, V, w, chi2, sigma, delta_u);
    case 3:
      return PropagateBatchWithChannels<3>(groups, count, Sigma0, C, V, w, chi2, sigma, delta_u);
    case 6:
      return PropagateBatchWithChannels<6>(groups, count, Sigma0, C, V, w, chi2, sigma, delta_u);
    default:
      return PropagateBatchWithChannels<Eigen::Dynamic>(groups, count, Sigma0, C, V, w, chi2, sigma,
                                                        delta_u);
  }
}

}  // namespace

bool ChanceConstraintTube::PropagateInGroups(const Eigen::MatrixXd& C, const Eigen::MatrixXd& V) {
  const int N = problem_.horizon;
  const int nb = problem_.num_bounded_states();
  if (!off_group_zero_) {  // entries between groups: zero, and left so by the groups
    for (int k = 1; k <= N; ++k) Sigma_[static_cast<std::size_t>(k)].setZero();
    off_group_zero_ = true;
  }
  delta_u_.setZero();  // inputs of no group (a zero gain at every step) keep it
  const bool sensor = C.rows() > 0;
  // Groups of one class (states, channels) follow one another in group_run_ (Regroup): each run
  // goes in batches of up to kBatch.
  const auto slices_of = [&](int g) {
    const int b = group_begin_(g), cb = channel_begin_(g), ib = input_begin_(g);
    return GroupSlices{order_.data() + b,
                       group_begin_(g + 1) - b,
                       channel_order_.data() + cb,
                       sensor ? channel_begin_(g + 1) - cb : 0,
                       group_inputs_.data() + ib,
                       input_begin_(g + 1) - ib,
                       acl_blocks_.data() + acl_offset_(g),
                       gain_blocks_.data() + gain_offset_(g)};
  };
  GroupSlices batch[kBatch];
  int count = 0;
  for (int r = 0; r < num_groups_; ++r) {
    batch[count++] = slices_of(group_run_(r));
    if (count < kBatch && r + 1 < num_groups_) {
      const GroupSlices next = slices_of(group_run_(r + 1));
      if (next.size == batch[0].size && next.num_channels == batch[0].num_channels) continue;
    }
    if (!PropagateAnyBatch(batch, count, Sigma_[0], C, V, w_diag_, chi_square_, &Sigma_,
                           &delta_u_)) {
      off_group_zero_ = false;  // the full recursion rewrites every entry
      return false;
    }
    count = 0;
  }
  for (int k = 0; k < N; ++k) {
    const Eigen::MatrixXd& next = Sigma_[static_cast<std::size_t>(k) + 1];
    for (int s = 0; s < nb; ++s) {
      const int i = problem_.bounded_states[s];
      delta_x_(s, k) = HalfWidth(chi_square_, next(i, i));
    }
  }
  return true;
}

void ChanceConstraintTube::Widest() {
  delta_x_ = half_x_.unaryExpr([](double h) { return std::isfinite(h) ? h : 0.0; });
  delta_u_ = half_u_.unaryExpr([](double h) { return std::isfinite(h) ? h : 0.0; });
  delta_0_ = delta_x_.col(0);
  saturated_ = static_cast<int>(delta_x_.size() + delta_u_.size());
  first_empty_ = problem_.num_bounded_states() > 0 ? 1 : 0;
  emptied_first_inputs_ = static_cast<int>(delta_u_.rows());
}

void ChanceConstraintTube::Cap() {
  saturated_ = 0;
  first_empty_ = 0;
  emptied_first_inputs_ = 0;
  for (Eigen::Index k = 0; k < delta_x_.cols(); ++k) {
    for (Eigen::Index s = 0; s < delta_x_.rows(); ++s) {
      if (delta_x_(s, k) >= half_x_(s, k)) {
        delta_x_(s, k) = half_x_(s, k);
        ++saturated_;
        if (first_empty_ == 0) first_empty_ = static_cast<int>(k + 1);
      }
    }
    for (Eigen::Index j = 0; j < delta_u_.rows(); ++j) {
      if (delta_u_(j, k) >= half_u_(j, k)) {
        delta_u_(j, k) = half_u_(j, k);
        ++saturated_;
        if (k == 0) ++emptied_first_inputs_;
      }
    }
  }
}

void ChanceConstraintTube::Update(const Eigen::MatrixXd& Sigma0, const Eigen::MatrixXd& C,
                                  const Eigen::MatrixXd& V) {
  const int n = problem_.state_size;
  const int N = problem_.horizon;
  const int nb = problem_.num_bounded_states();
  EPC_CHECK(Sigma0.size() == 0 || (Sigma0.rows() == n && Sigma0.cols() == n),
            "ChanceConstraintTube::Update: Sigma0 must be empty or " << n << " x " << n);
  EPC_CHECK(C.rows() == 0 || C.cols() == n,
            "ChanceConstraintTube::Update: C must have " << n << " columns, got " << C.cols());
  EPC_CHECK(V.rows() == C.rows() && V.cols() == C.rows(),
            "ChanceConstraintTube::Update: V must be " << C.rows() << " x " << C.rows() << ", got "
                                                       << V.rows() << " x " << V.cols());
  last_reused_ = false;
  const bool reuse = settings_.reuse_tolerance > 0.0 && settings_.type == TubeType::kBelief &&
                     settings_.input_margin == InputMargin::kBelief;
  const double chi2 = chi_square_;
  const auto sd = [chi2](double variance) { return HalfWidth(chi2, variance); };
  if (reuse && Sigma0.size() != 0 && Sigma0.allFinite() && CachedTubeCovers(Sigma0, C, V)) {
    for (int s = 0; s < nb; ++s)
      delta_0_(s) = sd(Sigma0(problem_.bounded_states[s], problem_.bounded_states[s]));
    last_reused_ = true;
    ++reused_updates_;
    return;
  }
  cache_valid_ = false;
  Eigen::MatrixXd& S0 = Sigma_[0];
  if (Sigma0.size() == 0) {
    S0.setZero();
  } else {
    S0 = Sigma0;
  }
  if (!S0.allFinite() || (S0.diagonal().array() < 0.0).any()) {
    Widest();
    return;
  }
  for (int s = 0; s < nb; ++s)
    delta_0_(s) = sd(S0(problem_.bounded_states[s], problem_.bounded_states[s]));
  // The tube is built for the inflated belief and sensor noise the next Updates may keep.
  if (reuse && Sigma0.size() != 0) CacheInflated(C, V);
  const Eigen::MatrixXd& sensor_noise = cache_valid_ ? cache_V_ : V;

  switch (settings_.type) {
    case TubeType::kFixed:
      for (int k = 0; k < N; ++k) {
        delta_x_.col(k) = settings_.fixed_state_delta;
        delta_u_.col(k) = settings_.fixed_input_delta;
      }
      delta_0_ = settings_.fixed_state_delta;
      break;
    case TubeType::kSetPropagation: {
      for (int i = 0; i < n; ++i) box_(i) = sd(S0(i, i));
      Phi_.setIdentity();
      sum_ = box_;
      for (int k = 0; k < N; ++k) {
        const auto K = static_cast<std::size_t>(k);
        for (int j = 0; j < problem_.input_size; ++j) {
          double d = 0.0;
          for (int i = 0; i < n; ++i) d += std::abs(S_[K](j, i)) * sum_(i);
          delta_u_(j, k) = d;
        }
        Phi_next_.noalias() = Acl_[K] * Phi_;
        Phi_.swap(Phi_next_);
        for (int i = 0; i < n; ++i) {
          double d = 0.0;
          for (int l = 0; l < n; ++l) d += std::abs(Phi_(i, l)) * box_(l);
          sum_(i) += d;
        }
        for (int s = 0; s < nb; ++s) delta_x_(s, k) = sum_(problem_.bounded_states[s]);
      }
      break;
    }
    case TubeType::kBelief: {
      state_groups_ = 1;
      if (settings_.split_groups && settings_.input_margin == InputMargin::kBelief) {
        if (!groups_valid_ || SensorPatternChanged(C, sensor_noise) || BeliefPatternChanged(S0)) {
          Regroup(C, sensor_noise, S0);
        }
        if (groups_valid_ && groups_fit_ && PropagateInGroups(C, sensor_noise)) {
          state_groups_ = num_groups_;
          break;
        }
      }
      off_group_zero_ = false;  // the full recursion below writes every entry of Sigma_k
      const Eigen::Index channels = C.rows();
      const bool estimate = settings_.input_margin == InputMargin::kEstimate;
      if (estimate) {  // E_0: Sigma_0 on the bounded states, where (5.18) may move mu_0
        E_.setZero();
        for (int a : problem_.bounded_states) {
          for (int b : problem_.bounded_states) E_(a, b) = S0(a, b);
        }
      }
      for (int k = 0; k < N; ++k) {
        const auto K = static_cast<std::size_t>(k);
        const Eigen::MatrixXd& Sk = Sigma_[K];
        const Eigen::MatrixXd& margin = estimate ? E_ : Sk;
        // The matrices are small (n <= ~12): coefficient-wise products avoid the blocked
        // kernels' dispatch, which dominates at these sizes.
        Sn_.noalias() = S_[K].lazyProduct(margin);
        for (int j = 0; j < problem_.input_size; ++j) {
          delta_u_(j, k) = sd(Sn_.row(j).dot(S_[K].row(j)));
        }
        M_.noalias() = Acl_[K].lazyProduct(Sk);
        P_.noalias() = M_.lazyProduct(Acl_[K].transpose());
        P_.diagonal() += w_diag_;  // W_k = W + W_learn, both diagonal
        Eigen::MatrixXd& next = Sigma_[K + 1];
        next = P_;
        bool informed = false;
        if (channels > 0) {
          // The sensor's channels may change between updates; the tube outlives a failed call,
          // so its workspaces change size apart from their old storage (core/failsafe_eigen.hpp).
          FailsafeResize(&PCt_, n, channels);
          FailsafeResize(&L_, channels, channels);
          FailsafeResize(&T_, channels, n);
          PCt_.noalias() = P_.lazyProduct(C.transpose());
          L_.noalias() = C.lazyProduct(PCt_);
          L_ += sensor_noise;
          FailsafeCompute(&llt_, L_);
          if (llt_.info() == Eigen::Success) {
            T_ = PCt_.transpose();
            llt_.solveInPlace(T_);
            gain_.noalias() = PCt_.lazyProduct(T_);  // P C' L^-1 C P: the innovations' covariance
            next -= gain_;
            informed = true;
          }
        }
        if (estimate) {  // E_{k+1} = Acl E_k Acl' + (P_k - Sigma_{k+1})
          M_.noalias() = Acl_[K].lazyProduct(E_);
          E_.noalias() = M_.lazyProduct(Acl_[K].transpose());
          if (informed) E_ += gain_;
        }
        // Symmetric by construction; rounding is removed so the diagonal stays meaningful.
        for (int r = 0; r < n; ++r) {
          for (int c = r + 1; c < n; ++c) next(r, c) = next(c, r) = 0.5 * (next(r, c) + next(c, r));
        }
        for (int s = 0; s < nb; ++s) {
          const int i = problem_.bounded_states[s];
          delta_x_(s, k) = sd(next(i, i));
        }
      }
      break;
    }
  }
  Cap();
}

}  // namespace epc
