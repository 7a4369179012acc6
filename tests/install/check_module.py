"""Checks an installed epc package: `import epc` is the package below ROOT (argv[1]), not the
build tree's, and it lists and runs the scenarios installed with it."""

import os
import sys


def fail(message):
    sys.exit(f"check_module: {message}")


root = os.path.realpath(sys.argv[1])


def below(path):
    return os.path.realpath(path).startswith(root + os.sep)


import epc  # noqa: E402  (after the argument check)

if not below(epc.__file__):
    fail(f"epc imported from {epc.__file__}, not from below {root}")
if not below(epc.scenario_dir()):
    fail(f"epc.scenario_dir() is {epc.scenario_dir()}, not below {root}")
names = [s["name"] for s in epc.list_scenarios() if not s["error"]]
if "pendulum_swing" not in names:
    fail(f"epc.list_scenarios() has no pendulum_swing: {names}")
result = epc.run("pendulum_swing", overrides={"duration_s": 1})
if result.summary["scenario"] != "pendulum_swing" or result.data.shape[0] < 1:
    fail(f"epc.run('pendulum_swing') gave {result!r}")
print(f"module ok: {epc.__file__}, scenarios in {epc.scenario_dir()}, {result!r}")
