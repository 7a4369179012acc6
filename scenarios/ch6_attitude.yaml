name: ch6_attitude
description: "Ch. 6.2.2: explicit adaptive NMPC in the attitude loop (N = 15, roll/pitch limits of 0.5 rad and three torque limits, 200 Hz) of the 790 g quadrotor, LQR translational control at 100 Hz, 600 s of random smooth trajectories (1.7 m/s, 5.1 m/s^2). The database is built offline by Alg. 6.1 over roll, pitch and yaw; variants compare the simple (EPC) order, the Markov order and the simplified chain (Table 6.4), and a torque region of 30% of the roll/pitch torque limit without and with adaptation (Table 6.5). The plant has motor lag and drag the models lack"
thesis:
  chapter: 6
  tables: ["6.3", "6.4", "6.5"]
  database_size: 570
  tree_branches: 3000
  simulation_steps: 602060
  table_6_4:
    simple: {queries: 49166, coverage: 1.0, mean_loop_ms: 1.49, safety: "failed on first call"}
    markov: {queries: 49074, coverage: 1.0, mean_loop_ms: 1.24, safety: "failed on first call"}
    markov_simplified: {queries: 118956, coverage: 0.9997, mean_loop_ms: 1.45, safety_calls: 34}
  table_6_5:
    no_adaptation: {roll_rad: 0.0908, pitch_rad: 0.0909, x_m: 0.0400, y_m: 0.0360}
    adaptation: {roll_rad: 0.0597, pitch_rad: 0.0585, x_m: 0.0299, y_m: 0.0271}
  database_from: {simple: markov_simplified, markov: markov_simplified,
                  region_no_adaptation: markov_simplified, region_adaptation: markov_simplified,
                  simple_compute_delay: markov_simplified, markov_compute_delay: markov_simplified,
                  markov_simplified_compute_delay: markov_simplified,
                  markov_simplified_no_fallback: markov_simplified, usage: markov_simplified}
  findings:
    # Tables 6.3-6.4 against the thesis's own figures, one rule for every such figure: ours within
    # a factor of two (larger_by_at_most: 1.0; where smaller is not better, as for the tree's
    # size, also smaller_by_at_most: 0.5).
    - {claim: "The database is about as small as the thesis's (Table 6.3)", thesis: "570", metric: controllers_learned, row: markov_simplified, thesis_value: 570, larger_by_at_most: 1.0,
       cause: "measured: the tree reaches M = 50,000 covered steps in a row only at branch 16,757; at the thesis's 3000 branches it held 459 controllers (fewer than the thesis's 570) and the later 844 are rare laws: 951 of the 1303 were entered at most 10 times in the build's 2.75 million steps, and a 600 s flight (seed 1) uses 40 of them"}
    - {claim: "The tree has about as many branches as the thesis's (Table 6.3)", thesis: "3000", metric: explicit_build_branches, row: markov_simplified, thesis_value: 3000, larger_by_at_most: 1.0, smaller_by_at_most: 0.5,
       cause: "measured: the termination at M = 50,000 covered steps in a row comes 5.6x later than the thesis's (see the database finding); 5515 of the 16,757 branches end early where their setpoint leaves the roll/pitch limits, so a branch averages 164 steps against the thesis's 201 (602,060 / 3000)"}
    - {claim: "The tree simulates about as many steps as the thesis's (Table 6.3)", thesis: "602,060", metric: explicit_build_steps, row: markov_simplified, thesis_value: 602060, larger_by_at_most: 1.0, smaller_by_at_most: 0.5,
       cause: "measured: 16,757 branches of 164 steps on average (see the branch finding above)"}
    # The simplified chain at the thesis's setting (no search past Omega_{j*}) beside the chosen
    # 64-candidate fallback.
    - {claim: "The simplified chain without fallback covers nearly every query (Table 6.4)", thesis: "99.97%", metric: explicit_coverage, row: markov_simplified_no_fallback, at_least: 0.999,
       cause: "measured: the simplified lists keep 1.39 successors per controller (rho = 0.99); without the fallback a query whose law the list dropped goes to the safety controller and j* stays, so the flight stays with the safety controller until a kept successor fits again: 314 ± 246 calls per 600 s (569, 591, 120, 96 and 194 over seeds 1-5), against 65 ± 57 with the chosen 64-candidate fallback (99.95%) and 16 ± 12 for the full Markov search (99.987%)"}
    - {claim: "The simplified chain needs the safety controller as rarely as in the thesis (Table 6.4)", thesis: "34", metric: explicit_safety_calls, row: markov_simplified, thesis_value: 34, larger_by_at_most: 1.0}
    - {claim: "The simplified chain without fallback needs the safety controller as rarely as in the thesis (Table 6.4)", thesis: "34", metric: explicit_safety_calls, row: markov_simplified_no_fallback, thesis_value: 34, larger_by_at_most: 1.0,
       cause: "measured: see the coverage finding at the same setting above"}
    # Against the order by controller utility without the previous-first rule (Sect. 6.1.4).
    - claim: "The Markov order evaluates fewer candidates than the usage order (Table 6.4)"
      thesis: "1.24 vs 1.49 ms"
      metric: explicit_candidates_mean
      lower: markov
      than: usage
      cause: "measured: one law, the usage order's first, serves 99% of seed 1's queries (the flight stays near hover), so the usage order starts with the right law about as often as the Markov order's self-loop: 1.317 vs 1.286 candidates per query over 5 seeds (-2.3%, within the seeds' spread); on the pendulum, whose flight moves through more laws, the same comparison gives -74.7%"
    - {claim: "The simplified chain completes the 600 s with nearly full coverage (Table 6.4)", thesis: "99.97%", metric: explicit_coverage, row: markov_simplified, at_least: 0.999,
       cause: "measured: every safety call of the simplified chain is a budget stop (65 per 600 s on average, 64 candidates each): its lists keep 1.39 successors per controller, and a transition they dropped is not always found within the budget. The full Markov search covers 99.987% (16 calls), above the thesis's figure"}
    - claim: "The Markov order evaluates fewer candidates than the simple order (Table 6.4)"
      thesis: "1.24 vs 1.49 ms"
      metric: explicit_candidates_mean
      lower: markov
      than: simple
      cause: "measured: the database covers 99.99% of the queries, and on those both orders try the previous controller first (the Markov order's self-loop, the simple order's most recent entry) and find the law within 1.3 candidates on average; when the controller changes, recency finds the next law slightly sooner than the tree's transition frequencies (1.22 vs 1.29 candidates per query). The thesis's simple order must have been costlier (6x its Markov query time on the pendulum)"
    # On the database law's torques before the clamp to the box: the applied torques cannot leave
    # it (input_violation_count is 0 by construction).
    - {claim: "The torque limits hold (Fig. 6.9)", thesis: "held", metric: preclamp_input_violation_count, row: markov_simplified, at_most: 0, clamp_metric: clamp_fraction_torque}
    - claim: "Adaptation lowers the position error in the torque region (Table 6.5)"
      thesis: "-25%"
      metric: region_position_error_peak_mean_m
      lower: region_adaptation
      than: region_no_adaptation
      thesis_reduction: 0.25
      cause: "measured: the 30% torque barely moves our attitude loop, so there is little for adaptation to remove. The region's peak error is 0.1444 m with no torque at all (the markov_simplified row), 0.1492 m with it and 0.1453 m with adaptation, which removes 81% of the torque's excess; seed 1's mean x error in the region is 0.0400, 0.0420 and 0.0405 m. The learner's estimate reaches 70% of the torque. The thesis's -25% means its torque raised the error by at least a third"
    # Table 6.4's failures with the thesis's search times (runner/compute_delay.hpp). Measured
    # over seeds 1-5: both full searches crash in every seed, 1.4-2.0 s after their first search
    # over 50 ms (230 ms for all 1,303 laws), at 3.5-428 s; the simplified chain completes every
    # seed, its budget stops costing 12.3 ms (64 laws), with 13-40 safety calls in four seeds and
    # coverage 0.9997-0.9999, but in seed 1 it falls from 370 s on into budget stops on every
    # query it starts (15,557 calls, coverage 0.825) while still tracking (RMSE 0.074 m).
    - {claim: "With the thesis's search times, the full search with the simple order fails (Table 6.4)", thesis: "failed on first call", metric: aborted, row: simple_compute_delay, at_least: 1}
    - {claim: "With the thesis's search times, the full search with the Markov order fails (Table 6.4)", thesis: "failed on first call", metric: aborted, row: markov_compute_delay, at_least: 1}
    - {claim: "With the same search times, the simplified chain completes the 600 s (Table 6.4)", thesis: "completed, 34 safety calls", metric: aborted, row: markov_simplified_compute_delay, at_most: 0}
