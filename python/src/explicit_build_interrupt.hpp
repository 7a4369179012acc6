#pragma once
// Ctrl-C during a database build (Alg. 6.1) started from Python: ExplicitNmpc.build, the
// constructor with settings={"build": ...} and from_scenario. The build runs with the GIL
// released inside the controller factory; the check installed here (planning/cl_rrt_stop.hpp)
// takes the GIL every kClRrtStopPollSteps simulated steps and asks Python whether a signal
// arrived, so KeyboardInterrupt is raised once the build has unwound, a few ms after the
// signal, with nothing of the build kept.
#include <pybind11/pybind11.h>

#include <optional>

#include "epc/planning/cl_rrt_stop.hpp"

namespace epc::python {

/// While alive, the builds started on this thread stop on a Python signal. Create it with the
/// GIL held; it must outlive the release of the GIL around the build.
class ExplicitBuildInterrupt {
 public:
  ExplicitBuildInterrupt();
  /// The exception the signal's handler raised (KeyboardInterrupt), for a ClRrtStopped that
  /// came through the build; `stopped` itself when no signal was seen. Call with the GIL held.
  [[noreturn]] void Raise(const ClRrtStopped& stopped);

 private:
  std::optional<pybind11::error_already_set> raised_;
  ScopedClRrtStopCheck check_;
};

}  // namespace epc::python
