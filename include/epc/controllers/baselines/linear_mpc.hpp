#pragma once
/// @file
/// Baselines built on the condensed QP (4.3) of a model linearized once about (x*, u*):
///
/// - `FiniteHorizonLqr`: the unconstrained MPC law @f$ u = u^* + [-\mathcal{H}^{-1} h]_{0} @f$
///   (the finite-horizon LQR gain applied to the reference window), saturated to the input box.
/// - `LinearMpc`: online QP every step with soft state constraints (slack with quadratic and exact
///   L1 penalty, as the intermediate controller (3.12)-(3.13)) and hard input constraints,
///   warm-started from the previous active set. It can never exceed its input bounds: the
///   command is the QP's first input, which satisfies them, or the safe command.

#include <memory>

#include "epc/controllers/controller.hpp"
#include "epc/core/linearize.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/qp/soft_qp_solver.hpp"

namespace epc {

/// A linear model about a nominal point, with the MPC problem posed on it.
struct LinearMpcSetup {
  MpcProblem problem;
  AffineModel model;          ///< discrete (A, B, c) about (x*, u*)
  Eigen::VectorXd x_nominal;  ///< x*
  Eigen::VectorXd u_nominal;  ///< u* (also the safe command, clamped to the input box)
};

/// Settings of LinearMpc.
struct LinearMpcSettings {
  double slack_quadratic_weight = 1e4;  ///< S in (3.13)
  double slack_linear_weight = 1e2;     ///< exact-penalty weight on the slack
  QpSettings qp;                        ///< solver settings (iteration/time limits)
  void Validate() const;
};

/// The first-step feedback gain K_0 of the finite-horizon LQR on (A, B) with the problem's
/// Q_1..Q_N and R_0..R_{N-1} (Riccati recursion P_N = Q_N, K_k = (R_k + B'P_{k+1}B)^{-1}
/// B'P_{k+1}A, P_k = Q_k + A'P_{k+1}(A - B K_k), with Q_0 = Q_1): the unconstrained MPC law about
/// a reference at the nominal point is u_0 = u* - K_0 (x - x*). A static PD law with these gains
/// is what Sect. 3.2.1 compares ("PD gains comparable to a finite horizon LQR").
/// @throws std::invalid_argument on size mismatch or an R_k + B'PB that is not positive definite.
Eigen::MatrixXd FirstStepLqrGain(const MpcProblem& problem, const AffineModel& model);

/// Unconstrained MPC (finite-horizon LQR) about a fixed linearization, or about the model given
/// by SetAffineModel (successive linearization; the Hessian is refactorized).
class FiniteHorizonLqr final : public Controller {
 public:
  explicit FiniteHorizonLqr(LinearMpcSetup setup);

 private:
  void DoCompute(const ControllerInput& input, ControllerOutput* out) override;
  bool DoSetAffineModel(const AffineModel& model) override;
  bool DoSetInputCompensation(const Eigen::VectorXd& u_p) override;

  LinearMpcSetup setup_;
  CondensedQpBuilder builder_;
  MpcStepData data_;
  CondensedQp qp_;
  Eigen::LLT<Eigen::MatrixXd> llt_{Eigen::MatrixXd::Identity(
      1, 1)};  // computed once: a default LLT leaves its status unset, and copying it is UB
  Eigen::VectorXd z_;
  bool hessian_ok_ = true;
};

/// Linear MPC with soft state and hard input constraints about a fixed linearization, or about
/// the model given by SetAffineModel (successive linearization: the QP is rebuilt).
class LinearMpc final : public Controller {
 public:
  LinearMpc(LinearMpcSetup setup, LinearMpcSettings settings = {});

  /// Slack of the last solve (size |S| N); zero when no state constraint was violated.
  const Eigen::VectorXd& last_slack() const { return solver_.result().slack; }

 private:
  void DoCompute(const ControllerInput& input, ControllerOutput* out) override;
  bool DoSetAffineModel(const AffineModel& model) override;
  bool DoSetInputCompensation(const Eigen::VectorXd& u_p) override;

  LinearMpcSetup setup_;
  LinearMpcSettings settings_;
  // False after a model whose condensed Hessian is not PD or whose rows are not finite.
  bool hessian_ok_ = true;
  CondensedQpBuilder builder_;
  MpcStepData data_;
  CondensedQp qp_;
  SoftQpSolver solver_;
  std::vector<ActiveConstraint> warm_;
};

}  // namespace epc
