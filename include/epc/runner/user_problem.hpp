#pragma once
/// @file
/// A user's own linear MPC problem as a file, the CLI's way to the explicit NMPC and the
/// microcontroller without a shipped scenario (`epc explicit-build FILE`, `epc explicit-export
/// DB --scenario FILE`). The file names the affine model and the controller's settings:
/// @code
/// problem:                      # x_{k+1} - x* = A (x_k - x*) + B (u_k - u*) + c
///   name: double_integrator     # the database's model name (its fingerprint)
///   dt: 0.05                    # model step = control period, s
///   A: [[1, 0.05], [0, 1]]
///   B: [[0.00125], [0.05]]
///   c: [0, 0]                   # optional (default 0)
///   x_nominal: [0, 0]           # optional x* (default 0)
///   u_nominal: [0]              # optional u* (default 0; the safe command)
///   u_lower: [-1]               # actuator box (default unbounded)
///   u_upper: [1]
///   replay: {lower: [-2, -1], upper: [2, 1], hold_s: 2.0, seed: 1}   # optional: setpoints
///                               # of `explicit-export --replay-s` (default the build's box)
/// settings:                     # the explicit_nmpc settings block (registry), e.g.
///   horizon: 10
///   Q: [10, 1]
///   R: [0.1]
///   state_bounds: [{index: 1, lower: -1, upper: 1}]
///   build: {sample_lower: [-2, -1], sample_upper: [2, 1], consecutive_covered: 5000}
/// @endcode
/// The model simulates itself when the database is built (Alg. 6.1 in the state box,
/// planning/cl_rrt.hpp).

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "epc/controllers/controller.hpp"
#include "epc/controllers/registry.hpp"
#include "epc/io/config.hpp"

namespace epc {

/// A parsed problem file.
struct UserProblem {
  ControlLoopSpec spec;
  ConfigNode root;  ///< the whole file (after overrides)
  /// Setpoints of a recorded replay: box and hold time (RecordSetpointReplay).
  Eigen::VectorXd replay_lower, replay_upper;
  double replay_hold_s = 2.0;
  std::uint64_t replay_seed = 1;

  /// The file's `settings` block.
  ConfigNode settings() const { return root.Child("settings"); }
};

/// True when `root` is a problem file (a top-level `problem:` block) rather than a scenario.
bool IsUserProblem(const ConfigNode& root);

/// Parses a problem file. @throws ConfigError naming the file, line and key.
UserProblem ParseUserProblem(const ConfigNode& root);

/// The explicit NMPC of the problem (controllers/registry.hpp's explicit_nmpc), built from the
/// settings block as written (with `build:` it runs Alg. 6.1 now).
/// @throws ConfigError for bad settings.
std::unique_ptr<Controller> MakeUserProblemController(const UserProblem& problem);

}  // namespace epc
