// The scenario runner (runner/scenario_runner.hpp) for epc.run() and epc.list_scenarios(): the run
// happens without the GIL; every few steps its keep_going hook takes the GIL back to check for
// signals, so Ctrl-C stops a run with KeyboardInterrupt.
#include <pybind11/stl.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <optional>

#include "convert.hpp"
#include "epc/runner/run_log.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "explicit_build_interrupt.hpp"

namespace epc::python {

namespace fs = std::filesystem;

namespace {

// The fraction of the last run done when it ended (1 when it ran to the end), for tests of
// cancellation.
std::atomic<double> last_run_fraction{0.0};

py::dict InfoDict(const ScenarioInfo& s) {
  py::dict d;
  d["name"] = s.name;
  d["description"] = s.description;
  d["waiting_for"] = s.waiting_for;
  d["runnable"] = s.waiting_for.empty() && s.error.empty();
  d["variants"] = s.variants;
  d["quick_overrides"] = s.quick_overrides;
  d["path"] = s.path;
  d["error"] = s.error;
  return d;
}

py::tuple Run(const std::string& scenario, const py::object& seed, const py::object& variant,
              const py::object& overrides, bool quick, const std::string& out_dir,
              const py::object& db_in, const py::object& db_out, bool progress, bool allow_large) {
  RunOptions o;
  const std::string path = ResolveScenario(scenario);
  o.overrides = RunOverrides(path, quick, overrides);
  o.out_dir = out_dir;
  if (!seed.is_none()) {
    const long s = seed.cast<long>();
    if (s < 0) throw py::value_error("seed: expected an integer >= 0, got " + std::to_string(s));
    o.has_seed = true;
    o.seed = static_cast<unsigned long>(s);
  }
  if (!variant.is_none()) o.variant = variant.cast<std::string>();
  if (!db_in.is_none()) o.db_in = py::str(db_in).cast<std::string>();
  if (!db_out.is_none()) o.db_out = py::str(db_out).cast<std::string>();
  o.progress = progress;
  o.allow_large = allow_large;
  RunLog log;
  o.log_out = &log;
  // The interrupt seen by the hook, raised once the runner has unwound (destroyed with the GIL).
  std::optional<py::error_already_set> interrupt;
  long calls = 0;
  last_run_fraction = 0.0;
  o.keep_going = [&interrupt, &calls](double fraction) {
    last_run_fraction = fraction;
    if (++calls % 64 != 0) return true;
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() == 0) return true;
    interrupt.emplace();
    return false;
  };
  RunReport r;
  ExplicitBuildInterrupt build_interrupt;  // a database the scenario builds before its run
  try {
    py::gil_scoped_release release;
    r = RunScenario(path, o);
  } catch (const RunCancelled&) {
    if (interrupt) throw py::error_already_set(*interrupt);
    throw;
  } catch (const ClRrtStopped& stopped) {
    build_interrupt.Raise(stopped);
  }
  py::dict report;
  report["scenario"] = r.scenario;
  report["variant"] = r.variant;
  report["seed"] = r.seed;
  report["duration_s"] = r.duration_s;
  report["metrics"] = r.metrics;
  py::dict timing;
  for (const auto& [name, s] : r.timing_us) {
    py::dict t;
    t["median"] = s.median;
    t["p99"] = s.p99;
    t["max"] = s.max;
    t["mean"] = s.mean;
    t["count"] = s.count;
    timing[py::str(name)] = t;
  }
  report["timing_us"] = timing;
  report["abort_reason"] = r.abort_reason;
  report["out_dir"] = r.out_dir;
  const auto rows = static_cast<py::ssize_t>(log.rows());
  const auto cols = static_cast<py::ssize_t>(log.cols());
  py::array_t<double> data({rows, cols});
  double* d = data.mutable_data();
  for (py::ssize_t i = 0; i < rows; ++i) {
    for (py::ssize_t j = 0; j < cols; ++j) {
      d[i * cols + j] = log.At(static_cast<std::size_t>(i), static_cast<int>(j));
    }
  }
  return py::make_tuple(report, log.columns(), data);
}

}  // namespace

std::string ResolveScenario(const std::string& name_or_path) {
  if (fs::is_regular_file(name_or_path)) return name_or_path;
  const fs::path candidate = fs::path(ScenarioDirectory()) / (name_or_path + ".yaml");
  if (fs::is_regular_file(candidate)) return candidate.string();
  throw ConfigError("scenario '" + name_or_path + "': no such file, and no " + candidate.string() +
                    " (epc.list_scenarios() lists the shipped ones)");
}

std::vector<std::string> RunOverrides(const std::string& path, bool quick,
                                      const py::handle& overrides) {
  std::vector<std::string> out;
  if (quick) out = ReadScenarioInfo(path).QuickOverrides();  // as `epc reproduce --quick`
  for (std::string& o : ToOverrides(overrides)) out.push_back(std::move(o));
  return out;
}

void BindRunner(py::module_& m) {
  m.def("_run", &Run, py::arg("scenario"), py::arg("seed"), py::arg("variant"),
        py::arg("overrides"), py::arg("quick"), py::arg("out_dir"), py::arg("db_in"),
        py::arg("db_out"), py::arg("progress"), py::arg("allow_large"),
        "Runs a scenario; returns (summary dict, column names, log array). Use epc.run().");
  m.def(
      "_last_run_fraction", [] { return last_run_fraction.load(); },
      "The fraction of the last run's steps done when it ended (for tests of Ctrl-C).");
  m.def("scenario_dir", &ScenarioDirectory,
        "scenario_dir() -> str: where scenario names are looked up ($EPC_SCENARIO_DIR, else the "
        "scenarios/ installed with the module, else the source tree's).");
  m.def("resolve_scenario", &ResolveScenario, py::arg("scenario"),
        "resolve_scenario(name_or_path) -> str: the scenario file a name stands for. Raises "
        "epc.ConfigError if there is none.");
  m.def(
      "read_scenario_info",
      [](const std::string& scenario) {
        return InfoDict(ReadScenarioInfo(ResolveScenario(scenario)));
      },
      py::arg("scenario"),
      "read_scenario_info(name_or_path) -> dict: name, description, variants, quick_overrides, "
      "waiting_for, runnable, path of a scenario, without running it. Raises epc.ConfigError.");
}

}  // namespace epc::python
