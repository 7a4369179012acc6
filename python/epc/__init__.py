"""epc: experience-driven predictive control.

Python interface to the epc C++ library (the controllers, learners and experiments of the thesis
"Safe, Efficient, and Robust Predictive Control of Constrained Nonlinear Systems"):

- ``DenseQpSolver``: the dense active-set QP solver behind every controller (App. A.1).
- ``LinearMpc``, ``Epc`` (Alg. 4.1), ``RobustEpc`` (Alg. 5.1), ``ExplicitNmpc`` (Alg. 6.2):
  controllers built from numpy arrays or from a scenario's loop, with
  ``compute(x, reference) -> (u, info)``.
- ``Lwpr``, ``Issgpr``: the perturbation learners of Sect. 2.5 / 4.1.1.
- ``run(scenario)``: a scenario of ``scenarios/`` simulated as ``epc run`` does, with the summary as a
  dict and the log as arrays; ``list_scenarios()``.

Quick start::

    import epc
    result = epc.run("pendulum_swing", quick=True)
"""

import os as _os
import shutil as _shutil
import tempfile as _tempfile

from ._epc import (  # noqa: F401  (re-exported)
    ActiveConstraint,
    ConfigError,
    Controller,
    DenseQpSolver,
    Epc,
    ExplicitNmpc,
    Issgpr,
    IssgprSettings,
    LinearMpc,
    Lwpr,
    LwprSettings,
    QpProximal,
    QpResult,
    QpSettings,
    QpStatus,
    RobustEpc,
    __version__,
    read_scenario_info,
    resolve_scenario,
    scenario_dir,
    standard_problem,
)
from . import _epc

__all__ = [
    "ActiveConstraint",
    "ConfigError",
    "Controller",
    "DenseQpSolver",
    "Epc",
    "ExplicitNmpc",
    "Issgpr",
    "IssgprSettings",
    "LinearMpc",
    "Lwpr",
    "LwprSettings",
    "QpProximal",
    "QpResult",
    "QpSettings",
    "QpStatus",
    "RobustEpc",
    "Result",
    "list_scenarios",
    "read_scenario_info",
    "resolve_scenario",
    "run",
    "scenario_dir",
    "standard_problem",
]


class Result:
    """What ``epc.run`` returns.

    Attributes:
        summary: the run's summary.json as a dict (scenario, variant, seed, duration_s, metrics,
            timing_us, abort_reason, out_dir).
        metrics: ``summary["metrics"]``, flat keys with units in the name.
        columns: the log's column names (those of log.csv).
        data: the log as a float64 array of shape (steps, len(columns)), full precision.
        log: a pandas DataFrame of ``data`` when pandas is importable, else a dict
            {column: 1-D array} (views into ``data``).
    """

    def __init__(self, summary, columns, data):
        self.summary = summary
        self.metrics = summary["metrics"]
        self.columns = list(columns)
        self.data = data
        try:
            import pandas  # noqa: F401
        except ImportError:
            self.log = {name: data[:, i] for i, name in enumerate(self.columns)}
        else:
            self.log = pandas.DataFrame(data, columns=self.columns, copy=False)

    def column(self, name):
        """The log column ``name`` as a 1-D array; KeyError listing the columns if absent."""
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r} (columns: {', '.join(self.columns)})") from None

    def __repr__(self):
        s = self.summary
        variant = f" variant={s['variant']}" if s["variant"] else ""
        return (f"Result({s['scenario']}{variant} seed={s['seed']}: {self.data.shape[0]} steps, "
                f"{s['duration_s']:.3g} s)")


def run(scenario, seed=None, variant=None, overrides=None, *, quick=False, out_dir=None,
        db_in=None, db_out=None, progress=False, allow_large=False):
    """Runs a scenario as ``epc run`` does and returns a ``Result``.

    Args:
        scenario: a name from ``list_scenarios()`` or a path to a scenario YAML file.
        seed: replaces the scenario's seed (an integer >= 0), or None.
        variant: one of the scenario's ``variants`` (a row of the thesis's comparison), or None.
        overrides: {dotted.key: value} (values as YAML would give them, e.g.
            {"duration_s": 5, "control.loop.settings.horizon": 8}) or a list of "key=value"
            strings; applied after the variant, as ``--set``.
        quick: a quick run, as ``epc reproduce --quick`` makes it: the run shortened to 20 s
            and the scenario's ``quick:`` overrides applied (e.g. a short offline build).
        out_dir: where summary.json and log.csv are written; None: a temporary folder, removed
            afterwards (the summary and log are returned in memory either way).
        db_in, db_out: database files to load before and save after the run (``--db-in``,
            ``--db-out``).
        progress: draw the progress bar (on a terminal).
        allow_large: run past the runner's memory and substep limits.

    Raises:
        epc.ConfigError: a bad scenario, variant or override (the message names file, line and
            key). RuntimeError: a scenario that is not runnable yet or an unwritable out_dir.
        KeyboardInterrupt: Ctrl-C during the run (it stops within a few steps).

    The GIL is released while the simulation runs.
    """
    tmp = None
    if out_dir is None:
        tmp = _tempfile.mkdtemp(prefix="epc_run_")
        out_dir = tmp
    try:
        summary, columns, data = _epc._run(str(scenario), seed, variant, overrides, bool(quick),
                                           _os.fspath(out_dir), db_in, db_out, bool(progress),
                                           bool(allow_large))
    finally:
        if tmp is not None:
            _shutil.rmtree(tmp, ignore_errors=True)
    if tmp is not None:
        summary["out_dir"] = None
    return Result(summary, columns, data)


def list_scenarios():
    """The shipped scenarios: a list of dicts (name, description, variants, quick_overrides,
    runnable, waiting_for, path, error), sorted by name. A file that cannot be read is listed
    with its ``error`` and ``runnable`` False."""
    folder = scenario_dir()
    out = []
    for f in sorted(_os.listdir(folder)):
        if not f.endswith(".yaml"):
            continue
        path = _os.path.join(folder, f)
        try:
            out.append(read_scenario_info(path))
        except ValueError as e:
            out.append({"name": f[:-5], "description": "", "waiting_for": "", "runnable": False,
                        "variants": [], "quick_overrides": [], "path": path, "error": str(e)})
    return out
