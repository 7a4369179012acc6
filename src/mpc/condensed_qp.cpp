#include "epc/mpc/condensed_qp.hpp"

#include "epc/core/check.hpp"
#include "epc/core/column_kernels.hpp"
#include "epc/core/failsafe_eigen.hpp"

namespace epc {

Eigen::MatrixXd CondensedQp::Gamma() const {
  const int ns = num_state_rows();
  const int nv = num_variables();
  Eigen::MatrixXd G(num_one_sided_rows(), nv);
  G.topRows(ns) = SB;
  G.middleRows(ns, ns) = -SB;
  G.middleRows(2 * ns, nv).setIdentity();
  G.bottomRows(nv) = -Eigen::MatrixXd::Identity(nv, nv);
  return G;
}

Eigen::VectorXd CondensedQp::gamma() const {
  Eigen::VectorXd g(num_one_sided_rows());
  g << state_upper, -state_lower, input_upper, -input_lower;
  return g;
}

CondensedQpBuilder::CondensedQpBuilder(MpcProblem problem) : problem_(std::move(problem)) {
  problem_.Validate();
  const int n = problem_.state_size;
  const int m = problem_.input_size;
  const int N = problem_.horizon;
  AkB_.assign(N, Eigen::MatrixXd(n, m));
  M_.assign(N, Eigen::MatrixXd(n, n));
  BtM_.resize(m, n);
  e_.resize(n * N);
  v_.resize(n);
  v_next_.resize(n);
  x_bar0_.resize(n);
  u_p_.resize(m);
  u_target_.resize(m);
  At_.resize(n, n);
  Bt_.resize(m, n);
}

void CondensedQpBuilder::CheckStepData(const MpcStepData& data) const {
  const int n = problem_.state_size;
  const int m = problem_.input_size;
  EPC_CHECK(data.model != nullptr, "MpcStepData.model must be set");
  CheckSize(data.model->A, n, n, "MpcStepData.model->A");
  CheckSize(data.model->B, n, m, "MpcStepData.model->B");
  CheckSize(data.model->c, n, 1, "MpcStepData.model->c");
  CheckSize(data.x0, n, 1, "MpcStepData.x0");
  CheckSize(data.x_nominal, n, 1, "MpcStepData.x_nominal");
  CheckSize(data.u_nominal, m, 1, "MpcStepData.u_nominal");
  CheckSize(data.reference, n, problem_.horizon, "MpcStepData.reference");
  EPC_CHECK(data.u_compensation.size() == 0 || data.u_compensation.size() == m,
            "MpcStepData.u_compensation must be empty or have " << m << " entries");
  EPC_CHECK(data.input_reference.size() == 0 || (data.input_reference.rows() == m &&
                                                 data.input_reference.cols() == problem_.horizon),
            "MpcStepData.input_reference must be empty or " << m << " x " << problem_.horizon);
  EPC_CHECK(data.step_offsets.size() == 0 ||
                (data.step_offsets.rows() == n && data.step_offsets.cols() == problem_.horizon),
            "MpcStepData.step_offsets must be empty or " << n << " x " << problem_.horizon);
  EPC_CHECK(
      data.step_compensation.size() == 0 ||
          (data.step_compensation.rows() == m && data.step_compensation.cols() == problem_.horizon),
      "MpcStepData.step_compensation must be empty or " << m << " x " << problem_.horizon);
}

void CondensedQpBuilder::BuildPowers(const AffineModel& model) {
  AkB_[0] = model.B;
  for (int k = 1; k < problem_.horizon; ++k) AkB_[k].noalias() = model.A * AkB_[k - 1];
}

void CondensedQpBuilder::Build(const MpcStepData& data, CondensedQp* out) {
  CheckStepData(data);
  const int n = problem_.state_size;
  const int m = problem_.input_size;
  const int N = problem_.horizon;
  const int nb = problem_.num_bounded_states();
  const Eigen::MatrixXd& A = data.model->A;
  BuildPowers(*data.model);

  // Bcal: block (k, j) = A^{k-j} B for k >= j (0-based block rows k <-> x_{k+1}).
  // The output outlives a failed call: its matrices are sized apart from their old storage
  // (core/failsafe_eigen.hpp); a QP of the same size is rebuilt without an allocation.
  FailsafeResize(&out->Bcal, n * N, m * N);
  out->Bcal.setZero();
  for (int k = 0; k < N; ++k) {
    for (int j = 0; j <= k; ++j) out->Bcal.block(k * n, j * m, n, m) = AkB_[k - j];
  }

  // M_k (stored at index k-1): M_N = Q_N, M_k = Q_k + A' M_{k+1} A.
  M_[N - 1] = problem_.Q[N - 1];
  for (int k = N - 2; k >= 0; --k) {
    M_[k].noalias() = A.transpose() * M_[k + 1] * A;
    M_[k] += problem_.Q[k];
  }
  // H_{j,l} = B' M_{j+1} A^{j-l} B for j >= l; M_{j+1} is stored at index j.
  FailsafeResize(&out->H, m * N, m * N);
  for (int j = 0; j < N; ++j) {
    BtM_.noalias() = data.model->B.transpose() * M_[j];
    for (int l = 0; l <= j; ++l) {
      out->H.block(j * m, l * m, m, m).noalias() = BtM_ * AkB_[j - l];
    }
    out->H.block(j * m, j * m, m, m) += problem_.R[j];
  }
  // Upper triangle by symmetry; symmetrize the diagonal blocks exactly.
  for (int j = 0; j < N; ++j) {
    for (int l = j + 1; l < N; ++l) {
      out->H.block(j * m, l * m, m, m) = out->H.block(l * m, j * m, m, m).transpose();
    }
    // In place, without a temporary: average each off-diagonal pair of the block.
    auto diag = out->H.block(j * m, j * m, m, m);
    for (int r = 0; r < m; ++r) {
      for (int c = r + 1; c < m; ++c) diag(r, c) = diag(c, r) = 0.5 * (diag(r, c) + diag(c, r));
    }
  }

  // State-constraint rows are rows of Bcal (S is a selection).
  FailsafeResize(&out->SB, nb * N, m * N);
  for (int k = 0; k < N; ++k) {
    for (int s = 0; s < nb; ++s) {
      out->SB.row(k * nb + s) = out->Bcal.row(k * n + problem_.bounded_states[s]);
    }
  }
  UpdateOffsets(data, out);
}

void CondensedQpBuilder::UpdateOffsets(const MpcStepData& data, CondensedQp* out) {
  CheckStepData(data);
  const int n = problem_.state_size;
  const int m = problem_.input_size;
  const int N = problem_.horizon;
  const int nb = problem_.num_bounded_states();
  EPC_CHECK(out->H.rows() == m * N && out->Bcal.rows() == n * N,
            "CondensedQpBuilder::UpdateOffsets needs a CondensedQp from Build first");
  const Eigen::MatrixXd& A = data.model->A;
  // c~_k: column k of the step offsets, else the model's one offset at every step.
  const bool per_step_c = data.step_offsets.size() != 0;
  const auto ct = [&](int k) {
    return Eigen::Map<const Eigen::VectorXd>(
        per_step_c ? data.step_offsets.data() + static_cast<Eigen::Index>(k) * n
                   : data.model->c.data(),
        n);
  };
  // The products below are 12 x 12-sized: the column kernel, with the transposes copied once
  // (a general matrix-vector product costs several times the arithmetic at these sizes).
  At_ = A.transpose();
  Bt_ = data.model->B.transpose();

  // Free response c_1 = A x0bar + c~_0, c_{k+1} = A c_k + c~_k.
  x_bar0_ = data.x0 - data.x_nominal;
  FailsafeResize(&out->c, n * N);
  ColumnsTimes(A.data(), n, n, n, x_bar0_.data(), out->c.data());
  out->c.head(n) += ct(0);
  for (int k = 1; k < N; ++k) {
    double* ck = out->c.data() + k * n;
    ColumnsTimes(A.data(), n, n, n, ck - n, ck);
    out->c.segment(k * n, n) += ct(k);
  }
  // e = c - rbar, rbar_k = r_k - x*.
  for (int k = 0; k < N; ++k) {
    e_.segment(k * n, n) = out->c.segment(k * n, n) - (data.reference.col(k) - data.x_nominal);
  }
  // h_j = B' v_{j+1} - R_j (u_p,j + ubar_r,j), v_N = Q_N e_N, v_k = Q_k e_k + A' v_{k+1}.
  const bool per_step_u = data.step_compensation.size() != 0;
  if (!per_step_u && data.u_compensation.size() == m) {
    u_p_ = data.u_compensation;
  } else if (!per_step_u) {
    u_p_.setZero();
  }
  FailsafeResize(&out->h, m * N);
  ColumnsTimes(problem_.Q[N - 1].data(), n, n, n, e_.data() + (N - 1) * n, v_.data());
  for (int j = N - 1; j >= 0; --j) {
    double* hj = out->h.data() + j * m;
    if (per_step_u) u_p_ = data.step_compensation.col(j);
    ColumnsTimes(Bt_.data(), m, m, n, v_.data(), hj);
    if (data.input_reference.size() != 0) {
      u_target_ = -(u_p_ + data.input_reference.col(j) - data.u_nominal);
    } else {
      u_target_ = -u_p_;
    }
    ColumnsTimesAdd(problem_.R[j].data(), m, m, m, u_target_.data(), hj);
    if (j > 0) {
      ColumnsTimes(At_.data(), n, n, n, v_.data(), v_next_.data());
      ColumnsTimesAdd(problem_.Q[j - 1].data(), n, n, n, e_.data() + (j - 1) * n, v_next_.data());
      v_.swap(v_next_);
    }
  }
  // Constraint right-hand sides in deviation coordinates: S x_k <= hi  <=>  SB u <= hi - S x* - S
  // c.
  FailsafeResize(&out->state_lower, nb * N);
  FailsafeResize(&out->state_upper, nb * N);
  for (int k = 0; k < N; ++k) {
    for (int s = 0; s < nb; ++s) {
      const int i = problem_.bounded_states[s];
      const double shift = data.x_nominal(i) + out->c(k * n + i);
      out->state_lower(k * nb + s) = problem_.state_lower(s, k) - shift;
      out->state_upper(k * nb + s) = problem_.state_upper(s, k) - shift;
    }
  }
  FailsafeResize(&out->input_lower, m * N);
  FailsafeResize(&out->input_upper, m * N);
  for (int k = 0; k < N; ++k) {
    out->input_lower.segment(k * m, m) = problem_.input_lower.col(k) - data.u_nominal;
    out->input_upper.segment(k * m, m) = problem_.input_upper.col(k) - data.u_nominal;
  }
}

void SetInputReference(const MpcProblem& problem, const Eigen::MatrixXd& reference_input,
                       MpcStepData* data) {
  if (problem.track_input_reference && reference_input.rows() == problem.input_size &&
      reference_input.cols() >= problem.horizon) {
    FailsafeAssign(&data->input_reference, reference_input.leftCols(problem.horizon));
  } else if (data->input_reference.size() != 0) {
    data->input_reference.resize(0, 0);
  }
}

}  // namespace epc
