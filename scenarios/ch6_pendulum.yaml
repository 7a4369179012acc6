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
  # The other orderings fly the database the markov row built (one database, as in the thesis);
  # markov_references_in_x builds its own at the thesis's reference set.
  database_from: {simple: markov, markov_simplified: markov, usage: markov,
                  markov_simplified_no_fallback: markov, markov_plant_as_model: markov}
  findings:
    # Tables 6.1-6.2 against the thesis's own figures, one rule for every such figure: ours within
    # a factor of two (larger_by_at_most: 1.0; where smaller is not better, as for the tree's
    # size, also smaller_by_at_most: 0.5).
    - {claim: "The database is about as small as the thesis's (Table 6.1)", thesis: "268", metric: controllers_learned, row: markov, thesis_value: 268, larger_by_at_most: 1.0,
       cause: "measured: with the flight's references beyond the rate limit (the chosen build, see build:) the tree reaches M = 50,000 covered steps in a row only after 2522 branches; it held 467 controllers at the thesis's 560 branches and 268 at branch 96, and kept adding rare laws: 234 of the 628 were entered at most 10 times in the build's 706,734 steps, and a 600 s flight (seed 1) uses 55 of them. At the thesis's reference set (r in X^N, the markov_references_in_x row) the database has 234 controllers, 13% below the thesis's"}
    - {claim: "The database is about as small as the thesis's, references in X (Table 6.1)", thesis: "268", metric: controllers_learned, row: markov_references_in_x, thesis_value: 268, larger_by_at_most: 1.0}
    - {claim: "The tree has about as many branches as the thesis's (Table 6.1)", thesis: "560", metric: explicit_build_branches, row: markov, thesis_value: 560, larger_by_at_most: 1.0, smaller_by_at_most: 0.5,
       cause: "measured: a branch averages 280 steps (706,734 / 2522, none cut) against the thesis's 742 (415,517 / 560), and the tree needs 70% more steps than the thesis's before M = 50,000 covered steps in a row (see the database finding)"}
    - {claim: "The tree has about as many branches as the thesis's, references in X (Table 6.1)", thesis: "560", metric: explicit_build_branches, row: markov_references_in_x, thesis_value: 560, larger_by_at_most: 1.0, smaller_by_at_most: 0.5,
       cause: "measured: our branches are shorter: 642 of the 1871 end where their reference leaves X (Sect. 6.1.2), so a branch averages 176 steps (329,824 in all) against the thesis's 742 (415,517 / 560); the chosen build (references beyond X, no branch cut) averages 280 steps over 2522 branches"}
    - {claim: "The tree simulates about as many steps as the thesis's (Table 6.1)", thesis: "415,517", metric: explicit_build_steps, row: markov, thesis_value: 415517, larger_by_at_most: 1.0, smaller_by_at_most: 0.5}
    # Coverage at the chosen reference set (beyond X, see build:) and at the thesis's (r in X^N).
    - {claim: "The database covers nearly every query (Table 6.2)", thesis: "99.987%", metric: explicit_coverage, row: markov, at_least: 0.999}
    - {claim: "The database covers nearly every query, references in X (Table 6.2)", thesis: "99.987%", metric: explicit_coverage, row: markov_references_in_x, at_least: 0.999,
       cause: "measured: the flight's references run faster than the rate limit (up to 1.2 rad/s against 1 rad/s) and a tree whose references stay in X meets few of those queries' active sets: 366 of seed 1's 385 safety calls come where the reference rate exceeds 1 rad/s (all 385 above 0.95). The chosen build (references beyond X) covers 99.996% (4.4 calls). The safety controller (the soft-constrained MPC of the same horizon) commands the same torque there, so both rows fly the same states"}
    - {claim: "The safety controller is needed as rarely as in the thesis (Table 6.2)", thesis: "15", metric: explicit_safety_calls, row: markov, thesis_value: 15, larger_by_at_most: 1.0}
    - {claim: "The safety controller is needed as rarely as in the thesis, references in X (Table 6.2)", thesis: "15", metric: explicit_safety_calls, row: markov_references_in_x, thesis_value: 15, larger_by_at_most: 1.0,
       cause: "measured: see the coverage finding at the same setting above (301 ± 59 calls, 99.75% coverage)"}
    - {claim: "The simple order needs the safety controller as rarely as in the thesis (Table 6.2)", thesis: "30", metric: explicit_safety_calls, row: simple, thesis_value: 30, larger_by_at_most: 1.0}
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
    # Against the order by controller utility without the previous-first rule (Sect. 6.1.4); the
    # candidates are the load-free measure of the search's cost (query times are wall clock).
    - claim: "Markov ordering evaluates fewer candidates per query than the usage order (Table 6.2)"
      thesis: "0.13 vs 0.78 ms"
      metric: explicit_candidates_mean
      lower: markov
      than: usage
      thesis_reduction: 0.83
    # On the database law's torque before the clamp to the box: the applied torque cannot leave it
    # (violation_count_tau is 0 by construction).
    - {claim: "The torque limit holds (Fig. 6.4)", thesis: "held", metric: preclamp_violation_count_tau, row: markov, at_most: 0, clamp_metric: clamp_fraction_tau}
    - {claim: "The angular-rate limit holds (Fig. 6.4)", thesis: "held", metric: max_violation_omega, row: markov, at_most: 0,
       cause: "measured: the excess comes where the reference runs faster than the 1 rad/s limit (159 of seed 1's 168 steps) and the law holds the predicted rate at the limit; our side's model and estimate errors then carry the plant past it. Seed 1's peak excess is 0.0287 rad/s as flown, 0.0214 with the true state in place of the EKF's estimate, 0.0111 with the plant equal to the model (the markov_plant_as_model row, 0.0112 ± 0.0010 over 5 seeds) and 0.0029 with both (on all 416 steps whose reference exceeds the limit: the residual of the 20 ms affine prediction). The limit is exceeded in 5 of 5 seeds (seed 3 by 0.0008 rad/s on 2 steps). No defect of the constraint handling was found: the constraint binds on the predicted states, which carry these errors; the thesis gives no plant-model mismatch for the pendulum"}
    - {claim: "The angular-rate limit holds with the plant equal to the model (Fig. 6.4)", thesis: "held", metric: max_violation_omega, row: markov_plant_as_model, at_most: 0,
       cause: "measured: without the mass and friction mismatch the EKF's estimate error remains: seed 1's peak excess is 0.0111 rad/s, 0.0029 with the true state as well (see the finding above)"}
seed: 1
# Each trial builds its own database (Alg. 6.1's random tree) as well as flying its own trajectory.
seeded_keys: [control.loop.settings.build.seed]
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
  # The simplified chain as Sect. 6.1.3 defines it: Omega_{j*} only, then the safety controller.
  markov_simplified_no_fallback:
    control.loop.settings.ordering: markov_simplified
    control.loop.settings.max_candidates: 0
  # Sect. 6.1.4's baseline: every entry by its usage in the build, no previous-first rule.
  usage:
    control.loop.settings.ordering: usage
  # The thesis's reference set (r in X^N) for the build, beside the chosen one above.
  markov_references_in_x:
    control.loop.settings.build.references_in_state_bounds: true
  # Fig. 6.4's rate limit without the plant's unmodelled mass and friction.
  markov_plant_as_model:
    plant.true_mass_scale: 1.0
    plant.true_damping: 0.0
