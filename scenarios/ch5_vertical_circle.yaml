name: ch5_vertical_circle
description: "Ch. 5.2.2: three laps of a vertical circle (y-z plane, radius 0.6 m, centre 1.2 m high, 1.5 m/s) with Gaussian position noise (sigma 0.03 m) below 1 m height, broadcast to the EKF; velocity limits 1.2 m/s on y and z. Robust EPC's belief-propagation tube vs a fixed bound (the largest bound Robust EPC applied, and half of it) and the set-propagation tube (Figs. 5.10-5.12)"
thesis:
  chapter: 5
  figures: ["5.10", "5.11", "5.12"]
  y_error_m: {robust_epc_mean: 0.22, robust_epc_max: 0.41, fixed_bound_mean: 0.24, fixed_bound_max: 0.51}
  setup: "the thesis gives neither the circle's size and speed nor the velocity limits; ours make the limits bind on every lap"
  database: "the thesis reports no controller usage for this trajectory (Fig. 5.8 is the line's: the intermediate controller only in the first laps). Measured (seed 1, 3 laps, 954 outer steps): the hit test is exact - the full QP solved at every step found no step whose optimal active set was stored but rejected, and no background result was already stored - and the table's size does not matter (100 or 3000 elements: intermediate 41.9% vs 41.2%). Two causes remain. (1) 98 steps (10%) start with the estimated velocity already beyond 1.2 m/s, outside X_0, where Alg. 5.1 applies the intermediate controller and the robust QP is infeasible (49 of 216 background solves); the violation comes first: the vehicle overshoots while a stored law plans x_1 on the tightened bound, since the roll loop (torque-limited) delivers the commanded force 0.1-0.2 s late, an effect neither the double-integrator model nor the 0.5 Hz learner follows (about 35 such steps on every lap of a 10-lap run, however complete the database). (2) With the 25-step horizon the runs of steps on the velocity bounds move every control step: the optimal active set changes at 56% of the steps, 242 distinct sets in 3 laps, of which only 53% recur on the next lap; each is visited for about one step while a background result arrives two steps later. The database does fill in over laps (10 laps, 3000 elements: intermediate 57% of lap 1, 22% of lap 9, 320 sets). Receding-horizon shift candidates (beyond Alg. 4.1, off by default: the robust_epc_shifted row, shifted_candidate: true) take robust_epc's intermediate share from 41.9/40.9/41.5/42.0/43.3% to 36.7/36.9/39.0/36.3/40.4% (seeds 1-5); only 19% of the changes of the optimal set are a one-step shift, so most of the share is (1) and the new sets of (2)"
  report_metrics: [outer_intermediate_fraction, tube_mean_delta_x4, py_error_abs_mean_m, py_error_abs_max_m, pz_error_abs_mean_m, tube_max_delta_x4, tube_max_delta_x5, tube_start_set_first_empty_step, tube_start_belief_first_empty_step, tube_peak_set_first_empty_step, tube_peak_belief_first_empty_step]
  findings:
    - {claim: "Robust EPC tracks y better than the fixed bound at the largest bound it applied, which the thesis's vehicle could not fly (Fig. 5.11)", thesis: "fixed true upper bound fails to track", figure: {signal: "py,pz", thesis: "5.11", rows: [fixed_bound_max, fixed_bound_half]}, metric: py_error_abs_mean_m, lower: robust_epc, than: fixed_bound_max}
    - {claim: "Robust EPC's mean y error is below the less conservative fixed bound's (Fig. 5.11)", thesis: "0.22 vs 0.24 m", figure: {signal: "py,pz", thesis: "5.11", rows: [fixed_bound_max, fixed_bound_half]}, metric: py_error_abs_mean_m, lower: robust_epc, than: fixed_bound_half, thesis_reduction: 0.083,
       cause: "measured: Robust EPC's own tube on the velocities averages 0.265 m/s (largest 0.450; tube_mean_delta_x4). Above 1 m its bound is set by the process noise W (0.028 m/s per step) more than by the measurements, so the half bound (0.225 m/s everywhere) is on average less conservative than Robust EPC itself"}
    - {claim: "Robust EPC's largest y error is below the less conservative fixed bound's (Fig. 5.11)", thesis: "0.41 vs 0.51 m", figure: {signal: "py,pz", thesis: "5.11", rows: [fixed_bound_max, fixed_bound_half]}, metric: py_error_abs_max_m, lower: robust_epc, than: fixed_bound_half, thesis_reduction: 0.196,
       cause: "measured: Robust EPC's own tube on the velocities averages 0.265 m/s (largest 0.450; tube_mean_delta_x4). Above 1 m its bound is set by the process noise W (0.028 m/s per step) more than by the measurements, so the half bound (0.225 m/s everywhere) is on average less conservative than Robust EPC itself"}
    - {claim: "At the start of tracking, set propagation empties the tightened set within the 25-step horizon (Fig. 5.12)", thesis: "too fast to yield feasible constraints", metric: tube_start_set_first_empty_step, row: robust_epc, at_least: 1,
       cause: "measured (seed 1): at the start the set tube on v_y grows from 0.093 to 0.691 m/s over the 25 steps (7.5 times) while the belief tube levels off at 0.21 m/s; it leaves 0.51 m/s of the 1.2 m/s limit at step 25, so the set is not empty. The thesis's growth is shown (tube_start_set_delta_x4_k*), its emptiness only at the run's most uncertain belief (next finding)"}
    - {claim: "At the start of tracking, belief propagation keeps every tightened set non-empty over the horizon (Fig. 5.12)", thesis: "feasible", metric: tube_start_belief_first_empty_step, row: robust_epc, at_most: 0}
    - {claim: "At the run's most uncertain belief, set propagation empties the tightened set within the horizon (Fig. 5.12)", thesis: "too fast to yield feasible constraints", metric: tube_peak_set_first_empty_step, row: robust_epc, at_least: 1}
    - {claim: "At the run's most uncertain belief, belief propagation keeps every tightened set non-empty (Fig. 5.12)", thesis: "feasible", metric: tube_peak_belief_first_empty_step, row: robust_epc, at_most: 0}
seed: 1
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03}
estimator: {type: ekf, measurement: ch5_height_noise}
trajectory: {type: vertical_circle, center: [0.0, 0.0, 1.2], speed_mps: 1.5, laps: 3}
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
      state_bounds: [{index: 4, lower: -1.2, upper: 1.2}, {index: 5, lower: -1.2, upper: 1.2}]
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
metrics: {velocity_limit_mps: 1.2, velocity_axes: [1, 2]}
variants:
  robust_epc: {}
  # Beyond Alg. 4.1 (controllers/epc/shifted_active_set.hpp): on a miss, the receding-horizon
  # shift of the last optimal active set is tested with the same KKT test before the intermediate.
  robust_epc_shifted: {control.outer.settings.shifted_candidate: true}
  set_propagation: {control.outer.settings.tube: set_propagation}
  # The largest bound Robust EPC applied over the run (its tube_max_delta_* metrics, seed 1:
  # 0.450 m/s on both velocities, 2.288 N on every force), held at every step (Fig. 5.11).
  fixed_bound_max:
    control.outer.settings.tube: fixed
    control.outer.settings.fixed_state_delta: [0.450, 0.450]
    control.outer.settings.fixed_input_delta: [2.288, 2.288, 2.288]
  # A less conservative fixed bound: half of it.
  fixed_bound_half:
    control.outer.settings.tube: fixed
    control.outer.settings.fixed_state_delta: [0.225, 0.225]
    control.outer.settings.fixed_input_delta: [1.144, 1.144, 1.144]
