#!/usr/bin/env python3
"""Draws the calibration of Robust EPC's chance constraints (`epc reproduce` writes the data).

Usage: plot_calibration.py CALIBRATION.csv OUT.png

The CSV has one line per (alpha, row and bound): alpha, row (`variant:bound`), active steps,
violations. For each
row the empirical per-step violation rate (violations over steps whose law planned the next state
on the tightened bound) is drawn against alpha with a 95% Wilson interval; the diagonal is a
calibrated tube, points below it a conservative one.
"""
import csv
import math
import sys


def wilson(k, n, z=1.96):
    if n == 0:
        return 0.0, 0.0, 1.0
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return p, max(0.0, c - h), min(1.0, c + h)


def main():
    if len(sys.argv) != 3:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot_calibration.py: python3-matplotlib is not installed; skipping", file=sys.stderr)
        return 0
    rows = {}
    with open(sys.argv[1]) as f:
        for r in csv.DictReader(f):
            rows.setdefault(r["row"], []).append(
                (float(r["alpha"]), int(r["active_steps"]), int(r["violations"])))
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    alphas = sorted({a for v in rows.values() for a, _, _ in v})
    floor = min(alphas) / 30
    for i, (name, pts) in enumerate(sorted(rows.items())):
        pts.sort()
        xs = [a * (1 + 0.08 * (i - (len(rows) - 1) / 2)) for a, _, _ in pts]
        est = [wilson(k, n) for _, n, k in pts]
        ys = [max(p, floor) for p, _, _ in est]
        lo = [y - max(l, floor) for y, (_, l, _) in zip(ys, est)]
        hi = [max(u, floor) - y for y, (_, _, u) in zip(ys, est)]
        ax.errorbar(xs, ys, yerr=[lo, hi], fmt="o", capsize=3, label=name)
    ax.plot([floor, 1], [floor, 1], "k--", lw=0.8, label="rate = alpha")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(min(alphas) / 3, max(alphas) * 3)
    ax.set_ylim(floor / 2, 1)
    ax.set_xlabel("alpha (chance-constraint parameter)")
    ax.set_ylabel("violations per active step (zero drawn at the floor)")
    ax.set_title("Calibration of the tightened constraints", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(sys.argv[2], dpi=110)
    print(f"  wrote {sys.argv[2]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
