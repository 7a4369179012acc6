"""A user's own problem to the microcontroller from Python: ExplicitNmpc.build on (A, B) and on
a Python model, export_c with a recorded replay, and a Python model's successive linearization
for the other controllers."""

import json
import os
import subprocess

import numpy as np
import pytest

import epc

DT = 0.05
A = np.array([[1.0, DT], [0.0, 1.0]])
B = np.array([[0.5 * DT * DT], [DT]])
BUILD = {"sample_lower": [-2.0, -1.0], "sample_upper": [2.0, 1.0], "segment_s": 3.0,
         "consecutive_covered": 3000, "threads": 2, "seed": 4}
MPC = dict(dt=DT, u_lower=[-1.0], u_upper=[1.0], state_bounds=[(1, -1.0, 1.0)])


def _linear():
    return epc.ExplicitNmpc.build(A, B, None, [10.0, 1.0], [0.1], 10, build=BUILD,
                                  settings={"ordering": "markov"}, **MPC)


def test_build_from_arrays_hits_equal_the_online_qp():
    nmpc = _linear()
    assert nmpc.database_size > 3
    mpc = epc.LinearMpc(A, B, None, [10.0, 1.0], [0.1], 10, **MPC)
    rng = np.random.default_rng(3)
    hits = steps = 0
    # Closed-loop flights to held setpoints in the build's box, as the tree was grown.
    for _ in range(10):
        x = np.array([rng.uniform(-2, 2), rng.uniform(-0.9, 0.9)])
        r = np.array([rng.uniform(-2, 2), 0.0])
        for _ in range(60):
            u, info = nmpc.compute(x, r)
            v, _ = mpc.compute(x, r)
            steps += 1
            if info["controller_index"] >= 0:
                hits += 1
                assert u[0] == pytest.approx(v[0], abs=1e-6)
            x = A @ x + B @ u
    assert hits > 0.9 * steps


def test_build_needs_the_build_block_once():
    with pytest.raises(TypeError, match="build"):
        epc.ExplicitNmpc.build(A, B, None, [10.0, 1.0], [0.1], 10, **MPC)
    with pytest.raises(ValueError, match="once"):
        epc.ExplicitNmpc.build(A, B, None, [10.0, 1.0], [0.1], 10, build=BUILD,
                               settings={"build": BUILD}, **MPC)
    with pytest.raises(epc.ConfigError, match="sample_lower"):
        epc.ExplicitNmpc.build(A, B, None, [10.0, 1.0], [0.1], 10,
                               build={"sample_lower": [-1, -1, -1], "sample_upper": [1, 1, 1]},
                               **MPC)


def test_export_c_writes_sources_and_a_replay_the_host_check_accepts(tmp_path):
    nmpc = _linear()
    out = tmp_path / "mcu"
    summary = nmpc.export_c(str(out), replay_s=10.0, replay_lower=[-2.0, -0.5],
                            replay_upper=[2.0, 0.5], hold_s=2.5)
    for name in ("epc_database.c", "epc_database.h", "epc_database_config.h", "export.json",
                 "replay_in.bin", "replay_host.bin"):
        assert (out / name).is_file(), name
    assert summary["entries"] == nmpc.database_size
    assert summary["replay_queries"] == 200
    assert json.loads((out / "export.json").read_text())["entries"] == nmpc.database_size
    # The runtime compiled for the host replays the recording; epc explicit-replay-check
    # compares every command and index with the host's.
    epc_cli = os.environ.get("EPC_CLI")
    src = os.environ.get("EPC_SOURCE_DIR")
    if not epc_cli or not src:
        pytest.fail("EPC_CLI and EPC_SOURCE_DIR must name the epc binary and the source tree")
    inc = ["-I" + str(out), "-I" + os.path.join(src, "embedded/include"),
           '-DEPC_CONFIG_HEADER="epc_database_config.h"']
    subprocess.run(["cc", "-std=c99", "-O2", *inc, os.path.join(src, "embedded/src/epc_query.c"),
                    str(out / "epc_database.c"),
                    os.path.join(src, "embedded/host/replay_host_main.c"), "-lm", "-o",
                    str(out / "replay_host")], check=True)
    subprocess.run([str(out / "replay_host"), str(out)], check=True)
    check = subprocess.run([epc_cli, "explicit-replay-check", str(out)], capture_output=True,
                           text=True)
    assert check.returncode == 0, check.stdout + check.stderr


