#pragma once
// The built-in loop structures (registered by StructureRegistry's constructor).
#include "epc/runner/loop_structure.hpp"

namespace epc::structures {

void RegisterSingle(StructureRegistry& registry);
void RegisterCascade(StructureRegistry& registry);

}  // namespace epc::structures
