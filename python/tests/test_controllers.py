"""epc.LinearMpc, epc.Epc, epc.ExplicitNmpc: equal to the C++ results for the same inputs, shapes,
errors, and the EPC database in the CLI's file format."""
import json

import numpy as np
import pytest

import epc
from conftest import load_json, run_cli


def _export(tmp, problem, horizon, state_bounds, steps=80):
    path = tmp / f"{problem}_{horizon}_{state_bounds}.json"
    args = ["qp-export", "--problem", problem, "--horizon", str(horizon), "--steps", str(steps),
            "--out", str(path)]
    if not state_bounds:
        args.append("--no-state-bounds")
    run_cli(*args)
    return load_json(path)


def _arrays(p):
    return dict(dt=p["dt"], u_lower=p["u_lower"], u_upper=p["u_upper"],
                state_bounds=p["state_bounds"] or None, Qf=p["Qf"], x_nominal=p["x_nominal"],
                u_nominal=p["u_nominal"])


def test_linear_mpc_commands_equal_the_cpp_qp_solutions(tmp):
    # Without state bounds the soft-constrained MPC is the export's QP (input bounds only).
    N = 10
    seq = _export(tmp, "pendulum", N, state_bounds=False)
    p = epc.standard_problem("pendulum", N, with_state_bounds=False)
    mpc = epc.LinearMpc(p["A"], p["B"], p["c"], p["Q"], p["R"], N, **_arrays(p))
    m = mpc.input_size
    worst, bound_steps = 0.0, 0
    for step in seq["steps"]:
        u, info = mpc.compute(np.array(step["x"]), p["target_state"])
        assert info["status"] == "ok"
        want = p["u_nominal"] + np.array(step["solution"][:m])
        worst = max(worst, float(np.max(np.abs(u - want))))
        bound_steps += bool(step["active_set"])
    assert worst <= 1e-12
    assert bound_steps > 0


@pytest.mark.parametrize("problem,horizon", [("pendulum", 10), ("attitude", 8)])
def test_epc_hits_equal_the_cpp_qp_solutions(tmp, problem, horizon):
    # The states of the C++ closed loop, replayed: each EPC hit must be that step's optimum.
    seq = _export(tmp, problem, horizon, state_bounds=True)
    p = epc.standard_problem(problem, horizon)
    ctrl = epc.Epc(p["A"], p["B"], p["c"], p["Q"], p["R"], horizon, **_arrays(p),
                   settings={"max_table_size": 50})
    m = ctrl.input_size
    hits, worst = 0, 0.0
    for step in seq["steps"]:
        u, info = ctrl.compute(np.array(step["x"]), p["target_state"])
        if info["status"] == "ok":
            hits += 1
            assert info["controller_index"] >= 0
            want = p["u_nominal"] + np.array(step["solution"][:m])
            worst = max(worst, float(np.max(np.abs(u - want))))
        else:
            assert info["status"] == "intermediate"
    assert hits >= len(seq["steps"]) // 2
    assert ctrl.database_size > 0
    assert worst <= 1e-12
    assert ctrl.status_counts["ok"] == hits


def test_compute_refuses_wrong_shapes_and_dtypes():
    p = epc.standard_problem("pendulum", 5)
    ctrl = epc.LinearMpc(p["A"], p["B"], None, p["Q"], p["R"], 5, **_arrays(p))
    x, r = p["initial_state"], p["target_state"]
    with pytest.raises(ValueError, match="x: expected length 2, got 3"):
        ctrl.compute(np.zeros(3), r)
    with pytest.raises(ValueError, match=r"reference: expected shape \(2, 5\), got \(2, 4\)"):
        ctrl.compute(x, np.zeros((2, 4)))
    # Integer and float32 arrays convert as numpy's own functions convert them.
    u64, _ = ctrl.compute(np.array([1.0, 0.0]), r)
    u_int, _ = ctrl.compute(np.array([1, 0], dtype=np.int64), r)
    u_f32, _ = ctrl.compute(np.array([1, 0], dtype=np.float32), r)
    np.testing.assert_allclose(u_int, u64, rtol=0, atol=1e-12)
    np.testing.assert_allclose(u_f32, u64, rtol=0, atol=1e-12)
    with pytest.raises(TypeError, match="x: expected a real numeric array, got dtype complex128"):
        ctrl.compute(np.zeros(2, dtype=np.complex128), r)
    with pytest.raises(TypeError, match="x: expected a real numeric array, got dtype bool"):
        ctrl.compute(np.zeros(2, dtype=bool), r)
    with pytest.raises(ValueError, match=r"covariance: expected shape \(2, 2\)"):
        ctrl.compute(x, r, covariance=np.eye(3))
    u, info = ctrl.compute(x, np.tile(r[:, None], (1, 5)))
    assert u.shape == (1,) and set(info) >= {"status", "controller_index", "time_us"}
    # A NaN estimate is a status, and the command stays finite.
    u, info = ctrl.compute(np.array([np.nan, 0.0]), r)
    assert info["status"] == "bad_estimate" and np.all(np.isfinite(u))


