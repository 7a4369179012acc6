#!/usr/bin/env python3
"""Fly the pendulum with EPC from Python and plot it with matplotlib.

The controller is the EPC of scenario pendulum_swing (Alg. 4.1; N = 10 at 20 ms steps, torque and
rate limits), built as `epc run` builds it. The loop is closed in Python on the scenario's nominal
nonlinear model (controller.simulate), relinearizing about each state as the scenario does, and
tracks a sum of sines. The plot shows the angle, the rate against its limit, the torque, and
which controller EPC used (a stored law or the intermediate MPC).

Usage: pendulum_epc.py [--duration S] [--out FILE.png]
"""
import argparse
import os

import numpy as np

import epc


def reference(t, dt, N):
    """Angle and rate of the reference at t + dt .. t + N dt (an n x N window)."""
    ts = t + dt * np.arange(1, N + 1)
    theta = 0.6 * np.sin(0.8 * ts) + 0.2 * np.sin(2.1 * ts)
    omega = 0.48 * np.cos(0.8 * ts) + 0.42 * np.cos(2.1 * ts)
    return np.vstack([theta, omega])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--out", default="out/python_examples/pendulum_epc.png")
    args = ap.parse_args()

    ctrl = epc.Epc.from_scenario("pendulum_swing")
    period = 1.0 / 200.0                     # the scenario's 200 Hz loop
    steps = int(round(args.duration / period))
    x = ctrl.x_nominal.copy()
    u = ctrl.u_nominal.copy()
    log = {k: np.zeros(steps) for k in ("t", "theta", "ref", "omega", "tau", "hit")}
    for k in range(steps):
        t = k * period
        ctrl.set_model(*ctrl.linearize(x, u))          # successive linearization
        r = reference(t, ctrl.dt, ctrl.horizon)
        u, info = ctrl.compute(x, r, time=t)
        log["t"][k], log["theta"][k], log["omega"][k] = t, x[0], x[1]
        log["ref"][k], log["tau"][k] = reference(t - ctrl.dt, ctrl.dt, 1)[0, 0], u[0]
        log["hit"][k] = info["status"] == "ok"
        x = ctrl.simulate(x, u, period)
    print(f"{steps} steps: {ctrl.database_size} controllers learned, "
          f"{100 * log['hit'].mean():.1f}% of the steps from a stored law, "
          f"angle RMSE {np.sqrt(np.mean((log['theta'] - log['ref']) ** 2)):.4f} rad")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(4, 1, sharex=True, figsize=(8, 8))
    ax[0].plot(log["t"], log["ref"], "k--", label="reference")
    ax[0].plot(log["t"], log["theta"], label="EPC")
    ax[0].set_ylabel("angle (rad)")
    ax[0].legend()
    # The scenario's MPC bounds (state_bounds and input_bounds of pendulum_swing.yaml), and the
    # actuator box the controller was built for.
    ax[1].plot(log["t"], log["omega"])
    for b in (-1.0, 1.0):
        ax[1].axhline(b, color="r", lw=0.8)
    ax[1].set_ylabel("rate (rad/s)")
    ax[2].plot(log["t"], log["tau"])
    for b in (-2.0, 2.0):
        ax[2].axhline(b, color="r", lw=0.8)
    for b in (ctrl.u_lower[0], ctrl.u_upper[0]):
        ax[2].axhline(b, color="gray", lw=0.8, ls=":")
    ax[2].set_ylabel("torque (N m)")
    ax[3].plot(log["t"], log["hit"], drawstyle="steps-post")
    ax[3].set_yticks([0, 1], ["intermediate", "stored law"])
    ax[3].set_xlabel("time (s)")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
