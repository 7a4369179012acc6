#include "epc/controllers/baselines/online_nmpc.hpp"

#include "epc/core/check.hpp"

namespace epc {
namespace {

Eigen::VectorXd SafeInput(const MpcProblem& p, const Eigen::VectorXd& u_ref) {
  CheckSize(u_ref, p.input_size, 1, "OnlineNmpc: input_reference");
  return u_ref.cwiseMax(p.input_lower.col(0)).cwiseMin(p.input_upper.col(0));
}

}  // namespace

template <DynamicsModel Model>
OnlineNmpc<Model>::OnlineNmpc(Model model, MpcProblem problem, Eigen::VectorXd input_reference,
                              NlpSettings settings)
    : Controller("online_nmpc", problem.state_size, problem.input_size, problem.horizon,
                 SafeInput(problem, input_reference)),
      solver_(std::move(model), problem, settings),
      input_reference_(input_reference.replicate(1, problem.horizon)) {
  iterations_.reserve(200000);
}

template <DynamicsModel Model>
void OnlineNmpc<Model>::DoCompute(const ControllerInput& input, ControllerOutput* out) {
  const NlpResult& r =
      solver_.Solve(input.x, input.reference, input_reference_, have_warm_ ? &warm_ : nullptr);
  last_status_ = r.status;
  if (iterations_.size() < iterations_.capacity()) iterations_.push_back(r.iterations);
  const MpcProblem& p = solver_.problem();
  const int m = p.input_size;
  if (r.u.size() != m * p.horizon || !r.u.allFinite()) {
    have_warm_ = false;
    out->u = safe_command();
    out->status = ControllerStatus::kFallback;
    return;
  }
  out->u_unclamped = r.u.head(m);
  out->u = out->u_unclamped.cwiseMax(p.input_lower.col(0)).cwiseMin(p.input_upper.col(0));
  out->qp_iterations = r.qp_iterations;
  warm_ = SqpSolver<Model>::ShiftInputs(r.u, m);
  have_warm_ = true;
}

template class OnlineNmpc<Quadrotor>;

}  // namespace epc