def test_construction_errors_name_the_argument_or_key():
    p = epc.standard_problem("pendulum", 5)
    with pytest.raises(ValueError, match="A: expected a square"):
        epc.Epc(np.zeros((2, 3)), p["B"], None, p["Q"], p["R"], 5, dt=0.05)
    with pytest.raises(ValueError, match=r"B: expected shape \(2, any\)"):
        epc.Epc(p["A"], np.zeros((3, 1)), None, p["Q"], p["R"], 5, dt=0.05)
    with pytest.raises(ValueError, match=r"Q: expected shape \(2, 2\) or a diagonal"):
        epc.Epc(p["A"], p["B"], None, np.zeros((2, 2, 2)), p["R"], 5, dt=0.05)
    with pytest.raises(epc.ConfigError, match="horizon"):
        epc.Epc(p["A"], p["B"], None, p["Q"], p["R"], 0, dt=0.05)
    with pytest.raises(epc.ConfigError, match="max_tabel_size"):
        epc.Epc(p["A"], p["B"], None, p["Q"], p["R"], 5, dt=0.05,
                settings={"max_tabel_size": 3})
    settings = {"max_table_size": 3}
    epc.Epc(p["A"], p["B"], None, p["Q"], p["R"], 5, dt=0.05, settings=settings)
    assert settings == {"max_table_size": 3}  # the caller's dict is not changed
    with pytest.raises(ValueError, match="'horizon' is also given as the argument N"):
        epc.Epc(p["A"], p["B"], None, p["Q"], p["R"], 5, dt=0.05, settings={"horizon": 4})
    assert issubclass(epc.ConfigError, ValueError)


def test_from_scenario_and_the_database_file_of_the_cli(tmp):
    out, db = tmp / "run", tmp / "db.json"
    run_cli("run", "pendulum_swing", "--set", "duration_s=2", "--out", str(out), "--db-out",
            str(db), "--quiet")
    learned = load_json(out / "summary.json")["metrics"]["controllers_learned"]
    assert learned > 0
    ctrl = epc.Epc.from_scenario("pendulum_swing")
    assert (ctrl.state_size, ctrl.input_size, ctrl.horizon) == (2, 1, 10)
    ctrl.load_database(str(db))
    assert ctrl.database_size == learned
    again = tmp / "again.json"
    ctrl.save_database(str(again))
    assert load_json(again) == load_json(db)
    # The CLI loads what Python wrote.
    run_cli("run", "pendulum_swing", "--set", "duration_s=0.5", "--out", str(tmp / "run2"),
            "--db-in", str(again), "--quiet")
    assert load_json(tmp / "run2" / "summary.json")["metrics"]["controllers_learned"] >= learned
    # A database of another horizon is refused, naming it, and the database is unchanged.
    other = epc.Epc.from_scenario("pendulum_swing",
                                  overrides={"control.loop.settings.horizon": 8})
    with pytest.raises(ValueError, match="horizon"):
        other.load_database(str(db))
    assert other.database_size == 0
    # The loop's nonlinear model, for successive linearization from Python.
    A, B, c = ctrl.linearize(ctrl.x_nominal, ctrl.u_nominal)
    assert A.shape == (2, 2) and B.shape == (2, 1) and c.shape == (2,)
    assert ctrl.set_model(A, B, c)
    x1 = ctrl.simulate(np.array([0.1, 0.0]), ctrl.u_nominal, ctrl.dt)
    assert x1.shape == (2,) and x1[0] != 0.1
    with pytest.raises(ValueError, match="runs epc, not linear_mpc"):
        epc.LinearMpc.from_scenario("pendulum_swing")
    lin = epc.LinearMpc.from_scenario("pendulum_swing", variant="linear_mpc")
    u, info = lin.compute(np.array([0.1, 0.0]), np.zeros(2))
    assert info["status"] == "ok" and abs(u[0]) <= 2.0
    with pytest.raises(epc.ConfigError, match="no variant 'nope'"):
        epc.Epc.from_scenario("pendulum_swing", variant="nope")
    with pytest.raises(ValueError, match="has no loop 'inner'"):
        epc.Epc.from_scenario("pendulum_swing", loop="inner")


