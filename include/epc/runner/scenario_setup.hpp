#pragma once
/// @file
/// The pieces of a scenario run that every front end builds the same way: `epc run`
/// (runner/scenario_runner.hpp) and the ROS nodes (ros/bridge), so a vehicle flown through ROS
/// sees the estimator and seed an offline run of the same file and seed sees.

#include <cstdint>
#include <memory>

#include "epc/io/config.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc/runner/state_estimator.hpp"

namespace epc {

/// The run's seed: `seed` when `has_seed` (the command line's --seed), else the file's `seed:`
/// (checked >= 0 either way). Applies `seeded_keys: [dotted.key, ...]`, the sub-seeds that follow
/// the run's seed (e.g. a database build's samples), to `root`. @throws ConfigError.
std::uint64_t ResolveScenarioSeed(ConfigNode* root, bool has_seed, std::uint64_t seed);

/// The estimator of the `estimator:` block on `plant`'s sensors, or null without one (the
/// controllers then see the true state). @throws ConfigError naming the bad key.
std::unique_ptr<StateEstimator> BuildScenarioEstimator(const ConfigNode& root,
                                                       const PlantSetup& plant, std::uint64_t seed);

}  // namespace epc
