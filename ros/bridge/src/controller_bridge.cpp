// The scenario's loop structure driven from outside: the runner's own registries build it
// (runner/loop_structure.hpp), fed by the received estimate and reference window.
#include <Eigen/Core>
#include <chrono>
#include <cmath>
#include <exception>
#include <stdexcept>

#include "epc/controllers/controller.hpp"
#include "epc/controllers/epc/adaptive_epc.hpp"
#include "epc/controllers/epc/epc.hpp"
#include "epc/controllers/epc/robust/robust_epc.hpp"
#include "epc/runner/loop_structure.hpp"
#include "epc/runner/run_log.hpp"
#include "epc/runner/scenario_trajectory.hpp"
#include "epc_ros/bridge.hpp"
#include "loaded_scenario.hpp"
#include "window_trajectory.hpp"

namespace epc_ros {

namespace {

CommandStatus FromController(double status) {
  switch (static_cast<epc::ControllerStatus>(static_cast<int>(status))) {
    case epc::ControllerStatus::kOk:
      return CommandStatus::kOk;
    case epc::ControllerStatus::kIntermediate:
      return CommandStatus::kIntermediate;
    case epc::ControllerStatus::kFallback:
      return CommandStatus::kFallback;
    case epc::ControllerStatus::kBadEstimate:
      return CommandStatus::kBadEstimate;
  }
  return CommandStatus::kError;
}

// The experience database behind a loop's controller: EPC's own, or the EPC inside its robust
// and adaptive forms; nullptr for controllers that keep none.
epc::Epc* FindEpc(epc::Controller& c) {
  if (auto* e = dynamic_cast<epc::Epc*>(&c)) return e;
  if (auto* r = dynamic_cast<epc::RobustEpc*>(&c)) return &r->epc();
  if (auto* a = dynamic_cast<epc::AdaptiveEpc*>(&c)) {
    try {
      return &a->epc();
    } catch (const std::logic_error&) {
      return nullptr;  // an adapted explicit NMPC
    }
  }
  return nullptr;
}

// The scenario, with the report loop's controller replaced when one is asked for.
internal::LoadedScenario LoadWithController(const ScenarioSelection& selection,
                                            const std::string& report_loop,
                                            const std::string& controller) {
  internal::LoadedScenario s = internal::LoadScenario(selection);
  if (!controller.empty()) internal::ReplaceLoopController(&s.root, report_loop, controller);
  return s;
}

bool AllFinite(const std::vector<double>& v) {
  for (double d : v) {
    if (!std::isfinite(d)) return false;
  }
  return true;
}

}  // namespace

struct ControllerBridge::Impl {
  internal::LoadedScenario scenario;
  epc::PlantSetup plant;
  internal::WindowTrajectory window;
  std::unique_ptr<epc::LoopStructure> structure;
  std::vector<epc::ControlLoop*> loops;
  epc::RunLog log;
  std::vector<double> row;  // the structure's columns of one step
  int status_column = -1, index_column = -1, us_column = -1;
  Eigen::VectorXd x, u;
  Eigen::MatrixXd covariance;
  std::vector<double> safe;
  double horizon_s = 0.0;
  long k = 0;
  std::string report_name, controller_name;
  epc::Epc* database_owner = nullptr;  // the report loop's EPC, if it keeps a database

  Impl(const ScenarioSelection& selection, const std::string& report_loop,
       const std::string& controller)
      : scenario(LoadWithController(selection, report_loop, controller)),
        plant(scenario.BuildPlant()) {
    const epc::ConfigNode control = scenario.root.Child("control");
    const std::string structure_name =
        control.Get<std::string>("structure", plant.default_structure);
    structure = epc::StructureRegistry::Instance().Create(
        structure_name, epc::StructureContext{control, plant, window});
    loops = structure->loops();
    // As `epc run` does for the whole file: a key no loop read (a misspelling, or a setting of
    // another controller than the one the loop runs) is an error naming it.
    control.CheckAllKeysUsed();
    structure->AddColumns(&log);
    row.assign(log.cols(), 0.0);
    const epc::ControlLoop* reported = loops.back();
    if (!report_loop.empty()) {
      reported = nullptr;
      std::string known;
      for (const epc::ControlLoop* l : loops) {
        known += (known.empty() ? "" : ", ") + l->name();
        if (l->name() == report_loop) reported = l;
      }
      if (reported == nullptr) {
        throw std::invalid_argument("loop '" + report_loop + "' is not in " + scenario.name +
                                    "'s " + structure_name + " structure (loops: " + known + ")");
      }
    }
    report_name = reported->name();
    controller_name = control.Child(report_name).Get<std::string>("controller");
    database_owner = FindEpc(reported->controller());
    status_column = log.Index(reported->name() + "_status");
    index_column = log.Index(reported->name() + "_index");
    us_column = log.Index(reported->name() + "_us");
    for (const epc::ControlLoop* l : loops) {
      const double n = static_cast<double>(l->controller().horizon());
      horizon_s = std::max(horizon_s, (n + 1.0) * l->step());
    }
    internal::CopyTo(plant.u_nominal, &safe);
    x.resize(plant.state_size());
    u = plant.u_nominal;
    covariance.resize(plant.state_size(), plant.state_size());
  }

