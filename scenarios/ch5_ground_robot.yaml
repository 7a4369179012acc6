name: ch5_ground_robot
description: "Ch. 5.2.1: the skid-steer robot (n = 8, m = 2, N = 10 at 200 Hz) tracks a path around a furnished room and down a corridor under limits on both commands and on x-dot, y-dot, theta-dot, from a UKF on laser localization whose covariance comes from ICP (millimetres in the room, growing without bound along the corridor axis); EPC vs Robust EPC (alpha = 0.001)"
thesis:
  chapter: 5
  figures: ["5.3", "5.4", "5.5"]
  query_time_ms: {epc: 0.1305, robust_epc: 0.1767}
  query_time_std_ms: {epc: 0.0927, robust_epc: 0.1548}
  controllers_learned: {epc: 4, robust_epc: 17}
  setup: "the thesis's map, path and speeds are not given; ours are ground_robot_track's (a room lap, then 10 m down a corridor where ICP loses the position along it). The laser's range noise is 3 cm, the specification of the 270 deg, 1081-beam, 30 m scanner the thesis describes (Hokuyo UTM-30LX). The plant's dynamics are the model's, as in the thesis's simulation, where only the localization is uncertain: with ground_robot_track's slipping wheels and slower velocity loops (rows *_slip) the filter, whose model has neither, is inconsistent (NEES 176-204 of 6 in the room, 5 seeds) and in the corridor, where nothing measures the speed along it, both controllers fall 5 m behind (abort 5 of 5 at 58-60 s; so they did before the corridor's degeneracy was detected), with no limit violated"
  report_metrics: [position_final_error_m, tube_input_emptied_steps, tube_max_delta_u0, estimation_position_rmse_m, tube_max_delta_x1, tube_max_delta_x3, tube_max_delta_x5, calibration_violation_rate, "violation_count_*", "max_violation_*"]
  findings:
    - {claim: "Robust EPC learns more controllers than EPC: it meets its tightened constraints more often (Fig. 5.4)", thesis: "17 vs 4", metric: controllers_learned, lower: epc, than: robust_epc}
    - {claim: "Robust EPC violates the x-dot limit less than EPC (Fig. 5.5)", thesis: "repeated vs one small violation", metric: violation_count_x_dot, lower: robust_epc, than: epc,
       cause: "measured (5 seeds): with the filter's noise on the commands (estimation/ukf.hpp) EPC no longer violates the x-dot limit (0 in 5 of 5 seeds; 82.8 +- 123.7 with the former diagonal noise, whose x-dot estimate wandered in the corridor), and Robust EPC has 0 too, stalled in the corridor (see the last finding)"}
    - {claim: "Robust EPC violates the y-dot limit less than EPC (Fig. 5.5)", thesis: "repeated vs none", metric: violation_count_y_dot, lower: robust_epc, than: epc,
       cause: "measured: our path's y legs are too short for its reference to reach the y-dot limit (largest reference |y-dot| below 0.45 m/s against the 0.5 m/s limit), so no controller meets it"}
    - {claim: "Robust EPC violates the theta-dot limit less than EPC", thesis: "", metric: violation_count_theta_dot, lower: robust_epc, than: epc}
    - {claim: "Robust EPC violates the velocity limits at most slightly (Fig. 5.5)", thesis: "one small x-dot violation", metric: max_violation_x_dot, row: robust_epc, at_most: 0.05,
       cause: "holds, but on a robot that stalls in the corridor (next findings): its zero violations are those of a standing robot"}
    - {claim: "Both controllers track the path stably (R1): EPC reaches its end", thesis: "stable tracking", metric: position_final_error_m, row: epc, at_most: 0.5}
    - {claim: "Both controllers track the path stably (R1): Robust EPC reaches its end, with the thesis's input tightening (5.8)", thesis: "stable tracking", metric: position_final_error_m, row: robust_epc, at_most: 0.5,
       cause: "measured (5 seeds): Robust EPC with (5.8) stops at x = 13.8 m of 18. Beyond x ~ 9 m the position along the corridor is unobserved (both registrations degenerate there), its variance in Sigma grows without bound, and (5.8) maps it through the ancillary gain (5.16) into a v_des margin that reaches the half-width of [-0.6, 0.6] (tube_max_delta_u0 0.600; the interval emptied outright in 34 +- 7 steps, tube_input_emptied_steps), leaving the speed command next to no room. The ancillary law acts on the estimate, which no measurement moves along that axis: the row robust_epc_estimate_margin tightens the command by the covariance of the estimate's deviation from the mean instead (tube.input_margin: estimate, chance_constraint_tube.hpp): its v_des margin stays at 0.024 and it ends 0.15 m from the path's end (position RMSE 0.21 m against EPC's 0.05 m: its x-dot tightening, 0.20 m/s, slows it in the corridor). The thesis's corridor is not given; ours leaves the position along it unobservable"}
    - {claim: "Robust EPC reaches the path's end when its command margin covers only what the estimate can do (beyond the thesis: input_margin estimate)", thesis: "stable tracking", metric: position_final_error_m, row: robust_epc_estimate_margin, at_most: 0.5}
    - {claim: "Robust EPC with the estimate's input margin violates the velocity limits at most slightly (Fig. 5.5)", thesis: "one small x-dot violation", metric: max_violation_x_dot, row: robust_epc_estimate_margin, at_most: 0.05}
