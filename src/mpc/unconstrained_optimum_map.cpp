#include "epc/mpc/unconstrained_optimum_map.hpp"

#include "epc/core/check.hpp"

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
  y_probe_.setZero(np_);
}

void UnconstrainedOptimumMap::Probe(CondensedQpBuilder* builder,
                                    const Eigen::LLT<Eigen::MatrixXd>& llt,
                                    const MpcStepData& data) {
  builder->UpdateOffsets(data, &probe_qp_);
  const int ns = nb_ * N_;
  const Eigen::VectorXd u0 = -llt.solve(probe_qp_.h);
  y_probe_.head(ns).noalias() = probe_qp_.SB * u0;
  for (int k = 0; k < N_; ++k) {
    for (int s = 0; s < nb_; ++s) y_probe_(k * nb_ + s) += probe_qp_.c(k * n_ + bounded_[s]);
  }
  y_probe_.tail(np_ - ns) = u0;
}

void UnconstrainedOptimumMap::Build(CondensedQpBuilder* builder, const CondensedQp& qp,
                                    const Eigen::LLT<Eigen::MatrixXd>& llt,
                                    const MpcStepData& data) {
  EPC_CHECK(data.model != nullptr, "UnconstrainedOptimumMap::Build: data.model must be set");
  CheckSize(qp.H, np_ - nb_ * N_, np_ - nb_ * N_, "UnconstrainedOptimumMap::Build: qp.H");
  built_ = false;
  Invalidate();
  probe_qp_ = qp;
  AffineModel model = *data.model;
  model.c.setZero();
  MpcStepData unit;
  unit.model = &model;
  unit.x_nominal = data.x_nominal;
  unit.u_nominal = data.u_nominal;
  unit.x0 = data.x_nominal;
  unit.reference = data.x_nominal.replicate(1, N_);
  unit.u_compensation = Eigen::VectorXd::Zero(m_);
  // Columns of Y_x: x0 = x* + e_j.
  for (int j = 0; j < n_; ++j) {
    unit.x0(j) += 1.0;
    Probe(builder, llt, unit);
    Yx_.col(j) = y_probe_;
    unit.x0(j) = data.x_nominal(j);
  }
  // Columns of Y_theta: c~ = e_j, then r = x* + e_j over the whole window, then u-bar = e_j.
  for (int j = 0; j < n_; ++j) {
    model.c(j) = 1.0;
    Probe(builder, llt, unit);
    Ytheta_.col(j) = y_probe_;
    model.c(j) = 0.0;
  }
  for (int j = 0; j < n_; ++j) {
    unit.reference.row(j).array() += 1.0;
    Probe(builder, llt, unit);
    Ytheta_.col(n_ + j) = y_probe_;
    unit.reference.row(j).setConstant(data.x_nominal(j));
  }
  for (int j = 0; j < m_; ++j) {
    unit.u_compensation(j) = 1.0;
    Probe(builder, llt, unit);
    Ytheta_.col(2 * n_ + j) = y_probe_;
    unit.u_compensation(j) = 0.0;
  }
  built_ = Yx_.allFinite() && Ytheta_.allFinite();
}

bool UnconstrainedOptimumMap::IsSetPoint(const MpcStepData& data) {
  const Eigen::MatrixXd& r = data.reference;
  for (Eigen::Index k = 1; k < r.cols(); ++k) {
    for (Eigen::Index i = 0; i < r.rows(); ++i) {
      if (r(i, k) != r(i, 0)) return false;
    }
  }
  const Eigen::MatrixXd& ur = data.input_reference;
  for (Eigen::Index k = 1; k < ur.cols(); ++k) {
    for (Eigen::Index i = 0; i < ur.rows(); ++i) {
      if (ur(i, k) != ur(i, 0)) return false;
    }
  }
  return true;
}

void UnconstrainedOptimumMap::Parameters(const MpcStepData& data) {
  theta_.head(n_) = data.model->c;
  theta_.segment(n_, n_) = data.reference.col(0) - data.x_nominal;
  auto u_bar = theta_.tail(m_);
  if (data.u_compensation.size() == m_) {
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
    block_products_.col(b).noalias() = Ytheta_.middleCols(begin[b], size[b]) * now;
    cached = now;
    block_valid_[b] = true;
  }
  x_bar0_ = data.x0 - data.x_nominal;
  y_ = block_products_.col(0) + block_products_.col(1) + block_products_.col(2);
  y_.noalias() += Yx_ * x_bar0_;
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
