#include "epc/controllers/epc/kkt_query.hpp"

#include <algorithm>
#include <cmath>

#include "epc/core/check.hpp"
#include "epc/core/column_kernels.hpp"
#include "epc/core/failsafe_eigen.hpp"

namespace epc {
namespace {

// In-place lower Cholesky of the leading k x k block of M (only the lower triangle is read).
// A pivot d_j with d_j < tol^2 M_jj means row j is within a sine of tol of the span of the rows
// before it (in the metric M is the Gram matrix of): the rows are treated as dependent.
bool SmallCholesky(Eigen::MatrixXd* M, int k, double tol) {
  Eigen::MatrixXd& L = *M;
  const double tol2 = tol * tol;
  for (int j = 0; j < k; ++j) {
    const double mjj = L(j, j);
    double d = mjj;
    for (int p = 0; p < j; ++p) d -= L(j, p) * L(j, p);
    if (!(d > tol2 * mjj) || !(mjj > 0.0)) return false;
    const double ljj = std::sqrt(d);
    L(j, j) = ljj;
    for (int i = j + 1; i < k; ++i) {
      double x = L(i, j);
      for (int p = 0; p < j; ++p) x -= L(i, p) * L(j, p);
      L(i, j) = x / ljj;
    }
  }
  return true;
}

// x <- (L L')^-1 x for the leading k x k lower factor L.
void SmallCholeskySolve(const Eigen::MatrixXd& L, int k, double* x) {
  for (int i = 0; i < k; ++i) {
    double s = x[i];
    for (int p = 0; p < i; ++p) s -= L(i, p) * x[p];
    x[i] = s / L(i, i);
  }
  for (int i = k - 1; i >= 0; --i) {
    double s = x[i];
    for (int p = i + 1; p < k; ++p) s -= L(p, i) * x[p];
    x[i] = s / L(i, i);
  }
}

}  // namespace

void KktQuerySettings::Validate() const {
  EPC_CHECK(std::isfinite(primal_tolerance) && primal_tolerance > 0.0,
            "KktQuerySettings.primal_tolerance must be finite and > 0, got " << primal_tolerance);
  EPC_CHECK(std::isfinite(dual_tolerance) && dual_tolerance > 0.0,
            "KktQuerySettings.dual_tolerance must be finite and > 0, got " << dual_tolerance);
  EPC_CHECK(
      std::isfinite(dependency_tolerance) && dependency_tolerance > 0.0 &&
          dependency_tolerance < 1.0,
      "KktQuerySettings.dependency_tolerance must be in (0, 1), got " << dependency_tolerance);
  EPC_CHECK(check_block_rows >= 1,
            "KktQuerySettings.check_block_rows must be >= 1, got " << check_block_rows);
}

void ToOneSidedRows(std::span<const ActiveConstraint> active_set, const ConstraintLayout& layout,
                    std::vector<int>* rows) {
  rows->clear();
  for (const ActiveConstraint& c : active_set) {
    // DenseQpSolver numbers rows of S B first, then the bounds on u: the pair index.
    rows->push_back(layout.RowOf(c.index, c.upper));
  }
  std::sort(rows->begin(), rows->end());
}

bool ComputeKktLaw(const Eigen::LLT<Eigen::MatrixXd>& llt, const Eigen::MatrixXd& SB,
                   double dependency_tolerance, ExperienceElement* element) {
  ExperienceElement& e = *element;
  const int nv = static_cast<int>(llt.rows());
  const int ns = static_cast<int>(SB.rows());
  const int np = ns + nv;
  const int k = e.size();
  if (k == 0) {
    // The empty active set: no multipliers, every pair inactive, the law is the unconstrained
    // optimum. Handled apart because blocks and rows of zero-column matrices are pointer
    // arithmetic on their null data (undefined behaviour, reported by clang's UBSan).
    e.Minv.resize(0, 0);
    e.inactive.resize(static_cast<std::size_t>(np));
    for (int p = 0; p < np; ++p) e.inactive[static_cast<std::size_t>(p)] = p;
    e.R.resize(np, 0);
    e.last_violated = -1;
    e.last_dual = -1;
    return true;
  }
  // X = H^-1 Gamma_a', P = G X with G = [SB; I].
  Eigen::MatrixXd X = Eigen::MatrixXd::Zero(nv, k);
  for (int i = 0; i < k; ++i) {
    const int p = e.pair[i];
    if (p < ns) {
      X.col(i) = e.sign[i] * SB.row(p).transpose();
    } else {
      X(p - ns, i) = e.sign[i];
    }
  }
  // An empty active set has zero columns: Eigen's triangular solve would bind a reference to
  // their null data (undefined behaviour), so skip the empty products.
  if (k > 0) llt.solveInPlace(X);
  Eigen::MatrixXd P(np, k);
  if (k > 0) P.topRows(ns).noalias() = SB * X;
  P.bottomRows(nv) = X;
  // M_aa = Gamma_a X: the signed rows of P at the active pairs.
  Eigen::MatrixXd M(k, k);
  for (int i = 0; i < k; ++i) M.row(i) = e.sign[i] * P.row(e.pair[i]);
  Eigen::MatrixXd L = 0.5 * (M + M.transpose());
  if (!SmallCholesky(&L, k, dependency_tolerance)) return false;
  // The law is built apart and swapped into the element at the end, so that a failed allocation
  // (std::bad_alloc) leaves the element's old law intact (core/failsafe_eigen.hpp).
  Eigen::MatrixXd Minv = Eigen::MatrixXd::Identity(k, k);
  for (int j = 0; j < k; ++j) SmallCholeskySolve(L, k, Minv.col(j).data());
  M = 0.5 * (Minv + Minv.transpose());  // M (k x k) is free again: no reallocation
  std::vector<char> active(static_cast<std::size_t>(np), 0);
  for (int p : e.pair) active[static_cast<std::size_t>(p)] = 1;
  std::vector<int> inactive;
  inactive.reserve(static_cast<std::size_t>(np));
  for (int p = 0; p < np; ++p) {
    if (!active[static_cast<std::size_t>(p)]) inactive.push_back(p);
  }
  const int ni = static_cast<int>(inactive.size());
  Eigen::MatrixXd P_in(ni, k);
  for (int i = 0; i < ni; ++i) P_in.row(i) = P.row(inactive[i]);
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(ni, k);
  if (k > 0 && ni > 0) R.noalias() = P_in * M;
  e.Minv.swap(M);
  e.inactive.swap(inactive);
  e.R.swap(R);
  e.last_violated = -1;
  e.last_dual = -1;
  return true;
}

namespace {
ConstraintLayout CheckedLayout(const ConstraintLayout& layout) {
  EPC_CHECK(layout.num_variables >= 1 && layout.num_state_rows >= 0,
            "KktQuery: layout needs num_variables >= 1 and num_state_rows >= 0");
  return layout;
}
}  // namespace

// The factorization starts at its final size: computing it again at another size would reallocate
// it in place, which a failed allocation turns into a dangling pointer (core/failsafe_eigen.hpp).
// Every other member is sized once from empty, which a failure leaves empty.
KktQuery::KktQuery(ConstraintLayout layout, KktQuerySettings settings)
    : layout_(CheckedLayout(layout)),
      settings_((settings.Validate(), settings)),
      ns_(layout.num_state_rows),
      nv_(layout.num_variables),
      np_(ns_ + nv_),
      llt_(Eigen::MatrixXd::Identity(nv_, nv_)) {
  Hinv_.setZero(nv_, nv_);
  SB_.setZero(ns_, nv_);
  threshold_.setZero(np_);
  W_.setZero(nv_, np_);
  w_version_.assign(static_cast<std::size_t>(np_), -1);
  u0_.setZero(nv_);
  y0_.setZero(np_);
  lo_.setZero(np_);
  hi_.setZero(np_);
  lo_tol_.setZero(np_);
  hi_tol_.setZero(np_);
  Wa_.setZero(nv_, nv_);
  Maa_.setZero(nv_, nv_);
  s_.setZero(nv_);
  lam_.setZero(nv_);
  v_.setZero(nv_);
  w_.setZero(nv_);
  t_.setZero(np_);
  y_.setZero(np_);
  u_.setZero(nv_);
}

bool KktQuery::SetStructure(const CondensedQp& qp) {
  CheckSize(qp.H, nv_, nv_, "KktQuery::SetStructure: qp.H");
  CheckSize(qp.SB, ns_, nv_, "KktQuery::SetStructure: qp.SB");
  ++version_;
  offsets_on_structure_ = 0;
  hinv_valid_ = false;
  SB_ = qp.SB;
  llt_.compute(qp.H);
  structure_ok_ = llt_.info() == Eigen::Success && qp.H.allFinite() && SB_.allFinite();
  threshold_.head(ns_) = settings_.primal_tolerance * SB_.rowwise().norm();
  threshold_.tail(nv_).setConstant(settings_.primal_tolerance);
  dual_threshold_ = -settings_.dual_tolerance * (1.0 + qp.H.diagonal().cwiseAbs().maxCoeff());
  return structure_ok_;
}

void KktQuery::SetOffsets(const CondensedQp& qp) {
  EPC_ASSERT(qp.h.size() == nv_);
  if (!structure_ok_) return;
  if (++offsets_on_structure_ == 2 && !hinv_valid_) {
    // The structure has survived a step: an explicit inverse makes u0 one matrix-vector product.
    Hinv_.setIdentity();
    llt_.solveInPlace(Hinv_);
    hinv_valid_ = true;
  }
  if (hinv_valid_) {
    u0_ = -qp.h;
    ColumnsTimes(Hinv_.data(), nv_, nv_, nv_, u0_.data(), w_.data());
    u0_ = w_;
  } else {
    u0_ = -qp.h;
    llt_.solveInPlace(u0_);
  }
  ColumnsTimes(SB_.data(), ns_, ns_, nv_, u0_.data(), y0_.data());
  y0_.tail(nv_) = u0_;
  lo_.head(ns_) = qp.state_lower;
  lo_.tail(nv_) = qp.input_lower;
  hi_.head(ns_) = qp.state_upper;
  hi_.tail(nv_) = qp.input_upper;
  lo_tol_ = lo_ - threshold_;
  hi_tol_ = hi_ + threshold_;
}

void KktQuery::SetConstraintValues(const Eigen::Ref<const Eigen::VectorXd>& y0) {
  EPC_ASSERT(y0.size() == np_);
  if (!structure_ok_) return;
  ++offsets_on_structure_;
  y0_ = y0;
  u0_ = y0.tail(nv_);
}

void KktQuery::SetConstraintBounds(const Eigen::Ref<const Eigen::VectorXd>& lower,
                                   const Eigen::Ref<const Eigen::VectorXd>& upper) {
  EPC_ASSERT(lower.size() == np_ && upper.size() == np_);
  lo_ = lower;
  hi_ = upper;
  lo_tol_ = lo_ - threshold_;
  hi_tol_ = hi_ + threshold_;
}

const double* KktQuery::WColumn(int pair) {
  if (w_version_[pair] != version_) {
    auto col = W_.col(pair);
    if (pair < ns_) {
      col = SB_.row(pair).transpose();
      llt_.matrixL().solveInPlace(col);
    } else {
      // L^-1 e_j is zero above j.
      const int j = pair - ns_;
      col.head(j).setZero();
      col.tail(nv_ - j).setZero();
      col(j) = 1.0;
      auto tail = col.tail(nv_ - j);
      llt_.matrixLLT()
          .bottomRightCorner(nv_ - j, nv_ - j)
          .triangularView<Eigen::Lower>()
          .solveInPlace(tail);
    }
    w_version_[pair] = version_;
  }
  return W_.col(pair).data();
}

int KktQuery::FirstViolation(const Eigen::VectorXd& y, int begin, int end) const {
  const int len = end - begin;
  if (len <= 0) return -1;
  const auto ys = y.segment(begin, len).array();
  if (((ys > hi_tol_.segment(begin, len).array()) || (ys < lo_tol_.segment(begin, len).array()))
          .any()) {
    for (int p = begin; p < end; ++p) {
      if (y[p] > hi_tol_[p] || y[p] < lo_tol_[p]) return p;
    }
  }
  return -1;
}

bool KktQuery::EvaluateUnconstrained() {
  if (FirstViolation(y0_, 0, np_) >= 0) return false;
  u_ = u0_;
  return true;
}

bool KktQuery::Evaluate(ExperienceElement* element, bool use_law, KktPath* path, bool* dependent) {
  ExperienceElement& e = *element;
  const int k = e.size();
  const bool law = use_law && e.law_version == version_;
  if (path) *path = law ? KktPath::kPrecomputed : KktPath::kSetup;
  if (dependent) *dependent = false;
  if (!structure_ok_) return false;
  if (k == 0) return EvaluateUnconstrained();

  // s = gamma_a - Gamma_a u0 (slack of the unconstrained optimum on the active rows).
  for (int i = 0; i < k; ++i) {
    const int p = e.pair[i];
    s_[i] = e.sign[i] > 0.0 ? hi_[p] - y0_[p] : y0_[p] - lo_[p];
  }
  const int block = settings_.check_block_rows;
  if (law) {
    // What rejected the element last time first (one row each), then lambda_a = -Minv s block by
    // block, then y_in = y0_in + R s on the inactive pairs (the active ones sit on their bounds).
    const double* s = s_.data();
    const double q_max = -dual_threshold_;  // lambda_i < threshold  <=>  (Minv s)_i > q_max
    const double* Minv = e.Minv.data();
    const int ni = static_cast<int>(e.inactive.size());
    const int* inactive = e.inactive.data();
    const double* R = e.R.data();
    const Eigen::Index ld = e.R.rows();
    const double* y0 = y0_.data();
    const double* hi = hi_tol_.data();
    const double* lo = lo_tol_.data();
    if (e.last_dual >= 0 && e.Minv.col(e.last_dual).dot(s_.head(k)) > q_max) return false;
    if (e.last_violated >= 0) {
      const int p = inactive[e.last_violated];
      const double y = y0[p] + e.R.row(e.last_violated).dot(s_.head(k));
      if (y > hi[p] || y < lo[p]) return false;
    }
    double* q = lam_.data();
    for (int r0 = 0; r0 < k; r0 += block) {
      const int len = std::min(block, k - r0);
      ColumnsTimes(Minv + r0, k, len, k, s, q + r0);
      for (int i = r0; i < r0 + len; ++i) {
        if (q[i] > q_max) {
          e.last_dual = i;
          return false;
        }
      }
    }
    // y_in = y0_in + R s on the inactive pairs (the active ones sit on their bounds).
    double* t = t_.data();
    for (int r0 = 0; r0 < ni; r0 += block) {
      const int len = std::min(block, ni - r0);
      ColumnsTimes(R + r0, ld, len, k, s, t + r0);
      bool bad = false;
      for (int i = r0; i < r0 + len; ++i) {
        const int p = inactive[i];
        const double y = y0[p] + t[i];
        bad |= (y > hi[p]) | (y < lo[p]);
      }
      if (bad) {
        for (int i = r0; i < r0 + len; ++i) {
          const int p = inactive[i];
          const double y = y0[p] + t[i];
          if (y > hi[p] || y < lo[p]) {
            e.last_violated = i;
            break;
          }
        }
        return false;
      }
    }
    lam_.head(k) = -lam_.head(k);
    for (int i = 0; i < ni; ++i) {
      const int p = inactive[i];
      if (p >= ns_) u_[p - ns_] = y0[p] + t[i];
    }
    for (int i = 0; i < k; ++i) {
      const int p = e.pair[i];
      if (p >= ns_) u_[p - ns_] = e.sign[i] > 0.0 ? hi_[p] : lo_[p];
    }
    return true;
  }
  // lambda_a = -M_aa^-1 s with M_aa = W_a' W_a from the cached columns.
  for (int i = 0; i < k; ++i) {
    const double* w = WColumn(e.pair[i]);
    Wa_.col(i) = e.sign[i] * Eigen::Map<const Eigen::VectorXd>(w, nv_);
  }
  Maa_.topLeftCorner(k, k).noalias() = Wa_.leftCols(k).transpose() * Wa_.leftCols(k);
  if (!SmallCholesky(&Maa_, k, settings_.dependency_tolerance)) {
    if (dependent) *dependent = true;
    return false;
  }
  lam_.head(k) = -s_.head(k);
  SmallCholeskySolve(Maa_, k, lam_.data());
  if (!(lam_.head(k).minCoeff() >= dual_threshold_)) return false;

  // w = L^-T W_a lambda_a = H^-1 Gamma_a' lambda_a; y = y0 - G w, the last violated pair first.
  const int last = e.last_violated_pair;
  w_.noalias() = Wa_.leftCols(k) * lam_.head(k);
  llt_.matrixU().solveInPlace(w_);
  y_.tail(nv_) = u0_ - w_;
  if (last >= ns_ && (y_[last] > hi_tol_[last] || y_[last] < lo_tol_[last])) return false;
  if (last >= 0 && last < ns_) {
    y_[last] = y0_[last] - SB_.row(last).dot(w_);
    if (y_[last] > hi_tol_[last] || y_[last] < lo_tol_[last]) return false;
  }
  int bad = FirstViolation(y_, ns_, np_);
  if (bad >= 0) {
    e.last_violated_pair = bad;
    return false;
  }
  for (int r0 = 0; r0 < ns_; r0 += block) {
    const int len = std::min(block, ns_ - r0);
    y_.segment(r0, len) = y0_.segment(r0, len);
    y_.segment(r0, len).noalias() -= SB_.middleRows(r0, len) * w_;
    bad = FirstViolation(y_, r0, r0 + len);
    if (bad >= 0) {
      e.last_violated_pair = bad;
      return false;
    }
  }
  u_ = y_.tail(nv_);
  return true;
}

int KktQuery::FindFirst(ExperienceDatabase* database, std::span<const int> order, bool use_laws,
                        KktQueryInfo* info, std::span<const int> skip) {
  KktQueryInfo local;
  KktQueryInfo& q = info ? *info : local;
  q = KktQueryInfo{};
  for (int pos = 0; pos < static_cast<int>(order.size()); ++pos) {
    const int slot = order[pos];
    if (!skip.empty() && std::find(skip.begin(), skip.end(), slot) != skip.end()) continue;
    KktPath path = KktPath::kSetup;
    bool dependent = false;
    const bool hit = Evaluate(&database->mutable_element(slot), use_laws, &path, &dependent);
    ++q.candidates;
    q.precomputed += path == KktPath::kPrecomputed;
    q.dependent += dependent;
    if (hit) {
      q.hit_position = pos;
      q.hit_slot = slot;
      return pos;
    }
  }
  return -1;
}

bool KktQuery::ComputeLaw(ExperienceElement* element) {
  element->law_version = -1;
  if (!structure_ok_) return false;
  if (!ComputeKktLaw(llt_, SB_, settings_.dependency_tolerance, element)) {
    return false;
  }
  element->law_version = version_;
  return true;
}

}  // namespace epc