def test_explicit_nmpc_from_a_scenario_and_from_its_database_file(tmp):
    ctrl = epc.ExplicitNmpc.from_scenario("ch6_pendulum", quick=True)
    assert ctrl.database_size > 0
    x = ctrl.x_nominal + np.array([0.05, 0.0])
    u, info = ctrl.compute(x, ctrl.x_nominal)
    assert np.all(np.isfinite(u)) and info["status"] in ("ok", "intermediate", "fallback")
    assert ctrl.totals["queries"] == 1
    path = tmp / "explicit.json"
    ctrl.save_database(str(path))
    loaded = epc.ExplicitNmpc.from_scenario(
        "ch6_pendulum", overrides={"control.loop.settings.build": None,
                                   "control.loop.settings.database": str(path)})
    assert loaded.database_size == ctrl.database_size
    u2, info2 = loaded.compute(x, ctrl.x_nominal)
    np.testing.assert_array_equal(u, u2)
    assert info2["controller_index"] == info["controller_index"]
    # From arrays: the scenario loop's model and problem, with the database file.
    A, B, c = ctrl.model
    kw = dict(dt=ctrl.dt, u_lower=ctrl.u_lower, u_upper=ctrl.u_upper,
              state_bounds=[(1, -1.0, 1.0)], x_nominal=ctrl.x_nominal, u_nominal=ctrl.u_nominal,
              settings={"input_bounds": {"lower": [-2.0], "upper": [2.0]}}, database=str(path))
    arrays = epc.ExplicitNmpc(A, B, c, [200.0, 2.0], [0.2], 10, model_name="pendulum", **kw)
    assert arrays.database_size == ctrl.database_size
    u3, info3 = arrays.compute(x, ctrl.x_nominal)
    np.testing.assert_array_equal(u, u3)
    with pytest.raises(ValueError, match="model"):
        epc.ExplicitNmpc(A, B, c, [200.0, 2.0], [0.2], 10, model_name="other", **kw)


def test_docstrings():
    for cls in (epc.Controller, epc.LinearMpc, epc.Epc, epc.ExplicitNmpc):
        assert cls.__doc__ and len(cls.__doc__) > 40
    for f in (epc.Controller.compute, epc.Epc.save_database, epc.Epc.load_database,
              epc.Epc.from_scenario, epc.Epc.__init__):
        assert f.__doc__ and len(f.__doc__) > 40, f


