// The dual method in the range space of H (see DenseQpSolver, "Range-space iterations").
//
// On the active set W (signed normals n_i, i in W, each written n_i' z >= b_i), the optimum is
// z = z0 + sum_i u_i y_i with y_i = H^-1 n_i and G_W u = d_W, where G_W = N_W' H^-1 N_W is the Gram
// matrix of the normals in the metric of H^-1 and d_i = b_i - n_i' z0. The y of every row
// (Y = H^-1 A') and of every bound (a column of H^-1) are formed once per H and A, so an entry of
// G is a lookup or one dot product, and G_W = L D L' is updated by one row per added constraint
// and by the trailing rows after a removal: O(q^2) instead of the O(n^2) of the Goldfarb-Idnani
// factorisation. This is the dual active-set method of DAQP (Arnstroem, Bemporad, Axehill 2022)
// in the variables z.
#include <algorithm>
#include <cmath>
#include <limits>

#include "epc/qp/dense_qp_solver.hpp"

namespace epc {
namespace {

// Pivots of G_W below this fraction of the new constraint's own G entry hand over to the
// Goldfarb-Idnani factorisation: the Gram matrix squares the conditioning a QR of the normals
// sees, so the range space only iterates while G_W is well conditioned.
constexpr double kMinRelativeGramPivot = 1e-10;

}  // namespace

bool DenseQpSolver::RangeSpaceApplies() const {
  return settings_.range_space && weights_ == Weights::kDual && z0_from_inverse_ && rho_ == 0.0 &&
         num_equalities_ == 0;
}

bool DenseQpSolver::RangeSpaceIsCheaper(std::span<const ActiveConstraint> warm_start) const {
  // A dual step costs about q^2 + n q here and 3 n (n - q) in the factorisation (the
  // reflection of J_2 and the step J_2 d_2): equal near q = 0.65 n. The warm start's size stands
  // for the q of this solve (closed-loop active sets move by a few constraints per step).
  return 3 * static_cast<int>(warm_start.size()) <= 2 * n_;
}

void DenseQpSolver::FormRangeSpaceDirections() {
  // y_k = H^-1 a_k for every row; a bound's is a column of H^-1 itself.
  if (m_ > 0) Y_.noalias() = H_inv_ * At_;
}

double DenseQpSolver::Gram(int a, int b) const {
  if (a >= m_ && b >= m_) return H_inv_(a - m_, b - m_);
  if (a >= m_) return Y_(a - m_, b);  // e_j' H^-1 a_b
  if (b >= m_) return Y_(b - m_, a);
  const int len = row_len_[a];
  return At_.col(a).head(len).dot(Y_.col(b).head(len));
}

double DenseQpSolver::GramRhs(int k, int sign) const {
  const double bound = sign > 0 ? lo_[k] : up_[k];
  return sign * (bound - RowDot(k, z0_));
}

bool DenseQpSolver::AppendGram(int k, int sign, double multiplier) {
  const int q = q_;
  // Row q of L D L' (L unit lower triangular): L w = g for g_i = G(q, i), i < q, by columns of L
  // (contiguous), then L(q, i) = w_i / D_i and the pivot G(q, q) - sum_i w_i L(q, i).
  for (int i = 0; i < q; ++i) lg_w_[i] = sign * sign_[i] * Gram(k, active_[i]);
  for (int t = 0; t + 1 < q; ++t) {
    const double w = lg_w_[t];
    if (w == 0.0) continue;
    for (int i = t + 1; i < q; ++i) lg_w_[i] -= Lg_(i, t) * w;
  }
  const double own = Gram(k, k);
  double pivot = own;
  for (int i = 0; i < q; ++i) {
    const double l = lg_w_[i] / Dg_[i];
    Lg_(q, i) = l;
    pivot -= lg_w_[i] * l;
  }
  if (!(pivot > kMinRelativeGramPivot * own)) return false;
  Dg_[q] = pivot;
  active_[q] = k;
  sign_[q] = static_cast<signed char>(sign);
  state_[k] = static_cast<signed char>(sign);
  dW_[q] = GramRhs(k, sign);
  u_[q] = multiplier;
  ++q_;
  return true;
}

void DenseQpSolver::RemoveGram(int pos) {
  const int q = q_;
  state_[active_[pos]] = 0;
  // Without row and column pos, G_W's trailing block is L22 D2 L22' + d_pos w w' with w the
  // column of L below pivot pos: the rows after pos move up, the columns after pos left, and
  // the trailing factor takes the rank-one update (Gill, Golub, Murray and Saunders 1974,
  // method C1): O(q^2) where factorising the trailing rows afresh would cost O(q^3).
  double alpha = Dg_[pos];
  for (int r = pos + 1; r < q; ++r) lg_w_[r - 1] = Lg_(r, pos);
  for (int c = 0; c < q; ++c) {  // by columns (contiguous); column c - 1 is done when c is read
    if (c < pos) {
      for (int r = pos + 1; r < q; ++r) Lg_(r - 1, c) = Lg_(r, c);
    } else if (c > pos) {
      for (int r = c + 1; r < q; ++r) Lg_(r - 1, c - 1) = Lg_(r, c);
    }
  }
  for (int i = pos; i + 1 < q; ++i) {
    active_[i] = active_[i + 1];
    sign_[i] = sign_[i + 1];
    u_[i] = u_[i + 1];
    dW_[i] = dW_[i + 1];
    Dg_[i] = Dg_[i + 1];
  }
  --q_;
  for (int j = pos; j < q_; ++j) {
    const double p = lg_w_[j];
    const double d = Dg_[j] + alpha * p * p;
    const double beta = p * alpha / d;
    alpha *= Dg_[j] / d;
    Dg_[j] = d;
    for (int r = j + 1; r < q_; ++r) {
      lg_w_[r] -= p * Lg_(r, j);
      Lg_(r, j) += beta * lg_w_[r];
    }
  }
}

void DenseQpSolver::SolveGram(Eigen::Ref<Eigen::VectorXd> v) const {
  const int q = static_cast<int>(v.size());
  for (int t = 0; t + 1 < q; ++t) {  // L x = v by columns of L (contiguous)
    const double x = v[t];
    if (x == 0.0) continue;
    for (int r = t + 1; r < q; ++r) v[r] -= Lg_(r, t) * x;
  }
  for (int r = 0; r < q; ++r) v[r] /= Dg_[r];
  for (int r = q - 2; r >= 0; --r) {
    double x = v[r];
    for (int t = r + 1; t < q; ++t) x -= Lg_(t, r) * v[t];
    v[r] = x;
  }
}

void DenseQpSolver::PrimalFromMultipliers() {
  z_ = z0_;
  for (int i = 0; i < q_; ++i) {
    const double coefficient = sign_[i] * u_[i];
    if (coefficient == 0.0) continue;
    const int k = active_[i];
    if (k < m_) {
      z_.noalias() += coefficient * Y_.col(k);
    } else {
      z_.noalias() += coefficient * H_inv_.col(k - m_);
    }
  }
}

DenseQpSolver::IterationOutcome DenseQpSolver::RunRangeSpace(
    const VectorRef& h, std::span<const ActiveConstraint> warm_start, bool keep, double start) {
  ComputeUnconstrainedOptimum(h);
  q_eq_ = 0;
  // The last solve's W and G_W = L D L' (same H and A), edited to the warm start; else empty.
  if (keep) {
    EditKept(warm_start, KeptFactor::kGram);
  } else {
    q_ = 0;
  }
  // The warm start's independent constraints, then the largest dual-feasible subset (the most
  // negative multiplier removed one at a time), as RunDualMethod does.
  for (const ActiveConstraint& c : warm_start) {
    const int sign = WarmSign(c);
    if (sign == 0 || state_[c.index] != 0) continue;
    if (q_ == n_) break;
    AppendGram(c.index, sign, 0.0);  // a dependent one is skipped
  }
  while (q_ > 0) {
    auto target = lam_.head(q_);
    target = dW_.head(q_);
    SolveGram(target);
    int worst = -1;
    double worst_u = -settings_.dual_tolerance;
    for (int i = 0; i < q_; ++i) {
      if (target[i] < worst_u) {
        worst_u = target[i];
        worst = i;
      }
    }
    if (worst < 0) {
      u_.head(q_) = target.cwiseMax(0.0);
      break;
    }
    RemoveGram(worst);
    ++result_.iterations;
  }
  PrimalFromMultipliers();
  z_prev_ = z_;
  for (;;) {
    ComputeAz();
    int p_sign = 0;
    const int p = MostViolated(&p_sign);
    if (p < 0) return IterationOutcome::kSolved;
    // p dependent on W (n_p = N_W r, G_W r = N_W' H^-1 n_p): the dual moves along
    // (u_W - t r, u_p + t) without moving z until the first multiplier of W reaches zero; that
    // constraint leaves and p is tried again. No multiplier blocking proves infeasibility, which
    // the factorisation certifies.
    double u_p = 0.0;
    while (q_ == n_ || !AppendGram(p, p_sign, u_p)) {
      if (q_ == 0) return IterationOutcome::kHandOver;
      if (result_.iterations >= settings_.max_iterations) {
        return IterationOutcome::kIterationLimit;
      }
      ++result_.iterations;
      auto r = lam_.head(q_);
      for (int i = 0; i < q_; ++i) r[i] = p_sign * sign_[i] * Gram(p, active_[i]);
      SolveGram(r);
      double t = std::numeric_limits<double>::infinity();
      int drop = -1;
      for (int i = 0; i < q_; ++i) {
        if (r[i] > 0.0 && u_[i] / r[i] < t) {
          t = u_[i] / r[i];
          drop = i;
        }
      }
      if (drop < 0) return IterationOutcome::kHandOver;
      u_.head(q_) -= t * r;
      u_[drop] = 0.0;
      u_p += t;
      RemoveGram(drop);
    }
    int p_pos = q_ - 1;  // p's position in W (moves up when a constraint before it leaves)
    // Dual steps from u (u_p = 0) toward the optimum on W: a multiplier that would turn
    // negative first leaves W (partial step); otherwise the full step makes p active.
    for (;;) {
      if (const auto limit = LimitReached(start)) return AsOutcome(*limit);
      ++result_.iterations;
      const int q = q_;
      auto target = lam_.head(q);
      target = dW_.head(q);
      SolveGram(target);
      double t = 1.0;
      int drop = -1;
      for (int i = 0; i < q; ++i) {
        if (target[i] < 0.0) {
          const double ratio = u_[i] / (u_[i] - target[i]);
          if (ratio < t) {
            t = ratio;
            drop = i;
          }
        }
      }
      if (drop == p_pos || !std::isfinite(t)) return IterationOutcome::kHandOver;
      u_.head(q) += t * (target - u_.head(q));
      if (drop < 0) break;
      RemoveGram(drop);
      if (drop < p_pos) --p_pos;
    }
    z_prev_ = z_;
    PrimalFromMultipliers();
  }
}

}  // namespace epc
