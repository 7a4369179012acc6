name: ch4_ellipse_torque_region
description: "Ch. 4.2.1: 10 laps of an ellipse at 0.7 m/s through a region with a constant torque about x and y; attitude EPC-LWPR (N=15, 200 Hz) under torque limits tighter than the nominal commands. Variants: without adaptation (Fig. 4.5), and with loosened torque limits EPC-LWPR vs EPC-Luenberger vs L1 adaptive control (Fig. 4.7)"
thesis:
  chapter: 4
  figures: ["4.3", "4.4", "4.5", "4.7"]
  controllers_learned: 22
  query_time_ms: {mean: 0.77, std: 0.75, platform: "ODROID-XU4 2 GHz ARM"}
  qp_time_ms: {mean: 4.7, std: 3.2}
  peak_error_reduction_vs_l1: 0.268
  peak_error_reduction_vs_luenberger: 0.172
seed: 1
plant:
  type: quadrotor
  vehicle: thesis_790g
  motor_time_constant_s: 0.03
disturbances:
  # The region straddles the far (-x) end of the ellipse; the torque is half the EPC torque limit.
  - {type: region_torque, min: [-1.4, -0.6, 0.0], max: [-0.6, 0.6, 3.0], torque_nm: [0.025, 0.025, 0.0]}
trajectory:
  type: ellipse
  center: [0.0, 0.0, 1.0]
  axis1: [1.0, 0.0, 0.0]
  axis2: [0.0, 0.6, 0.0]
  speed_mps: 0.7
  laps: 10
control:
  outer:
    controller: lqr
    rate_hz: 100
    settings:
      horizon: 20
      Q: [30, 30, 30, 4, 4, 4]
      R: [0.5, 0.5, 0.5]
  inner:
    controller: epc
    rate_hz: 200
    settings:
      horizon: 15
      Q: [400, 400, 100, 4, 4, 1]
      R: [10, 10, 100]
      # Torque limits tighter than what a large attitude error asks for (Sect. 4.2.1).
      input_bounds: {lower: [-0.05, -0.05, -0.02], upper: [0.05, 0.05, 0.02]}
      state_bounds: [{index: 0, lower: -0.5, upper: 0.5}, {index: 1, lower: -0.5, upper: 0.5}]
      max_table_size: 100
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.01}
      # Model adaptation (Sect. 4.1.1): z = [attitude; rates; torques] -> p (6).
      learner: &lwpr
        type: lwpr
        lwpr:
          norm_in: [0.3, 0.3, 0.3, 2.0, 2.0, 2.0, 0.05, 0.05, 0.02]
          norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
          init_D: 1.0
          init_alpha: 100
          w_gen: 0.2
        gate_threshold: 0.05
        filter: {cutoff_hz: 1.0}
metrics:
  torque_limit_nm: [0.05, 0.05, 0.02]
variants:
  epc_lwpr: {}
  epc_issgpr:
    control.inner.settings.learner:
      type: issgpr
      issgpr:
        num_frequencies: 100
        length_scales: [0.5, 0.5, 1.0, 3.0, 3.0, 3.0, 0.08, 0.08, 0.04]
        signal_std: 1.0
        noise_std: 0.05
        norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
      gate_threshold: 0.05
      filter: {cutoff_hz: 1.0}
  epc_no_adaptation:
    control.inner.settings.learner: ~
  # Fig. 4.7: L1 adaptive control cannot respect input bounds, so the comparison loosens them.
  epc_lwpr_loose_limits:
    control.inner.settings.input_bounds: {lower: [-0.5, -0.5, -0.1], upper: [0.5, 0.5, 0.1]}
    metrics.torque_limit_nm: [0.5, 0.5, 0.1]
  epc_luenberger_loose_limits:
    control.inner.settings.input_bounds: {lower: [-0.5, -0.5, -0.1], upper: [0.5, 0.5, 0.1]}
    control.inner.settings.learner:
      type: luenberger
      luenberger: {gain: 0.2}
      filter: {cutoff_hz: 1.0}
    metrics.torque_limit_nm: [0.5, 0.5, 0.1]
  l1_adaptive_loose_limits:
    control.inner.controller: l1_adaptive
    control.inner.settings:
      # The nominal law EPC computes away from constraints: finite-horizon LQR, same Q, R, N.
      nominal: {type: lqr, settings: {horizon: 15, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100]}}
      cutoff_hz: 1.0
    metrics.torque_limit_nm: [0.5, 0.5, 0.1]
