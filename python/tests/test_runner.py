"""epc.run and epc.list_scenarios: the same run as `epc run`, errors, and Ctrl-C."""
import csv
import os
import signal
import threading

import numpy as np
import pytest

import epc
from conftest import load_json, run_cli


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def _comparable(metrics):
    # Wall-clock measurements differ between two runs; everything else must not.
    return {k: v for k, v in metrics.items() if not (k.endswith("_us") or k.endswith("_build_s"))}


def test_run_equals_the_cli_run(tmp):
    out = tmp / "cli"
    run_cli("run", "pendulum_swing", "--seed", "3", "--set", "duration_s=2", "--out", str(out),
            "--quiet")
    summary = load_json(out / "summary.json")
    r = epc.run("pendulum_swing", seed=3, overrides={"duration_s": 2})
    assert r.summary["scenario"] == "pendulum_swing" and r.summary["seed"] == 3
    py_m, cli_m = _comparable(r.metrics), _comparable(summary["metrics"])
    assert py_m.keys() == cli_m.keys() and len(py_m) > 5
    for k in cli_m:
        assert py_m[k] == pytest.approx(cli_m[k], rel=1e-12, abs=1e-12), k
    columns, data = _read_csv(out / "log.csv")
    assert r.columns == columns
    assert r.data.shape == data.shape == (400, len(columns))
    timed = [i for i, c in enumerate(columns) if c.endswith("_us")]
    keep = [i for i in range(len(columns)) if i not in timed]
    # log.csv holds 9 significant digits; the in-memory log is exact.
    np.testing.assert_allclose(r.data[:, keep], data[:, keep], rtol=2e-8, atol=1e-12)
    assert r.column("theta").shape == (400,)
    # A pandas DataFrame when pandas is importable, else a dict of columns: the same data.
    np.testing.assert_array_equal(np.asarray(r.log["theta"]), r.column("theta"))
    with pytest.raises(KeyError, match="no column 'nope'"):
        r.column("nope")


def test_variants_overrides_and_out_dir(tmp):
    a = epc.run("pendulum_swing", variant="linear_mpc", overrides=["duration_s=1"],
                out_dir=tmp / "lin")
    assert a.summary["variant"] == "linear_mpc"
    assert (tmp / "lin" / "summary.json").exists() and (tmp / "lin" / "log.csv").exists()
    assert "controllers_learned" not in a.metrics
    b = epc.run("pendulum_swing", overrides={"duration_s": 1})
    assert b.metrics["controllers_learned"] > 0
    assert b.summary["out_dir"] is None


def test_list_scenarios():
    names = {s["name"]: s for s in epc.list_scenarios()}
    assert "pendulum_swing" in names and "ch6_pendulum" in names
    assert names["pendulum_swing"]["variants"] == ["epc", "linear_mpc"]
    assert names["ch6_pendulum"]["quick_overrides"]
    assert all(s["path"].endswith(".yaml") for s in names.values())
    assert len(names) == len([f for f in os.listdir(epc.scenario_dir()) if f.endswith(".yaml")])


def test_errors_carry_the_cpp_messages():
    with pytest.raises(epc.ConfigError, match="scenario 'no_such_scenario': no such file"):
        epc.run("no_such_scenario")
    with pytest.raises(epc.ConfigError, match="control.loop.settings.horizn"):
        epc.run("pendulum_swing", overrides={"control.loop.settings.horizn": 3, "duration_s": 1})
    with pytest.raises(epc.ConfigError, match="no variant 'fast'"):
        epc.run("pendulum_swing", variant="fast")
    with pytest.raises(ValueError, match="seed"):
        epc.run("pendulum_swing", seed=-1)
    with pytest.raises(TypeError, match="overrides"):
        epc.run("pendulum_swing", overrides=3)


def test_ctrl_c_stops_a_run():
    # A run of many minutes, interrupted shortly after it starts.
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            epc.run("pendulum_swing", overrides={"duration_s": 2000, "trajectory.duration_s": 2000},
                    allow_large=True)
    finally:
        timer.cancel()
    fraction = epc._epc._last_run_fraction()
    assert 0.0 < fraction < 0.5, fraction
