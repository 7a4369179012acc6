name: fault_sensor_dropout
description: "Fault: the quadrotor flies the Ch. 4 line at 1 m/s on an EKF of motion capture, and the motion capture drops out for 1 s at t = 4 s (the estimator predicts through the gap); cascade LQR outer loop, EPC attitude loop. Reports the estimation and tracking errors and that the commands stay finite and inside the actuator box"
thesis: {chapter: 0, note: "robustness check beyond the thesis's experiments"}
seed: 1
duration_s: 10
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03, ground_height_m: 0}
estimator: {type: ekf, measurement: mocap, dropouts: [{begin_s: 4.0, end_s: 5.0}]}
trajectory: {type: line, start: [0.0, -1.5, 1.0], end: [0.0, 1.5, 1.0], leg_speeds_mps: [1.0, 1.0, 1.0, 1.0]}
control:
  outer:
    controller: lqr
    rate_hz: 100
    settings: {horizon: 20, Q: [30, 30, 30, 4, 4, 4], R: [0.5, 0.5, 0.5]}
  inner:
    controller: epc
    rate_hz: 200
    settings:
      horizon: 15
      Q: [400, 400, 100, 4, 4, 1]
      R: [10, 10, 100]
      max_table_size: 100
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.01}
