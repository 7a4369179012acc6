name: ch3_takeoff_landing
description: "Ch. 3.2.1: repeated 1.5 m altitude steps from an empty controller table with z-velocity and thrust limits; NPE on the 12-state model (N=10, 20 ms steps, 200 Hz): controller usage per sequence (Fig. 3.4) and Table 3.1 timings; rerun with --db-in from a --db-out table for Fig. 3.6"
thesis:
  chapter: 3
  figures: ["3.4", "3.5", "3.6"]
  controllers_learned: 36
  table_3_1: {query_ms: 1.107, intermediate_ms: 0.923, nlp_ms: 1412.6, local_qp_ms: 6.232, add_element_ms: 1.404, control_iterations: 20807, nlp_solves: 36}
seed: 1
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03}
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
