name: ch4_random_1000s
description: "Ch. 4.2.1: 1,000 s of random smooth trajectories (1.7 m/s, 5.1 m/s^2) through the torque region with turbulence; EPC-LWPR attitude control"
thesis:
  chapter: 4
  figures: ["4.8", "4.9", "4.10", "4.11"]
  controllers_learned: 52
  query_time_ms: {mean: 0.30}
  disturbance_rise_time_s: {early: "> 1.5", late: 0.5}
  findings:
    - claim: "Experience shortens the disturbance estimate's rise time (Fig. 4.10)"
      thesis: "> 1.5 s early, about 0.5 s late"
      metric: disturbance_rise_time_s_second_half_mean
      lower: ""
      than: ""
      than_metric: disturbance_rise_time_s_first_half_mean
      cause: "measured: the early rise times are already short (first-half mean 0.45 ± 0.05 s over 5 seeds; the thesis has more than 1.5 s), near the floor of the 1 Hz filter (a 10-90% rise of 0.35 s), so experience has no early transient to remove"
    # On EPC's torques before the clamp to the box: the applied torques cannot leave it
    # (input_violation_count is 0 by construction).
    - {claim: "EPC holds the torque limits for the whole run (Fig. 4.11)", thesis: "held", metric: preclamp_input_violation_count, row: "", at_most: 0, clamp_metric: clamp_fraction_torque}
seed: 1
duration_s: 1000
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03}
disturbances:
  - {type: region_torque, min: [-1.4, -0.6, 0.0], max: [-0.6, 0.6, 3.0], torque_nm: [0.025, 0.025, 0.0]}
  - {type: turbulence, sigma_mps: [0.3, 0.3, 0.15]}
trajectory: {type: random, duration_s: 1000, max_speed_mps: 1.7, max_acceleration_mps2: 5.1}
control:
  # EPC in both loops (Sect. 4.2.1); the outer one tracks the flatness force as u_r.
  outer:
    controller: epc
    rate_hz: 100
    settings: {horizon: 20, Q: [30, 30, 30, 4, 4, 4], R: [0.5, 0.5, 0.5], track_reference_input: true,
               max_table_size: 100, intermediate_horizon: 5, worker: {mode: deterministic, latency_s: 0.02}}
  inner:
    controller: epc
    rate_hz: 200
    settings:
      horizon: 15
      Q: [400, 400, 100, 4, 4, 1]
      R: [10, 10, 100]
      input_bounds: {lower: [-0.05, -0.05, -0.02], upper: [0.05, 0.05, 0.02]}
      state_bounds: [{index: 0, lower: -0.5, upper: 0.5}, {index: 1, lower: -0.5, upper: 0.5}]
      max_table_size: 200
      intermediate_horizon: 5
      worker: {mode: deterministic, latency_s: 0.01}
      # z = [attitude; rates; torques; position]: the region is defined by position.
      learner:
        type: lwpr
        context: true
        lwpr:
          norm_in: [0.3, 0.3, 0.3, 2.0, 2.0, 2.0, 0.05, 0.05, 0.02, 1.0, 1.0, 1.0]
          norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
          init_D: 1.0
          init_alpha: 100
          w_gen: 0.2
        gate_threshold: 0.05
        filter: {cutoff_hz: 1.0}
metrics:
  torque_limit_nm: [0.05, 0.05, 0.02]
  region: {min: [-1.4, -0.6, 0.0], max: [-0.6, 0.6, 3.0]}
