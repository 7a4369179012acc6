#include "epc/controllers/epc/robust/chance_constraint_tube.hpp"

#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <limits>
#include <type_traits>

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
  parent_ = group_of_ = order_ = Eigen::VectorXi::Zero(n);
  input_group_ = Eigen::VectorXi::Zero(m);
  group_begin_ = channel_begin_ = Eigen::VectorXi::Zero(n + 1);
  Acl_p_.assign(static_cast<std::size_t>(N), Eigen::MatrixXd::Zero(n, n));
  S_p_.assign(static_cast<std::size_t>(N), Eigen::MatrixXd::Zero(m, n));
  w_p_ = Eigen::VectorXd::Zero(n);
  Sig_p_ = next_p_ = P_p_ = Eigen::MatrixXd::Zero(n, n);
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

void ChanceConstraintTube::Regroup(const Eigen::MatrixXd& C, const Eigen::MatrixXd& V) {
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
  int p = 0, q = 0;
  for (int g = 0; g < num_groups_; ++g) {
    group_begin_(g) = p;
    channel_begin_(g) = q;
    for (int i = 0; i < n; ++i) {
      if (group_of_(i) == g) order_(p++) = i;
    }
    for (Eigen::Index c = 0; c < channels; ++c) {
      if (group_of_(channel_rep_(c)) == g) channel_order_(q++) = static_cast<int>(c);
    }
  }
  group_begin_(num_groups_) = p;
  channel_begin_(num_groups_) = q;
  for (int k = 0; k < N; ++k) {
    const auto K = static_cast<std::size_t>(k);
    for (int b = 0; b < n; ++b) {
      for (int a = 0; a < n; ++a) Acl_p_[K](a, b) = Acl_[K](order_(a), order_(b));
      for (int j = 0; j < m; ++j) S_p_[K](j, b) = S_[K](j, order_(b));
    }
  }
  sensor_C_ = C;
  sensor_V_ = V;
  groups_valid_ = true;
}

