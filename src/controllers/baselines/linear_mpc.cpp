#include "epc/controllers/baselines/linear_mpc.hpp"

#include <numeric>

#include "epc/core/check.hpp"
#include "epc/core/failsafe_eigen.hpp"
#include "epc/mpc/riccati.hpp"

namespace epc {
namespace {

Eigen::VectorXd ClampedNominal(const LinearMpcSetup& s) {
  return s.u_nominal.cwiseMax(s.problem.input_lower.col(0)).cwiseMin(s.problem.input_upper.col(0));
}

MpcStepData MakeStepData(const LinearMpcSetup& s) {
  MpcStepData d;
  d.x0 = s.x_nominal;
  d.x_nominal = s.x_nominal;
  d.u_nominal = s.u_nominal;
  d.reference = s.x_nominal.replicate(1, s.problem.horizon);
  d.u_compensation = Eigen::VectorXd::Zero(s.problem.input_size);
  return d;
}

void CheckSetup(const LinearMpcSetup& s) {
  s.problem.Validate();
  CheckSize(s.x_nominal, s.problem.state_size, 1, "LinearMpcSetup.x_nominal");
  CheckSize(s.u_nominal, s.problem.input_size, 1, "LinearMpcSetup.u_nominal");
}

}  // namespace

void LinearMpcSettings::Validate() const {
  EPC_CHECK(slack_quadratic_weight > 0.0,
            "LinearMpcSettings.slack_quadratic_weight must be > 0, got " << slack_quadratic_weight);
  EPC_CHECK(slack_linear_weight >= 0.0,
            "LinearMpcSettings.slack_linear_weight must be >= 0, got " << slack_linear_weight);
  qp.Validate();
}

FiniteHorizonLqr::FiniteHorizonLqr(LinearMpcSetup setup)
    : Controller("lqr", setup.problem.state_size, setup.problem.input_size, setup.problem.horizon,
                 (CheckSetup(setup), ClampedNominal(setup))),
      setup_(std::move(setup)),
      builder_(setup_.problem),
      data_(MakeStepData(setup_)) {
  data_.model = &setup_.model;
  builder_.Build(data_, &qp_);
  FailsafeCompute(&llt_, qp_.H);  // the 1 x 1 default is resized (core/failsafe_eigen.hpp)
  EPC_CHECK(llt_.info() == Eigen::Success, "FiniteHorizonLqr: condensed Hessian is not PD");
  z_.resize(qp_.num_variables());
}

bool FiniteHorizonLqr::DoSetAffineModel(const AffineModel& model) {
  setup_.model = model;
  builder_.Build(data_, &qp_);
  FailsafeCompute(&llt_, qp_.H);
  hessian_ok_ = llt_.info() == Eigen::Success;
  return true;
}

void FiniteHorizonLqr::DoCompute(const ControllerInput& input, ControllerOutput* out) {
  if (!hessian_ok_) {
    out->u = safe_command();
    out->status = ControllerStatus::kFallback;
    return;
  }
  data_.x0 = input.x;
  data_.reference = input.reference;
  SetInputReference(setup_.problem, input.reference_input, &data_);
  builder_.UpdateOffsets(data_, &qp_);
  z_ = -qp_.h;
  llt_.solveInPlace(z_);
  const int m = input_size();
  out->u_unclamped = setup_.u_nominal + z_.head(m);
  out->u = out->u_unclamped.cwiseMax(setup_.problem.input_lower.col(0))
               .cwiseMin(setup_.problem.input_upper.col(0));
}

LinearMpc::LinearMpc(LinearMpcSetup setup, LinearMpcSettings settings)
    : Controller("linear_mpc", setup.problem.state_size, setup.problem.input_size,
                 setup.problem.horizon, (CheckSetup(setup), ClampedNominal(setup))),
      setup_(std::move(setup)),
      settings_((settings.Validate(), settings)),
      builder_(setup_.problem),
      data_(MakeStepData(setup_)) {
  data_.model = &setup_.model;
  builder_.Build(data_, &qp_);
  SoftConstraintSettings soft;
  soft.rows.resize(static_cast<std::size_t>(qp_.num_state_rows()));
  std::iota(soft.rows.begin(), soft.rows.end(), 0);
  soft.quadratic_weight = settings_.slack_quadratic_weight;
  soft.linear_weight = settings_.slack_linear_weight;
  solver_.Setup(qp_.num_variables(), qp_.num_state_rows(), soft, settings_.qp);
  EPC_CHECK(solver_.SetHessian(qp_.H), "LinearMpc: condensed Hessian is not positive definite");
  EPC_CHECK(solver_.SetConstraints(qp_.SB), "LinearMpc: the condensed state rows are not finite");
  warm_.reserve(static_cast<std::size_t>(2 * (qp_.num_variables() + qp_.num_state_rows())));
}

bool FiniteHorizonLqr::DoSetInputCompensation(const Eigen::VectorXd& u_p) {
  data_.u_compensation = u_p;
  return true;
}

bool LinearMpc::DoSetInputCompensation(const Eigen::VectorXd& u_p) {
  data_.u_compensation = u_p;
  return true;
}

bool LinearMpc::DoSetAffineModel(const AffineModel& model) {
  setup_.model = model;
  builder_.Build(data_, &qp_);
  // The rows S B are fixed while the model is: handed over once, not at every step.
  hessian_ok_ = solver_.SetHessian(qp_.H) && solver_.SetConstraints(qp_.SB);
  return true;
}

void LinearMpc::DoCompute(const ControllerInput& input, ControllerOutput* out) {
  if (!hessian_ok_) {
    out->u = safe_command();
    out->status = ControllerStatus::kFallback;
    warm_.clear();
    return;
  }
  data_.x0 = input.x;
  data_.reference = input.reference;
  SetInputReference(setup_.problem, input.reference_input, &data_);
  builder_.UpdateOffsets(data_, &qp_);
  const SoftQpResult& r = solver_.Solve(qp_.h, qp_.state_lower, qp_.state_upper, qp_.input_lower,
                                        qp_.input_upper, warm_);
  out->qp_iterations = r.iterations;
  if (r.status != QpStatus::kSolved) {
    out->u = safe_command();
    out->status = ControllerStatus::kFallback;
    warm_.clear();
    return;
  }
  warm_.assign(r.active_set.begin(), r.active_set.end());
  out->u = setup_.u_nominal + r.z.head(input_size());
}

Eigen::MatrixXd FirstStepLqrGain(const MpcProblem& problem, const AffineModel& model) {
  problem.Validate();
  const int n = problem.state_size, m = problem.input_size;
  CheckSize(model.A, n, n, "FirstStepLqrGain: A");
  CheckSize(model.B, n, m, "FirstStepLqrGain: B");
  std::vector<Eigen::MatrixXd> gains;
  Eigen::MatrixXd P;
  RiccatiWorkspace ws;
  EPC_CHECK(FiniteHorizonLqrGains(problem, model.A, model.B, &gains, &P, &ws),
            "FirstStepLqrGain: some R_k + B'PB is not positive definite");
  return gains.front();
}

}  // namespace epc
