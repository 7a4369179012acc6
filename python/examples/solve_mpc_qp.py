#!/usr/bin/env python3
"""Solve one MPC QP with epc.DenseQpSolver.

The pendulum of epc.standard_problem() is condensed by hand in numpy into the QP (4.3) of the
thesis,

    minimize 1/2 z'Hz + h'z   s.t.   l <= S z <= u,   lb <= z <= ub,

with z the input deviations over the horizon, then solved cold and warm-started. The first input
is what epc.LinearMpc would command on the same problem.

Usage: solve_mpc_qp.py [--horizon N]
"""
import argparse

import numpy as np

import epc


def condense(p):
    """Stacked prediction x = Bs z + cs of the deviations x_1..x_N, with H, h and the rows."""
    A, B, c, N = p["A"], p["B"], p["c"], p["N"]
    n, m = B.shape
    x0 = p["initial_state"] - p["x_nominal"]
    r = p["target_state"] - p["x_nominal"]
    Bs = np.zeros((n * N, m * N))
    cs = np.zeros(n * N)
    free = x0
    for k in range(N):
        free = A @ free + c
        cs[k * n:(k + 1) * n] = free
        for j in range(k + 1):
            Bs[k * n:(k + 1) * n, j * m:(j + 1) * m] = np.linalg.matrix_power(A, k - j) @ B
    Q = np.kron(np.eye(N), p["Q"])
    Q[-n:, -n:] = p["Qf"]
    R = np.kron(np.eye(N), p["R"])
    H = Bs.T @ Q @ Bs + R
    h = Bs.T @ Q @ (cs - np.tile(r, N))
    rows, lower, upper = [], [], []
    for index, lo, hi in p["state_bounds"]:
        for k in range(N):
            rows.append(Bs[k * n + index])
            lower.append(lo - p["x_nominal"][index] - cs[k * n + index])
            upper.append(hi - p["x_nominal"][index] - cs[k * n + index])
    S = np.array(rows).reshape(len(rows), m * N)
    lb = np.tile(p["u_lower"] - p["u_nominal"], N)
    ub = np.tile(p["u_upper"] - p["u_nominal"], N)
    return H, h, S, np.array(lower), np.array(upper), lb, ub


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=int, default=15)
    args = ap.parse_args()
    p = epc.standard_problem("pendulum", args.horizon)
    H, h, S, l, u, lb, ub = condense(p)
    solver = epc.DenseQpSolver(H.shape[0], S.shape[0])
    solver.set_hessian(np.asfortranarray(H))          # Fortran order: read in place
    cold = solver.solve(h, np.asfortranarray(S), l, u, lb, ub)
    warm = solver.solve(h, np.asfortranarray(S), l, u, lb, ub, warm_start=cold)
    print(f"QP: {H.shape[0]} variables, {S.shape[0]} state rows, {2 * H.shape[0]} bounds")
    print(f"cold start: {cold.status}, {cold.iterations} active-set changes, "
          f"objective {cold.objective:.6g}")
    print(f"warm start: {warm.status}, {warm.iterations} active-set changes")
    print("active constraints:", [tuple(a) for a in cold.active_set])
    u0 = p["u_nominal"] + cold.z[:p["B"].shape[1]]
    mpc = epc.LinearMpc(p["A"], p["B"], p["c"], p["Q"], p["R"], p["N"], dt=p["dt"],
                        u_lower=p["u_lower"], u_upper=p["u_upper"],
                        state_bounds=p["state_bounds"], Qf=p["Qf"], x_nominal=p["x_nominal"],
                        u_nominal=p["u_nominal"])
    u_mpc, info = mpc.compute(p["initial_state"], p["target_state"])
    print(f"first input: {u0[0]:.6f} N m (epc.LinearMpc: {u_mpc[0]:.6f}, {info['status']})")


if __name__ == "__main__":
    main()
