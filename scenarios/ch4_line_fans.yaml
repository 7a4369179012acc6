name: ch4_line_fans
description: "Ch. 4.2.2: 12 laps of a line along y in the 2-fan wind field (about 6 m/s along -x) with a 1.0 m/s velocity limit; translational EPC-LWPR. Variants give the rows of Table 4.1: L1 adaptive control, EPC-Luenberger, EPC-LWPR, EPC-ISSGPR"
thesis:
  chapter: 4
  table: "4.1"
  cross_track_mean_m: {l1: 0.0422, epc_luenberger: 0.0334, epc_lwpr: -0.0019, epc_issgpr: 0.0032, epc_lwpr_second_half: -0.0016, epc_issgpr_second_half: 0.0001}
  cross_track_std_m: {l1: 0.0518, epc_luenberger: 0.0527, epc_lwpr: 0.0623, epc_issgpr: 0.0514, epc_lwpr_second_half: 0.0587, epc_issgpr_second_half: 0.0494}
  velocity_limit: "L1 violates the 1.0 m/s limit repeatedly; every EPC variant satisfies it (LWPR: minor violations)"
  # Fig. 4.15 decides no finding: the x-axis disturbance each controller's adaptation estimates.
  overlays:
    - {title: "The x-axis disturbance acceleration each controller's adaptation estimates", signal: disturbance, thesis: "4.15", rows: [l1_adaptive, epc_luenberger, epc_lwpr, epc_issgpr]}
  findings:
    - {claim: "LWPR removes the mean cross-track error the Luenberger observer leaves (Table 4.1)", thesis: "|mean| 0.0019 vs 0.0334 m", figure: {signal: "error:px", thesis: "4.16", rows: [l1_adaptive, epc_luenberger, epc_lwpr, epc_issgpr]}, metric: cross_track_abs_mean_m, lower: epc_lwpr, than: epc_luenberger,
       cause: "measured: our Luenberger observer leaves no mean error (|mean| 0.0007 m, 0.0006 to 0.0008 m with its gain or the filter cutoff halved or doubled). The fan field is static along the line and the observer converges within a fraction of a 3 s leg. LWPR's estimate is the noisier one (cross-track std 0.092 vs 0.049 m, 0.076 vs 0.044 m without turbulence, 3 seeds); evaluated along the 0.2 s window (epc_lwpr_along_horizon) it does not help (|mean| 0.0097 ± 0.0067 m, std 0.096 m)",
       sensitivity: [{label: cutoff, keys: [control.outer.settings.learner.filter.cutoff_hz]}, {label: observer_gain, keys: [control.outer.settings.learner.luenberger.gain]}]}
    - {claim: "ISSGPR removes the mean cross-track error the Luenberger observer leaves (Table 4.1)", thesis: "|mean| 0.0032 vs 0.0334 m", figure: {signal: "error:px", thesis: "4.16", rows: [l1_adaptive, epc_luenberger, epc_lwpr, epc_issgpr]}, metric: cross_track_abs_mean_m, lower: epc_issgpr, than: epc_luenberger,
       cause: "measured: our Luenberger observer leaves no mean error (|mean| 0.0007 m, 0.0006 to 0.0008 m with its gain or the filter cutoff halved or doubled). The fan field is static along the line and the observer converges within a fraction of a 3 s leg. LWPR's estimate is the noisier one (cross-track std 0.092 vs 0.049 m, 0.076 vs 0.044 m without turbulence, 3 seeds); evaluated along the 0.2 s window (epc_lwpr_along_horizon) it does not help (|mean| 0.0097 ± 0.0067 m, std 0.096 m)"}
    - {claim: "EPC-Luenberger and L1 leave a comparable mean error, both larger than LWPR's (Table 4.1)", thesis: "|mean| 0.0019 vs 0.0422 m", figure: {signal: "error:px", thesis: "4.16", rows: [l1_adaptive, epc_luenberger, epc_lwpr, epc_issgpr]}, metric: cross_track_abs_mean_m, lower: epc_lwpr, than: l1_adaptive,
       cause: "measured: the Luenberger observer L1 shares leaves no mean error (|mean| 0.0007 m, 0.0006 to 0.0008 m with its gain or the filter cutoff halved or doubled). The fan field is static along the line and the observer converges within a fraction of a 3 s leg. LWPR's estimate is the noisier one (cross-track std 0.092 vs 0.049 m, 0.076 vs 0.044 m without turbulence, 3 seeds); evaluated along the 0.2 s window (epc_lwpr_along_horizon) it does not help (|mean| 0.0097 ± 0.0067 m, std 0.096 m)"}
    - {claim: "ISSGPR has a smaller cross-track spread than LWPR (Table 4.1)", thesis: "std 0.0514 vs 0.0623 m", figure: {signal: "error:px", thesis: "4.16", rows: [l1_adaptive, epc_luenberger, epc_lwpr, epc_issgpr]}, metric: cross_track_std_m, lower: epc_issgpr, than: epc_lwpr}
    - {claim: "L1 violates the velocity limit more than EPC (Fig. 4.14)", thesis: "repeated violations", figure: {thesis: "4.14", rows: [l1_adaptive, epc_luenberger, epc_lwpr, epc_issgpr]}, metric: max_violation_velocity_mps, lower: epc_luenberger, than: l1_adaptive}
    - {claim: "EPC-LWPR's velocity violations are minor (Fig. 4.14)", thesis: "minor", figure: {thesis: "4.14", rows: [l1_adaptive, epc_luenberger, epc_lwpr, epc_issgpr]}, metric: max_violation_velocity_mps, row: epc_lwpr, at_most: 0.05,
       cause: "measured: the violations come from the turbulence (sigma 0.3 m/s). Without it the largest violation is 0.010 m/s (LWPR) and 0.005 m/s (ISSGPR, Luenberger)"}
    - {claim: "EPC-ISSGPR holds the velocity limit (Fig. 4.14)", thesis: "held", figure: {thesis: "4.14", rows: [l1_adaptive, epc_luenberger, epc_lwpr, epc_issgpr]}, metric: max_violation_velocity_mps, row: epc_issgpr, at_most: 0.05,
       cause: "measured: the violations come from the turbulence (sigma 0.3 m/s). Without it the largest violation is 0.010 m/s (LWPR) and 0.005 m/s (ISSGPR, Luenberger)"}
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
      # The flatness force m (a + g e3) is the nominal input u_r (Sect. 6.1.1).
      track_reference_input: true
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
        # Unspecified in the thesis: 1 Hz for every adaptive row, L1 included ("the low-pass
        # filter bandwidth is equivalent"); REPORT.md shows it halved and doubled.
        filter: {cutoff_hz: 1.0}
  inner:
    controller: lqr
    rate_hz: 200
    settings: {horizon: 15, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100]}