def test_robust_epc_tube_equals_an_independent_belief_propagation():
    # (5.3), (5.7), (5.8) in numpy from the gains the controller reports: the deltas it applies
    # must be the chi-square box of the propagated covariance.
    p = epc.standard_problem("attitude", 10)
    settings = {"alpha": 0.01, "process_noise_std": [1e-4] * 6, "max_table_size": 20}
    ctrl = epc.RobustEpc(p["A"], p["B"], p["c"], p["Q"], p["R"], 10, **_arrays(p),
                         settings=settings)
    Sigma0 = np.diag([1e-7, 2e-7, 1e-7, 4e-6, 4e-6, 1e-6])
    C = np.zeros((3, 6))
    C[0, 0] = C[1, 1] = C[2, 2] = 1.0
    V = np.diag([1e-6, 1e-6, 4e-6])
    x = np.array(p["x_nominal"]) + np.array([0.05, -0.03, 0.0, 0.0, 0.0, 0.0])
    u, info = ctrl.compute(x, p["target_state"], covariance=Sigma0, measurement_matrix=C,
                           measurement_covariance=V)
    assert np.all(np.isfinite(u))
    tube = ctrl.tube
    chi2 = tube["chi_square"]
    from math import log
    # chi^2_6(0.01) from the closed form of the even-dof survival function, by bisection.
    def survival(q):
        term, total = 1.0, 0.0
        for i in range(3):
            total += term
            term *= 0.5 * q / (i + 1)
        return np.exp(-0.5 * q) * total
    lo, hi = 0.0, 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if survival(mid) > 0.01 else (lo, mid)
    assert abs(chi2 - 0.5 * (lo + hi)) < 1e-9
    A, B = np.array(p["A"]), np.array(p["B"])
    W = np.diag([1e-8] * 6)
    Sigma = Sigma0
    bounded = [0, 1]  # the attitude problem bounds roll and pitch
    for k, S in enumerate(tube["gains"]):
        du = np.sqrt(chi2 * np.diag(S @ Sigma @ S.T))
        want_u = np.minimum(du, 0.5 * (np.array(p["u_upper"]) - np.array(p["u_lower"])))
        assert np.allclose(tube["input_delta"][:, k], want_u, rtol=1e-9, atol=1e-12)
        Acl = A + B @ S
        P = Acl @ Sigma @ Acl.T + W
        Sigma = P - P @ C.T @ np.linalg.solve(C @ P @ C.T + V, C @ P)
        want_x = np.sqrt(chi2 * np.diag(Sigma)[bounded])
        assert np.allclose(tube["state_delta"][:, k], want_x, rtol=1e-8, atol=1e-12)
    assert tube["type"] == "belief"
    with pytest.raises(ValueError, match="both or neither"):
        ctrl.compute(x, p["target_state"], covariance=Sigma0, measurement_matrix=C)
    with pytest.raises(ValueError, match="measurement_covariance"):
        ctrl.compute(x, p["target_state"], covariance=Sigma0, measurement_matrix=C,
                     measurement_covariance=np.eye(2))


def test_a_robust_epc_whose_tube_takes_the_whole_input_box_says_so():
    # A double integrator, |u| <= 1, |v| <= 1, an uncertain position: (5.8) consumes the input
    # interval and the command is 0 at every step; info and one RuntimeWarning say so.
    dt = 0.1
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.5 * dt * dt], [dt]])
    kw = dict(dt=dt, u_lower=[-1.0], u_upper=[1.0], state_bounds=[(1, -1.0, 1.0)])
    ctrl = epc.RobustEpc(A, B, np.zeros(2), [10.0, 1.0], [0.1], 8, **kw,
                         settings={"process_noise_std": [1e-3, 1e-3]})
    cov = np.diag([1e-2, 1e-6])
    with pytest.warns(RuntimeWarning, match="tube_emptied_inputs"):
        u, info = ctrl.compute(np.zeros(2), np.array([1.0, 0.0]), covariance=cov)
    assert abs(u[0]) < 1e-9
    assert info["tube_emptied_inputs"] == 1
    assert info["tube_input_delta"][0] == pytest.approx(1.0)
    # The estimate's margin (no sensor: E_0 is Sigma_0 on the bounded velocity only) leaves room.
    roomy = epc.RobustEpc(A, B, np.zeros(2), [10.0, 1.0], [0.1], 8, **kw,
                          settings={"process_noise_std": [1e-3, 1e-3],
                                    "input_margin": "estimate"})
    u, info = roomy.compute(np.zeros(2), np.array([1.0, 0.0]), covariance=cov)
    assert info["tube_emptied_inputs"] == 0
    assert u[0] > 0.1


