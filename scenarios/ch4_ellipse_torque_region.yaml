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
  findings:
    - claim: "Adaptation lowers the peak error in the region once experienced (Fig. 4.5)"
      thesis: "EPC-LWPR below EPC without adaptation"
      metric: region_position_error_peak_mean_second_half_m
      lower: epc_lwpr
      than: epc_no_adaptation
      figure: {thesis: "4.5"}
      sensitivity:
        - {label: cutoff, keys: [control.inner.settings.learner.filter.cutoff_hz]}
    - claim: "Adaptation lowers the peak error in the region once experienced, at the thesis's query z = [x_k; u_k] (Fig. 4.5)"
      thesis: "EPC-LWPR below EPC without adaptation"
      metric: region_position_error_peak_mean_second_half_m
      lower: epc_lwpr_state_query
      than: epc_no_adaptation
      figure: {thesis: "4.5"}
      cause: "measured (5 seeds): at z = [x_k; u_k] on the estimated state the lead falls from 22.4% to 5.4% and varies 10 times more across seeds (0.0756 ± 0.0076 m). The estimate's error enters both x_k and u_k = -K x_k and correlates with the sample p = x_{k+1} - f(x_k, u_k), the errors-in-variables effect measured in Ch. 5 (REPORT.md, #30); the reference query removes it"
    - claim: "EPC-LWPR lowers the peak error vs L1 adaptive control (Fig. 4.7)"
      thesis: "-26.8%"
      metric: region_position_error_peak_mean_second_half_m
      lower: epc_lwpr_loose_limits
      than: l1_adaptive_loose_limits
      thesis_reduction: 0.268
      # Fig. 4.7 draws the three controllers of the two comparisons in one axes.
      figure: {thesis: "4.7", rows: [epc_luenberger_loose_limits]}
      cause: "measured (5 seeds, motion capture and gyro through the EKF): LWPR leads by 7.4% against both (0.0613 m against 0.0662 m), short of the thesis's lead. The estimators give nearly the same estimate, and the shared 1 Hz filter sets the lag of all three: the second-half rise times were 0.43 s (LWPR) and 0.36 s (Luenberger, L1), so LWPR's position-conditioned prediction does not lead the observer at region entry. Without sensing noise, raising the cutoff for all three rows grew LWPR's lead from -1.1% (1 Hz) to -4.0% (3 Hz) and -10.2% (10 Hz) against EPC-Luenberger and to -4.0% and -7.7% against L1 (3 seeds each, `--set control.inner.settings.learner.filter.cutoff_hz=F`, and `control.inner.settings.cutoff_hz=F` for L1)"
      sensitivity:
        - {label: cutoff, keys: [control.inner.settings.learner.filter.cutoff_hz, control.inner.settings.cutoff_hz]}
        - {label: observer_gain, keys: [control.inner.settings.observer_gain]}
    - claim: "EPC-LWPR lowers the peak error vs EPC-Luenberger (Fig. 4.7)"
      thesis: "-17.2%"
      metric: region_position_error_peak_mean_second_half_m
      lower: epc_lwpr_loose_limits
      than: epc_luenberger_loose_limits
      thesis_reduction: 0.172
      figure: {thesis: "4.7", rows: [l1_adaptive_loose_limits]}
      cause: "measured (5 seeds, motion capture and gyro through the EKF): LWPR leads by 7.4% against both (0.0613 m against 0.0662 m), short of the thesis's lead. The estimators give nearly the same estimate, and the shared 1 Hz filter sets the lag of all three: the second-half rise times were 0.43 s (LWPR) and 0.36 s (Luenberger, L1), so LWPR's position-conditioned prediction does not lead the observer at region entry. Without sensing noise, raising the cutoff for all three rows grew LWPR's lead from -1.1% (1 Hz) to -4.0% (3 Hz) and -10.2% (10 Hz) against EPC-Luenberger and to -4.0% and -7.7% against L1 (3 seeds each, `--set control.inner.settings.learner.filter.cutoff_hz=F`, and `control.inner.settings.cutoff_hz=F` for L1)"
      sensitivity:
        - {label: cutoff, keys: [control.inner.settings.learner.filter.cutoff_hz]}
        - {label: observer_gain, keys: [control.inner.settings.learner.luenberger.gain]}
    - claim: "EPC holds the torque limits by switching controllers (Fig. 4.4)"
      thesis: "limits held"
      # EPC's torques before the clamp to the box (the applied torques cannot leave it, so
      # input_violation_count is 0 by construction), and the share of steps the clamp acted.
      metric: preclamp_input_violation_count
      clamp_metric: clamp_fraction_torque
      row: epc_lwpr
      figure: {thesis: "4.4"}
      at_most: 0
