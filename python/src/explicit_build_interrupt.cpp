#include "explicit_build_interrupt.hpp"

namespace epc::python {

namespace py = pybind11;

ExplicitBuildInterrupt::ExplicitBuildInterrupt()
    : check_([this] {
        py::gil_scoped_acquire gil;
        // Runs the Python handlers of the signals that arrived (SIGINT: KeyboardInterrupt).
        if (PyErr_CheckSignals() == 0) return true;
        raised_.emplace();  // takes the pending exception
        return false;
      }) {}

void ExplicitBuildInterrupt::Raise(const ClRrtStopped& stopped) {
  if (raised_) throw py::error_already_set(*raised_);
  throw stopped;
}

}  // namespace epc::python
