name: ch3_takeoff_landing
description: "Ch. 3.2.1: repeated 1.5 m altitude steps from an empty controller table with z-velocity and thrust limits; NPE on the 12-state model (N=10, 20 ms steps, 200 Hz): controller usage per sequence (Fig. 3.4) and Table 3.1 timings; rerun with --db-in from a --db-out table for Fig. 3.6"
thesis:
  chapter: 3
  figures: ["3.4", "3.5", "3.6"]
  controllers_learned: 36
  table_3_1: {query_ms: 1.107, intermediate_ms: 0.923, nlp_ms: 1412.6, local_qp_ms: 6.232, add_element_ms: 1.404, control_iterations: 20807, nlp_solves: 36}
  # Fig. 3.6: the same sequences again, starting from the table the first run learned.
  database_from: {npe_stored_table: npe}
  findings:
    - claim: "NPE largely holds the z-velocity limit; violations come from the unmodeled motor lag (Fig. 3.5)"
      thesis: "minimal violations"
      metric: max_violation_velocity_mps
      row: npe
      at_most: 0.05
    - claim: "With the stored table the intermediate controller is used less (Fig. 3.6)"
      thesis: "never applied"
      metric: intermediate_fraction
      lower: npe_stored_table
      than: npe
    - claim: "With the stored table the intermediate controller is never applied (Fig. 3.6)"
      thesis: "0"
      metric: intermediate_fraction
      row: npe_stored_table
      at_most: 0
      cause: "measured (seeds 1-3, `epc run ... --variant npe --db-out` then `--variant npe_stored_table --db-in`): the second flight adds 3, 2 and 0 laws to the 39, 41 and 44 of the first, each at a state the first flight did not visit because the sensing noise differs (e.g. vz 1.03 m/s at 0.10 m on take-off, seed 1); the intermediate controller runs for the step before each law is stored (3, 2 and 0 steps of 20,000)"
seed: 1
# The effect Sect. 3.2.1 names: the motor time constant (no drag).
# State feedback as the thesis's vehicles had it (App. A.2, A.3.1): motion capture and the gyro
# at their own noise levels through the state estimator, so each seed is a trial.
estimator: {type: ekf, measurement: mocap_gyro}
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03, rotor_drag: [0, 0, 0], quadratic_drag: 0}
trajectory: {type: steps, step_height_m: 1.5, hold_time_s: 4.0, cycles: 12}
control:
  structure: single
  loop:
    controller: npe
    rate_hz: 200
    settings:
      horizon: 10
      step_s: 0.02
      Q: [40, 40, 40, 4, 4, 4, 2, 2, 2, 0.05, 0.05, 0.05]
      R: [0.05, 20, 20, 20]
      state_bounds: [{index: 5, lower: -1.5, upper: 1.5}]
      input_bounds: {lower: [3.0, -0.5, -0.5, -0.1], upper: [12.0, 0.5, 0.5, 0.1]}
      table_capacity: 50
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.005}
metrics: {velocity_limit_mps: 1.5, velocity_axes: [2]}
variants:
  npe: {}
  npe_stored_table: {}