seed: 1
# Each trial builds its own database (Alg. 6.1's random tree) as well as flying its own trajectory.
seeded_keys: [control.inner.settings.build.seed]
duration_s: 600
plant: {type: quadrotor, vehicle: thesis_790g, motor_time_constant_s: 0.03}
trajectory: {type: random, duration_s: 600, max_speed_mps: 1.7, max_acceleration_mps2: 5.1}
control:
  outer:
    controller: lqr
    rate_hz: 100
    settings: {horizon: 20, Q: [30, 30, 30, 4, 4, 4], R: [0.5, 0.5, 0.5], track_reference_input: true}
  inner:
    controller: explicit_nmpc
    rate_hz: 200
    settings:
      horizon: 15
      Q: [400, 400, 100, 4, 4, 1]
      R: [10, 10, 100]
      input_bounds: {lower: [-0.05, -0.05, -0.02], upper: [0.05, 0.05, 0.02]}
      state_bounds: [{index: 0, lower: -0.5, upper: 0.5}, {index: 1, lower: -0.5, upper: 0.5}]
      ordering: markov_simplified
      rho: 0.99
      # The budget bounds a query at 64 candidates (about 20 us here); within it a transition the
      # simplified lists dropped is still found.
      max_candidates: 64
      # Alg. 6.1 over roll, pitch (to their limits) and yaw; 1 s branches are the thesis's
      # steps per branch (602,060 / 3,000) at 200 Hz. The segments are the attitude setpoint's
      # path (held over the window, as the outer loop feeds it), at up to 0.5 rad/s and
      # 2 rad/s^2; a branch ends where its setpoint leaves the roll/pitch limits. The tree
      # stops at M = 50,000 covered steps in a row; max_branches only guards the build time.
      build: {sample_lower: [-0.5, -0.5, -0.5], sample_upper: [0.5, 0.5, 0.5], max_speed: 0.5,
              max_acceleration: 2.0, segment_s: 1.0, consecutive_covered: 50000,
              max_branches: 40000, threads: 2, seed: 1}
