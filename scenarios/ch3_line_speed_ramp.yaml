name: ch3_line_speed_ramp
description: "Ch. 3.2.1: line back and forth with leg speeds from 0.6 to 3.0 m/s on the full 12-state model (N=10, 20 ms prediction steps, 200 Hz). Variants: linear_mpc about hover, lqr (the thesis PD row: finite-horizon LQR gains), npe, online_nmpc (the NLP every step)"
thesis:
  chapter: 3
  figures: ["3.2", "3.3"]
  finding: "NPE has lower tracking error and less severe roll than PD and linear MPC; linear MPC keeps a sustained tracking error and large roll from its hover linearization; PD overshoots and oscillates at high speed"
seed: 1
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03}
trajectory:
  type: line
  start: [0.0, -1.8, 1.0]
  end: [0.0, 1.8, 1.0]
  leg_speeds_mps: [0.6, 0.6, 1.2, 1.2, 1.8, 1.8, 2.4, 2.4, 3.0, 3.0]
control:
  structure: single
  loop:
    controller: linear_mpc
    rate_hz: 200
    settings: &mpc
      horizon: 10
      step_s: 0.02
      # [p; v; roll, pitch, yaw; body rates] and [F; tau]
      Q: [40, 40, 40, 4, 4, 4, 2, 2, 2, 0.05, 0.05, 0.05]
      R: [0.05, 20, 20, 20]
      state_bounds:
        - {index: 3, lower: -3.5, upper: 3.5}
        - {index: 4, lower: -3.5, upper: 3.5}
        - {index: 5, lower: -2.0, upper: 2.0}
        - {index: 6, lower: -0.6, upper: 0.6}
        - {index: 7, lower: -0.6, upper: 0.6}
metrics: {cross_track_axis: [1, 0, 0]}
variants:
  linear_mpc: {}
  lqr:
    control.loop.controller: lqr
    control.loop.settings: {horizon: 10, step_s: 0.02, Q: [40, 40, 40, 4, 4, 4, 2, 2, 2, 0.05, 0.05, 0.05], R: [0.05, 20, 20, 20]}
  npe:
    control.loop.controller: npe
    control.loop.settings:
      horizon: 10
      step_s: 0.02
      Q: [40, 40, 40, 4, 4, 4, 2, 2, 2, 0.05, 0.05, 0.05]
      R: [0.05, 20, 20, 20]
      state_bounds:
        - {index: 3, lower: -3.5, upper: 3.5}
        - {index: 4, lower: -3.5, upper: 3.5}
        - {index: 5, lower: -2.0, upper: 2.0}
        - {index: 6, lower: -0.6, upper: 0.6}
        - {index: 7, lower: -0.6, upper: 0.6}
      table_capacity: 50
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.005}
  # The NLP every step (Table 3.1's baseline); unconstrained by the 200 Hz budget in simulation.
  online_nmpc:
    control.loop.controller: online_nmpc
    control.loop.settings:
      horizon: 10
      step_s: 0.02
      Q: [40, 40, 40, 4, 4, 4, 2, 2, 2, 0.05, 0.05, 0.05]
      R: [0.05, 20, 20, 20]
      state_bounds:
        - {index: 3, lower: -3.5, upper: 3.5}
        - {index: 4, lower: -3.5, upper: 3.5}
        - {index: 5, lower: -2.0, upper: 2.0}
        - {index: 6, lower: -0.6, upper: 0.6}
        - {index: 7, lower: -0.6, upper: 0.6}