namespace {

// One group's prediction and measurement factors at step k of the split recursion (5.3), on the
// permuted blocks: S Sigma (the group's inputs), P = Acl Sigma Acl' + W, P C', the Cholesky
// factor of L = C P C' + V and T = L^-1 C P. Size > 0 fixes the group's size so the loops
// unroll; 0 takes it from `end`. Returns `informed` unless the factorization failed (false).
template <int Size>
bool PredictGroup(const Eigen::MatrixXd& Acl, const Eigen::MatrixXd& S,
                  const Eigen::MatrixXd& Sig_p, const Eigen::MatrixXd& C_p,
                  const Eigen::MatrixXd& V_p, const Eigen::VectorXd& w_p,
                  const Eigen::VectorXi& input_group, int g, int b, int end, int cb, int ce,
                  bool informed, Eigen::MatrixXd& Sn, Eigen::MatrixXd& M, Eigen::MatrixXd& P_p,
                  Eigen::MatrixXd& PCt_p, Eigen::MatrixXd& L_p, Eigen::MatrixXd& T_p) {
  const int m = static_cast<int>(S.rows());
  const int e = Size > 0 ? b + Size : end;
  for (int c = b; c < e; ++c) {  // S Sigma, Acl Sigma
    for (int j = 0; j < m; ++j) {
      if (input_group(j) != g) continue;
      double sum = 0.0;
      for (int l = b; l < e; ++l) sum += S(j, l) * Sig_p(l, c);
      Sn(j, c) = sum;
    }
    for (int r = b; r < e; ++r) {
      double sum = 0.0;
      for (int l = b; l < e; ++l) sum += Acl(r, l) * Sig_p(l, c);
      M(r, c) = sum;
    }
  }
  for (int c = b; c < e; ++c) {  // P = Acl Sigma Acl' + W
    for (int r = b; r < e; ++r) {
      double sum = 0.0;
      for (int l = b; l < e; ++l) sum += M(r, l) * Acl(c, l);
      P_p(r, c) = sum;
    }
    P_p(c, c) += w_p(c);
  }
  if (ce == cb || !informed) return informed;
  for (int q = cb; q < ce; ++q) {  // P C'
    for (int r = b; r < e; ++r) {
      double sum = 0.0;
      for (int l = b; l < e; ++l) sum += P_p(r, l) * C_p(q, l);
      PCt_p(r, q) = sum;
    }
  }
  for (int q = cb; q < ce; ++q) {  // L = C P C' + V, factored in place (lower Cholesky)
    for (int t = cb; t < ce; ++t) {
      double sum = 0.0;
      for (int l = b; l < e; ++l) sum += C_p(t, l) * PCt_p(l, q);
      L_p(t, q) = sum + V_p(t, q);
    }
  }
  for (int j = cb; j < ce; ++j) {
    double d = L_p(j, j);
    for (int t = cb; t < j; ++t) d -= L_p(j, t) * L_p(j, t);
    if (!(d > 0.0)) return false;  // the full L is positive definite iff every block is
    L_p(j, j) = std::sqrt(d);
    for (int i = j + 1; i < ce; ++i) {
      double x = L_p(i, j);
      for (int t = cb; t < j; ++t) x -= L_p(i, t) * L_p(j, t);
      L_p(i, j) = x / L_p(j, j);
    }
  }
  for (int c = b; c < e; ++c) {  // T = L^-1 C P: forward, then backward substitution
    for (int q = cb; q < ce; ++q) {
      double x = PCt_p(c, q);
      for (int t = cb; t < q; ++t) x -= L_p(q, t) * T_p(t, c);
      T_p(q, c) = x / L_p(q, q);
    }
    for (int q = ce - 1; q >= cb; --q) {
      double x = T_p(q, c);
      for (int t = q + 1; t < ce; ++t) x -= L_p(t, q) * T_p(t, c);
      T_p(q, c) = x / L_p(q, q);
    }
  }
  return true;
}

// Sigma_{k+1} = P - P C' L^-1 C P of one group (P alone when some group's update failed),
// symmetrized, into the permuted next_p and scattered into the full Sigma_{k+1}.
template <int Size>
void PosteriorOfGroup(const Eigen::MatrixXd& P_p, const Eigen::MatrixXd& PCt_p,
                      const Eigen::MatrixXd& T_p, const Eigen::VectorXi& order, int b, int end,
                      int cb, int ce, bool informed, Eigen::MatrixXd& next_p,
                      Eigen::MatrixXd& full) {
  const int e = Size > 0 ? b + Size : end;
  if (!informed) ce = cb;
  for (int c = b; c < e; ++c) {
    for (int r = b; r < e; ++r) {
      double gain = 0.0;
      for (int q = cb; q < ce; ++q) gain += PCt_p(r, q) * T_p(q, c);
      next_p(r, c) = P_p(r, c) - gain;
    }
  }
  for (int r = b; r < e; ++r) {
    for (int c = r + 1; c < e; ++c) {
      next_p(r, c) = next_p(c, r) = 0.5 * (next_p(r, c) + next_p(c, r));
    }
  }
  for (int c = b; c < e; ++c) {
    for (int r = b; r < e; ++r) full(order(r), order(c)) = next_p(r, c);
  }
}

// Calls f(std::integral_constant<int, size>) for a group of 1, 2 or 3 states (unrolled loops)
// and f(std::integral_constant<int, 0>) otherwise (the size taken from the group's bounds).
template <class F>
auto WithGroupSize(int size, F f) {
  switch (size) {
    case 1:
      return f(std::integral_constant<int, 1>{});
    case 2:
      return f(std::integral_constant<int, 2>{});
    case 3:
      return f(std::integral_constant<int, 3>{});
    default:
      return f(std::integral_constant<int, 0>{});
  }
}

}  // namespace

bool ChanceConstraintTube::KeepsToGroups(const Eigen::MatrixXd& Sigma0) const {
  const int n = problem_.state_size;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      if (Sigma0(i, j) != 0.0 && group_of_(i) != group_of_(j)) return false;
    }
  }
  return true;
}

