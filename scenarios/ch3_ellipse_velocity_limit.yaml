name: ch3_ellipse_velocity_limit
description: "Ch. 3.2.2: ellipse commanding 1.1 m/s along y with a 1.0 m/s limit; LQR vs NPE velocity profiles (Fig. 3.9). The thesis cascades two NPE instances (100/200 Hz, N=20); here one NPE controls the 12-state model at 200 Hz (N=10, 20 ms steps) with the same velocity limit"
thesis:
  chapter: 3
  figures: ["3.9"]
  finding: "NPE enforces the 1.0 m/s limit with minor violations; LQR follows the 1.1 m/s profile"
  findings:
    - {claim: "NPE holds the 1.0 m/s limit where LQR exceeds it (Fig. 3.9)", thesis: "minor violations vs 1.1 m/s", metric: max_violation_velocity_mps, lower: npe, than: lqr}
    - {claim: "NPE's violations of the velocity limit are minor (Fig. 3.9)", thesis: "minor", metric: max_violation_velocity_mps, row: npe, at_most: 0.05}
seed: 1
# State feedback as the thesis's vehicles had it (App. A.2, A.3.1): motion capture and the gyro
# at their own noise levels through the state estimator, so each seed is a trial.
estimator: {type: ekf, measurement: mocap_gyro}
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03}
trajectory: {type: ellipse, center: [0, 0, 1], axis1: [0.8, 0, 0], axis2: [0, 1.1, 0], speed_mps: 1.1, laps: 5}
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
      state_bounds: [{index: 4, lower: -1.0, upper: 1.0}]
      table_capacity: 50
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.005}
variants:
  npe: {}
  lqr:
    control.loop.controller: lqr
    control.loop.settings: {horizon: 10, step_s: 0.02, Q: [40, 40, 40, 4, 4, 4, 2, 2, 2, 0.05, 0.05, 0.05], R: [0.05, 20, 20, 20]}
metrics: {velocity_limit_mps: 1.0, velocity_axes: [1]}
