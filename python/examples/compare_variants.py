#!/usr/bin/env python3
"""Run a thesis scenario and compare two of its variants in a plot.

Scenario pendulum_swing runs EPC as written and linear MPC as its `linear_mpc` variant, on the same
weights and limits; both runs are simulated by epc.run exactly as `epc run` would, and their logs
(numpy arrays, or pandas DataFrames when pandas is installed) are drawn side by side.

Usage: compare_variants.py [--scenario NAME] [--variants A B] [--duration S] [--out FILE.png]
"""
import argparse
import os

import epc


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="pendulum_swing")
    ap.add_argument("--variants", nargs=2, default=["epc", "linear_mpc"])
    ap.add_argument("--duration", type=float, default=None, help="shorten the runs (s)")
    ap.add_argument("--out", default="out/python_examples/compare_variants.png")
    args = ap.parse_args()

    overrides = {} if args.duration is None else {"duration_s": args.duration}
    runs = {v: epc.run(args.scenario, variant=v, overrides=overrides, quick=True)
            for v in args.variants}
    keys = sorted(set.intersection(*(set(r.metrics) for r in runs.values())))
    print(f"{'metric':45s}" + "".join(f"{v:>16s}" for v in args.variants))
    for k in keys:
        if k.endswith("_rmse_rad") or k.startswith("max_violation") or k.endswith("_count"):
            print(f"{k:45s}" + "".join(f"{runs[v].metrics[k]:16.5g}" for v in args.variants))

    first = next(iter(runs.values()))
    tracked = [c for c in first.columns if "ref_" + c in first.columns][0]
    inputs = first.summary.get("plot", {}).get("inputs") or ["tau"]
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(9, 6))
    ax[0].plot(first.column("t"), first.column("ref_" + tracked), "k--", label="reference")
    for v, r in runs.items():
        ax[0].plot(r.column("t"), r.column(tracked), label=v)
        ax[1].plot(r.column("t"), r.column(inputs[0]), label=v)
    ax[0].set_ylabel(tracked)
    ax[0].legend()
    ax[1].set_ylabel(inputs[0])
    ax[1].set_xlabel("time (s)")
    fig.suptitle(args.scenario)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
