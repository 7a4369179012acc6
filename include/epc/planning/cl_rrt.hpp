#pragma once
/// @file
/// Controller database generation from closed-loop RRT experience (Alg. 6.1, Sect. 6.1.2-6.1.3).
///
/// The tree starts at a flat state at rest (the root, no previous controller). Each sample:
///  1. draw a target s' in the reference space of the controller (lines 4): flat outputs uniform
///     in their box and their rates uniform in [-v_max, v_max] per channel (norm capped at
///     v_max). Sampling positions alone degenerates: the nearest node is then ever closer, the
///     segments ever shorter and slower, and the constraints that bind at speed are never met;
///  2. take the tree node nearest in flat outputs and rates, each scaled by its sampling range
///     (line 5; a nanoflann k-d tree);
///  3. build the polynomial segment from the node's flat state (position to jerk) to s' (line 6;
///     FlatSegment, within the speed and acceleration bounds);
///  4. simulate the closed loop along the segment, for at most `segment_duration_s` (T), at the
///     control period from the
///     node's state (lines 7-23): each step the reference window comes from the segment through
///     the loop's flat-output map, the condensed QP (6.1) of the loop's affine model (fixed, or
///     relinearized about the state and the last command as the runner does) is formed, and the
///     database is searched with the KKT test (the previous controller's successors first, which
///     changes only the cost of the search). A hit counts the transition
///     @f$ \Phi_{ji} \mathrel{+}= 1 @f$ and the covered-step counter k; a miss solves the QP
///     (DenseQpSolver), adds its active set and resets k. The nominal nonlinear model is
///     integrated with the command (RK4);
///  5. add a node with the end state, the segment's flat state at T and the last controller.
/// Generation stops once k reaches `consecutive_covered` (M; thesis 50,000) or after
/// `max_branches`. A step whose QP is infeasible (the state bounds cannot be met) takes the
/// unconstrained optimum clamped to the input box, adds nothing and leaves k unchanged; a branch
/// whose state becomes non-finite is dropped.
///
/// References in the state box (beyond the thesis). A loop without a flat-output map (a user's
/// own linear or nonlinear model) has no flat space to sample: each branch starts at the node whose
/// state is nearest a point drawn uniformly in the box [sample_lower, sample_upper] (n entries,
/// scaled by the box) and holds a setpoint s' drawn independently in the same box for T (a step
/// of the reference, the window constant, the nominal inputs u*). Drawing the start and the
/// target apart keeps the steps as large as the box allows as the tree fills. A loop without a
/// nonlinear model simulates its own affine model (`AffineSimulator`), so a user's (A, B) needs
/// nothing else.
///
/// Threads. Samples run in rounds of `threads` branches in parallel against the database and tree
/// as they were at the round's start, each worker holding its own replica of the laws; the
/// round's results are then merged in sample order (new active sets deduplicated, transitions and
/// k replayed step by step, a step that found an active set another branch of the round had just
/// added counting as covered). The result depends on the seed and the thread count only; one
/// thread is exactly the sequential Alg. 6.1. The round's branches run where the executor of
/// planning/cl_rrt_round.hpp puts them (threads by default, MPI ranks in distributed/).

#include <cstdint>
#include <functional>
#include <string>

#include "epc/controllers/epc/kkt_query.hpp"
#include "epc/controllers/explicit/explicit_database.hpp"
#include "epc/controllers/registry.hpp"
#include "epc/mpc/mpc_problem.hpp"
#include "epc/planning/cl_rrt_round.hpp"
#include "epc/qp/qp_types.hpp"
#include "epc/traj/trajectory.hpp"

namespace epc {

/// Sampling and termination of Alg. 6.1.
struct ClRrtSettings {
  /// Box of the flat outputs (3 entries: the loop's flat channels; others are ignored) or, for a
  /// loop without a flat-output map, the state box references are drawn from (n entries).
  Eigen::VectorXd sample_lower = Eigen::VectorXd::Constant(3, -1.0);
  Eigen::VectorXd sample_upper = Eigen::VectorXd::Constant(3, 1.0);
  double max_speed = 1.0;         ///< segment speed bound (flat units / s; flat sampling only)
  double max_acceleration = 1.0;  ///< segment acceleration bound (flat units / s^2; flat only)
  /// Longest branch a build may simulate (an hour: the shipped ones are 1 to 3.7 s).
  static constexpr double kMaxSegmentDurationS = 3600.0;
  double segment_duration_s = 2.0;   ///< T, the longest simulated branch
  long consecutive_covered = 50000;  ///< M: stop after this many covered steps in a row
  long max_branches = 1000000;       ///< stop after this many branches regardless
  /// End a branch where its reference window leaves the state constraints (r in X^N, Sect.
  /// 6.1.2). Off, the tree also learns the laws that hold the state at its bounds while the
  /// reference runs past them, which a flight whose references leave X needs.
  bool references_in_state_bounds = true;
  int threads = 1;  ///< branches simulated in parallel
  std::uint64_t seed = 1;

  /// @throws std::invalid_argument naming the first invalid field.
  void Validate() const;
};

/// The loop's affine model x_{k+1} - x* = A (x_k - x*) + B (u_k - u*) + c as its own simulator
/// (ControlLoopSpec::simulate), for loops that have no nonlinear model. `duration` must be a
/// whole number of the model's steps dt. @throws std::invalid_argument if the spec has no model.
std::function<void(const Eigen::VectorXd&, const Eigen::VectorXd&, double, Eigen::VectorXd*)>
AffineSimulator(const ControlLoopSpec& spec);

/// The closed loop Alg. 6.1 simulates.
struct ClRrtProblem {
  std::string model_name;
  /// The loop (nominal model at the prediction step `spec.dt`, simulate, and, with
  /// `relinearize`, linearize). With flat_reference and flat_channels the references are flat
  /// segments; without them they are drawn in the state box.
  ControlLoopSpec spec;
  double period = 0.0;       ///< control period = simulation step, s
  bool relinearize = false;  ///< successive linearization each step
  MpcProblem problem;
  KktQuerySettings kkt;
  QpSettings qp;
  FlatState root;  ///< the root node's flat state (at rest; flat sampling)

  /// True when the loop has a flat-output map (flat segments), false for the state box.
  bool flat_sampling() const { return static_cast<bool>(spec.flat_reference); }

  /// @throws std::invalid_argument naming what is missing or inconsistent.
  void Validate() const;
};

/// Progress of a build, reported after each round.
struct ClRrtProgress {
  long branches = 0;
  long steps = 0;
  long covered = 0;  ///< k, consecutive covered steps
  int size = 0;      ///< database entries
  double elapsed_s = 0.0;
};

/// Runs Alg. 6.1. `progress` (optional) is called about once a second and at the end.
/// @throws std::invalid_argument for invalid settings or problem (a sample box whose size is
///   neither 3 with flat sampling nor n in the state box).
/// @throws ClRrtStopped when the stop check installed on this thread asked the build to stop
///   (planning/cl_rrt_stop.hpp).
ExplicitDatabase BuildExplicitDatabase(
    const ClRrtProblem& problem, const ClRrtSettings& settings,
    const std::function<void(const ClRrtProgress&)>& progress = {});

}  // namespace epc
