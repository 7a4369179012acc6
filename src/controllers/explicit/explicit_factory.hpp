#pragma once
// Private: the `explicit_nmpc` registry entry (src/controllers/explicit/explicit_factory.cpp).
#include <memory>

#include "epc/controllers/epc/adaptive_epc.hpp"
#include "epc/controllers/registry.hpp"
#include "epc/planning/cl_rrt.hpp"

namespace epc {

/// The `learner:` block of an EPC-family controller's settings (learner_config.hpp): the
/// perturbation estimator, with the adaptation settings in `adaptive`.
/// @throws ConfigError naming the key.
std::unique_ptr<PerturbationEstimator> ParseLearnerBlock(const ControlLoopSpec& spec,
                                                         const ConfigNode& settings,
                                                         AdaptiveEpcSettings* adaptive);

/// Adds `explicit_nmpc` to the registry.
void RegisterExplicit(ControllerRegistry& registry);

/// The CL-RRT problem of a loop's explicit database: its model, rate, relinearization and flat
/// map, the QP `problem`, and the root at the nominal flat outputs at rest.
ClRrtProblem ExplicitBuildProblem(const ControlLoopSpec& spec, const MpcProblem& problem,
                                  const KktQuerySettings& kkt);

}  // namespace epc
