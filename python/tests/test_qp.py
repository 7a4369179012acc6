"""epc.DenseQpSolver against the C++ solver's own results (`epc qp-export`), shapes and errors."""
import numpy as np
import pytest

import epc
from conftest import load_json, run_cli

INF = 1e30  # the export's "no bound"


def _bounds(v):
    v = np.asarray(v, dtype=float)
    v[v >= INF] = np.inf
    v[v <= -INF] = -np.inf
    return v


@pytest.mark.parametrize("problem,horizon", [("pendulum", 10), ("attitude", 8)])
def test_solutions_equal_the_cpp_solver_on_a_closed_loop_sequence(tmp, problem, horizon):
    path = tmp / "qps.json"
    run_cli("qp-export", "--problem", problem, "--horizon", str(horizon), "--steps", "60",
            "--out", str(path))
    seq = load_json(path)
    H = np.array(seq["H"])
    A = np.array(seq["A"]).reshape(seq["num_rows"], seq["num_variables"])
    solver = epc.DenseQpSolver(seq["num_variables"], seq["num_rows"])
    assert solver.set_hessian(H)
    previous = None
    worst = 0.0
    active_steps = 0
    for k, step in enumerate(seq["steps"]):
        r = solver.solve(np.array(step["h"]), A, _bounds(step["lower"]), _bounds(step["upper"]),
                         _bounds(step["lb"]), _bounds(step["ub"]), warm_start=previous)
        assert str(r.status) == step["status"], f"step {k}"
        assert r.iterations == step["iterations"], f"step {k}"
        want = [(a["index"], a["side"] == "upper") for a in step["active_set"]]
        assert [tuple(a) for a in r.active_set] == want, f"step {k}"
        worst = max(worst, float(np.max(np.abs(r.z - np.array(step["solution"])))))
        active_steps += bool(want)
        previous = r
    assert worst <= 1e-12
    assert active_steps > 0  # the sequence exercises constraints, not only unconstrained steps


def _small_qp():
    H = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    h = np.array([-1.0, 2.0, -3.0])
    A = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 0.0]])
    return H, h, A


def test_layouts_give_the_same_solution_and_warm_start_reuses_the_active_set():
    H, h, A = _small_qp()
    l, u = np.array([-np.inf, -0.1]), np.array([0.5, 0.1])
    lb, ub = -np.ones(3), np.ones(3)
    s = epc.DenseQpSolver(3, 2)
    r_c = s.solve(h, A, l, u, lb, ub, H=H)                       # C-ordered: copied
    # In place, by a second solver: its first solve takes the same path as s's (later solves on
    # one H and A move to the range-space iterations, equal to rounding only).
    r_f = epc.DenseQpSolver(3, 2).solve(h, np.asfortranarray(A), l, u, lb, ub,
                                        H=np.asfortranarray(H))
    assert r_c.status == epc.QpStatus.solved and r_c.solved
    np.testing.assert_array_equal(r_c.z, r_f.z)
    # KKT: H z + h + A' lam + mu = 0.
    np.testing.assert_allclose(H @ r_c.z + h + A.T @ r_c.lam + r_c.mu, 0.0, atol=1e-12)
    assert r_c.active_set, "this QP has active constraints"
    warm = s.solve(h, A, l, u, lb, ub, warm_start=r_c)
    np.testing.assert_allclose(warm.z, r_c.z, atol=1e-14)
    assert warm.iterations <= r_c.iterations
    as_pairs = s.solve(h, A, l, u, lb, ub, warm_start=[tuple(a) for a in r_c.active_set])
    np.testing.assert_allclose(as_pairs.z, r_c.z, atol=1e-14)
    # The result is a copy: a later solve does not change it.
    z = r_c.z.copy()
    s.solve(-h, A, l, u, lb, ub)
    np.testing.assert_array_equal(r_c.z, z)


