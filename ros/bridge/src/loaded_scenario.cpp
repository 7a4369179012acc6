#include "loaded_scenario.hpp"

#include <stdexcept>

#include "epc/runner/scenario_runner.hpp"
#include "epc/runner/scenario_setup.hpp"

namespace epc_ros::internal {

LoadedScenario LoadScenario(const ScenarioSelection& selection) {
  epc::ConfigNode root =
      epc::LoadScenarioConfig(selection.scenario_path, selection.variant, selection.overrides);
  const std::string name = root.Get<std::string>("name");
  if (root.Has("waiting_for")) {
    throw std::invalid_argument(selection.scenario_path + ": scenario '" + name +
                                "' is waiting for " + root.Get<std::string>("waiting_for") +
                                " (not runnable yet)");
  }
  const std::uint64_t seed = epc::ResolveScenarioSeed(&root, selection.has_seed, selection.seed);
  epc::ConfigNode metrics =
      root.Has("metrics") ? root.Child("metrics") : epc::ConfigNode::LoadString("{}", "metrics");
  return LoadedScenario{root, name, seed, metrics};
}

epc::PlantSetup LoadedScenario::BuildPlant() const {
  std::unique_ptr<epc::ConfigNode> dist;
  if (root.Has("disturbances"))
    dist = std::make_unique<epc::ConfigNode>(root.Child("disturbances"));
  return epc::PlantRegistry::Instance().Create(
      epc::PlantContext{root.Child("plant"), dist.get(), metrics, seed});
}

std::string ReplaceLoopController(epc::ConfigNode* root, const std::string& loop,
                                  const std::string& controller) {
  const epc::ConfigNode control = root->Child("control");
  std::string chosen = loop, known;
  double fastest = -1.0;
  for (const std::string& key : control.Keys()) {
    const epc::ConfigNode block = control.Child(key);
    if (!block.IsMap() || !block.Has("controller")) continue;
    known += (known.empty() ? "" : ", ") + key;
    const double rate = block.Get<double>("rate_hz", 0.0);
    if (loop.empty() && rate >= fastest) {
      fastest = rate;
      chosen = key;
    }
  }
  if (chosen.empty() || !control.Has(chosen) || !control.Child(chosen).IsMap() ||
      !control.Child(chosen).Has("controller")) {
    control.Fail("no loop '" + loop + "' with a controller to replace by '" + controller +
                 "' (loops: " + known + ")");
  }
  root->Override("control." + chosen + ".controller=" + controller);
  return chosen;
}

}  // namespace epc_ros::internal