void ChanceConstraintTube::PropagateInGroups(const Eigen::MatrixXd& C, const Eigen::MatrixXd& V) {
  const int n = problem_.state_size;
  const int m = problem_.input_size;
  const int N = problem_.horizon;
  const int nb = problem_.num_bounded_states();
  const Eigen::Index channels = C.rows();
  FailsafeResize(&C_p_, channels, n);
  FailsafeResize(&V_p_, channels, channels);
  FailsafeResize(&PCt_p_, n, channels);
  FailsafeResize(&T_p_, channels, n);
  FailsafeResize(&L_p_, channels, channels);
  const double chi2 = chi_square_;
  const auto sd = [chi2](double variance) { return std::sqrt(chi2 * std::max(0.0, variance)); };
  // The permuted belief, sensor and noise: every group a diagonal block.
  for (int b = 0; b < n; ++b) {
    for (int a = 0; a < n; ++a) Sig_p_(a, b) = Sigma_[0](order_(a), order_(b));
    w_p_(b) = w_diag_(order_(b));
    for (Eigen::Index c = 0; c < channels; ++c) C_p_(c, b) = C(channel_order_(c), order_(b));
  }
  for (Eigen::Index d = 0; d < channels; ++d) {
    for (Eigen::Index c = 0; c < channels; ++c)
      V_p_(c, d) = V(channel_order_(c), channel_order_(d));
  }
  // The groups are a few states each: plain loops over the blocks (in the full recursion's
  // summation order) avoid the per-call cost of Eigen's kernels, which dominates at 2 x 2.
  for (int k = 0; k < N; ++k) {
    const auto K = static_cast<std::size_t>(k);
    const Eigen::MatrixXd& Acl = Acl_p_[K];
    const Eigen::MatrixXd& S = S_p_[K];
    bool informed = channels > 0;
    for (int g = 0; g < num_groups_; ++g) {
      const int b = group_begin_(g), e = group_begin_(g + 1);
      const int cb = channel_begin_(g), ce = channel_begin_(g + 1);
      const auto predict = [&](auto size) {
        return PredictGroup<decltype(size)::value>(Acl, S, Sig_p_, C_p_, V_p_, w_p_, input_group_,
                                                   g, b, e, cb, ce, informed, Sn_, M_, P_p_, PCt_p_,
                                                   L_p_, T_p_);
      };
      informed = WithGroupSize(e - b, predict);
    }
    for (int j = 0; j < m; ++j) {  // S_k Sigma_k S_k' on the input's own group
      const int g = input_group_(j);
      double sum = 0.0;
      if (g >= 0) {
        for (int c = group_begin_(g); c < group_begin_(g + 1); ++c) sum += Sn_(j, c) * S(j, c);
      }
      delta_u_(j, k) = sd(sum);
    }
    Eigen::MatrixXd& full = Sigma_[K + 1];
    full.setZero();
    for (int g = 0; g < num_groups_; ++g) {
      const int b = group_begin_(g), e = group_begin_(g + 1);
      const int cb = channel_begin_(g), ce = channel_begin_(g + 1);
      const auto posterior = [&](auto size) {
        PosteriorOfGroup<decltype(size)::value>(P_p_, PCt_p_, T_p_, order_, b, e, cb, ce, informed,
                                                next_p_, full);
      };
      WithGroupSize(e - b, posterior);
    }
    for (int s = 0; s < nb; ++s) {
      const int i = problem_.bounded_states[s];
      delta_x_(s, k) = sd(full(i, i));
    }
    Sig_p_.swap(next_p_);
  }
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
  const auto sd = [chi2](double variance) { return std::sqrt(chi2 * std::max(0.0, variance)); };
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
        if (!groups_valid_ || SensorPatternChanged(C, sensor_noise)) Regroup(C, sensor_noise);
        if (num_groups_ > 1 && KeepsToGroups(S0)) {
          state_groups_ = num_groups_;
          PropagateInGroups(C, sensor_noise);
          break;
        }
      }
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