def test_outcomes_are_statuses_not_exceptions():
    H, h, A = _small_qp()
    s = epc.DenseQpSolver(3, 2)
    s.set_hessian(H)
    r = s.solve(h, A, np.array([1.0, -np.inf]), np.array([np.inf, np.inf]),
                -0.1 * np.ones(3), 0.1 * np.ones(3))
    assert r.status == epc.QpStatus.infeasible
    # The dual ray certifies it: A' ray_lam + ray_mu = 0 and its support value is negative.
    assert r.ray_lam is not None and r.ray_mu is not None
    np.testing.assert_allclose(A.T @ r.ray_lam + r.ray_mu, 0.0, atol=1e-12)
    lo = np.array([1.0, -np.inf, -0.1, -0.1, -0.1])
    up = np.array([np.inf, np.inf, 0.1, 0.1, 0.1])
    y = np.concatenate([r.ray_lam, r.ray_mu])
    assert np.sum(np.where(y > 0, y * up, 0.0) + np.where(y < 0, y * lo, 0.0)) < 0.0
    assert np.all(np.isfinite(r.z))
    assert not s.set_hessian(-np.eye(3))
    assert s.solve(h, A).status == epc.QpStatus.bad_input
    limited = epc.DenseQpSolver(3, 2, max_iterations=1)
    r = limited.solve(h, A, np.array([0.2, -0.1]), np.array([0.2, 0.1]), -np.ones(3), np.ones(3),
                      H=H)
    assert r.status == epc.QpStatus.iteration_limit
    assert str(r.status) == "iteration limit"  # the C++ ToString


def test_wrong_shapes_and_dtypes_are_refused_naming_the_argument():
    H, h, A = _small_qp()
    s = epc.DenseQpSolver(3, 2)
    with pytest.raises(ValueError, match=r"H: expected shape \(3, 3\), got \(2, 2\)"):
        s.set_hessian(np.eye(2))
    with pytest.raises(TypeError, match="H: expected a real numeric array, got dtype complex128"):
        s.set_hessian(np.eye(3, dtype=np.complex128))
    s.set_hessian(np.eye(3, dtype=np.int64))  # integers convert as in numpy
    s.set_hessian(H)
    with pytest.raises(ValueError, match="h: expected length 3, got 2"):
        s.solve(h[:2], A)
    with pytest.raises(ValueError, match=r"A: expected shape \(2, 3\), got \(3, 3\)"):
        s.solve(h, H)
    with pytest.raises(ValueError, match="A: the solver was set up for 2 rows"):
        s.solve(h)
    with pytest.raises(ValueError, match="ub: give both simple bounds"):
        s.solve(h, A, lb=np.zeros(3))
    with pytest.raises(ValueError, match="h: expected a 1-D array"):
        s.solve(h.reshape(3, 1), A)
    with pytest.raises(TypeError, match="warm_start"):
        s.solve(h, A, warm_start=3)
    with pytest.raises(ValueError, match="unknown setting 'max_iter'"):
        epc.DenseQpSolver(3, max_iter=4)
    # The C++ checks' own messages.
    with pytest.raises(ValueError, match="QpSettings::max_iterations must be >= 1, got 0"):
        epc.DenseQpSolver(3, max_iterations=0)
    with pytest.raises(ValueError, match=r"n \(number of variables\) must be >= 1, got 0"):
        epc.DenseQpSolver(0)
    # Lists are taken as float64.
    r = s.solve(list(h), A.tolist())
    assert r.solved


def test_help_is_documented():
    for obj in (epc.DenseQpSolver, epc.DenseQpSolver.solve, epc.DenseQpSolver.set_hessian,
                epc.QpSettings, epc.standard_problem):
        assert obj.__doc__ and len(obj.__doc__) > 40, obj