seed: 1
plant:
  type: skid_steer
  true_traction_linear: 1.0
  true_traction_angular: 1.0
  true_velocity_gain_scale: 1.0
  # The room_corridor map (localization/wall_map.hpp): room x in [0, 8], y in [-4, 4] with two
  # pillars and two boxes; a doorway at x = 8, y in [-1, 1], onto the corridor y in [-1, 1] that
  # ends at x = 60, beyond the scanner's 30 m range from where the path ends.
  localization: {map: room_corridor, beams: 1081, field_of_view_deg: 270, max_range_m: 30,
                 range_noise_std_m: 0.03, scan_rate_hz: 40}
# A lap of the room clear of its pillars and boxes, then through the doorway and 10 m down the
# corridor, where the localization loses the position along x.
trajectory:
  type: waypoints
  points: [[1.0, 0, 0], [2.5, -1.5, 0], [4.5, -1.2, 0], [4.5, 1.0, 0], [2.0, 1.0, 0], [2.0, -0.3, 0],
           [5.0, 0, 0], [6.5, 0, 0], [8.0, 0, 0], [10.0, 0, 0], [12.0, 0, 0], [14.0, 0, 0],
           [16.0, 0, 0], [18.0, 0, 0]]
  # Faster than the 0.5 m/s rate limits along the straight legs: the limits bind there.
  max_speed_mps: 0.6
  max_acceleration_mps2: 0.3
# The filter's process noise enters as the plant's does (estimation/ukf.hpp): a velocity-loop
# disturbance on the commands, so the rates move with the wheels. The wheel-speed noise the plant
# gives the filter (1e-2 rad/s per 5 ms step on each wheel: 7.1e-4 m/s on v, 2.8e-3 rad/s on omega)
# is, through the first-order loops (1 - exp(-6 * 0.005) = 0.0296), a command noise of 0.024 m/s
# and 0.096 rad/s. The pose keeps its own noise; a diagonal noise on the rates random-walked
# x-dot - v cos(theta), which (A.2) never restores, when the corridor hides x-dot.
estimator: {type: ukf, measurement: laser_icp,
            process_noise_std: [1.0e-4, 0, 1.0e-4, 0, 1.0e-4, 0, 0, 0],
            input_noise_std: [0.024, 0.096]}
control:
  structure: single
  loop:
    controller: robust_epc
    rate_hz: 200
    relinearize: true   # the affine model about the current estimate (Ch. 4/5)
    settings:
      horizon: 10
      # Sect. 5.2.1 gives N = 10 "at the controller update rate"; ten 5 ms steps (50 ms) cannot
      # see a lateral error being corrected through the heading, and every controller drifts
      # off the path (linear MPC, no estimator: position RMSE 1.58 m at 5 ms steps, 0.045 m at
      # 50 ms steps). So the loop runs at 200 Hz with ten 50 ms prediction steps (0.5 s).
      step_s: 0.05
      Q: [200, 1, 200, 1, 20, 1, 0.01, 0.01]
      R: [1, 1]
      input_bounds: {lower: [-0.6, -1.2], upper: [0.6, 1.2]}
      state_bounds: [{index: 1, lower: -0.5, upper: 0.5}, {index: 3, lower: -0.5, upper: 0.5},
                     {index: 5, lower: -1.0, upper: 1.0}]
      max_table_size: 400
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.01}
      alpha: 0.001
      # The UKF's process noise per 5 ms step, over the ten steps of a 50 ms prediction step.
      process_noise_std: [3.2e-4, 3.2e-3, 3.2e-4, 3.2e-3, 3.2e-4, 3.2e-3, 3.2e-2, 3.2e-2]
metrics:
  limits: [{column: x_dot, lower: -0.5, upper: 0.5}, {column: y_dot, lower: -0.5, upper: 0.5},
           {column: theta_dot, lower: -1.0, upper: 1.0}, {column: v_des, lower: -0.6, upper: 0.6},
           {column: omega_des, lower: -1.2, upper: 1.2}]
variants:
  robust_epc: {}
  # Beyond the thesis: the command's margin from the covariance of the estimate's deviation from
  # the mean (what the ancillary law (5.4) can add), not from Sigma (5.8); the state tube is (5.7).
  robust_epc_estimate_margin:
    control.loop.settings.input_margin: estimate
  epc:
    control.loop.controller: epc
    control.loop.settings.alpha: ~
    control.loop.settings.process_noise_std: ~
  # ground_robot_track's plant: wheel slip and velocity loops slower than the model's.
  robust_epc_slip:
    plant.true_traction_linear: 0.9
    plant.true_traction_angular: 0.85
    plant.true_velocity_gain_scale: 0.8
  epc_slip:
    control.loop.controller: epc
    control.loop.settings.alpha: ~
    control.loop.settings.process_noise_std: ~
    plant.true_traction_linear: 0.9
    plant.true_traction_angular: 0.85
    plant.true_velocity_gain_scale: 0.8