  ControllerCommand Step(double t, const std::vector<double>& x_in,
                         const std::vector<double>& cov_in,
                         const std::vector<FlatSample>& reference) {
    ControllerCommand out;
    out.u = safe;
    const auto n = static_cast<std::size_t>(plant.state_size());
    if (x_in.size() != n || !(cov_in.empty() || cov_in.size() == n * n) || !AllFinite(x_in) ||
        !AllFinite(cov_in) || !std::isfinite(t)) {
      out.status = CommandStatus::kBadEstimate;
      return out;
    }
    if (reference.empty()) {
      out.status = CommandStatus::kNoReference;
      return out;
    }
    window.Assign(reference);
    for (std::size_t i = 0; i < n; ++i) x(static_cast<Eigen::Index>(i)) = x_in[i];
    epc::BeliefView belief;
    if (!cov_in.empty()) {
      for (std::size_t i = 0; i < n * n; ++i) {
        covariance(static_cast<Eigen::Index>(i / n), static_cast<Eigen::Index>(i % n)) = cov_in[i];
      }
      belief.covariance = &covariance;
    }
    try {
      structure->Step(k, t, x, belief, &u, row.data());
    } catch (const std::exception& e) {
      out.status = CommandStatus::kError;
      out.message = e.what();
      return out;
    }
    ++k;
    out.status = FromController(row[static_cast<std::size_t>(status_column)]);
    out.controller_index = static_cast<int>(row[static_cast<std::size_t>(index_column)]);
    out.compute_us = row[static_cast<std::size_t>(us_column)];
    if (!u.allFinite()) {
      out.status = CommandStatus::kBadCommand;
      return out;
    }
    internal::CopyTo(u, &out.u);
    return out;
  }
};

ControllerBridge::ControllerBridge(const ScenarioSelection& selection,
                                   const std::string& report_loop, const std::string& controller)
    : impl_(std::make_unique<Impl>(selection, report_loop, controller)) {}
ControllerBridge::~ControllerBridge() = default;

const std::string& ControllerBridge::scenario_name() const { return impl_->scenario.name; }
const std::string& ControllerBridge::plant_type() const { return impl_->plant.type; }
const std::vector<std::string>& ControllerBridge::state_names() const {
  return impl_->plant.state_names;
}
const std::vector<std::string>& ControllerBridge::input_names() const {
  return impl_->plant.input_names;
}
double ControllerBridge::period_s() const { return impl_->loops.back()->period(); }
double ControllerBridge::reference_horizon_s() const { return impl_->horizon_s; }
std::vector<std::string> ControllerBridge::loop_names() const {
  std::vector<std::string> names;
  for (const epc::ControlLoop* l : impl_->loops) names.push_back(l->name());
  return names;
}
const std::vector<double>& ControllerBridge::safe_command() const { return impl_->safe; }
long ControllerBridge::steps() const { return impl_->k; }
const std::string& ControllerBridge::report_loop() const { return impl_->report_name; }
const std::string& ControllerBridge::controller_name() const { return impl_->controller_name; }

int ControllerBridge::database_size() const {
  return impl_->database_owner != nullptr ? impl_->database_owner->database().size() : -1;
}

namespace {

epc::Epc& DatabaseOwner(epc::Epc* owner, const std::string& loop, const std::string& controller) {
  if (owner == nullptr) {
    throw std::runtime_error("the " + loop + " loop's controller '" + controller +
                             "' keeps no experience database");
  }
  return *owner;
}

}  // namespace

void ControllerBridge::SaveDatabase(const std::string& path) const {
  DatabaseOwner(impl_->database_owner, impl_->report_name, impl_->controller_name)
      .SaveDatabase(path);
}

void ControllerBridge::LoadDatabase(const std::string& path) {
  DatabaseOwner(impl_->database_owner, impl_->report_name, impl_->controller_name)
      .LoadDatabase(path);
}

ControllerCommand ControllerBridge::Step(double t, const std::vector<double>& x,
                                         const std::vector<double>& covariance,
                                         const std::vector<FlatSample>& reference) {
  return impl_->Step(t, x, covariance, reference);
}

}  // namespace epc_ros
