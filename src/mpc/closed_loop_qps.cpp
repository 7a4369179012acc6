#include "epc/mpc/closed_loop_qps.hpp"

#include "epc/core/check.hpp"
#include "epc/qp/dense_qp_solver.hpp"

namespace epc {

QpSequence RecordClosedLoopQps(const StandardMpc& mpc, int steps) {
  EPC_CHECK(steps >= 1, "RecordClosedLoopQps: steps must be >= 1, got " << steps);
  const MpcProblem& problem = mpc.problem;
  const int m = problem.input_size;
  CondensedQpBuilder builder(problem);
  MpcStepData data;
  data.model = &mpc.model;
  data.x0 = mpc.initial_state;
  data.x_nominal = mpc.x_nominal;
  data.u_nominal = mpc.u_nominal;
  data.reference = mpc.target_state.replicate(1, problem.horizon);
  CondensedQp qp;
  builder.Build(data, &qp);

  QpSequence seq;
  seq.problem = mpc.name;
  seq.horizon = problem.horizon;
  seq.dt = problem.dt;
  seq.H = qp.H;
  seq.A = qp.SB;
  DenseQpSolver solver(qp.num_variables(), qp.num_state_rows());
  solver.SetHessian(qp.H);
  std::vector<ActiveConstraint> warm;
  Eigen::VectorXd x = mpc.initial_state;
  for (int k = 0; k < steps; ++k) {
    data.x0 = x;
    builder.UpdateOffsets(data, &qp);
    // Solve(h, A, ...) as a user of the exported file would call it (python/tests/test_qp.py
    // replays the file through the Python module and expects the same iterations).
    const QpResult& res = solver.Solve(qp.h, qp.SB, qp.state_lower, qp.state_upper, qp.input_lower,
                                       qp.input_upper, warm);
    RecordedQp rec{
        x,          qp.h,  qp.state_lower, qp.state_upper, qp.input_lower, qp.input_upper,
        res.status, res.z, res.active_set, res.iterations};
    seq.steps.push_back(std::move(rec));
    warm = res.active_set;
    // First input of the solution; the nominal input if the solve failed (a safe fallback).
    const Eigen::VectorXd du =
        res.status == QpStatus::kSolved ? Eigen::VectorXd(res.z.head(m)) : Eigen::VectorXd::Zero(m);
    x = mpc.x_nominal + mpc.model.A * (x - mpc.x_nominal) + mpc.model.B * du + mpc.model.c;
  }
  return seq;
}

}  // namespace epc
