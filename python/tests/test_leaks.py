"""10,000 calls into the module do not grow the process (no leaked arrays or references)."""
import os
import sys

import numpy as np

import epc


def _rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _growth(call, n=10_000, warmup=2_000):
    for _ in range(warmup):
        call()
    before = _rss_bytes()
    for _ in range(n):
        call()
    return _rss_bytes() - before


LIMIT = 1 << 20  # 1 MiB: a leak of one small array per call would be several MiB


def test_qp_solver_loop_does_not_leak():
    p = epc.standard_problem("pendulum", 10)
    n = 10
    H = np.eye(n) * 2.0 + 0.1
    h = np.linspace(-1.0, 1.0, n)
    lb, ub = -0.2 * np.ones(n), 0.2 * np.ones(n)
    s = epc.DenseQpSolver(n)
    s.set_hessian(H)
    refs = sys.getrefcount(h)
    holder = {}

    def call():
        holder["r"] = s.solve(h, lb=lb, ub=ub, warm_start=holder.get("r"))

    assert _growth(call) < LIMIT
    assert sys.getrefcount(h) == refs
    assert holder["r"].solved and p["N"] == 10


def test_controller_loop_does_not_leak():
    p = epc.standard_problem("pendulum", 10)
    ctrl = epc.Epc(p["A"], p["B"], p["c"], p["Q"], p["R"], 10, dt=p["dt"], u_lower=p["u_lower"],
                   u_upper=p["u_upper"], state_bounds=p["state_bounds"],
                   x_nominal=p["x_nominal"], u_nominal=p["u_nominal"])
    x, r = p["initial_state"].copy(), p["target_state"]
    refs = sys.getrefcount(x)

    def call():
        u, info = ctrl.compute(x, r)
        assert info["status"] in ("ok", "intermediate")

    assert _growth(call) < LIMIT
    assert sys.getrefcount(x) == refs


def test_learner_loop_does_not_leak():
    lwpr = epc.Lwpr(2, 1)
    z = np.array([0.1, 0.2])
    for i in range(200):
        lwpr.update(np.array([np.sin(i), np.cos(i)]), np.array([np.sin(2 * i)]))

    def call():
        lwpr.predict(z)

    assert _growth(call) < LIMIT
