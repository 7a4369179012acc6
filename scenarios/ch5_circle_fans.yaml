name: ch5_circle_fans
description: "Ch. 5.2.2 (aggressive flight): three laps of a horizontal circle (radius 1.5 m) at 2.0 m/s through the turbulent wind field of eight fans, with a 2.3 m/s limit on the x and y velocities; Robust EPC (N = 25, 100 Hz, alpha = 0.001) on motion capture. Reports the violations (Fig. 5.16) and the cross-track error per lap and axis (Table 5.2)"
thesis:
  chapter: 5
  table: "5.2"
  figures: ["5.14", "5.15", "5.16", "5.17"]
  cross_track_mean_m: {lap1: [0.0287, 0.0075, 0.0161], lap2: [0.0266, 0.0061, 0.0242], lap3: [0.0110, 0.0012, 0.0022]}
  cross_track_std_m: {lap1: [0.0893, 0.0694, 0.0364], lap2: [0.1060, 0.1057, 0.0528], lap3: [0.0785, 0.0740, 0.0378]}
  max_violation_velocity_mps: 0.09
  report_metrics: ["cross_track_x_*", "cross_track_y_*", "cross_track_z_*"]
  findings:
    - {claim: "Robust EPC holds the 2.3 m/s limit in the fan field but for a minor violation (Fig. 5.16)", thesis: "one violation of 0.09 m/s", metric: max_violation_velocity_mps, row: robust_epc, at_most: 0.09}
    - {claim: "The x cross-track spread is smaller in lap 3 than in lap 1 (Table 5.2)", thesis: "std 0.0785 vs 0.0893 m", metric: cross_track_x_std_m_lap3, lower: robust_epc, than: robust_epc, than_metric: cross_track_x_std_m_lap1,
       cause: "measured: our spread is 0.036 m in lap 1 (the thesis's 0.089 m) and falls only 3% by lap 3: the observer adapts within the first lap, and what remains is the turbulence"}
    - {claim: "The z cross-track mean is smaller in lap 3 than in lap 1 (Table 5.2)", thesis: "0.0022 vs 0.0161 m", metric: cross_track_z_mean_m_lap3, lower: robust_epc, than: robust_epc, than_metric: cross_track_z_mean_m_lap1,
       cause: "measured: our z cross-track mean is already 0.0012 m in lap 1 (the thesis's is 0.0161 m): the Luenberger observer has converged within the first lap, so there is nothing left to improve"}
    - {claim: "Robust EPC with LWPR holds the limit too", thesis: "one violation of 0.09 m/s", metric: max_violation_velocity_mps, row: robust_epc_lwpr, at_most: 0.09,
       cause: "measured: at the reference query LWPR holds the limit in every seed (position RMSE 0.13 m against 0.068 m with the Luenberger observer); with the thesis query z = [x_k; u_k] of the estimate it tracks at 0.36 ± 0.31 m (robust_epc_lwpr_state_query; ch5_back_and_forth_noise says why)"}
seed: 1
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03}
disturbances: [{type: fans, layout: ch5_circle}, {type: turbulence, sigma_mps: [0.3, 0.3, 0.15]}]
estimator: {type: ekf, measurement: mocap}
trajectory: {type: horizontal_circle, speed_mps: 2.0, laps: 3}
control:
  outer:
    controller: robust_epc
    rate_hz: 100
    settings:
      horizon: 25
      Q: [30, 30, 30, 4, 4, 4]
      R: [0.5, 0.5, 0.5]
      Qf: dare
      track_reference_input: true
      state_bounds: [{index: 3, lower: -2.3, upper: 2.3}, {index: 4, lower: -2.3, upper: 2.3}]
      max_table_size: 100
      intermediate_horizon: 10
      worker: {mode: deterministic, latency_s: 0.02}
      alpha: 0.001
      process_noise_std: [1.4e-4, 1.4e-4, 1.4e-4, 0.028, 0.028, 0.028]
      learner: {type: luenberger, luenberger: {gain: 0.2}, filter: {cutoff_hz: 0.5}}
  inner:
    controller: lqr
    rate_hz: 200
    settings: {horizon: 15, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100]}
metrics: {velocity_limit_mps: 2.3, velocity_axes: [0, 1]}
variants:
  robust_epc: {}
  # As on the line (ch5_back_and_forth_noise): the learner queries at the reference; the
  # *_state_query row keeps the thesis's z = [x_k; u_k].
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
  robust_epc_lwpr_state_query:
    control.outer.settings.learner: *lwpr_learner
    control.outer.settings.learner.query: state
