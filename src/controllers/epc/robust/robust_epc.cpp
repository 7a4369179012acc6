#include "epc/controllers/epc/robust/robust_epc.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "epc/core/check.hpp"
#include "epc/core/linearize.hpp"

namespace epc {
namespace {

const Epc& Checked(const std::unique_ptr<Epc>& epc) {
  EPC_CHECK(epc != nullptr, "RobustEpc: the EPC to make robust must be given");
  return *epc;
}

}  // namespace

void RobustEpcSettings::Validate(int n) const {
  EPC_CHECK(!std::isnan(learned_noise_max_std) && learned_noise_max_std >= 0.0,
            "RobustEpcSettings.learned_noise_max_std must be >= 0 (+inf: no cap), got "
                << learned_noise_max_std);
  EPC_CHECK(learned_noise_max_stds.size() == 0 || learned_noise_max_stds.size() == n,
            "RobustEpcSettings.learned_noise_max_stds must be empty or have "
                << n << " entries, got " << learned_noise_max_stds.size());
  EPC_CHECK(!learned_noise_max_stds.array().isNaN().any() &&
                (learned_noise_max_stds.array() >= 0.0).all(),
            "RobustEpcSettings.learned_noise_max_stds must be >= 0 (+inf: no cap)");
}

RobustEpc::RobustEpc(std::unique_ptr<Epc> epc, RobustEpcSettings settings)
    : Controller(settings.online ? "robust_mpc" : "robust_epc", Checked(epc).state_size(),
                 epc->input_size(), epc->horizon(), epc->safe_command()),
      epc_(std::move(epc)),
      settings_(std::move(settings)),
      tube_(epc_->setup().problem, settings_.tube) {
  const int n = state_size();
  const int m = input_size();
  const MpcProblem& p = epc_->setup().problem;
  settings_.Validate(n);
  learned_cap_ = settings_.learned_noise_max_stds.size() == n
                     ? settings_.learned_noise_max_stds
                     : Eigen::VectorXd::Constant(n, settings_.learned_noise_max_std);
  learned_std_ = Eigen::VectorXd::Zero(n);
  learned_var_ = Eigen::VectorXd::Zero(n);
  info_.learned_std = Eigen::VectorXd::Zero(n);
  tube_A_ = epc_->model().A;
  tube_B_ = epc_->model().B;
  tube_.SetModel(tube_A_, tube_B_);
  mu0_ = Eigen::VectorXd::Zero(n);
  ancillary_ = Eigen::VectorXd::Zero(m);
  x1_ = Eigen::VectorXd::Zero(n);
  dx_ = Eigen::VectorXd::Zero(n);
  max_delta_x_ = Eigen::VectorXd::Zero(p.num_bounded_states());
  max_delta_u_ = Eigen::VectorXd::Zero(m);
  sum_delta_x_ = Eigen::VectorXd::Zero(p.num_bounded_states());
  no_rows_.resize(0, n);
  no_channels_.resize(0, 0);
  inner_.x = Eigen::VectorXd::Zero(n);
  inner_.reference = Eigen::MatrixXd::Zero(n, p.horizon);
}

bool RobustEpc::SetLearnedProcessNoise(const Eigen::Ref<const Eigen::VectorXd>& stddev) {
  if (!settings_.learned_process_noise) return false;
  const int n = state_size();
  EPC_CHECK(stddev.size() == 0 || stddev.size() == n,
            "RobustEpc::SetLearnedProcessNoise: stddev must be empty or have "
                << n << " entries, got " << stddev.size());
  for (Eigen::Index i = 0; i < stddev.size(); ++i) {
    EPC_CHECK(!std::isnan(stddev(i)) && stddev(i) >= 0.0,
              "RobustEpc::SetLearnedProcessNoise: stddev("
                  << i << ") must be >= 0 (+inf: no information), got " << stddev(i));
  }
  learned_capped_ = learned_ignored_ = 0;
  if (stddev.size() == 0) {
    learned_std_.setZero();
  } else {
    for (int i = 0; i < n; ++i) {
      double s = stddev(i);
      if (s > learned_cap_(i)) {  // +inf above a finite cap included
        s = learned_cap_(i);
        ++learned_capped_;
      }
      if (std::isinf(s)) {  // no finite cap: +inf carries no information
        s = 0.0;
        ++learned_ignored_;
      }
      learned_std_(i) = s;
    }
  }
  learned_var_ = learned_std_.array().square().matrix();
  tube_.SetLearnedProcessVariance(learned_var_);
  return (learned_var_.array() > 0.0).any();
}

bool RobustEpc::DoSetAffineModel(const AffineModel& model) {
  epc_->SetModel(model);
  return true;
}

void RobustEpc::DoCompute(const ControllerInput& input, ControllerOutput* out) {
  const MpcProblem& p = epc_->setup().problem;
  const AffineModel& model = epc_->model();
  if (model.A != tube_A_ || model.B != tube_B_) {
    tube_A_ = model.A;
    tube_B_ = model.B;
    tube_.SetModel(tube_A_, tube_B_);
  }
  if (input.covariance.rows() == state_size()) {
    const double trace = input.covariance.trace();
    if (start_sigma_.size() == 0) {  // once: the start of tracking
      start_sigma_ = input.covariance;
      start_C_ = input.measurement_matrix;
      start_V_ = input.measurement_covariance;
    }
    if (trace > peak_trace_) {  // copies of unchanged sizes: no allocation after the first
      peak_trace_ = trace;
      peak_sigma_ = input.covariance;
      peak_C_ = input.measurement_matrix;
      peak_V_ = input.measurement_covariance;
    }
  }
  // Step 1: S (5.16) and the deltas (5.7)-(5.8) from the belief now.
  const bool sensor = input.measurement_matrix.rows() > 0;
  if (sensor) {
    tube_.Update(input.covariance, input.measurement_matrix, input.measurement_covariance);
  } else {
    tube_.Update(input.covariance, no_rows_, no_channels_);
  }
  epc_->SetTightening(tube_.state_delta(), tube_.input_delta());
  if (first_delta_x_.size() == 0 && tube_.state_delta().size() != 0) {
    first_delta_x_ = tube_.state_delta();  // once: the start of tracking
    first_empty_ = tube_.first_empty_step();
  }
  {
    // Reset the step's info, keeping the learned_std storage (a fresh vector would allocate).
    Eigen::VectorXd kept = std::move(info_.learned_std);
    info_ = RobustEpcStepInfo{};
    info_.learned_std = std::move(kept);
  }
  info_.learned_std = learned_std_;
  info_.learned_noise_capped = learned_capped_;
  info_.learned_noise_ignored = learned_ignored_;
  info_.saturated_rows = tube_.saturated_rows();
  info_.emptied_inputs = tube_.emptied_first_inputs();
  if (info_.emptied_inputs > 0) ++input_emptied_steps_;
  for (Eigen::Index s = 0; s < max_delta_x_.size(); ++s) {
    max_delta_x_(s) = std::max(max_delta_x_(s), tube_.state_delta().row(s).maxCoeff());
  }
  if (sum_delta_x_.size() > 0) sum_delta_x_ += tube_.state_delta().col(0);
  ++steps_;
  for (Eigen::Index j = 0; j < max_delta_u_.size(); ++j) {
    max_delta_u_(j) = std::max(max_delta_u_(j), tube_.input_delta().row(j).maxCoeff());
  }

  // Step 2: mu_0 (5.18) against X_0, the step-1 box.
  mu0_ = input.x;
  const Eigen::VectorXd& d0 = tube_.initial_state_delta();
  for (int s = 0; s < p.num_bounded_states(); ++s) {
    const int i = p.bounded_states[static_cast<std::size_t>(s)];
    const double lo = p.state_lower(s, 0), hi = p.state_upper(s, 0);
    if (input.x(i) < lo || input.x(i) > hi) info_.outside_nominal = true;
    double tlo = lo + d0(s), thi = hi - d0(s);
    if (tlo > thi) tlo = thi = 0.5 * (lo + hi);
    mu0_(i) = std::clamp(input.x(i), tlo, thi);
  }
  if (info_.outside_nominal) {
    mu0_ = input.x;  // the soft-constrained intermediate QP starts from the state itself
    ++outside_steps_;
    epc_->RequestIntermediate();
  }
  if (settings_.online) epc_->RequestIntermediate();
  info_.projected = (mu0_ - input.x).cwiseAbs().maxCoeff() > 0.0;
  if (info_.projected) ++projected_steps_;

  // Step 3: the EPC step on the robust QP about mu_0.
  inner_.x = mu0_;
  inner_.reference = input.reference;
  inner_.reference_input = input.reference_input;
  inner_.context = input.context;
  inner_.time = input.time;
  const ControllerOutput& o = epc_->Compute(inner_);

  // Which tightened bounds of x_1 the stored law plans on.
  if (epc_->last_step().hit && p.num_bounded_states() > 0) {
    dx_ = mu0_ - epc_->setup().x_nominal;
    x1_.noalias() = model.A * dx_;
    x1_.noalias() += model.B * epc_->last_solution().head(input_size());
    x1_ += model.c + epc_->setup().x_nominal;
    for (int s = 0; s < p.num_bounded_states() && s < 32; ++s) {
      const int i = p.bounded_states[static_cast<std::size_t>(s)];
      const double d = tube_.state_delta()(s, 0);
      const double tol = 1e-6 * (1.0 + std::abs(x1_(i)));
      if (std::abs(x1_(i) - (p.state_upper(s, 0) - d)) <= tol) {
        info_.active_first_step |= std::uint64_t{1} << (2 * s);
      }
      if (std::abs(x1_(i) - (p.state_lower(s, 0) + d)) <= tol) {
        info_.active_first_step |= std::uint64_t{1} << (2 * s + 1);
      }
    }
  }

  // Step 4: the ancillary feedback (5.4) on the deviation from the mean.
  dx_ = input.x - mu0_;
  ancillary_.noalias() = tube_.gains().front() * dx_;
  // Before any saturation: the nominal EPC's own pre-clamp command plus the feedback.
  out->u_unclamped = o.u_unclamped + ancillary_;
  out->u = (o.u + ancillary_).cwiseMax(p.input_lower.col(0)).cwiseMin(p.input_upper.col(0));
  out->status = o.status;
  if (settings_.online && o.status == ControllerStatus::kIntermediate) {
    out->status = ControllerStatus::kOk;
  }
  out->controller_index = o.controller_index;
  out->qp_iterations = o.qp_iterations;
}

}  // namespace epc
