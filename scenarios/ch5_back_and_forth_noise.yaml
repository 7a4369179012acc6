name: ch5_back_and_forth_noise
description: "Ch. 5.2.2: five line laps between waypoints 3.6 m apart at up to 2.7 m/s, with Gaussian position noise (sigma 0.03 m) injected into motion capture where |y| < 0.5 m and broadcast to the EKF; velocity limit 2.5 m/s along the line. Robust EPC (N = 25, 100 Hz, alpha = 0.001, intermediate N = 10) vs L1 adaptive control, EPC and R-MPC (N = 10)"
thesis:
  chapter: 5
  figures: ["5.6", "5.7", "5.8", "5.9"]
  table_5_1: {query_ms: 1.089, intermediate_ms: 1.303, solve_qp_ms: 4.427, add_element_ms: 4.891}
  velocity_limit: "the thesis does not state the limit of Fig. 5.9; ours is 2.5 m/s, below the 2.7 m/s peak of the reference, so that it binds"
seed: 1
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03}
estimator: {type: ekf, measurement: ch5_line_noise}
trajectory:
  type: line
  start: [0.0, -1.8, 1.0]
  end: [0.0, 1.8, 1.0]
  leg_speeds_mps: [2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7]
control:
  outer:
    controller: robust_epc
    rate_hz: 100
    settings: &robust
      horizon: 25
      Q: [30, 30, 30, 4, 4, 4]
      R: [0.5, 0.5, 0.5]
      # The infinite-horizon cost-to-go closes both horizons: the N = 25 law and the N = 10
      # intermediate controller then share one LQR gain (Sect. 5.2.2).
      Qf: dare
      track_reference_input: true
      state_bounds: [{index: 4, lower: -2.5, upper: 2.5}]
      max_table_size: 100
      intermediate_horizon: 10
      worker: {mode: deterministic, latency_s: 0.02}
      alpha: 0.001
      # Per 10 ms prediction step, the EKF's process noise (position 1e-4 m, velocity 0.02 m/s
      # per 5 ms plant step) over two plant steps.
      process_noise_std: [1.4e-4, 1.4e-4, 1.4e-4, 0.028, 0.028, 0.028]
      learner:
        type: luenberger
        luenberger: {gain: 0.2}
        filter: {cutoff_hz: 0.5}
  inner:
    controller: lqr
    rate_hz: 200
    settings: {horizon: 15, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100]}
metrics: {cross_track_axis: [1, 0, 0], velocity_limit_mps: 2.5, velocity_axes: [1]}
variants:
  robust_epc: {}
  epc:
    control.outer.controller: epc
    control.outer.settings:
      horizon: 25
      Q: [30, 30, 30, 4, 4, 4]
      R: [0.5, 0.5, 0.5]
      Qf: dare
      track_reference_input: true
      state_bounds: [{index: 4, lower: -2.5, upper: 2.5}]
      max_table_size: 100
      intermediate_horizon: 10
      worker: {mode: deterministic, latency_s: 0.02}
      learner: {type: luenberger, luenberger: {gain: 0.2}, filter: {cutoff_hz: 0.5}}
  robust_mpc:
    control.outer.controller: robust_mpc
    control.outer.settings:
      horizon: 10
      Q: [30, 30, 30, 4, 4, 4]
      R: [0.5, 0.5, 0.5]
      Qf: dare
      track_reference_input: true
      state_bounds: [{index: 4, lower: -2.5, upper: 2.5}]
      alpha: 0.001
      process_noise_std: [1.4e-4, 1.4e-4, 1.4e-4, 0.028, 0.028, 0.028]
  l1_adaptive:
    control.outer.controller: l1_adaptive
    control.outer.settings:
      cutoff_hz: 0.5
      observer_gain: 0.2
      nominal: {type: lqr, settings: {horizon: 25, Q: [30, 30, 30, 4, 4, 4], R: [0.5, 0.5, 0.5], Qf: dare, track_reference_input: true}}
  robust_epc_lwpr:
    control.outer.settings.learner:
      type: lwpr
      lwpr:
        norm_in: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
        norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
        init_D: 1.0
        init_alpha: 100
        w_gen: 0.2
      gate_threshold: 0.05
      filter: {cutoff_hz: 0.5}
  robust_epc_issgpr:
    control.outer.settings.learner:
      type: issgpr
      issgpr:
        num_frequencies: 100
        length_scales: [1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0]
        signal_std: 1.0
        noise_std: 0.05
        norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
      gate_threshold: 0.05
      filter: {cutoff_hz: 0.5}
