// Linear MPC and EPC (Alg. 4.1) on a problem of your own, from (A, B, Q, R, N).
//
// The plant is a double integrator (position, velocity) with a 0.1 s step, |u| <= 1 and a speed
// limit |v| <= 1. Both controllers pose the MPC problem (4.2) on the same model; EPC answers a
// state from its database of affine laws when one passes the KKT test (a "hit") and otherwise
// applies its short-horizon intermediate QP while the full QP is solved and stored. The loop flies
// EPC and asks the linear MPC at the same states, so the two commands can be compared: on a hit
// they are the same optimum. Exits non-zero if they differ, a bound is broken, the state does not
// reach the origin, or the repeated flight hits no more often than the first.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "epc/controllers/baselines/linear_mpc.hpp"
#include "epc/controllers/epc/epc.hpp"
#include "epc/core/linearize.hpp"
#include "epc/mpc/mpc_problem.hpp"

int main() {
  // ---- the problem: x_{k+1} = A x_k + B u_k, cost (4.2) with Q, R over N steps ----
  const double dt = 0.1;
  const int N = 20;
  Eigen::MatrixXd A(2, 2), B(2, 1);
  A << 1.0, dt, 0.0, 1.0;
  B << 0.5 * dt * dt, dt;
  const Eigen::MatrixXd Q = Eigen::Vector2d(10.0, 1.0).asDiagonal();
  const Eigen::MatrixXd R = Eigen::MatrixXd::Constant(1, 1, 0.1);

  epc::MpcProblem problem = epc::MpcProblem::Uniform(N, dt, Q, R, /*Qf=*/Q);
  problem.SetInputBounds(Eigen::VectorXd::Constant(1, -1.0), Eigen::VectorXd::Constant(1, 1.0));
  problem.SetStateBounds({1}, Eigen::VectorXd::Constant(1, -1.0),  // state 1 (velocity)
                         Eigen::VectorXd::Constant(1, 1.0));

  // The model is affine about a nominal point (x*, u*): here the origin, with no offset c.
  const epc::AffineModel model{A, B, Eigen::VectorXd::Zero(2)};
  const Eigen::VectorXd x_nominal = Eigen::VectorXd::Zero(2);
  const Eigen::VectorXd u_nominal = Eigen::VectorXd::Zero(1);  // also the safe command

  // ---- the controllers ----
  epc::LinearMpc mpc(epc::LinearMpcSetup{problem, model, x_nominal, u_nominal});
  epc::EpcSettings settings;
  // On the caller's thread, so this program's output is the same on every run; a real-time
  // loop keeps the default (a background thread, WorkerMode::kThread).
  settings.worker.mode = epc::WorkerMode::kDeterministic;
  epc::Epc epc_controller(epc::EpcSetup{"double_integrator", problem, model, x_nominal, u_nominal},
                          settings);

  // ---- the loop: three approaches to the origin from rest; the third (from 4 m again) reuses
  // what the first one learned. The reference is a window of N states (here the origin). ----
  epc::ControllerInput input;
  input.reference = Eigen::MatrixXd::Zero(2, N);
  const int steps = 100;
  double worst_difference = 0.0, worst_speed = 0.0, worst_input = 0.0, worst_final = 0.0;
  std::vector<int> hits_per_flight;
  double time = 0.0;
  for (const double start : {4.0, -3.0, 4.0}) {
    Eigen::Vector2d x(start, 0.0);
    int hits = 0;
    for (int k = 0; k < steps; ++k, time += dt) {
      input.x = x;
      input.time = time;
      const epc::ControllerOutput& e = epc_controller.Compute(input);
      if (e.status == epc::ControllerStatus::kOk) {  // a hit: a stored law gave the optimum
        ++hits;
        worst_difference = std::max(worst_difference, std::abs(e.u(0) - mpc.Compute(input).u(0)));
      }
      worst_input = std::max(worst_input, std::abs(e.u(0)));
      x = A * x + B * e.u;
      worst_speed = std::max(worst_speed, std::abs(x(1)));
    }
    std::printf(
        "from %+.0f m: %3d of %d steps hit a stored law; %2d laws stored; final "
        "(%+.1e m, %+.1e m/s)\n",
        start, hits, steps, epc_controller.database().size(), x(0), x(1));
    hits_per_flight.push_back(hits);
    worst_final = std::max(worst_final, x.norm());
  }
  std::printf("largest |u_EPC - u_MPC| on a hit: %.1e; largest |u| %.3f, |v| %.3f\n",
              worst_difference, worst_input, worst_speed);

  // The claims of this example, checked (a soft speed limit may be exceeded a little).
  const bool ok = hits_per_flight.back() > hits_per_flight.front() && worst_difference < 1e-6 &&
                  worst_input <= 1.0 + 1e-9 && worst_speed < 1.0 + 1e-3 && worst_final < 1e-2;
  std::printf("%s\n", ok ? "example ok" : "example FAILED");
  return ok ? 0 : 1;
}