def test_warm_start_entries_outside_the_problem_or_repeated_are_errors():
    # Used to be dropped by the solver without a word.
    H, h, A = _small_qp()
    l, u = np.array([-np.inf, -0.1]), np.array([0.5, 0.1])
    lb, ub = -np.ones(3), np.ones(3)
    s = epc.DenseQpSolver(3, 2)
    s.set_hessian(H)
    with pytest.raises(ValueError, match=r"warm_start\[0\]: index 5 is outside the 5"):
        s.solve(h, A, l, u, lb, ub, warm_start=[(5, True)])
    with pytest.raises(ValueError, match=r"warm_start\[1\]: index -1"):
        s.solve(h, A, l, u, lb, ub, warm_start=[(0, True), (-1, False)])
    with pytest.raises(ValueError, match=r"index 2 is outside the 2 constraint rows"):
        s.solve(h, A, l, u, warm_start=[(2, True)])  # no simple bounds: rows of A only
    with pytest.raises(ValueError, match=r"warm_start\[1\]: row 1 is already warm_start\[0\]"):
        s.solve(h, A, l, u, lb, ub, warm_start=[(1, True), (1, False)])
    assert s.solve(h, A, l, u, lb, ub, warm_start=[(1, True), (4, False)]).solved


def test_equilibrate_and_the_final_check_fields():
    # Variables six decades apart: the equilibrated factorisation gives the same answer.
    H = np.diag([1e6, 1.0, 1e-6])
    h = np.array([1.0, -1.0, 1e-6])
    A = np.array([[1.0, 1.0, 1.0]])
    answers = []
    for equilibrate in (False, True):
        settings = epc.QpSettings(equilibrate=equilibrate)
        assert settings.equilibrate == equilibrate
        s = epc.DenseQpSolver(3, 1, settings)
        r = s.solve(h, A, np.array([0.5]), np.array([np.inf]), H=H)
        assert r.status == epc.QpStatus.solved
        assert r.complementarity_residual <= settings.primal_tolerance
        assert r.refinements >= 0
        answers.append(r.z)
    np.testing.assert_allclose(answers[0], answers[1], rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match="unknown setting 'equilibrat'"):
        epc.QpSettings(equilibrat=True)


def test_range_space_iterations_answer_a_fixed_problem_as_the_factorisation_does():
    # Two solves on one H and A: the second runs in the range space (the dual weights are formed
    # once H and A are seen unchanged) and gives the factorisation's answer.
    rng = np.random.default_rng(3)
    M = rng.standard_normal((6, 6))
    H = M @ M.T + 6.0 * np.eye(6)
    A = rng.standard_normal((4, 6))
    l, u = -0.2 * np.ones(4), 0.2 * np.ones(4)
    lb, ub = -0.3 * np.ones(6), 0.3 * np.ones(6)
    answers = {}
    for range_space in (False, True):
        settings = epc.QpSettings(range_space=range_space)
        assert settings.range_space == range_space
        s = epc.DenseQpSolver(6, 4, settings)
        assert s.set_hessian(H)
        for h in (rng.standard_normal(6) * 3.0, np.full(6, 2.0)):
            r = s.solve(h, A, l, u, lb, ub)
        assert r.status == epc.QpStatus.solved
        assert len(r.active_set) > 0
        assert r.range_space == range_space
        answers[range_space] = r.z
    np.testing.assert_allclose(answers[True], answers[False], rtol=1e-9, atol=1e-12)


def test_bound_elimination_answers_an_input_bounded_problem_as_the_factorisation_does():
    # Bounds only, most of them active: warm-started from the first answer, the second solve runs
    # on the free variables and gives the factorisation's answer.
    rng = np.random.default_rng(4)
    M = rng.standard_normal((8, 8))
    H = M @ M.T + 8.0 * np.eye(8)
    A = np.zeros((0, 8))
    none = np.zeros(0)
    lb, ub = -0.1 * np.ones(8), 0.1 * np.ones(8)
    h = 20.0 * rng.standard_normal(8)
    answers = {}
    for eliminate in (False, True):
        settings = epc.QpSettings(eliminate_bounds=eliminate, range_space=False)
        assert settings.eliminate_bounds == eliminate
        s = epc.DenseQpSolver(8, 0, settings)
        assert s.set_hessian(H)
        first = s.solve(h, A, none, none, lb, ub)
        r = s.solve(h + 0.5, A, none, none, lb, ub, warm_start=first.active_set)
        assert r.status == epc.QpStatus.solved
        assert len(r.active_set) > 4
        assert r.eliminated_bounds == eliminate
        assert not r.range_space
        answers[eliminate] = r.z
    np.testing.assert_allclose(answers[True], answers[False], rtol=1e-9, atol=1e-12)