def test_export_c_refuses_a_replay_without_its_box(tmp_path):
    with pytest.raises(ValueError, match="replay_lower"):
        _linear().export_c(str(tmp_path / "x"), replay_s=1.0)


def _cart(x, u):
    """A cart with quadratic drag and a stiffening spring."""
    return np.array([x[1], u[0] - 0.4 * x[1] * abs(x[1]) - 0.5 * x[0] ** 3])


def _cart_jacobian(x, u):
    return (np.array([[0.0, 1.0], [-1.5 * x[0] ** 2, -0.8 * abs(x[1])]]),
            np.array([[0.0], [1.0]]))


def test_python_model_linearization_matches_with_and_without_user_jacobians():
    args = ([0.0, 0.0], [0.0], [10.0, 1.0], [0.1], 10)
    fd = epc.LinearMpc.from_dynamics(_cart, *args, dt=DT, u_lower=[-1.0], u_upper=[1.0])
    exact = epc.LinearMpc.from_dynamics(_cart, *args, dt=DT, jacobian=_cart_jacobian,
                                        u_lower=[-1.0], u_upper=[1.0])
    x, u = np.array([0.7, -0.4]), np.array([0.3])
    A1, B1, c1 = fd.linearize(x, u)
    A2, B2, c2 = exact.linearize(x, u)
    np.testing.assert_allclose(A1, A2, atol=1e-7)
    np.testing.assert_allclose(B1, B2, atol=1e-7)
    np.testing.assert_allclose(c1, c2, atol=1e-9)
    # The spring at x = 0.7 is in the model: the linearization is not the one at rest.
    assert A2[1, 0] < -0.01
    # simulate() integrates the model: against a fine RK4 written here.
    ref, h = x.copy(), DT / 200
    for _ in range(200):
        k1 = _cart(ref, u)
        k2 = _cart(ref + h / 2 * k1, u)
        k3 = _cart(ref + h / 2 * k2, u)
        k4 = _cart(ref + h * k3, u)
        ref = ref + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(fd.simulate(x, u, DT), ref, atol=1e-8)


def test_python_model_relinearized_mpc_and_explicit_build():
    mpc = epc.LinearMpc.from_dynamics(_cart, [0.0, 0.0], [0.0], [10.0, 1.0], [0.1], 10, dt=DT,
                                      u_lower=[-1.0], u_upper=[1.0], relinearize=True)
    x = np.array([1.2, 0.0])
    for _ in range(60):
        u, info = mpc.compute(x, np.zeros(2))
        assert info["status"] == "ok"
        x = mpc.simulate(x, u, DT)
    assert abs(x[0]) < 0.1
    nmpc = epc.ExplicitNmpc.build(f=_cart, x_nominal=[0.0, 0.0], u_nominal=[0.0],
                                  Q=[10.0, 1.0], R=[0.1], N=10, dt=DT, u_lower=[-1.0],
                                  u_upper=[1.0], build=dict(BUILD, consecutive_covered=400,
                                                            sample_lower=[-1.5, -1.0],
                                                            sample_upper=[1.5, 1.0]))
    assert nmpc.database_size > 1


def test_python_model_errors_name_the_callable():
    with pytest.raises(TypeError, match="f:"):
        epc.LinearMpc.from_dynamics(3, [0.0], [0.0], [1.0], [1.0], 5, dt=0.1)
    with pytest.raises(ValueError, match=r"f\(x, u\)"):
        epc.LinearMpc.from_dynamics(lambda x, u: np.zeros(3), [0.0], [0.0], [1.0], [1.0], 5,
                                    dt=0.1)
