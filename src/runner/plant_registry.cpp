#include "epc/runner/plant_registry.hpp"

#include <algorithm>

#include "plants/plants.hpp"

namespace epc {

PlantRegistry& PlantRegistry::Instance() {
  static PlantRegistry registry;
  return registry;
}

PlantRegistry::PlantRegistry() {
  plants::RegisterQuadrotor(*this);
  plants::RegisterSkidSteer(*this);
  plants::RegisterPendulum(*this);
}

void PlantRegistry::Register(const std::string& name, const std::string& description,
                             PlantFactory factory) {
  const auto it = std::find_if(entries_.begin(), entries_.end(),
                               [&](const auto& e) { return e.first == name; });
  if (it != entries_.end()) {
    it->second = Entry{description, std::move(factory)};
  } else {
    entries_.emplace_back(name, Entry{description, std::move(factory)});
  }
}

std::vector<std::pair<std::string, std::string>> PlantRegistry::List() const {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [name, e] : entries_) out.emplace_back(name, e.description);
  std::sort(out.begin(), out.end());
  return out;
}

namespace {

/// A registration bug, not a user error: says which plant and which part.
void Require(bool ok, const std::string& plant, const std::string& what) {
  if (!ok) throw std::logic_error("plant '" + plant + "': " + what);
}

void CheckComplete(const PlantSetup& s, const std::string& name) {
  const int n = s.state_size(), m = s.input_size();
  Require(s.plant != nullptr, name, "no plant");
  Require(s.plant->state_size() == n && s.plant->input_size() == m, name,
          "state/input names do not match the plant's sizes");
  Require(s.input_lower.size() == m && s.input_upper.size() == m, name, "actuator box size");
  Require(s.x_nominal.size() == n && s.u_nominal.size() == m, name, "nominal point size");
  Require(s.loop_spec && s.linearize && s.reference && s.initial_state && s.make_estimator, name,
          "missing model functions");
  Require(!s.tracked.empty() && s.tracked.size() <= 3, name, "tracked output must have 1-3 states");
  for (int i : s.tracked) Require(i >= 0 && i < n, name, "tracked index out of range");
  for (int i : s.tracked_rates) Require(i >= 0 && i < n, name, "tracked rate index out of range");
  Require(s.tracked_rates.empty() || s.tracked_rates.size() == s.tracked.size(), name,
          "one rate per tracked state");
  Require(s.disturbance_names.empty() == !s.disturbance_values, name, "disturbance logging");
  Require(!s.measurements.empty() && s.process_noise_std.size() == n, name, "estimation parts");
}

}  // namespace

PlantSetup PlantRegistry::Create(const PlantContext& context) const {
  const std::string type = context.plant.Get<std::string>("type");
  const auto it = std::find_if(entries_.begin(), entries_.end(),
                               [&](const auto& e) { return e.first == type; });
  if (it == entries_.end()) {
    std::string known;
    for (const auto& [name, e] : List()) known += (known.empty() ? "" : ", ") + name;
    context.plant.Child("type").Fail("unknown plant '" + type + "' (known: " + known + ")");
  }
  PlantSetup setup = it->second.factory(context);
  CheckComplete(setup, type);
  return setup;
}

}  // namespace epc