def test_robust_epc_reuse_tolerance_keeps_a_tube_that_covers_the_belief():
    dt = 0.1
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.5 * dt * dt], [dt]])
    kw = dict(dt=dt, u_lower=[-1.0], u_upper=[1.0], state_bounds=[(1, -1.0, 1.0)])
    settings = {"process_noise_std": [1e-3, 1e-3], "reuse_tolerance": 0.05}
    ctrl = epc.RobustEpc(A, B, np.zeros(2), [10.0, 1.0], [0.1], 8, **kw, settings=settings)
    exact = epc.RobustEpc(A, B, np.zeros(2), [10.0, 1.0], [0.1], 8, **kw,
                          settings={"process_noise_std": [1e-3, 1e-3]})
    for k in range(30):
        cov = np.diag([1e-4, 1e-4 * (1.0 + 0.01 * k)])
        _, info = ctrl.compute(np.zeros(2), np.array([0.5, 0.0]), covariance=cov)
        _, info_exact = exact.compute(np.zeros(2), np.array([0.5, 0.0]), covariance=cov)
        kept, ref = np.asarray(info["tube_input_delta"]), np.asarray(info_exact["tube_input_delta"])
        assert np.all(kept >= ref * (1 - 1e-9)) and np.all(kept <= 1.05 * ref * (1 + 1e-9) + 1e-15)
    assert 0 < ctrl.tube["reused_updates"] < 30
    assert exact.tube["reused_updates"] == 0
    with pytest.raises(ValueError, match="reuse_tolerance"):
        epc.RobustEpc(A, B, np.zeros(2), [10.0, 1.0], [0.1], 8, **kw,
                      settings={"reuse_tolerance": 1.5})


def test_robust_epc_without_uncertainty_commands_what_epc_commands():
    p = epc.standard_problem("attitude", 8)
    args = (p["A"], p["B"], p["c"], p["Q"], p["R"], 8)
    plain = epc.Epc(*args, **_arrays(p), settings={"max_table_size": 20})
    robust = epc.RobustEpc(*args, **_arrays(p), settings={"max_table_size": 20})
    x = np.array(p["initial_state"])
    for _ in range(40):
        u1, _ = plain.compute(x, p["target_state"])
        u2, _ = robust.compute(x, p["target_state"])  # no covariance: the nominal constraints
        assert np.allclose(u1, u2, atol=1e-12)
        x = np.array(p["x_nominal"]) + np.array(p["A"]) @ (x - np.array(p["x_nominal"])) + \
            np.array(p["B"]) @ (u1 - np.array(p["u_nominal"]))
    assert robust.database_size == plain.database_size > 0


def test_qf_dare_repr_and_quick_mean_what_the_cli_means():
    p = epc.standard_problem("pendulum", 5)
    args = (p["A"], p["B"], None, p["Q"], p["R"], 5)
    kw = dict(_arrays(p), Qf="dare")
    dare = epc.LinearMpc(*args, **kw)
    # Qf = dare: the horizon-5 law equals the horizon-40 one (the infinite-horizon cost-to-go).
    long = epc.LinearMpc(p["A"], p["B"], None, p["Q"], p["R"], 40, **kw)
    x = np.array([0.05, 0.0])
    np.testing.assert_allclose(dare.compute(x, np.zeros(2))[0], long.compute(x, np.zeros(2))[0],
                               atol=1e-9)
    with pytest.raises(epc.ConfigError, match="Qf"):
        epc.LinearMpc(*args, **dict(kw, Qf="lqr"))
    text = repr(dare)
    for part in ("epc.LinearMpc(", "type='linear_mpc'", "n=2", "m=1", "N=5", "'Qf': 'dare'"):
        assert part in text, text
    # quick=True is `epc reproduce --quick`: 20 s (the scenario is 30 s), then its quick: keys.
    quick = epc.run("pendulum_swing", quick=True, seed=1)
    assert quick.summary["duration_s"] == pytest.approx(20.0)


def test_a_settings_list_that_contains_itself_is_refused_not_a_crash():
    p = epc.standard_problem("attitude", 8)
    loop = [1.0]
    loop.append(loop)
    with pytest.raises(ValueError, match="nested deeper than 64"):
        epc.Epc(p["A"], p["B"], p["c"], p["Q"], p["R"], 8, **_arrays(p),
                settings={"max_table_size": loop})
