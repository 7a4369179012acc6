#include "epc/runner/explicit_build.hpp"

#include "epc/controllers/epc/adaptive_epc.hpp"
#include "epc/runner/loop_structure.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "epc/runner/scenario_trajectory.hpp"
#include "epc/runner/user_problem.hpp"

namespace epc {

std::vector<std::string> ExplicitLoopSettings(const ConfigNode& root) {
  std::vector<std::string> out;
  if (!root.Has("control")) return out;
  const ConfigNode control = root.Child("control");
  for (const char* loop : {"outer", "inner", "loop"}) {
    if (control.Has(loop) && control.Child(loop).Has("controller") &&
        control.Child(loop).Get<std::string>("controller") == "explicit_nmpc") {
      out.push_back(std::string("control.") + loop + ".settings");
    }
  }
  return out;
}

ExplicitBuildResult BuildScenarioExplicitDatabase(const std::string& path,
                                                  const std::string& variant,
                                                  const std::vector<std::string>& overrides,
                                                  bool progress) {
  ConfigNode root = LoadScenarioConfig(path, variant, overrides);
  if (IsUserProblem(root)) {
    // A user's own problem file: its one loop is the explicit NMPC.
    if (!root.Has("settings") || !root.Child("settings").Has("build")) {
      root.Fail("explicit-build needs a settings.build: {...} block (Alg. 6.1's settings)");
    }
    root.Override("settings.database=null");
    if (progress) root.Override("settings.build.progress=true");
    const UserProblem problem = ParseUserProblem(root);
    const std::unique_ptr<Controller> c = MakeUserProblemController(problem);
    const auto* e = dynamic_cast<const ExplicitNmpc*>(c.get());
    if (e == nullptr) {
      throw ConfigError(path + ": a learner: block is not supported in a problem file");
    }
    return ExplicitBuildResult{e->database(), "settings", e->Footprint()};
  }
  const std::vector<std::string> loops = ExplicitLoopSettings(root);
  if (loops.empty()) {
    throw ConfigError(path + ": the scenario has no loop with controller explicit_nmpc");
  }
  const std::string settings = loops.back();
  const std::string loop_name = settings.substr(8, settings.size() - 8 - 9);  // control.X.settings
  const ConfigNode loop_settings = root.Child("control").Child(loop_name).Child("settings");
  if (!loop_settings.Has("build")) {
    loop_settings.Fail("explicit-build needs a build: {...} block (Alg. 6.1's settings)");
  }
  root.Override(settings + ".database=null");
  if (progress) root.Override(settings + ".build.progress=true");

  const long file_seed = root.Get<long>("seed", 0);
  const std::uint64_t seed = static_cast<std::uint64_t>(file_seed < 0 ? 0 : file_seed);
  const ConfigNode metrics =
      root.Has("metrics") ? root.Child("metrics") : ConfigNode::LoadString("{}", "metrics");
  std::unique_ptr<ConfigNode> dist;
  if (root.Has("disturbances")) dist = std::make_unique<ConfigNode>(root.Child("disturbances"));
  PlantSetup plant = PlantRegistry::Instance().Create(
      PlantContext{root.Child("plant"), dist.get(), metrics, seed});
  const ScenarioTrajectory traj = BuildScenarioTrajectory(root.Child("trajectory"), seed);
  const ConfigNode control = root.Child("control");
  const std::string structure_name = control.Get<std::string>("structure", plant.default_structure);
  std::unique_ptr<LoopStructure> structure = StructureRegistry::Instance().Create(
      structure_name, StructureContext{control, plant, *traj.trajectory});
  for (ControlLoop* l : structure->loops()) {
    if (l->name() != loop_name) continue;
    const Controller* c = &l->controller();
    const auto* a = dynamic_cast<const AdaptiveEpc*>(c);
    const ExplicitNmpc* e =
        a != nullptr ? a->explicit_nmpc() : dynamic_cast<const ExplicitNmpc*>(c);
    if (e == nullptr) break;
    return ExplicitBuildResult{e->database(), settings, e->Footprint()};
  }
  throw ConfigError(path + ": the " + loop_name + " loop built no explicit database");
}

}  // namespace epc
