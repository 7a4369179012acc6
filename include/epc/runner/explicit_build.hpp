#pragma once
/// @file
/// The offline side of Ch. 6 for a scenario: its explicit_nmpc loop's database built by Alg. 6.1
/// (planning/cl_rrt.hpp) from the loop's `build:` settings, as `epc run` would build it, without
/// running the scenario (`epc explicit-build`).

#include <string>
#include <vector>

#include "epc/controllers/explicit/explicit_nmpc.hpp"
#include "epc/io/config.hpp"

namespace epc {

/// `control.<loop>.settings` of every loop of `root` whose controller is explicit_nmpc, slowest
/// loop first.
std::vector<std::string> ExplicitLoopSettings(const ConfigNode& root);

/// A built database and what it takes at run time.
struct ExplicitBuildResult {
  ExplicitDatabase database;
  std::string loop;  ///< e.g. "control.loop.settings"
  ExplicitFootprint footprint;
};

/// Builds the database of the fastest explicit_nmpc loop of the scenario at `path` (after the
/// variant and `overrides`), ignoring a `database:` file it names; `path` may also be a user's
/// problem file (runner/user_problem.hpp). `progress` prints to stderr.
/// @throws ConfigError if the scenario has no such loop or the loop has no `build:` block, or
///   for bad settings.
ExplicitBuildResult BuildScenarioExplicitDatabase(const std::string& path,
                                                  const std::string& variant,
                                                  const std::vector<std::string>& overrides,
                                                  bool progress);

}  // namespace epc
