#include "epc/controllers/npe/npe_element.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <utility>

#include "epc/core/check.hpp"

namespace epc {

void NpeElement::Evaluate(const Eigen::VectorXd& x0, const Eigen::VectorXd& reference_stacked,
                          Eigen::VectorXd* u, Eigen::VectorXd* lambda_a) const {
  const Eigen::VectorXd xbar0 = x0 - x_nominal;
  u->resize(k_ff.size());
  lambda_a->resize(l_ff.size());
  EvaluateDeviation(xbar0, reference_stacked, *u, *lambda_a);
}

namespace {

// out = M1 xbar0 + M2 r + ff (3.10); with `nonzero` (`count` indices into the stacked r), only
// the columns of M2 at r's nonzero entries, the others contributing nothing.
void AffineLaw(const Eigen::MatrixXd& M1, const Eigen::MatrixXd& M2, const Eigen::VectorXd& ff,
               const Eigen::VectorXd& xbar0, const Eigen::VectorXd& r, const int* nonzero,
               int count, Eigen::Ref<Eigen::VectorXd> out) {
  out.noalias() = M1 * xbar0;
  if (nonzero == nullptr) {
    out.noalias() += M2 * r;
  } else {
    for (int i = 0; i < count; ++i) out += M2.col(nonzero[i]) * r(nonzero[i]);
  }
  out += ff;
}

}  // namespace

void NpeElement::EvaluateDeviation(const Eigen::VectorXd& xbar0,
                                   const Eigen::VectorXd& reference_stacked,
                                   Eigen::Ref<Eigen::VectorXd> u,
                                   Eigen::Ref<Eigen::VectorXd> lambda_a) const {
  AffineLaw(K1, K2, k_ff, xbar0, reference_stacked, nullptr, 0, u);
  AffineLaw(L1, L2, l_ff, xbar0, reference_stacked, nullptr, 0, lambda_a);
}

void NpeElement::EvaluateInputsSparse(const Eigen::VectorXd& xbar0,
                                      const Eigen::VectorXd& reference_stacked, const int* nonzero,
                                      int count, Eigen::Ref<Eigen::VectorXd> u) const {
  AffineLaw(K1, K2, k_ff, xbar0, reference_stacked, nonzero, count, u);
}

void NpeElement::EvaluateMultipliersSparse(const Eigen::VectorXd& xbar0,
                                           const Eigen::VectorXd& reference_stacked,
                                           const int* nonzero, int count,
                                           Eigen::Ref<Eigen::VectorXd> lambda_a) const {
  AffineLaw(L1, L2, l_ff, xbar0, reference_stacked, nonzero, count, lambda_a);
}

bool NpeElement::LocalDualOk(const Eigen::Ref<const Eigen::VectorXd>& lambda_a,
                             double tolerance) const {
  return lambda_a.size() == 0 || lambda_a.minCoeff() >= -tolerance;
}

bool NpeElement::LocalPrimalOk(const Eigen::VectorXd& x0, const Eigen::VectorXd& u,
                               double tolerance) const {
  const Eigen::Index ns = SB.rows();
  for (Eigen::Index p = 0; p < ns; ++p) {
    const double s = SB.row(p).dot(u - u_nominal) + SAcal.row(p).dot(x0 - x_nominal);
    if (s > state_upper(p) + tolerance || s < state_lower(p) - tolerance) return false;
  }
  for (Eigen::Index j = 0; j < u.size(); ++j) {
    const double ubar = u(j) - u_nominal(j);
    if (ubar > input_upper(j) + tolerance || ubar < input_lower(j) - tolerance) return false;
  }
  return true;
}

bool NpeElement::LocalPrimalOkAt(const Eigen::VectorXd& xbar0, const Eigen::VectorXd& u,
                                 double tolerance, Eigen::Ref<Eigen::VectorXd> ubar,
                                 Eigen::Ref<Eigen::VectorXd> slack) const {
  ubar = u - u_nominal;
  for (Eigen::Index j = 0; j < ubar.size(); ++j) {
    if (ubar(j) > input_upper(j) + tolerance || ubar(j) < input_lower(j) - tolerance) return false;
  }
  slack.noalias() = SB * ubar;
  slack.noalias() += SAcal * xbar0;
  for (Eigen::Index p = 0; p < slack.size(); ++p) {
    if (slack(p) > state_upper(p) + tolerance || slack(p) < state_lower(p) - tolerance) {
      return false;
    }
  }
  return true;
}

void NpeElement::SignedMultipliers(const Eigen::Ref<const Eigen::VectorXd>& lambda_a,
                                   Eigen::VectorXd* state, Eigen::VectorXd* input) const {
  const ConstraintLayout layout{static_cast<int>(SB.rows()), static_cast<int>(SB.cols())};
  state->setZero(layout.num_state_rows);
  input->setZero(layout.num_variables);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const int pair = layout.PairOf(rows[i]);
    const double signed_value = layout.IsUpper(rows[i]) ? lambda_a(i) : -lambda_a(i);
    if (pair < layout.num_state_rows) {
      (*state)(pair) = signed_value;
    } else {
      (*input)(pair - layout.num_state_rows) = signed_value;
    }
  }
}

