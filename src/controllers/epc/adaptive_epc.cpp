#include "epc/controllers/epc/adaptive_epc.hpp"

#include <Eigen/QR>
#include <cmath>

#include "epc/core/check.hpp"

namespace epc {
namespace {

template <class C>
const C& Checked(const std::unique_ptr<C>& c) {
  EPC_CHECK(c != nullptr, "AdaptiveEpc: the controller to adapt must be given");
  return *c;
}

}  // namespace

AdaptiveEpc::AdaptiveEpc(std::unique_ptr<Epc> epc, std::unique_ptr<PerturbationEstimator> estimator,
                         AdaptiveEpcSettings settings)
    : AdaptiveEpc("epc_adaptive", epc.get(), nullptr, Checked(epc).setup(), std::move(estimator),
                  settings) {
  inner_ = std::move(epc);
}

AdaptiveEpc::AdaptiveEpc(std::unique_ptr<RobustEpc> robust_epc,
                         std::unique_ptr<PerturbationEstimator> estimator,
                         AdaptiveEpcSettings settings)
    : AdaptiveEpc(
          Checked(robust_epc).settings().online ? "robust_mpc_adaptive" : "robust_epc_adaptive",
          &robust_epc->epc(), nullptr, robust_epc->epc().setup(), std::move(estimator), settings) {
  robust_ = robust_epc.get();
  inner_ = std::move(robust_epc);
}

AdaptiveEpc::AdaptiveEpc(std::unique_ptr<ExplicitNmpc> explicit_nmpc,
                         std::unique_ptr<PerturbationEstimator> estimator,
                         AdaptiveEpcSettings settings)
    : AdaptiveEpc("explicit_nmpc_adaptive", nullptr, explicit_nmpc.get(),
                  Checked(explicit_nmpc).setup(), std::move(estimator), settings) {
  inner_ = std::move(explicit_nmpc);
}

Epc& AdaptiveEpc::epc() {
  if (epc_ == nullptr) throw std::logic_error("AdaptiveEpc: the adapted controller is not an EPC");
  return *epc_;
}

AdaptiveEpc::AdaptiveEpc(const char* name, Epc* epc, ExplicitNmpc* explicit_nmpc,
                         const EpcSetup& setup, std::unique_ptr<PerturbationEstimator> estimator,
                         AdaptiveEpcSettings settings)
    : Controller(name, setup.problem.state_size, setup.problem.input_size, setup.problem.horizon,
                 epc != nullptr ? epc->safe_command() : explicit_nmpc->safe_command()),
      epc_(epc),
      explicit_(explicit_nmpc),
      setup_(&setup),
      estimator_(std::move(estimator)),
      settings_(settings) {
  EPC_CHECK(estimator_ != nullptr, "AdaptiveEpc: the perturbation estimator must be given");
  const int n = state_size();
  const int m = input_size();
  EPC_CHECK(estimator_->state_size() == n, "AdaptiveEpc: the learner predicts "
                                               << estimator_->state_size()
                                               << " perturbation elements, the model has " << n
                                               << " states");
  const int c = settings_.context_size;
  EPC_CHECK(c >= 0, "AdaptiveEpc: context_size must be >= 0, got " << c);
  EPC_CHECK(estimator_->query_size() == n + m + c,
            "AdaptiveEpc: the learner's query has size "
                << estimator_->query_size() << ", expected n + m + context = " << n + m + c);
  const Eigen::MatrixXd& B = setup_->model.B;
  b_pinv_ = B.completeOrthogonalDecomposition().pseudoInverse();
  disturbance_ = Eigen::VectorXd::Zero(m);
  x_prev_ = Eigen::VectorXd::Zero(n);
  dx_ = Eigen::VectorXd::Zero(n);
  du_ = Eigen::VectorXd::Zero(m);
  u_prev_ = safe_command();
  z_ = Eigen::VectorXd::Zero(n + m + c);
  z_prev_ = z_;
  context_prev_ = Eigen::VectorXd::Zero(c);
  x_next_nominal_ = Eigen::VectorXd::Zero(n);
  p_hat_ = Eigen::VectorXd::Zero(n);
  c_tilde_ = setup_->model.c;
  u_p_ = Eigen::VectorXd::Zero(m);
  if (settings_.along_horizon) {
    EPC_CHECK(c == 0, "AdaptiveEpc: along_horizon needs context_size 0, got " << c);
    const int N = horizon();
    z_window_ = z_;
    mu0_ = sd0_ = mu_j_ = sd_j_ = dp_ = Eigen::VectorXd::Zero(n);
    c_steps_ = setup_->model.c.replicate(1, N);
    u_p_steps_ = Eigen::MatrixXd::Zero(m, N);
  }
}

void AdaptiveEpc::Stack(const Eigen::Ref<const Eigen::VectorXd>& x,
                        const Eigen::Ref<const Eigen::VectorXd>& u,
                        const Eigen::VectorXd& context) {
  const Eigen::Index n = x.size(), m = u.size();
  z_.head(n) = x;
  z_.segment(n, m) = u;
  if (settings_.context_size > 0) z_.tail(settings_.context_size) = context;
}

void AdaptiveEpc::LearnPreviousStep(const Eigen::VectorXd& x) {
  const EpcSetup& setup = *setup_;
  const AffineModel& nominal = setup.model;
  // Deviations into workspaces first: a product with an expression operand would allocate.
  dx_ = x_prev_ - setup.x_nominal;
  du_ = u_prev_ - setup.u_nominal;
  x_next_nominal_.noalias() = nominal.A * dx_;
  x_next_nominal_.noalias() += nominal.B * du_;
  x_next_nominal_ += setup.x_nominal + nominal.c;
  if (settings_.query == LearnerQuery::kReference) {
    z_ = z_prev_;
  } else {
    Stack(x_prev_, u_prev_, context_prev_);
  }
  estimator_->Observe(z_, x, x_next_nominal_);
}

void AdaptiveEpc::StackPredictionQuery(const ControllerInput& input) {
  if (settings_.query == LearnerQuery::kReference) {
    if (input.reference_input.cols() > 0) {
      Stack(input.reference.col(0), input.reference_input.col(0), input.context);
    } else {
      Stack(input.reference.col(0), setup_->u_nominal, input.context);
    }
    z_prev_ = z_;
  } else {
    Stack(input.x, u_prev_, input.context);
  }
}

void AdaptiveEpc::EvaluateAlongHorizon(const ControllerInput& input) {
  const Eigen::Index n = state_size(), m = input_size();
  const Eigen::VectorXd& threshold = estimator_->gate_thresholds();
  const bool has_input = input.reference_input.cols() > 0;
  for (Eigen::Index j = 0; j < c_steps_.cols(); ++j) {
    z_window_.head(n) = input.reference.col(j);
    if (has_input) {
      z_window_.segment(n, m) = input.reference_input.col(j);
    } else {
      z_window_.segment(n, m) = setup_->u_nominal;
    }
    if (j == 0) {
      estimator_->learner().Predict(z_window_, mu0_, sd0_);
      dp_.setZero();
    } else {
      estimator_->learner().Predict(z_window_, mu_j_, sd_j_);
      // Only where the learner knows both ends: a gated element adds nothing at this step.
      for (Eigen::Index i = 0; i < n; ++i) {
        const bool known = sd_j_(i) <= threshold(i) && sd0_(i) <= threshold(i);
        dp_(i) = known ? mu_j_(i) - mu0_(i) : 0.0;
      }
    }
    c_steps_.col(j) = c_tilde_;
    c_steps_.col(j) += dp_;
    if (settings_.compensate) {
      dp_ += p_hat_;
      u_p_steps_.col(j).noalias() = b_pinv_ * dp_;
      u_p_steps_.col(j) *= -1.0;
    }
  }
}

void AdaptiveEpc::DoCompute(const ControllerInput& input, ControllerOutput* out) {
  // A missing context is an error of the caller; Compute turns the throw into the safe command.
  EPC_CHECK(input.context.size() == settings_.context_size || settings_.context_size == 0,
            "AdaptiveEpc: ControllerInput.context must have "
                << settings_.context_size << " entries, got " << input.context.size());
  EPC_CHECK(input.applied_input.size() == 0 ||
                (input.applied_input.size() == input_size() && input.applied_input.allFinite()),
            "AdaptiveEpc: ControllerInput.applied_input must be empty or " << input_size()
                                                                           << " finite entries");
  EPC_CHECK(settings_.query != LearnerQuery::kReference || input.reference_input.cols() == 0 ||
                input.reference_input.rows() == input_size(),
            "AdaptiveEpc: ControllerInput.reference_input must have " << input_size() << " rows");
  EPC_CHECK(!settings_.along_horizon || input.reference_input.cols() == 0 ||
                input.reference_input.cols() == horizon(),
            "AdaptiveEpc: along_horizon needs ControllerInput.reference_input with "
                << horizon() << " columns, got " << input.reference_input.cols());
  // The command the plant received over the last step replaces this controller's own.
  if (input.applied_input.size() > 0) u_prev_ = input.applied_input;
  if (have_previous_) LearnPreviousStep(input.x);  // step 1
  StackPredictionQuery(input);                     // step 2
  p_hat_ = estimator_->Estimate(z_);
  // The learner's uncertainty at the query as process noise of Robust EPC's belief (Sect. 7.2);
  // a no-op unless its settings ask for it.
  if (robust_ != nullptr) robust_->SetLearnedProcessNoise(estimator_->raw_stddev());
  // Step 4: the adapted model (4.1) and the compensating input of (4.2).
  c_tilde_ = setup_->model.c + p_hat_;
  disturbance_.noalias() = b_pinv_ * p_hat_;
  if (settings_.compensate) u_p_ = -disturbance_;
  if (settings_.along_horizon) {
    EvaluateAlongHorizon(input);
    if (epc_ != nullptr) {
      epc_->SetStepOffsets(c_steps_, u_p_steps_);
    } else {
      explicit_->SetStepOffsets(c_steps_, u_p_steps_);
    }
  } else if (epc_ != nullptr) {
    epc_->SetOffset(c_tilde_, u_p_);
  } else {
    explicit_->SetOffset(c_tilde_, u_p_);
  }

  const ControllerOutput& inner = inner_->Compute(input);
  out->u = inner.u;
  out->u_unclamped = inner.u_unclamped;
  out->status = inner.status;
  out->controller_index = inner.controller_index;
  out->qp_iterations = inner.qp_iterations;
  out->candidates = inner.candidates;
  out->disturbance_estimate = disturbance_;
  x_prev_ = input.x;
  u_prev_ = inner.u;
  if (settings_.context_size > 0) context_prev_ = input.context;
  have_previous_ = true;
}

const RobustEpc* FindRobustEpc(const Controller& c) {
  const Controller* inner = &c;
  if (const auto* a = dynamic_cast<const AdaptiveEpc*>(inner)) inner = &a->inner();
  return dynamic_cast<const RobustEpc*>(inner);
}

}  // namespace epc
