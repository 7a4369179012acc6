#pragma once
// A scenario file read the way `epc run` reads it (runner/scenario_runner.hpp): the variant's
// assignments, then the overrides, then the run's seed and its seeded keys.
#include <cstdint>
#include <memory>
#include <string>

#include "epc/io/config.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc_ros/bridge.hpp"

namespace epc_ros::internal {

struct LoadedScenario {
  epc::ConfigNode root;
  std::string name;
  std::uint64_t seed = 0;
  epc::ConfigNode metrics;  ///< `metrics:` (plant-specific keys), `{}` when absent

  /// The plant of `plant:` and `disturbances:` from the plant registry.
  epc::PlantSetup BuildPlant() const;
};

/// @throws epc::ConfigError (std::invalid_argument) naming the file, line and key;
///   std::invalid_argument for a scenario that is not runnable yet.
LoadedScenario LoadScenario(const ScenarioSelection& selection);

/// Replaces the `controller:` of the loop `loop` under `control:` (empty: the fastest by
/// `rate_hz`) by `controller` (a registry name), as an override after the scenario's own.
/// @returns the loop's key. @throws epc::ConfigError naming the key when no such loop exists.
std::string ReplaceLoopController(epc::ConfigNode* root, const std::string& loop,
                                  const std::string& controller);

/// Copies an Eigen vector into a std::vector (sized once).
template <class Vector>
void CopyTo(const Vector& v, std::vector<double>* out) {
  out->resize(static_cast<std::size_t>(v.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) (*out)[static_cast<std::size_t>(i)] = v(i);
}

}  // namespace epc_ros::internal
