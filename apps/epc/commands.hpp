#pragma once
// Subcommands of the `epc` tool; each registers itself on the CLI11 app and runs when chosen.

#include <CLI/CLI.hpp>
#include <string>

namespace epc::app {

/// `epc qp-export --problem NAME --horizon N --steps K --out FILE`.
void RegisterQpExportCommand(CLI::App& app);

/// `epc run SCENARIO [--out DIR] [--seed N] [--set k=v ...]` and `epc list`.
void RegisterRunCommands(CLI::App& app);

/// `epc reproduce [--quick] [--chapter N] [--scenario NAME] [--seeds K] [--no-sensitivity]
/// [--out DIR]`.
void RegisterReproduceCommand(CLI::App& app);

/// `epc explicit-build SCENARIO --out FILE` and `epc explicit-merge FILES... --out FILE`.
void RegisterExplicitCommands(CLI::App& app);

/// `epc explicit-export DB --scenario S --out DIR [--cached] [--replay-s T]` and
/// `epc explicit-replay-check DIR` (the microcontroller runtime, embedded/).
void RegisterExplicitExportCommands(CLI::App& app);

/// Thrown after an aborted run has written its outputs: `epc` exits with kExitAborted.
struct RunAborted {};
/// Thrown by `epc run` after a Ctrl-C stopped the run and its partial outputs were written.
struct RunInterrupted {};
inline constexpr int kExitAborted = 3;
/// Exit code after Ctrl-C stopped `epc run` (128 + SIGINT, as a shell reports it).
inline constexpr int kExitInterrupted = 130;

/// Path of a scenario given by file or by name in the scenario directory.
/// @throws std::runtime_error if neither exists.
std::string ResolveScenario(const std::string& name_or_path);

/// The scenario directory: $EPC_SCENARIO_DIR, ./scenarios, the install's share/epc/scenarios
/// (found from this executable's path), or the source tree's (a tool run from its build tree).
/// scripts/ and embedded/ lie beside it.
std::string ScenarioDirectory();

}  // namespace epc::app
