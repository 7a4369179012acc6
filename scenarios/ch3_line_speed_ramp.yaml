name: ch3_line_speed_ramp
description: "Ch. 3.2.1: line back and forth with leg speeds from 0.6 to 3.0 m/s on the full 12-state model (N=10, 20 ms prediction steps, 200 Hz). Variants: linear_mpc about hover, pd (static gains of the finite-horizon LQR's first step, as the thesis chooses them), npe, online_nmpc (the NLP every step), and npe on a plant with rotor and quadratic drag"
thesis:
  chapter: 3
  figures: ["3.2", "3.3"]
  finding: "NPE has lower tracking error and less severe roll than PD and linear MPC; linear MPC keeps a sustained tracking error and large roll from its hover linearization; PD overshoots and oscillates at high speed"
  findings:
    - {claim: "NPE tracks better than PD (Fig. 3.3)", thesis: "NPE below PD", metric: position_rmse_m, lower: npe, than: pd}
    - {claim: "NPE tracks better than linear MPC (Fig. 3.3)", thesis: "NPE below linear MPC", metric: position_rmse_m, lower: npe, than: linear_mpc}
    - {claim: "NPE rolls less than linear MPC (Fig. 3.3)", thesis: "less severe roll", metric: max_abs_roll_rad, lower: npe, than: linear_mpc}
    - {claim: "NPE rolls less than PD (Fig. 3.3)", thesis: "less severe roll", metric: max_abs_roll_rad, lower: npe, than: pd}
    - {claim: "NPE's peak error on the last 3.0 m/s leg is below PD's (Fig. 3.3)", thesis: "PD overshoots and oscillates at high speed", metric: position_error_peak_m_lap10, lower: npe, than: pd}
    - {claim: "NPE's peak error on the last 3.0 m/s leg is below linear MPC's (Fig. 3.3)", thesis: "linear MPC keeps a sustained error", metric: position_error_peak_m_lap10, lower: npe, than: linear_mpc}
seed: 1
# The effect Sect. 3.2.1 names: the motor time constant (no drag); npe_drag_plant adds drag.
# State feedback as the thesis's vehicles had it (App. A.2, A.3.1): motion capture and the gyro
# at their own noise levels through the state estimator, so each seed is a trial.
estimator: {type: ekf, measurement: mocap_gyro}
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03, rotor_drag: [0, 0, 0], quadratic_drag: 0}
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
  # "PD control gains ... comparable to an unconstrained version of the linear MPC (i.e., finite
  # horizon LQR)": the LQR's first-step gain on position, velocity, attitude and rate errors.
  pd:
    control.loop.controller: pd
    control.loop.settings: {gains: lqr, horizon: 10, step_s: 0.02, Q: [40, 40, 40, 4, 4, 4, 2, 2, 2, 0.05, 0.05, 0.05], R: [0.05, 20, 20, 20]}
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
  npe_drag_plant:
    plant.rotor_drag: [0.2, 0.2, 0.05]
    plant.quadratic_drag: 0.015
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
