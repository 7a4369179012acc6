name: fault_motor_failure
description: "Fault: the 790 g quadrotor hovers at 1 m and at t = 3 s its front-left rotor (0, X layout) loses 30% of its thrust for good; cascade LQR outer loop, EPC attitude loop, none of which knows. Reports the deviation and that the commands stay finite and inside the actuator box; the variant loses the whole rotor and crashes (the run aborts and says so)"
thesis: {chapter: 0, note: "robustness check beyond the thesis's experiments"}
seed: 1
duration_s: 10
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03, ground_height_m: 0}
disturbances:
  - {type: motor_failure, time_s: 3.0, rotor: 0, remaining: 0.7}
trajectory: {type: hover, position: [0.0, 0.0, 1.0], duration_s: 10}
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
variants:
  partial_loss: {}
  rotor_lost:
    disturbances: [{type: motor_failure, time_s: 0.5, rotor: 0, remaining: 0.0}]