quick: ["control.inner.settings.build.consecutive_covered=2000",
        "control.inner.settings.build.max_branches=60"]
metrics:
  torque_limit_nm: [0.05, 0.05, 0.02]
  region: {min: [-1.4, -0.6, 0.0], max: [-0.6, 0.6, 3.0]}
variants:
  markov_simplified: {}
  # The full searches of Table 6.4, without a budget.
  simple:
    control.inner.settings.ordering: simple
    control.inner.settings.max_candidates: 0
  markov:
    control.inner.settings.ordering: markov
    control.inner.settings.max_candidates: 0
  # The simplified chain as Sect. 6.1.3 defines it: Omega_{j*} only, then the safety controller.
  markov_simplified_no_fallback:
    control.inner.settings.max_candidates: 0
  # Sect. 6.1.4's baseline: every entry by its usage in the build, no previous-first rule.
  usage:
    control.inner.settings.ordering: usage
    control.inner.settings.max_candidates: 0
  # Table 6.5: a torque of 30% of the roll/pitch torque limit in a region of the flight volume.
  region_no_adaptation:
    disturbances: [{type: region_torque, min: [-1.4, -0.6, 0.0], max: [-0.6, 0.6, 3.0], torque_nm: [0.015, 0.015, 0.0]}]
  region_adaptation:
    disturbances: [{type: region_torque, min: [-1.4, -0.6, 0.0], max: [-0.6, 0.6, 3.0], torque_nm: [0.015, 0.015, 0.0]}]
    control.inner.settings.learner:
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
  # Compute delay (runner/compute_delay.hpp) from Table 6.4 and Sect. 6.2.2: a full search of the
  # 570-law database took "over 100 ms", at least 0.176 ms per law evaluated; the Markov row's
  # 1.24 ms mean loop time less 1.29 laws (our mean per query) leaves about 1.0 ms per step.
  # The torque reaches the plant after the step's time; a search longer than 5 ms holds the
  # previous torque and skips the loop's ticks until it ends.
  simple_compute_delay:
    control.inner.settings.ordering: simple
    control.inner.settings.max_candidates: 0
    control.inner.compute_delay: &table_6_4_delay {model: thesis_tables, times_ms: {ok: 1.0, intermediate: 1.0, per_candidate: 0.176}}
  markov_compute_delay:
    control.inner.settings.ordering: markov
    control.inner.settings.max_candidates: 0
    control.inner.compute_delay: *table_6_4_delay
  markov_simplified_compute_delay:
    control.inner.compute_delay: *table_6_4_delay
