name: ground_robot_track
description: "The skid-steer robot (App. A.2: 8 states, 2 inputs) tracks a path around a furnished room and out along a 52 m corridor at up to 0.6 m/s with EPC, N = 10 at 200 Hz, under limits on both commands and on x-dot, y-dot, theta-dot (Sect. 5.2.1), from a UKF on laser localization (App. A.3.2: a simulated 270 deg, 1081-beam, 30 m scan at 40 Hz, scan-to-map and scan-to-scan point-to-line ICP). Its covariance is ICP's own: millimetres in the room, growing without bound along the corridor axis, where the parallel walls leave the position along it unobservable. The plant's wheels slip and its velocity loops are slower than the model's"
thesis:
  chapter: 5
  note: "setup of Sect. 5.2.1 with plain EPC; Robust EPC and its comparison are ch5_ground_robot"
seed: 1
plant:
  type: skid_steer
  true_traction_linear: 0.9
  true_traction_angular: 0.85
  true_velocity_gain_scale: 0.8
  # The room_corridor map (localization/wall_map.hpp): room x in [0, 8], y in [-4, 4] with two
  # pillars and two boxes; a doorway at x = 8, y in [-1, 1], onto the corridor y in [-1, 1] that
  # ends at x = 60, beyond the scanner's 30 m range from where the path ends.
  localization: {map: room_corridor, beams: 1081, field_of_view_deg: 270, max_range_m: 30,
                 range_noise_std_m: 0.01, scan_rate_hz: 40}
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
estimator: {type: ukf, measurement: laser_icp}
control:
  structure: single
  loop:
    controller: epc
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
      max_table_size: 100
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.01}
metrics:
  limits: [{column: x_dot, lower: -0.5, upper: 0.5}, {column: y_dot, lower: -0.5, upper: 0.5},
           {column: theta_dot, lower: -1.0, upper: 1.0}, {column: v_des, lower: -0.6, upper: 0.6},
           {column: omega_des, lower: -1.2, upper: 1.2}]
