name: ch5_back_and_forth_noise
description: "Ch. 5.2.2: five line laps between waypoints 3.6 m apart at up to 2.7 m/s, with Gaussian position noise (sigma 0.03 m) injected into motion capture where |y| < 0.5 m and broadcast to the EKF; velocity limit 2.5 m/s along the line. Robust EPC (N = 25, 100 Hz, alpha = 0.001, intermediate N = 10) vs L1 adaptive control, EPC and R-MPC (N = 10)"
thesis:
  chapter: 5
  figures: ["5.6", "5.7", "5.8", "5.9"]
  table_5_1: {query_ms: 1.089, intermediate_ms: 1.303, solve_qp_ms: 4.427, add_element_ms: 4.891}
  velocity_limit: "the thesis does not state the limit of Fig. 5.9; ours is 2.5 m/s, below the 2.7 m/s peak of the reference, so that it binds"
  learner_filter: "the thesis does not give the learners' low-pass cutoff in Ch. 5; ours is 0.5 Hz for every adaptive row (L1 included). At 1 Hz, near the rate of the 2 s legs, the Luenberger estimate lags the drag at the turns and Robust EPC violates the limit outside the noise (56 steps, 0.13 m/s); at 0.5 Hz and 0.25 Hz it does not (REPORT.md shows the cutoff halved and doubled)"
  report_metrics: [tube_max_delta_x4, tube_peak_set_first_empty_step, calibration_violation_rate, intermediate_time_s_after_lap3, "intermediate_time_s_lap*"]
  # robust_epc_per_bound tightens each bound by its own one-dimensional quantile (chi^2 with one
  # degree of freedom) instead of the box of the n-dimensional ellipsoid (5.7): how close to
  # alpha can the tube get?
  calibration: {rows: [robust_epc, robust_epc_per_bound], key: control.outer.settings.alpha, alphas: [0.1, 0.01, 0.001], seeds: 200}
  findings:
    - {claim: "Robust EPC violates the velocity limit less than EPC under time-varying noise (Fig. 5.9)", thesis: "only Robust EPC satisfies the limits", figure: {thesis: "5.9"}, metric: velocity_violation_count, lower: robust_epc, than: epc,
       sensitivity: [{label: learner_cutoff, keys: [control.outer.settings.learner.filter.cutoff_hz]}]}
    - {claim: "Robust EPC satisfies the velocity limit over repeat trials (Fig. 5.9)", thesis: "satisfied in every trial", figure: {thesis: "5.9"}, metric: velocity_violation_count, row: robust_epc, at_most: 0}
    # The cutoff decides the verdict above: the same claim at Ch. 4's 1 Hz (one value for all chapters).
    - {claim: "Robust EPC satisfies the velocity limit over repeat trials, at Ch. 4's 1 Hz learner cutoff (Fig. 5.9)", thesis: "satisfied in every trial (cutoff not given)", figure: {thesis: "5.9"}, metric: velocity_violation_count, row: robust_epc_1hz, at_most: 0,
       cause: "measured (5 seeds): 56, 49, 43, 52 and 81 violation steps (up to 0.126 m/s) against 0 in every seed at 0.5 Hz. At 1 Hz, near the rate of the 2 s legs, the Luenberger estimate lags the drag at the turns; the chapter's rows use 0.5 Hz (see thesis.learner_filter)"}
    - {claim: "L1 adaptive control violates the limit most: it enforces no constraint (Fig. 5.9)", thesis: "violates", figure: {thesis: "5.9"}, metric: velocity_violation_count, lower: epc, than: l1_adaptive}
    - {claim: "R-MPC (N = 10) violates the velocity limit where Robust EPC does not (Fig. 5.9)", thesis: "substantial violations", figure: {thesis: "5.9"}, metric: velocity_violation_count, lower: robust_epc, than: robust_mpc,
       cause: "measured: our R-MPC, the same tube and soft QP solved online at N = 10, never violates the limit (0 steps in every seed, also with Qf = Q and at N = 25). Its cost is tracking: position RMSE 0.112 m against Robust EPC's 0.088 m (0.40 m with Qf = Q). With the compute delay of the thesis's ODROID (Table 5.1) it still holds the limit: see the finding below"}
    # A lap is one pass along the line (the noise is "in the center of each lap").
    - {claim: "The intermediate controller ceases to be used past lap 3 (Fig. 5.8)", thesis: "unused past lap 3", metric: intermediate_time_s_after_lap3, row: robust_epc, at_most: 0,
       cause: "measured (5 seeds): 0.69-0.77 s of intermediate control in laps 4-10 (0.03-0.15 s in lap 10), because the database is still growing: seed 1 adds 3, 2, 10, 4, 8, 10, 5, 10, 5 and 6 laws in laps 1-10 (92 of its 100 slots by the end). 57% of the late intermediate steps are inside the noise region, where the belief-dependent tightening moves the velocity bound from step to step, so active sets keep appearing that the database has not stored"}
    - {claim: "The intermediate controller is used less in the last lap than in the first (Fig. 5.8)", thesis: "only used in the first few laps", metric: intermediate_time_s_lap10, lower: robust_epc, than: robust_epc, than_metric: intermediate_time_s_lap1}
    - {claim: "Robust EPC with LWPR satisfies the limit like Robust EPC with the Luenberger observer (Fig. 5.6: comparable)", thesis: "comparable", figure: {signal: tracking_error, thesis: "5.6", rows: [robust_epc, robust_epc_issgpr]}, metric: velocity_violation_count, row: robust_epc_lwpr, at_most: 0,
       cause: "measured: LWPR flies the 2.7 m/s line stably in every seed (position RMSE 0.146 ± 0.040 m against 0.088 m with the Luenberger observer); its violations (17 ± 19 steps, up to 0.03 m/s; none in 2 of 5 seeds) fall in the first legs, before the learner has experience. Its earlier divergence (RMSE 0.99 m, estimates of tens of newtons, 1,204 fields) had two causes. (1) Learning at z = [x_k; u_k] of the EKF estimate, whose error enters the sample p with the opposite sign: a linear fit of p_vx on [x_k; u_k] has R^2 0.34 in the lateral axis where the true perturbation is nil, and the same LWPR on the true state flies at 0.119 m with 109 fields; the thesis query still gives 93 ± 42 steps (robust_epc_lwpr_state_query), the reference query removes it. (2) A predictive bound that neither grew away from the fields nor covered young ones; with the library bound but its trust rule: 50 ± 33 steps (robust_epc_lwpr_library_trust). Beyond the thesis, the learner deviation as process noise removes the violations (robust_epc_lwpr_learned_w: 0 in every seed, at 0.5 and 1 Hz, RMSE 0.24 m)"}
    - {claim: "Robust EPC holds the limit on the 3.6 m/s line but for a minor violation (Fig. 5.13)", thesis: "one 0.03 m/s violation", figure: {thesis: "5.13"}, metric: max_violation_velocity_mps, row: aggressive_3_6, at_most: 0.05,
       cause: "measured (seed 1): 62 steps over 3.3 m/s in the two fastest legs, up to 0.22 m/s, all but one while the intermediate controller runs (the fastest legs are new to the database). The intermediate plan keeps its bound (an exact-penalty weight 100 times larger changes nothing); the plant's attitude loop and motors overshoot it. Without the learner: 42 steps, 0.087 m/s"}
    - {claim: "Robust EPC with ISSGPR satisfies the limit like Robust EPC with the Luenberger observer (Fig. 5.6: comparable)", thesis: "comparable", figure: {signal: tracking_error, thesis: "5.6", rows: [robust_epc, robust_epc_lwpr]}, metric: velocity_violation_count, row: robust_epc_issgpr, at_most: 0,
       cause: "measured: every ISSGPR violation is outside the noise region and while the intermediate controller runs, in the deceleration into a turn (0, 20, 36, 42 steps in the five seeds); ISSGPR's drag estimate lags there as the Luenberger observer's does with a 1 Hz filter"}
    - {claim: "With Table 5.1's compute times, R-MPC (N = 10) violates the velocity limit where Robust EPC does not (Fig. 5.9)", thesis: "substantial violations", figure: {thesis: "5.9"}, metric: velocity_violation_count, lower: robust_epc_compute_delay, than: robust_mpc_compute_delay,
       sensitivity: [{label: compute_time, keys: [control.outer.compute_delay.times_ms.ok, control.outer.compute_delay.times_ms.intermediate]}],
       cause: "measured: the delay is not what R-MPC lacks. At 1.303 ms (and at the N = 25 QP's 4.427 ms, robust_mpc_compute_delay_qp_n25) its setpoint reaches the 200 Hz attitude loop one tick (5 ms) late, and it still never violates the limit (0 steps in every seed; position RMSE 0.113 m against 0.112 m without the delay). Robust EPC with its own 1.089/1.303 ms gains 15 steps (up to 0.035 m/s) in one seed of five"}
    - {claim: "Robust EPC satisfies the velocity limit with Table 5.1's compute times (Fig. 5.9, R3)", thesis: "satisfied in every trial", figure: {thesis: "5.9"}, metric: velocity_violation_count, row: robust_epc_compute_delay, at_most: 0,
       cause: "measured: 0 steps in four seeds; in seed 5, 15 steps up to 0.035 m/s in one 75 ms stretch of lap 4 outside the noise region (y from -0.85 to -1.03 m), while the intermediate controller is in force and the reference decelerates into the turn. The same seed without the delay has none"}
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
    control.outer.settings: &robust_mpc_settings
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
  # The learners query at the reference (learner.query, learning/learner_config.hpp): the
  # estimate's error enters both [x_k; u_k] and the sample p, and a learner fitted on it learns
  # that error's reversion (the *_state_query rows keep the thesis's z = [x_k; u_k]).
  # LWPR's fields predict once their noise estimate exists (lwpr.require_noise_estimate; the
  # library lets a field predict from 2n updates with a noise estimate of 0, which on the
  # estimate lets young fields' predictions through the gate: the *_library_trust row).
  robust_epc_lwpr:
    control.outer.settings.learner: &lwpr_learner
      type: lwpr
      query: reference
      lwpr:
        require_noise_estimate: true
        norm_in: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
        norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
        init_D: 1.0
        init_alpha: 100
        w_gen: 0.2
      gate_threshold: 0.05
      filter: {cutoff_hz: 0.5}
  robust_epc_issgpr:
    control.outer.settings.learner: &issgpr_learner
      type: issgpr
      query: reference
      issgpr:
        num_frequencies: 100
        length_scales: [1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0]
        signal_std: 1.0
        noise_std: 0.05
        norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
      gate_threshold: 0.05
      filter: {cutoff_hz: 0.5}
  robust_epc_lwpr_state_query:
    control.outer.settings.learner: *lwpr_learner
    control.outer.settings.learner.query: state
  robust_epc_issgpr_state_query:
    control.outer.settings.learner: *issgpr_learner
    control.outer.settings.learner.query: state
  robust_epc_lwpr_library_trust:
    control.outer.settings.learner: *lwpr_learner
    control.outer.settings.learner.lwpr.require_noise_estimate: false
  # Beyond the thesis: the learned perturbation along the reference window, one c~_j per step.
  robust_epc_lwpr_along_horizon:
    control.outer.settings.learner: *lwpr_learner
    control.outer.settings.learner.along_horizon: true
  robust_epc_issgpr_along_horizon:
    control.outer.settings.learner: *issgpr_learner
    control.outer.settings.learner.along_horizon: true
  # Beyond the thesis (Sect. 7.2): the learner's predictive standard deviation at the query as
  # process noise of the belief (learned_process_noise; capped at the gate threshold), beside
  # the fixed W, at the chapter's 0.5 Hz cutoff and at Ch. 4's 1 Hz.
  robust_epc_1hz:
    control.outer.settings.learner.filter.cutoff_hz: 1.0
  robust_epc_lwpr_1hz:
    control.outer.settings.learner: *lwpr_learner
    control.outer.settings.learner.filter.cutoff_hz: 1.0
  robust_epc_lwpr_learned_w:
    control.outer.settings.learner: *lwpr_learner
    control.outer.settings.learned_process_noise: true
  robust_epc_lwpr_learned_w_1hz:
    control.outer.settings.learner: *lwpr_learner
    control.outer.settings.learner.filter.cutoff_hz: 1.0
    control.outer.settings.learned_process_noise: true
  robust_epc_issgpr_1hz:
    control.outer.settings.learner: *issgpr_learner
    control.outer.settings.learner.filter.cutoff_hz: 1.0
  robust_epc_issgpr_learned_w:
    control.outer.settings.learner: *issgpr_learner
    control.outer.settings.learned_process_noise: true
  robust_epc_issgpr_learned_w_1hz:
    control.outer.settings.learner: *issgpr_learner
    control.outer.settings.learner.filter.cutoff_hz: 1.0
    control.outer.settings.learned_process_noise: true
  # Beyond the thesis: each bound tightened by its own 1 - alpha two-sided quantile.
  robust_epc_per_bound: {control.outer.settings.chi_square_dof: 1}
  # Sect. 5.2.2, aggressive flight: the line flown faster each lap up to 3.6 m/s on clean motion
  # capture (Fig. 5.13). The limit is not stated; ours, 3.3 m/s, binds on the two fastest laps.
  aggressive_3_6:
    estimator.measurement: mocap
    trajectory.leg_speeds_mps: [2.0, 2.0, 2.4, 2.4, 2.8, 2.8, 3.2, 3.2, 3.6, 3.6]
    control.outer.settings.state_bounds: [{index: 4, lower: -3.3, upper: 3.3}]
    metrics.velocity_limit_mps: 3.3
  # Compute delay (runner/compute_delay.hpp) at Table 5.1's ODROID-XU4 times: the outer loop's
  # setpoint reaches the attitude loop after the time its step took (the inner loop's next
  # tick). Robust EPC: a query 1.089 ms, an intermediate step 1.303 ms (its full QP already
  # runs off the loop, worker.latency_s). R-MPC solves an N = 10 soft QP each step, the
  # intermediate controller's work: 1.303 ms; the _qp_n25 row takes Table 5.1's N = 25 QP,
  # 4.427 ms, the figure the issue quotes.
  robust_epc_compute_delay:
    control.outer.compute_delay: {model: thesis_tables, times_ms: {ok: 1.089, intermediate: 1.303}}
  robust_mpc_compute_delay:
    control.outer.controller: robust_mpc
    control.outer.settings: *robust_mpc_settings
    control.outer.compute_delay: {model: thesis_tables, times_ms: {ok: 1.303}}
  robust_mpc_compute_delay_qp_n25:
    control.outer.controller: robust_mpc
    control.outer.settings: *robust_mpc_settings
    control.outer.compute_delay: {model: thesis_tables, times_ms: {ok: 4.427}}
