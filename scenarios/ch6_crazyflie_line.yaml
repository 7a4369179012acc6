name: ch6_crazyflie_line
description: "Ch. 6.3: the Crazyflie (32 g) flies a line with the explicit database in the outer (translational) loop at 100 Hz (N = 10, x- and y-velocity limits of 0.5 m/s and the three force limits), a PD attitude loop inside; the database is built offline by Alg. 6.1 and simplified to the successors covering 99% of each controller's transitions. The plant has motor lag, rotor drag and a control delay the models lack"
thesis:
  chapter: 6
  tables: ["6.6"]
  platform: "Crazyflie 2.0, 32 g, STM32F405 168 MHz"
  database_size: 191
  database_bytes: {active_sets_and_successors: 3900, with_cached_matrices: 8800}
  successors_mean: 9
  coverage: 0.97443
  queries: 8268
  safety_calls: 217
  report_metrics: [explicit_switches, explicit_controllers_used, explicit_safety_calls, explicit_coverage, position_rmse_m]
  findings:
    # Table 6.6 and Sect. 6.3 against the thesis's own figures, with Ch. 6's one rule for every
    # such figure: ours at most twice the thesis's (larger_by_at_most: 1.0).
    - {claim: "The database is about as small as the thesis's (Sect. 6.3)", thesis: "191 entries", metric: controllers_learned, row: learned_offset, thesis_value: 191, larger_by_at_most: 1.0,
       cause: "measured: the size follows the build's reference speeds, which the thesis does not give. Sampled up to 0.7 m/s (beyond the 0.5 m/s limits, so that they bind) the tree ends with 406 ± 24 controllers; with the references kept inside the limits (build.references_in_state_bounds: true) it ends with 5, and the line then needs 73 safety calls at 99.1% coverage (seed 1)"}
    - {claim: "Active sets and successor lists take about the thesis's memory (Sect. 6.3)", thesis: "3.9 KB", metric: explicit_database_bytes, row: learned_offset, thesis_value: 3900, larger_by_at_most: 1.0}
    - {claim: "Few successors per controller after simplification (Sect. 6.3)", thesis: "9 on average", metric: explicit_successors_mean, row: learned_offset, thesis_value: 9, larger_by_at_most: 1.0}
    - {claim: "The database covers most queries (Table 6.6)", thesis: "97.443%", metric: explicit_coverage, row: learned_offset, at_least: 0.95}
    - {claim: "The safety controller is needed about as rarely as in the thesis (Table 6.6)", thesis: "217 calls", metric: explicit_safety_calls, row: learned_offset, thesis_value: 217, larger_by_at_most: 1.0}
    - {claim: "The flight switches between controllers of the database (Fig. 6.13)", thesis: "a set of transitions", metric: explicit_switches, row: learned_offset, at_least: 1}
    - {claim: "The x- and y-velocity limits hold (Sect. 6.3)", thesis: "held", metric: max_violation_velocity_mps, row: learned_offset, at_most: 0.05}
    - {claim: "The line is flown stably (Sect. 6.3, R1)", thesis: "stable", metric: aborted, row: learned_offset, at_most: 0}
seed: 1
# Each trial builds its own database (Alg. 6.1's random tree) as well as flying with its own noise.
seeded_keys: [control.outer.settings.build.seed]
duration_s: 82.68
plant: {type: quadrotor, vehicle: crazyflie}
# The flight's conditions (Sect. 6.3, App. A.3.1): state feedback from motion capture and the
# gyro through the estimator. On the true state the law never leaves its first controller.
estimator: {type: ekf, measurement: mocap_gyro}
trajectory: {type: line, start: [0, -1, 1], end: [0, 1, 1],
             leg_speeds_mps: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5,
                              0.5, 0.5, 0.5, 0.5, 0.5, 0.5]}
control:
  outer:
    controller: explicit_nmpc
    rate_hz: 100
    settings:
      horizon: 10
      # The 790 g vehicle's weights with R scaled by the mass ratio squared (forces are 25x
      # smaller): the same closed-loop bandwidth.
      Q: [30, 30, 30, 4, 4, 4]
      R: [300, 300, 300]
      track_reference_input: true
      input_bounds: {lower: [-0.1, -0.1, 0.15], upper: [0.1, 0.1, 0.5]}
      state_bounds: [{index: 3, lower: -0.5, upper: 0.5}, {index: 4, lower: -0.5, upper: 0.5}]
      ordering: markov_simplified
      rho: 0.99
      # The budget bounds a query at 64 candidates (about 20 us here); within it a transition the
      # simplified lists dropped is still found.
      max_candidates: 64
      # The learned offset (Sect. 6.1.1: the laws are parameterized by the learned dynamics): the
      # Luenberger observer of EPC on the translational model. The thesis does not name the
      # Crazyflie's learner; the lwpr_offset row flies LWPR, no_learner none.
      learner: {type: luenberger, luenberger: {gain: 0.2}, filter: {cutoff_hz: 1.0}}
      # Alg. 6.1 over positions in a 2 m cube and speeds up to 0.7 m/s (beyond the limit, so that
      # the velocity rows bind, as on the line; ended at X the tree keeps only 5 entries).
      build: {sample_lower: [-1.0, -1.0, -1.0], sample_upper: [1.0, 1.0, 1.0], max_speed: 0.7,
              max_acceleration: 2.0, segment_s: 3.0, consecutive_covered: 50000, threads: 2,
              seed: 1, references_in_state_bounds: false}
  inner:
    controller: pd
    rate_hz: 500
    # PD attitude gains: the finite-horizon LQR's first-step gain (inertia ~200x smaller than the
    # 790 g vehicle's: R scaled by its square).
    settings: {gains: lqr, horizon: 15, Q: [400, 400, 100, 4, 4, 1], R: [4.0e+5, 4.0e+5, 4.0e+6]}
quick: ["control.outer.settings.build.consecutive_covered=2000",
        "control.outer.settings.build.max_branches=60"]
metrics: {cross_track_axis: [1, 0, 0], velocity_limit_mps: 0.5, velocity_axes: [0, 1]}
variants:
  learned_offset: {}
  no_learner:
    control.outer.settings.learner: ~
  # measured (seed 1): on the true state (`--set estimator=null`) this LWPR flies the line at
  # 0.046 m RMSE; on the EKF's estimate its x-force estimate drifts to -0.03 to -0.04 N (12% of the
  # weight) where the true x-force is nil, and the vehicle drifts 2.4 m off the line: the
  # commanded x-force stays within 0.01 N of 0, the law's position feedback and its compensation
  # of the believed force balancing 1-2 m off the line for 30 s (t = 39-69 s).
  lwpr_offset:
    control.outer.settings.learner:
      type: lwpr
      query: reference
      lwpr:
        require_noise_estimate: true
        # Ch. 5's translational LWPR with the input scale of the 25 times smaller forces.
        norm_in: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.08, 0.08, 0.08]
        norm_out: [1.0e-4, 1.0e-4, 1.0e-4, 0.02, 0.02, 0.02]
        init_D: 1.0
        init_alpha: 100
        w_gen: 0.2
      gate_threshold: 0.05
      filter: {cutoff_hz: 1.0}
  # The trivial line of earlier: the true state, no learner (one controller for every query).
  true_state:
    estimator: ~
    control.outer.settings.learner: ~
