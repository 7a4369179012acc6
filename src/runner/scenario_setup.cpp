// Shared by `epc run` and the ROS bridge: one reader of the seed and of the estimator block.
#include "epc/runner/scenario_setup.hpp"

#include <string>

namespace epc {

std::uint64_t ResolveScenarioSeed(ConfigNode* root, bool has_seed, std::uint64_t seed) {
  // The file's seed is read (and checked) even when --seed replaces it.
  const long file_seed = root->Get<long>("seed", 0);
  if (file_seed < 0) root->Child("seed").Fail("expected a seed >= 0");
  const std::uint64_t run_seed = has_seed ? seed : static_cast<std::uint64_t>(file_seed);
  // Sub-seeds that follow the run's seed, so a trial also varies e.g. the database build
  // (Alg. 6.1's samples) and not only the flight.
  if (root->Has("seeded_keys")) {
    const ConfigNode keys = root->Child("seeded_keys");
    if (!keys.IsSequence()) keys.Fail("expected a list of dotted keys");
    for (std::size_t i = 0; i < keys.size(); ++i) {
      const std::string key = keys.Element(i).As<std::string>();
      if (key.empty() || key.find('=') != std::string::npos) {
        keys.Element(i).Fail("expected a dotted key, got '" + key + "'");
      }
      root->Override(key + "=" + std::to_string(run_seed));
    }
  }
  return run_seed;
}

std::unique_ptr<StateEstimator> BuildScenarioEstimator(const ConfigNode& root,
                                                       const PlantSetup& plant,
                                                       std::uint64_t seed) {
  if (!root.Has("estimator")) return nullptr;
  const ConfigNode cfg = root.Child("estimator");
  EstimatorSpec spec;
  spec.type = cfg.Get<std::string>("type");
  if (!IsKnownEstimatorType(spec.type)) {
    cfg.Child("type").Fail("expected 'ekf' or 'ukf', got '" + spec.type + "'");
  }
  const std::string name = cfg.Get<std::string>("measurement", plant.measurements.front().first);
  std::string known;
  const MeasurementSettings* found = nullptr;
  for (const auto& [n, m] : plant.measurements) {
    known += (known.empty() ? "" : ", ") + n;
    if (n == name) found = &m;
  }
  if (found == nullptr) {
    cfg.Child("measurement")
        .Fail("the " + plant.type + " plant has no sensor '" + name + "' (known: " + known + ")");
  }
  spec.measurement = *found;
  spec.process_noise_std = cfg.Has("process_noise_std")
                               ? cfg.GetVector("process_noise_std", plant.state_size())
                               : plant.process_noise_std;
  if (!(spec.process_noise_std.array() >= 0.0).all() || !spec.process_noise_std.allFinite()) {
    cfg.Child("process_noise_std").Fail("expected finite standard deviations >= 0");
  }
  if (cfg.Has("input_noise_std")) {
    spec.input_noise_std = cfg.GetVector("input_noise_std", plant.input_size());
    if (!(spec.input_noise_std.array() >= 0.0).all() || !spec.input_noise_std.allFinite()) {
      cfg.Child("input_noise_std").Fail("expected finite standard deviations >= 0");
    }
  }
  spec.seed = seed ^ 0x5e115e11ULL;
  return plant.make_estimator(spec);
}

}  // namespace epc