metrics: {cross_track_axis: [1, 0, 0], velocity_limit_mps: 1.0, velocity_axes: [1]}
variants:
  # "Both L1 and the first EPC instance use the same Luenberger observer" (Sect. 4.2.2): the
  # same gain, the same filter, and the nominal gains of EPC's unconstrained law.
  l1_adaptive:
    control.outer.controller: l1_adaptive
    control.outer.settings:
      cutoff_hz: 1.0
      observer_gain: 0.2
      nominal: {type: lqr, settings: {horizon: 20, Q: [30, 30, 30, 4, 4, 4], R: [0.5, 0.5, 0.5], track_reference_input: true}}
  epc_luenberger:
    control.outer.settings.learner:
      type: luenberger
      luenberger: {gain: 0.2}
      filter: {cutoff_hz: 1.0}
  epc_lwpr: {}
  epc_issgpr:
    control.outer.settings.learner: &issgpr_learner
      type: issgpr
      issgpr:
        num_frequencies: 100
        length_scales: [1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0]
        signal_std: 1.0
        noise_std: 0.05
        norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
      gate_threshold: 0.05
      filter: {cutoff_hz: 1.0}
  # Beyond the thesis: the learned perturbation evaluated along the reference window, one c~_j
  # per horizon step (learner.along_horizon; AdaptiveEpc step 4), so the model leads where the
  # wind changes along the line; the rows above keep the thesis's one c~ for the horizon.
  epc_lwpr_along_horizon:
    control.outer.settings.learner.along_horizon: true
  epc_issgpr_along_horizon:
    control.outer.settings.learner: *issgpr_learner
    control.outer.settings.learner.along_horizon: true
