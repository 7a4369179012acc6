name: ch4_line_fans
description: "Ch. 4.2.2: 12 laps of a line along y in the 2-fan wind field (about 6 m/s along -x) with a 1.0 m/s velocity limit; translational EPC-LWPR. Variants give the rows of Table 4.1: L1 adaptive control, EPC-Luenberger, EPC-LWPR, EPC-ISSGPR"
thesis:
  chapter: 4
  table: "4.1"
  cross_track_mean_m: {l1: 0.0422, epc_luenberger: 0.0334, epc_lwpr: -0.0019, epc_issgpr: 0.0032, epc_lwpr_second_half: -0.0016, epc_issgpr_second_half: 0.0001}
  cross_track_std_m: {l1: 0.0518, epc_luenberger: 0.0527, epc_lwpr: 0.0623, epc_issgpr: 0.0514, epc_lwpr_second_half: 0.0587, epc_issgpr_second_half: 0.0494}
  velocity_limit: "L1 violates the 1.0 m/s limit repeatedly; every EPC variant satisfies it (LWPR: minor violations)"
seed: 1
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03}
disturbances:
  - {type: fans, layout: ch4_line}
  - {type: turbulence, sigma_mps: [0.3, 0.3, 0.15]}
trajectory:
  type: line
  start: [0.0, -1.5, 1.0]
  end: [0.0, 1.5, 1.0]
  leg_speeds_mps: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
control:
  outer:
    controller: epc
    rate_hz: 100
    settings:
      horizon: 20
      Q: [30, 30, 30, 4, 4, 4]
      R: [0.5, 0.5, 0.5]
      state_bounds: [{index: 4, lower: -1.0, upper: 1.0}]
      max_table_size: 100
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.02}
      # z = [position; velocity; world force]: the wind field is a function of position.
      learner:
        type: lwpr
        lwpr:
          norm_in: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
          norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
          init_D: 1.0
          init_alpha: 100
          w_gen: 0.2
        gate_threshold: 0.05
        filter: {cutoff_hz: 1.0}
  inner:
    controller: lqr
    rate_hz: 200
    settings: {horizon: 15, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100]}
metrics: {cross_track_axis: [1, 0, 0], velocity_limit_mps: 1.0, velocity_axes: [1]}
variants:
  l1_adaptive:
    control.outer.controller: l1_adaptive
    control.outer.settings:
      cutoff_hz: 1.0
      nominal: {type: lqr, settings: {horizon: 20, Q: [30, 30, 30, 4, 4, 4], R: [0.5, 0.5, 0.5]}}
  epc_luenberger:
    control.outer.settings.learner:
      type: luenberger
      luenberger: {gain: 0.2}
      filter: {cutoff_hz: 1.0}
  epc_lwpr: {}
  epc_issgpr:
    control.outer.settings.learner:
      type: issgpr
      issgpr:
        num_frequencies: 100
        length_scales: [1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0]
        signal_std: 1.0
        noise_std: 0.05
        norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
      gate_threshold: 0.05
      filter: {cutoff_hz: 1.0}
