name: ch6_pendulum
description: "Ch. 6.2.1: explicit adaptive NMPC for the pendulum (N = 10, angular-rate and torque limits, 200 Hz): a database from closed-loop RRT experience (Alg. 6.1, M = 50,000 covered steps in a row), then 600 s of random smooth trajectories queried in Markov order (Alg. 6.2) against the simple (EPC) order. The plant's bob is 10% heavier than the model's and its pivot has friction the model lacks"
thesis:
  chapter: 6
  tables: ["6.1", "6.2"]
  database_size: 268
  tree_branches: 560
  simulation_steps: 415517
  coverage: {markov: 0.99987, simple: 0.99975}
  mean_query_ms: {markov: 0.1316, simple: 0.7778}
  safety_calls: {markov: 15, simple: 30}
  # The other orderings fly the database the markov row built (one database, as in the thesis).
  database_from: {simple: markov, markov_simplified: markov}
  findings:
    - {claim: "The database stays far below the explicit-MPC bound 3^20 (Table 6.1)", thesis: "268", metric: controllers_learned, row: markov, at_most: 3486784401}
    - {claim: "The database covers nearly every query (Table 6.2)", thesis: "99.987%", metric: explicit_coverage, row: markov, at_least: 0.999}
    - claim: "Markov ordering evaluates fewer candidates per query than the simple order (Table 6.2)"
      thesis: "0.13 vs 0.78 ms"
      metric: explicit_candidates_mean
      lower: markov
      than: simple
      thesis_reduction: 0.83
      cause: "measured: our simple order is EPC's importance order (most recently used first), which tries the previous controller first just as the Markov order's self-loop does; the controller changes rarely along these smooth trajectories, so both evaluate about 1.1 candidates per query (the thesis's simple order must have been costlier: 6x its Markov query time)"
    - claim: "Markov ordering queries faster than the simple order (Table 6.2)"
      thesis: "0.1316 vs 0.7778 ms"
      metric: explicit_query_mean_us
      lower: markov
      than: simple
      thesis_reduction: 0.83
      cause: "measured: both orders evaluate about 1.1 candidates per query (see the finding above); each query is dominated by the per-step setup of the relinearized QP (about 3 us), not by the search"
    - {claim: "The safety controller is rarely needed (Table 6.2)", thesis: "15 of 119,165", metric: explicit_safety_calls, row: markov, at_most: 120}
    # On the database law's torque before the clamp to the box: the applied torque cannot leave it
    # (violation_count_tau is 0 by construction).
    - {claim: "The torque limit holds (Fig. 6.4)", thesis: "held", metric: preclamp_violation_count_tau, row: markov, at_most: 0, clamp_metric: clamp_fraction_tau}
seed: 1
duration_s: 600
plant: {type: pendulum, true_mass_scale: 1.1, true_damping: 0.05, torque_max_nm: 3.0}
trajectory: {type: random, duration_s: 600, max_speed_mps: 1.2, max_acceleration_mps2: 4.0,
             box_min: [-0.8, 0, 0], box_max: [0.8, 0, 0]}
estimator: {type: ekf, measurement: encoder}
control:
  structure: single
  loop:
    controller: explicit_nmpc
    rate_hz: 200
    relinearize: true
    settings:
      horizon: 10
      step_s: 0.02
      Q: [200, 2]
      R: [0.2]
      input_bounds: {lower: [-2.0], upper: [2.0]}
      state_bounds: [{index: 1, lower: -1.0, upper: 1.0}]
      ordering: markov
      # Alg. 6.1: targets in the trajectories' angle box, segments within their speed and
      # acceleration bounds; T = 3.7 s is the thesis's steps per branch (415,517 / 560) at 200 Hz.
      # The flight's references run faster than the rate limit (so that it binds), so the tree's
      # do too: ended at X, the tree lacks those laws (99.75% coverage, 301 safety calls).
      build: {sample_lower: [-0.8, 0, 0], sample_upper: [0.8, 0, 0], max_speed: 1.2,
              max_acceleration: 4.0, segment_s: 3.7, consecutive_covered: 50000, threads: 2,
              seed: 1, references_in_state_bounds: false}
# Smoke tests and `epc reproduce --quick`: a database from fewer covered steps.
quick: ["control.loop.settings.build.consecutive_covered=2000",
        "control.loop.settings.build.max_branches=60"]
metrics:
  limits: [{column: omega, lower: -1.0, upper: 1.0}, {column: tau, lower: -2.0, upper: 2.0}]
variants:
  markov: {}
  simple:
    control.loop.settings.ordering: simple
  markov_simplified:
    control.loop.settings.ordering: markov_simplified
    control.loop.settings.max_candidates: 64
