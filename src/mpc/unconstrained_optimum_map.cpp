#include "epc/mpc/unconstrained_optimum_map.hpp"

#include "epc/core/check.hpp"
#include "epc/core/column_kernels.hpp"

namespace epc {

UnconstrainedOptimumMap::UnconstrainedOptimumMap(const MpcProblem& problem)
    : n_(problem.state_size),
      m_(problem.input_size),
      N_(problem.horizon),
      nb_(problem.num_bounded_states()),
      np_(problem.num_state_rows() + problem.num_variables()),
      bounded_(problem.bounded_states) {
  Yx_.setZero(np_, n_);
  Ytheta_.setZero(np_, 2 * n_ + m_);
  theta_.setZero(2 * n_ + m_);
  theta_cached_.setZero(2 * n_ + m_);
  block_products_.setZero(np_, 3);
  y_.setZero(np_);
  x_bar0_.setZero(n_);
  u_probe_.setZero(np_ - nb_ * N_);
  unit_model_.A.setZero(n_, n_);
  unit_model_.B.setZero(n_, m_);
  unit_model_.c.setZero(n_);
  unit_.x0.setZero(n_);
  unit_.x_nominal.setZero(n_);
  unit_.u_nominal.setZero(m_);
  unit_.reference.setZero(n_, N_);
  unit_.u_compensation.setZero(m_);
}

void UnconstrainedOptimumMap::Start(const MpcStepData& data) {
  EPC_CHECK(data.model != nullptr, "UnconstrainedOptimumMap::Start: data.model must be set");
  CheckSize(data.model->A, n_, n_, "UnconstrainedOptimumMap::Start: data.model->A");
  CheckSize(data.model->B, n_, m_, "UnconstrainedOptimumMap::Start: data.model->B");
  CheckSize(data.x_nominal, n_, 1, "UnconstrainedOptimumMap::Start: data.x_nominal");
  CheckSize(data.u_nominal, m_, 1, "UnconstrainedOptimumMap::Start: data.u_nominal");
  Invalidate();
  unit_model_.A = data.model->A;
  unit_model_.B = data.model->B;
  unit_model_.c.setZero(n_);
  unit_.model = &unit_model_;
  unit_.x_nominal = data.x_nominal;
  unit_.u_nominal = data.u_nominal;
  unit_.x0 = data.x_nominal;
  unit_.reference.resize(n_, N_);
  unit_.reference.colwise() = data.x_nominal;
  unit_.u_compensation.setZero(m_);
  unit_.input_reference.resize(0, 0);
  // UpdateOffsets checks only the row counts of H and Bcal: zero columns, no storage.
  probe_qp_.H.resize(m_ * N_, 0);
  probe_qp_.Bcal.resize(n_ * N_, 0);
  next_column_ = 0;
}

bool UnconstrainedOptimumMap::Continue(CondensedQpBuilder* builder, const CondensedQp& qp,
                                       const Eigen::LLT<Eigen::MatrixXd>& llt, int columns) {
  const int nv = np_ - nb_ * N_;
  const int ns = nb_ * N_;
  CheckSize(qp.SB, ns, nv, "UnconstrainedOptimumMap::Continue: qp.SB");
  EPC_CHECK(llt.rows() == nv, "UnconstrainedOptimumMap::Continue: llt must factorize H");
  const int total = 3 * n_ + m_;
  for (int done = 0; done < columns && next_column_ < total; ++done, ++next_column_) {
    // Unit parameter j: x0 = x* + e_j, then c~ = e_j, then r = x* + e_j over the window, then
    // u-bar = e_j (the map is linear: its column is the response).
    const int j = next_column_;
    const int block = j < n_ ? 0 : j < 2 * n_ ? 1 : j < 3 * n_ ? 2 : 3;
    const int i = block < 3 ? j - block * n_ : j - 3 * n_;
    if (block == 0) unit_.x0(i) += 1.0;
    if (block == 1) unit_model_.c(i) = 1.0;
    if (block == 2) unit_.reference.row(i).array() += 1.0;
    if (block == 3) unit_.u_compensation(i) = 1.0;
    builder->UpdateOffsets(unit_, &probe_qp_);
    u_probe_ = -probe_qp_.h;
    llt.solveInPlace(u_probe_);
    auto y = block == 0 ? Yx_.col(i) : Ytheta_.col(j - n_);
    y.head(ns).noalias() = qp.SB * u_probe_;
    for (int k = 0; k < N_; ++k) {
      for (int s = 0; s < nb_; ++s) y(k * nb_ + s) += probe_qp_.c(k * n_ + bounded_[s]);
    }
    y.tail(nv) = u_probe_;
    if (block == 0) unit_.x0(i) = unit_.x_nominal(i);
    if (block == 1) unit_model_.c(i) = 0.0;
    if (block == 2) unit_.reference.row(i).setConstant(unit_.x_nominal(i));
    if (block == 3) unit_.u_compensation(i) = 0.0;
  }
  if (next_column_ == total && !built_) built_ = Yx_.allFinite() && Ytheta_.allFinite();
  return built_;
}

void UnconstrainedOptimumMap::Build(CondensedQpBuilder* builder, const CondensedQp& qp,
                                    const Eigen::LLT<Eigen::MatrixXd>& llt,
                                    const MpcStepData& data) {
  Start(data);
  Continue(builder, qp, llt, 3 * n_ + m_);
}

namespace {

// Every column of `M` equals its first (true for an empty matrix): in column-major storage,
// entry j equals entry j - rows for all j >= rows. The sum of |differences| is 0 exactly then (two
// finite doubles differ by a nonzero amount unless equal), in one vectorised pass the control path
// pays every step; an infinite or NaN entry counts as a change.
bool ColumnsEqual(const Eigen::MatrixXd& M) {
  const Eigen::Index shifted = M.size() - M.rows();
  if (shifted <= 0) return true;
  const Eigen::Map<const Eigen::ArrayXd> later(M.data() + M.rows(), shifted);
  const Eigen::Map<const Eigen::ArrayXd> earlier(M.data(), shifted);
  return (later - earlier).abs().sum() == 0;
}

}  // namespace

bool UnconstrainedOptimumMap::IsSetPoint(const MpcStepData& data) {
  return ColumnsEqual(data.reference) && ColumnsEqual(data.input_reference) &&
         ColumnsEqual(data.step_offsets) && ColumnsEqual(data.step_compensation);
}

void UnconstrainedOptimumMap::Parameters(const MpcStepData& data) {
  // With step offsets, IsSetPoint holds only when their columns are equal: column 0 is c~.
  if (data.step_offsets.size() != 0) {
    theta_.head(n_) = data.step_offsets.col(0);
  } else {
    theta_.head(n_) = data.model->c;
  }
  theta_.segment(n_, n_) = data.reference.col(0) - data.x_nominal;
  auto u_bar = theta_.tail(m_);
  if (data.step_compensation.size() != 0) {
    u_bar = data.step_compensation.col(0);
  } else if (data.u_compensation.size() == m_) {
    u_bar = data.u_compensation;
  } else {
    u_bar.setZero();
  }
  if (data.input_reference.size() != 0) u_bar += data.input_reference.col(0) - data.u_nominal;
}

const Eigen::VectorXd& UnconstrainedOptimumMap::Evaluate(const MpcStepData& data) {
  EPC_ASSERT(built_);
  Parameters(data);
  const int begin[3] = {0, n_, 2 * n_};
  const int size[3] = {n_, n_, m_};
  for (int b = 0; b < 3; ++b) {
    const auto now = theta_.segment(begin[b], size[b]);
    auto cached = theta_cached_.segment(begin[b], size[b]);
    if (block_valid_[b] && now == cached) continue;
    ColumnsTimes(Ytheta_.col(begin[b]).data(), np_, np_, size[b], now.data(),
                 block_products_.col(b).data());
    cached = now;
    block_valid_[b] = true;
  }
  x_bar0_ = data.x0 - data.x_nominal;
  y_ = block_products_.col(0) + block_products_.col(1) + block_products_.col(2);
  ColumnsTimesAdd(Yx_.data(), np_, np_, n_, x_bar0_.data(), y_.data());
  return y_;
}

void UnconstrainedOptimumMap::Bounds(const MpcProblem& problem, const Eigen::VectorXd& x_nominal,
                                     const Eigen::VectorXd& u_nominal, Eigen::VectorXd* lower,
                                     Eigen::VectorXd* upper) {
  const int N = problem.horizon;
  const int nb = problem.num_bounded_states();
  const int m = problem.input_size;
  const int ns = nb * N;
  lower->resize(ns + m * N);
  upper->resize(ns + m * N);
  for (int k = 0; k < N; ++k) {
    for (int s = 0; s < nb; ++s) {
      const double x = x_nominal(problem.bounded_states[s]);
      (*lower)(k * nb + s) = problem.state_lower(s, k) - x;
      (*upper)(k * nb + s) = problem.state_upper(s, k) - x;
    }
    lower->segment(ns + k * m, m) = problem.input_lower.col(k) - u_nominal;
    upper->segment(ns + k * m, m) = problem.input_upper.col(k) - u_nominal;
  }
}

}  // namespace epc
