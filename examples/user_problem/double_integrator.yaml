# A user's own problem, from (A, B) to the microcontroller (README, "Your own problem"):
#   epc explicit-build examples/user_problem/double_integrator.yaml --out db.json
#   epc explicit-export db.json --scenario examples/user_problem/double_integrator.yaml \
#       --out mcu --replay-s 20
#   (then embedded/scripts/replay.sh builds and checks the firmware, on the host or in QEMU)
# The file format is documented in include/epc/runner/user_problem.hpp.
problem:
  name: double_integrator   # position (m) and velocity (m/s), force per mass (m/s^2)
  dt: 0.05                  # 20 Hz
  A: [[1, 0.05], [0, 1]]
  B: [[0.00125], [0.05]]
  u_lower: [-1]
  u_upper: [1]
  replay: {lower: [-2, -0.5], upper: [2, 0.5], hold_s: 3.0, seed: 1}
settings:
  horizon: 10
  Q: [10, 1]
  R: [0.1]
  state_bounds: [{index: 1, lower: -1, upper: 1}]
  ordering: markov            # the previous law, its successors, then every entry by usage
  # Alg. 6.1 in the state box: setpoints and starts drawn in [sample_lower, sample_upper].
  build: {sample_lower: [-2, -1], sample_upper: [2, 1], segment_s: 3.0,
          consecutive_covered: 6000, threads: 2, seed: 1}