seed: 1
# State feedback as the thesis's vehicles had it (App. A.2, A.3.1): motion capture and the gyro
# at their own noise levels through the state estimator, so each seed is a trial.
estimator: {type: ekf, measurement: mocap_gyro}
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
  # Sect. 4.2.1: EPC "separately to the translational and rotational dynamics". The outer EPC
  # tracks the flatness force m (a + g e3) of the trajectory as its nominal input u_r
  # (Sect. 6.1.1), so the attitude loop is not left to correct a feedforward-free lag.
  outer:
    controller: epc
    rate_hz: 100
    settings:
      horizon: 20
      Q: [30, 30, 30, 4, 4, 4]
      R: [0.5, 0.5, 0.5]
      track_reference_input: true
      max_table_size: 100
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.02}
  inner:
    controller: epc
    rate_hz: 200
    settings:
      horizon: 15
      Q: [400, 400, 100, 4, 4, 1]
      R: [10, 10, 100]
      # Torque limits tighter than what the attitude loop asks for in the region (Sect. 4.2.1).
      input_bounds: {lower: [-0.05, -0.05, -0.02], upper: [0.05, 0.05, 0.02]}
      state_bounds: [{index: 0, lower: -0.5, upper: 0.5}, {index: 1, lower: -0.5, upper: 0.5}]
      max_table_size: 100
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.01}
      # Model adaptation (Sect. 4.1.1): z = [attitude; rates; torques; position] -> p (6). The
      # region is defined by position, which the attitude state alone cannot locate (`context`).
      learner:
        type: lwpr
        context: true
        # On the estimated state the learner queries at the reference (learning/learner_config.hpp),
        # as in Ch. 5: the estimate's error, in x_k and in u_k = -K x_k, correlates with the sample
        # p = x_{k+1} - f(x_k, u_k). The epc_lwpr_state_query row keeps the thesis's z = [x_k; u_k].
        query: reference
        lwpr:
          norm_in: [0.3, 0.3, 0.3, 2.0, 2.0, 2.0, 0.05, 0.05, 0.02, 1.0, 1.0, 1.0]
          norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
          init_D: 1.0
          init_alpha: 100
          w_gen: 0.2
        gate_threshold: 0.05
        # The thesis gives no cutoff; 1 Hz for every adaptive row (EPC and L1 alike, Sect. 4.2.1:
        # "the low-pass filter bandwidth is equivalent"), about a tenth of the attitude loop's
        # closed-loop bandwidth. REPORT.md shows the findings with it halved and doubled.
        filter: {cutoff_hz: 1.0}
metrics:
  torque_limit_nm: [0.05, 0.05, 0.02]
  # Peaks inside and outside the disturbance region, per lap (Fig. 4.5, 4.7).
  region: {min: [-1.4, -0.6, 0.0], max: [-0.6, 0.6, 3.0]}
variants:
  epc_lwpr: {}
  epc_issgpr:
    control.inner.settings.learner:
      type: issgpr
      context: true
      query: reference
      issgpr:
        num_frequencies: 100
        length_scales: [0.5, 0.5, 1.0, 3.0, 3.0, 3.0, 0.08, 0.08, 0.04, 1.0, 1.0, 1.0]
        signal_std: 1.0
        noise_std: 0.05
        norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
      gate_threshold: 0.05
      filter: {cutoff_hz: 1.0}
  epc_lwpr_state_query:
    control.inner.settings.learner.query: state
  epc_no_adaptation:
    control.inner.settings.learner: ~
  # Fig. 4.7: L1 adaptive control cannot respect input bounds, so the comparison loosens them.
  epc_lwpr_loose_limits:
    control.inner.settings.input_bounds: {lower: [-0.5, -0.5, -0.1], upper: [0.5, 0.5, 0.1]}
    metrics.torque_limit_nm: [0.5, 0.5, 0.1]
  # Observer gain: the thesis gives none; 0.2 per step (a 25 ms time constant at 200 Hz) for
  # both rows that use the observer (EPC-Luenberger and L1 share it, Sect. 4.2.2).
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
      observer_gain: 0.2
      cutoff_hz: 1.0
    metrics.torque_limit_nm: [0.5, 0.5, 0.1]
