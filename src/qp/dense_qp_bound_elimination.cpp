// The dual method on the free variables (see DenseQpSolver, "Bound elimination").
//
// When every constraint is a simple bound, the active set W fixes the variables B at their
// bounds and the optimum on W is z_F = -H_FF^-1 (h_F + H_FB z_B) over the free ones F. The
// factorisation is J_F (f x f) with J_F' H_FF J_F = I: it is the Goldfarb-Idnani J_2 (the rows of
// J_2 at B vanish) without J_1 and R, whose q^2 entries only carry the multipliers; a bound's
// multiplier is read off the gradient instead, u_i = sign_i (H z + h)_j. A bound joining W is one
// reflection of J_F that gathers the variable's row into one column, which then leaves with the
// row (O(f^2)); a bound leaving W adds the variable's direction H-orthogonalised against J_F
// (O(f^2)). A dual step costs O(f^2 + q f) where the factorisation costs O(n (n - q) + q^2).
// Rows of A may be present; the first one that is violated ends the elimination, and the
// factorisation continues from the bounds of W.
#define EIGEN_RUNTIME_NO_MALLOC

#include <algorithm>
#include <cmath>
#include <limits>

#include "epc/core/check.hpp"
#include "epc/qp/dense_qp_solver.hpp"

namespace epc {
namespace {

// A Cholesky pivot of H_FF below this times its diagonal entry hands the solve over.
constexpr double kMinFreePivot = 1e-14;
// A released variable whose H-orthogonal part, squared, is below this fraction of H_jj has lost
// its direction to cancellation (H_jj - |J_F' H_Fj|^2): the factorisation takes over.
constexpr double kMinReleasedPivot = 1e-10;

}  // namespace

bool DenseQpSolver::BoundEliminationApplies(std::span<const ActiveConstraint> warm_start) const {
  if (!settings_.eliminate_bounds || rho_ != 0.0 || num_equalities_ != 0) return false;
  for (const ActiveConstraint& c : warm_start) {
    if (c.index < m_ && WarmSign(c) != 0) return false;  // a row to start from
  }
  return true;
}

bool DenseQpSolver::FactorizeFreeBlock() {
  f_ = 0;
  for (int j = 0; j < n_; ++j) {
    if (state_[m_ + j] == 0) {
      free_pos_[j] = f_;
      free_[f_++] = j;
    } else {
      free_pos_[j] = -1;
    }
  }
  const int f = f_;
  if (f == n_) {
    Jf_ = J0_;  // L^-T of H itself
    return true;
  }
  // Lower Cholesky factor of H_FF in place, then its inverse in place (column by column: entry
  // (i, c) of L^-1 needs L's row i from column c on and L^-1's column c above i), then J_F = L^-T.
  auto L = Jf_.topLeftCorner(f, f);
  for (int c = 0; c < f; ++c) {
    for (int r = c; r < f; ++r) {
      double a = H_(free_[r], free_[c]);
      for (int t = 0; t < c; ++t) a -= L(r, t) * L(c, t);
      if (r == c) {
        if (!(a > kMinFreePivot * H_(free_[c], free_[c]))) return false;
        L(c, c) = std::sqrt(a);
      } else {
        L(r, c) = a / L(c, c);
      }
    }
  }
  for (int c = 0; c < f; ++c) {
    L(c, c) = 1.0 / L(c, c);
    for (int i = c + 1; i < f; ++i) {
      double a = 0.0;
      for (int t = c; t < i; ++t) a += L(i, t) * L(t, c);
      L(i, c) = -a / L(i, i);
    }
  }
  for (int c = 0; c < f; ++c) {
    for (int r = c + 1; r < f; ++r) {
      L(c, r) = L(r, c);
      L(r, c) = 0.0;
    }
  }
  return true;
}

bool DenseQpSolver::EliminateBound(int k, int sign, double multiplier) {
  const int j = k - m_;
  const int row = free_pos_[j];
  const int f = f_;
  EPC_ASSERT(row >= 0 && row < f);
  auto J = Jf_.topLeftCorner(f, f);
  auto d = d_.head(f);
  d = J.row(row).transpose();
  const double alpha = d.norm();
  if (!(alpha > 0.0) || !std::isfinite(alpha)) return false;
  if (f > 1 && d.head(f - 1).cwiseAbs().maxCoeff() > 0.0) {
    // P = I - beta v v', v = d + sigma alpha e_last, maps d to -sigma alpha e_last: after
    // J <- J P, row `row` is zero but in the last column, which leaves with it.
    const double last = d[f - 1];
    const double sigma = last >= 0.0 ? alpha : -alpha;
    const double beta = 1.0 / (alpha * (alpha + std::abs(last)));
    d[f - 1] += sigma;  // d is now v
    auto w = hw_.head(f);
    w.noalias() = J * d;
    J.noalias() -= (beta * w) * d.transpose();
  }
  // Row `row` and the last column leave: the last row takes the place of `row`.
  const int last_row = f - 1;
  if (row != last_row) {
    Jf_.row(row).head(f - 1) = Jf_.row(last_row).head(f - 1);
    free_[row] = free_[last_row];
    free_pos_[free_[row]] = row;
  }
  free_pos_[j] = -1;
  --f_;
  active_[q_] = k;
  sign_[q_] = static_cast<signed char>(sign);
  u_[q_] = multiplier;
  state_[k] = static_cast<signed char>(sign);
  ++q_;
  return true;
}

bool DenseQpSolver::ReleaseBound(int pos) {
  const int k = active_[pos];
  const int j = k - m_;
  state_[k] = 0;
  for (int i = pos; i + 1 < q_; ++i) {
    active_[i] = active_[i + 1];
    sign_[i] = sign_[i + 1];
    u_[i] = u_[i + 1];
  }
  --q_;
  // The new column c = (e_j - J_F J_F' H_Fj) / s is H-orthogonal to J_F (whose row j is zero),
  // and c' H c = 1 for s^2 = H_jj - |J_F' H_Fj|^2.
  const int f = f_;
  auto J = Jf_.topLeftCorner(f, f);
  auto coupling = hw_.head(f);
  for (int r = 0; r < f; ++r) coupling[r] = H_(free_[r], j);
  auto w = w_.head(f);
  w.noalias() = J.transpose() * coupling;
  const double own = H_(j, j);
  const double s2 = own - w.squaredNorm();
  if (!(s2 > kMinReleasedPivot * own)) return false;
  const double inv_s = 1.0 / std::sqrt(s2);
  Jf_.col(f).head(f).noalias() = J * w;
  Jf_.col(f).head(f) *= -inv_s;
  Jf_.row(f).head(f).setZero();
  Jf_(f, f) = inv_s;
  free_[f] = j;
  free_pos_[j] = f;
  ++f_;
  return true;
}

void DenseQpSolver::FreeOptimum(const VectorRef& h) {
  const int f = f_;
  auto c = hw_.head(f);  // h_F + H_FB z_B
  for (int r = 0; r < f; ++r) c[r] = h[free_[r]];
  for (int i = 0; i < q_; ++i) {
    const int k = active_[i];
    const int b = k - m_;
    const double bound = sign_[i] > 0 ? lo_[k] : up_[k];
    z_[b] = bound;
    if (bound == 0.0) continue;
    const double* column = H_.col(b).data();  // H_Fb, H symmetric
    for (int r = 0; r < f; ++r) c[r] += column[free_[r]] * bound;
  }
  auto J = Jf_.topLeftCorner(f, f);
  auto t = w_.head(f);
  t.noalias() = J.transpose() * c;
  auto zf = lam_.head(f);
  zf.noalias() = J * t;
  for (int r = 0; r < f; ++r) z_[free_[r]] = -zf[r];
}

void DenseQpSolver::BoundMultipliers(const VectorRef& h) {
  // One product with all of H (q is most of n here), which the final check then reuses.
  hz_.noalias() = H_ * z_;
  for (int i = 0; i < q_; ++i) {
    const int b = active_[i] - m_;
    u_[i] = sign_[i] * (hz_[b] + h[b]);
  }
}

DenseQpSolver::IterationOutcome DenseQpSolver::RunBoundElimination(
    const VectorRef& h, std::span<const ActiveConstraint> warm_start, bool keep, double start) {
  q_eq_ = 0;
  z0_of_h_ = false;  // z0_ is not formed here: the final check's unconstrained bound is not for z_
  if (keep) {
    // The last solve's W and J_F (same H), edited to the warm start as EditKept edits the
    // factorisation: the bounds it no longer holds are released, the new ones eliminated.
    for (const ActiveConstraint& c : warm_start) {
      const int sign = WarmSign(c);
      if (sign != 0 && want_[c.index] == 0) want_[c.index] = static_cast<signed char>(sign);
    }
    bool lost = false;
    for (int i = q_ - 1; i >= 0 && !lost; --i) {
      const int k = active_[i];
      if (want_[k] == sign_[i]) {
        state_[k] = sign_[i];
      } else {
        lost = !ReleaseBound(i);
      }
    }
    for (const ActiveConstraint& c : warm_start) {
      if (c.index >= 0 && c.index < m_ + n_) want_[c.index] = 0;
    }
    if (lost) return IterationOutcome::kHandOver;
    for (const ActiveConstraint& c : warm_start) {
      const int sign = WarmSign(c);
      if (sign == 0 || state_[c.index] != 0) continue;
      if (!EliminateBound(c.index, sign, 0.0)) return IterationOutcome::kHandOver;
    }
  } else {
    q_ = 0;
    for (const ActiveConstraint& c : warm_start) {
      const int sign = WarmSign(c);
      if (sign == 0 || state_[c.index] != 0) continue;
      active_[q_] = c.index;
      sign_[q_] = static_cast<signed char>(sign);
      u_[q_] = 0.0;
      state_[c.index] = static_cast<signed char>(sign);
      ++q_;
    }
    if (!FactorizeFreeBlock()) return IterationOutcome::kHandOver;
  }
  // The largest dual-feasible subset of the warm start, the most negative multiplier released
  // one at a time, as RunDualMethod does.
  for (;;) {
    FreeOptimum(h);
    BoundMultipliers(h);
    int worst = -1;
    double worst_u = -settings_.dual_tolerance;
    for (int i = 0; i < q_; ++i) {
      if (u_[i] < worst_u) {
        worst_u = u_[i];
        worst = i;
      }
    }
    if (worst < 0) break;
    if (!ReleaseBound(worst)) return IterationOutcome::kHandOver;
    ++result_.iterations;
  }
  for (int i = 0; i < q_; ++i) u_[i] = std::max(u_[i], 0.0);
  z_prev_ = z_;
  bool stepped = false;  // z moved since the multipliers were read off H z + h
  for (;;) {
    if (constrained_rows_ > 0) ComputeAz();
    int p_sign = 0;
    const int p = MostViolated(&p_sign);
    if (p >= 0 && p < m_) {
      // A row joins W: the factorisation continues from the bounds found so far.
      CopyActiveInequalities();
      return IterationOutcome::kRowNeeded;
    }
    if (p < 0) {
      // The multipliers at the final z, exact for it where the dual steps accumulated rounding.
      if (stepped) {
        BoundMultipliers(h);
        for (int i = 0; i < q_; ++i) u_[i] = std::max(u_[i], 0.0);
      }
      hz_of_z_ = true;
      return IterationOutcome::kSolved;
    }
    const int j = p - m_;
    const double bound = p_sign > 0 ? lo_[p] : up_[p];
    double u_p = 0.0;
    stepped = true;
    // Goldfarb-Idnani's steps with s = J_F J_F' n_p (primal) and r_i = -sign_i (H s)_{b_i}
    // (dual, from H s = n_p - N_W r): a full step makes p active, a partial one releases the
    // first bound whose multiplier reaches zero and tries p again.
    for (;;) {
      if (const auto limit = LimitReached(start)) return AsOutcome(*limit);
      ++result_.iterations;
      const int f = f_;
      const int q = q_;
      auto J = Jf_.topLeftCorner(f, f);
      auto d = d_.head(f);
      d = J.row(free_pos_[j]).transpose();
      auto s = z_step_.head(f);
      s.noalias() = J * d;
      if (p_sign < 0) s = -s;
      const double d2 = d.squaredNorm();
      double t1 = std::numeric_limits<double>::infinity();
      int drop = -1;
      for (int i = 0; i < q; ++i) {
        const double* column = H_.col(active_[i] - m_).data();
        double hs = 0.0;
        for (int r = 0; r < f; ++r) hs += column[free_[r]] * s[r];
        r_[i] = -sign_[i] * hs;
        if (r_[i] > 0.0 && u_[i] / r_[i] < t1) {
          t1 = u_[i] / r_[i];
          drop = i;
        }
      }
      const double t2 = -p_sign * (z_[j] - bound) / d2;
      if (!std::isfinite(t2)) return IterationOutcome::kHandOver;
      const double t = std::min(t1, t2);
      z_prev_ = z_;
      for (int r = 0; r < f; ++r) z_[free_[r]] += t * s[r];
      u_.head(q) -= t * r_.head(q);
      if (t2 <= t1) {
        if (!EliminateBound(p, p_sign, u_p + t2)) return IterationOutcome::kHandOver;
        break;
      }
      u_[drop] = 0.0;
      u_p += t1;
      if (!ReleaseBound(drop)) return IterationOutcome::kHandOver;
    }
    FreeOptimum(h);  // z on the new W, exact where the steps accumulated rounding
  }
}

}  // namespace epc
