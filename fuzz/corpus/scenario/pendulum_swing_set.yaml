name: pendulum_swing
description: "The pendulum (Ch. 6.2.1 setup) tracks a random smooth angle trajectory at 200 Hz with N = 10 under angular-rate and torque limits; EPC (as written) and linear MPC (variant) on the same weights, both linearized each step about the estimate. The plant's bob is 10% heavier than the model's and its pivot has friction the model lacks"
thesis:
  chapter: 6
  note: "setup of Sect. 6.2.1 (states, input, N = 10, rate and torque constraints); the thesis's Ch. 6 tables come from the explicit database (ch6_pendulum), not from this run"
seed: 1
duration_s: 30
plant: {type: pendulum, true_mass_scale: 1.1, true_damping: 0.05, torque_max_nm: 3.0}
# Angles within +-0.8 rad; the reference's rate peaks above the 1.0 rad/s limit and holding
# 0.8 rad on the heavier plant needs about 1.9 N m of the 2.0 N m allowed: both limits bind.
trajectory: {type: random, duration_s: 30, max_speed_mps: 1.2, max_acceleration_mps2: 4.0,
             box_min: [-0.8, 0, 0], box_max: [0.8, 0, 0]}
estimator: {type: ekf, measurement: encoder}
control:
  structure: single
  loop:
    controller: epc
    rate_hz: 200
    relinearize: true
    settings:
      horizon: 10
      step_s: 0.02
      Q: [200, 2]
      R: [0.2]
      input_bounds: {lower: [-2.0], upper: [2.0]}
      state_bounds: [{index: 1, lower: -1.0, upper: 1.0}]
      max_table_size: 100
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.01}
metrics:
  limits: [{column: omega, lower: -1.0, upper: 1.0}, {column: tau, lower: -2.0, upper: 2.0}]
variants:
  epc: {}
  linear_mpc:
    control.loop.controller: linear_mpc
    control.loop.settings: {horizon: 10, step_s: 0.02, Q: [200, 2], R: [0.2],
                            input_bounds: {lower: [-2.0], upper: [2.0]},
                            state_bounds: [{index: 1, lower: -1.0, upper: 1.0}]}
#set duration_s=2
#set control.loop.rate_hz=50
