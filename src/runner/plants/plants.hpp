#pragma once
// The built-in plant registrations (called once by PlantRegistry's constructor: a static library
// drops self-registering objects nobody references).
#include "epc/runner/plant_registry.hpp"

namespace epc::plants {

void RegisterQuadrotor(PlantRegistry& registry);
void RegisterSkidSteer(PlantRegistry& registry);
void RegisterPendulum(PlantRegistry& registry);

/// The `disturbances:` a ModelPlant understands: `{type: input_offset, value: [m values]}`
/// (constant, added to the saturated input: e.g. a torque on the pendulum). Returns the summed
/// offset (zero when there are none).
Eigen::VectorXd ModelPlantInputOffset(const ConfigNode* disturbances, int input_size);

}  // namespace epc::plants
