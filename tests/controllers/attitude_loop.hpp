#pragma once
// The attitude loop of the standard problems (n = 6, m = 3) as a ControlLoopSpec, for the
// registry tests.
#include "epc/controllers/registry.hpp"
#include "epc/mpc/standard_problems.hpp"

namespace epc::testing {

inline ControlLoopSpec AttitudeLoop() {
  const StandardMpc mpc = MakeStandardMpc("attitude", 15);
  ControlLoopSpec spec;
  spec.model_name = "quadrotor_attitude";
  spec.dt = mpc.problem.dt;
  spec.model = mpc.model;
  spec.x_nominal = mpc.x_nominal;
  spec.u_nominal = mpc.u_nominal;
  spec.input_lower = mpc.problem.input_lower.col(0);
  spec.input_upper = mpc.problem.input_upper.col(0);
  return spec;
}

}  // namespace epc::testing