bool BuildNpeElement(const TrajectoryQp& tqp, const ConstraintLayout& layout,
                     const Eigen::VectorXd& x_nominal, const Eigen::VectorXd& u_nominal,
                     const std::vector<int>& rows, NpeElement* out) {
  const CondensedQp& qp = tqp.qp;
  const int nv = qp.num_variables();
  const int ns = qp.num_state_rows();
  EPC_CHECK(layout.num_variables == nv && layout.num_state_rows == ns,
            "BuildNpeElement: layout (" << layout.num_state_rows << ", " << layout.num_variables
                                        << ") does not match the QP (" << ns << ", " << nv << ")");
  if (!layout.Check(rows).empty()) return false;
  const int n = static_cast<int>(tqp.Acal.cols());
  const int nN = static_cast<int>(tqp.h_r.cols());
  const int na = static_cast<int>(rows.size());
  // Gamma_a (na x nv), gamma_a at xbar0 = 0 and its xbar0 coefficient.
  Eigen::MatrixXd Ga = Eigen::MatrixXd::Zero(na, nv);
  Eigen::VectorXd ga(na);
  Eigen::MatrixXd ga_x = Eigen::MatrixXd::Zero(na, n);
  for (int i = 0; i < na; ++i) {
    const int pair = layout.PairOf(rows[i]);
    const bool upper = layout.IsUpper(rows[i]);
    const double sign = upper ? 1.0 : -1.0;
    if (pair < ns) {
      Ga.row(i) = sign * qp.SB.row(pair);
      ga(i) = upper ? qp.state_upper(pair) : -qp.state_lower(pair);
      ga_x.row(i) = -sign * tqp.SAcal.row(pair);
    } else {
      const int j = pair - ns;
      Ga(i, j) = sign;
      ga(i) = upper ? qp.input_upper(j) : -qp.input_lower(j);
    }
  }
  if (!ga.allFinite()) return false;
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(nv + na, nv + na);
  M.topLeftCorner(nv, nv) = qp.H;
  M.topRightCorner(nv, na) = Ga.transpose();
  M.bottomLeftCorner(na, nv) = Ga;
  Eigen::MatrixXd rhs(nv + na, n + nN + 1);
  rhs.topLeftCorner(nv, n) = -tqp.h_x0;
  rhs.bottomLeftCorner(na, n) = ga_x;
  rhs.block(0, n, nv, nN) = -tqp.h_r;
  rhs.block(nv, n, na, nN).setZero();
  rhs.col(n + nN).head(nv) = -qp.h;
  rhs.col(n + nN).tail(na) = ga;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(M);
  if (!lu.isInvertible()) return false;
  const Eigen::MatrixXd sol = lu.solve(rhs);
  if (!sol.allFinite()) return false;
  out->x_nominal = x_nominal;
  out->u_nominal = u_nominal;
  out->rows = rows;
  out->K1 = sol.topLeftCorner(nv, n);
  out->K2 = sol.block(0, n, nv, nN);
  out->k_ff = sol.col(n + nN).head(nv) + u_nominal;
  out->L1 = sol.bottomLeftCorner(na, n);
  out->L2 = sol.block(nv, n, na, nN);
  out->l_ff = sol.col(n + nN).tail(na);
  out->SB = qp.SB;
  out->SAcal = tqp.SAcal;
  out->state_lower = qp.state_lower;
  out->state_upper = qp.state_upper;
  out->input_lower = qp.input_lower;
  out->input_upper = qp.input_upper;
  return true;
}

NpeTable::NpeTable(int capacity) : capacity_(capacity) {
  EPC_CHECK(capacity >= 1, "NpeTable: capacity must be >= 1, got " << capacity);
  elements_.reserve(capacity);
}

bool NpeTable::Insert(NpeElement element, double time) {
  bool evicted = false;
  if (size() >= capacity_) {
    elements_.pop_back();
    evicted = true;
  }
  element.importance = time;
  elements_.insert(elements_.begin(), std::move(element));
  return evicted;
}

void NpeTable::Touch(int position, double time) {
  EPC_ASSERT(position >= 0 && position < size());
  NpeElement& e = elements_[position];
  e.importance = time;
  ++e.hits;
  std::rotate(elements_.begin(), elements_.begin() + position, elements_.begin() + position + 1);
}

}  // namespace epc
