#!/usr/bin/env python3
"""Draws a run directory's log.csv and summary.json (the runner writes data; Python draws it).

Usage: plot_run.py RUN_DIR

Works for every plant from summary.json's `plot` object (plant, state and input names, tracked
outputs with their reference columns, bounds per column, loops):
  <quantity>.png              tracked outputs vs reference (position.png, angle.png)
  velocity.png / <q>_rate.png their rates vs reference, with the bounds that apply
  path.png                    the path seen from above (two or more tracked positions)
  states.png                  every state vs its reference, with bounds
  inputs.png                  every input, with bounds
  tracking_and_disturbance.png tracking error norm; disturbance truth and the adaptive
                              controllers' estimates (Fig. 4.6, 4.15)
  controller_usage.png        time with each controller per lap (Fig. 3.4 / 4.3; EPC, NPE)
  database_growth.png         an explicit database's size over the tree's branches (Fig. 6.1,
                              6.6), when the run directory holds its database.json
  transitions.png             its Markov chain's transition probabilities (Fig. 6.2, 6.7, 6.11)
A log without a `plot` object (older runs) gets one panel per column (overview.png).
"""
import csv
import json
import math
import os
import sys


def load(run_dir):
    with open(os.path.join(run_dir, "log.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    cols = {}
    for key in rows[0].keys() if rows else []:
        try:
            cols[key] = [float(r[key]) for r in rows]
        except ValueError:
            pass
    summary = {}
    path = os.path.join(run_dir, "summary.json")
    if os.path.exists(path):
        with open(path) as f:
            summary = json.load(f)
    return cols, summary


# "scenario [variant], seed K": the title of every figure, set by main() from summary.json.
TITLE = ""
# Column -> unit, from summary.json's plot.units.
UNITS = {}


def label(name):
    """An axis label with its unit, e.g. "vx [m/s]"."""
    unit = UNITS.get(name)
    return f"{name} [{unit}]" if unit else name


def save(fig, run_dir, name, subtitle=""):
    out = os.path.join(run_dir, name)
    text = "\n".join(t for t in (TITLE, subtitle) if t)
    if text:
        fig.suptitle(text, fontsize=9)
    fig.align_ylabels()
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"  wrote {out}")


def draw_bounds(ax, bounds):
    """The finite bounds of a column as red dashed lines, one legend entry for them."""
    first = True
    for b in bounds:
        if abs(b) < 1e200:
            ax.axhline(b, color="r", ls="--", lw=0.8, label="limit" if first else None)
            first = False


def tracking_error(c, tracked):
    """The norm of the tracked outputs' error to their references at every logged step."""
    return [math.sqrt(sum((c[s][k] - c["ref_" + s][k]) ** 2 for s in tracked))
            for k in range(len(c["t"]))]


def plane_of_motion(c, tracked):
    """The two tracked axes along which the reference moves most, in their logged order (a
    vertical circle is drawn in x-z, not as a line seen from above)."""
    spread = {s: max(c["ref_" + s]) - min(c["ref_" + s]) for s in tracked}
    return sorted(sorted(tracked, key=lambda s: -spread[s])[:2], key=tracked.index)


def panels(plt, c, names, bounds, run_dir, file_name, with_reference=True):
    names = [n for n in names if n in c]
    if not names:
        return
    t = c["t"]
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.0 + 1.5 * len(names)), sharex=True,
                             squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        ref = "ref_" + name
        if with_reference and ref in c:
            ax.plot(t, c[ref], "k--", lw=1, label="reference")
        ax.plot(t, c[name], lw=1, label="plant")
        draw_bounds(ax, bounds.get(name, []))
        ax.set_ylabel(label(name), fontsize=8)
        ax.grid(alpha=0.3)
    # One legend with every kind of line that appears (a limit may show on a lower panel only).
    handles = {}
    for ax in axes[:, 0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    axes[0, 0].legend(handles.values(), handles.keys(), loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    save(fig, run_dir, file_name)


def figures(plt, c, summary, run_dir):
    plot = summary["plot"]
    bounds = plot.get("bounds", {})
    tracked = [s for s, _ in plot["tracked"]]
    quantity, unit = plot.get("tracked_quantity", "position"), plot.get("tracked_unit", "m")
    t = c["t"]
    panels(plt, c, tracked, bounds, run_dir, f"{quantity}.png")
    states = plot["states"]
    rates = plot.get("rates", [])
    panels(plt, c, rates, bounds, run_dir, "velocity.png" if unit == "m" else f"{quantity}_rate.png")
    panels(plt, c, states, bounds, run_dir, "states.png")
    panels(plt, c, plot["inputs"], bounds, run_dir, "inputs.png", with_reference=False)

    if len(tracked) >= 2:
        a, b = plane_of_motion(c, tracked)
        fig, ax = plt.subplots(figsize=(6, 6))
        ax.plot(c["ref_" + a], c["ref_" + b], "k--", lw=1, label="reference")
        ax.plot(c[a], c[b], lw=1, label="plant")
        ax.set_xlabel(f"{a} [{unit}]")
        ax.set_ylabel(f"{b} [{unit}]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, run_dir, "path.png")

    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    err = tracking_error(c, tracked)
    axes[0].plot(t, err, lw=0.8)
    axes[0].set_ylabel(f"|{quantity} error| [{unit}]")
    for name in sorted(k for k in c if k.startswith("dist_")):
        if any(v != 0.0 for v in c[name]):
            axes[1].plot(t, c[name], lw=0.8, label=name[5:] + " (truth)")
    for loop in plot.get("loops", []):
        for name in sorted(k for k in c if k.startswith(loop + "_est_")):
            if any(v != 0.0 for v in c[name]):
                axes[1].plot(t, c[name], lw=0.8, ls="--", label=name + " (estimate)")
    if axes[1].lines:
        axes[1].legend(fontsize=7, loc="upper right")
    axes[1].set_ylabel("disturbance")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    save(fig, run_dir, "tracking_and_disturbance.png")

    # Controller usage per lap for the fastest loop that used a database: index 0 = intermediate
    # (or none), k = database element k - 1.
    for loop in reversed(plot.get("loops", [])):
        index, status = c.get(loop + "_index"), c.get(loop + "_status")
        if index is None or not any(i >= 0 for i in index):
            continue
        laps = [int(v) for v in c["lap"]]
        idx = [0 if int(s) == 1 else int(i) + 1 for s, i in zip(status, index)]
        n_laps, n_idx = max(laps) + 1, max(idx) + 1
        dt = t[1] - t[0] if len(t) > 1 else 0.0
        usage = [[0.0] * n_idx for _ in range(n_laps)]
        for lap, i in zip(laps, idx):
            usage[lap][max(i, 0)] += dt
        fig, ax = plt.subplots(figsize=(min(14, 4 + 0.3 * n_idx), 2.8 + 0.35 * n_laps))
        im = ax.imshow(usage, aspect="auto", cmap="viridis", origin="lower",
                       extent=(-0.5, n_idx - 0.5, 0.5, n_laps + 0.5))
        from matplotlib.ticker import MaxNLocator
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel(f"{loop} controller index (0 = intermediate)")
        ax.set_ylabel("lap")
        fig.colorbar(im, ax=ax, label="time applied [s]", fraction=0.05, pad=0.02)
        save(fig, run_dir, "controller_usage.png")
        break


def explicit_database_figures(plt, run_dir):
    """Growth curve and transition matrix of an explicit database file (Ch. 6)."""
    path = os.path.join(run_dir, "database.json")
    if not os.path.exists(path):
        return
    with open(path) as f:
        doc = json.load(f)
    if doc.get("format") != "epc-explicit-database":
        return
    p = doc["payload"]
    growth = p.get("growth", [])
    if growth:
        fig, ax = plt.subplots(figsize=(7, 3.2))
        ax.step([0] + [g[0] for g in growth] + [p["stats"]["branches"]],
                [0] + [g[1] for g in growth] + [growth[-1][1]], where="post")
        ax.set_xlabel("tree branches")
        ax.set_ylabel("controllers in the database")
        ax.grid(alpha=0.3)
        save(fig, run_dir, "database_growth.png")
    n = len(p["elements"])
    if n == 0:
        return
    import numpy as np
    counts = np.zeros((n, n))
    for frm, to, c in p["transitions"]:
        if frm >= 0:
            counts[frm, to] += c
    rows = counts.sum(axis=1, keepdims=True)
    prob = np.divide(counts, rows, out=np.zeros_like(counts), where=rows > 0)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    im = ax.imshow(prob, cmap="viridis", interpolation="nearest", vmin=0, vmax=1)
    ax.set_xlabel("next controller")
    ax.set_ylabel("previous controller")
    fig.colorbar(im, ax=ax, label="transition probability")
    save(fig, run_dir, "transitions.png")


def tube_growth_figure(plt, summary, run_dir):
    """Fig. 5.12: the belief-propagation and set-propagation tubes over the horizon, both from
    the most uncertain belief of a Robust EPC run (the runner's tube_peak_* metrics)."""
    m = summary.get("metrics", {})
    prefix_b, prefix_s = "tube_peak_belief_delta_", "tube_peak_set_delta_"
    states = sorted({k[len(prefix_b):].rsplit("_k", 1)[0] for k in m if k.startswith(prefix_b)})
    if not states:
        return
    fig, axes = plt.subplots(1, len(states), figsize=(5 * len(states), 3.6), squeeze=False)
    for ax, x in zip(axes[0], states):
        steps = sorted(int(k.rsplit("_k", 1)[1]) for k in m if k.startswith(prefix_b + x + "_k"))
        ax.plot(steps, [m[f"{prefix_b}{x}_k{k}"] for k in steps], "o-", label="belief propagation")
        ax.plot(steps, [m[f"{prefix_s}{x}_k{k}"] for k in steps], "s-", label="set propagation")
        ax.set_xlabel("horizon step k")
        ax.set_ylabel(f"delta of {x} (capped at half the interval)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    empty = m.get("tube_peak_set_first_empty_step", 0)
    save(fig, run_dir, "tube_growth.png",
         "Tubes at the most uncertain belief"
         + (f" (set propagation: empty from step {int(empty)})" if empty else ""))


def generic_figure(plt, c, run_dir):
    t = c["t"]
    names = [k for k in c if k != "t"]
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 1.8 * len(names)), sharex=True,
                             squeeze=False)
    for ax, k in zip(axes[:, 0], names):
        ax.plot(t, c[k], lw=1.0)
        ax.set_ylabel(k, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    save(fig, run_dir, "overview.png")


def main():
    global TITLE, UNITS
    if len(sys.argv) != 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot_run.py: python3-matplotlib is not installed; skipping plots", file=sys.stderr)
        return 0
    cols, summary = load(sys.argv[1])
    if "scenario" in summary:
        TITLE = (f"{summary['scenario']} [{summary.get('variant') or 'default'}], "
                 f"seed {summary.get('seed', '?')}")
    UNITS = summary.get("plot", {}).get("units", {})
    if not cols:
        print(f"plot_run.py: {sys.argv[1]}/log.csv has no rows", file=sys.stderr)
        return 1
    explicit_database_figures(plt, sys.argv[1])
    tube_growth_figure(plt, summary, sys.argv[1])
    if "plot" in summary:
        figures(plt, cols, summary, sys.argv[1])
    else:
        generic_figure(plt, cols, sys.argv[1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
