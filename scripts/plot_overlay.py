#!/usr/bin/env python3
"""Draws the rows one thesis finding compares in one axes (Figs. 4.5, 4.7, 4.14-4.16, 5.6, 5.11).

Usage: plot_overlay.py OUT.png --title T --metric M [--signal S] [--thesis FIG] LABEL=RUN_DIR ...

Each LABEL=RUN_DIR is one row's run directory (log.csv and summary.json, as `epc run` writes
them); its `plot` object gives the columns, units and tracked outputs. The signal S:
  tracking_error  the norm of the tracked outputs' error over time (the disturbance region
                  shaded where the first run's disturbance acts, for region metrics)
  error:COLUMN    the signed error of one tracked output, e.g. error:px (Fig. 4.16's
                  cross-track error of a line along y)
  cross_track     the norm of the position error across the reference velocity
  violation       every bounded column the metric names (velocity: rates, torque or input:
                  inputs) with its limits
  disturbance     the disturbance truth and each row's estimate of it
  path            the path in the plane of motion
  COL[,COL...]    those columns over time, with their reference and bounds (Fig. 5.11: py,pz)
Without --signal it is derived from the metric (DefaultSignal). Lap boundaries are dotted.
"""
import argparse
import math
import os
import sys
import textwrap

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import plot_run  # noqa: E402  (the helpers of the per-run plots: load, label, draw_bounds)

KINDS = ("tracking_error", "cross_track", "violation", "disturbance", "path")


class Run:
    """One row's first-seed run: its label, columns (name -> values) and summary.json."""

    def __init__(self, label, run_dir):
        self.label = label
        self.dir = run_dir
        self.cols, self.summary = plot_run.load(run_dir)
        if not self.cols:
            raise ValueError(f"{run_dir}/log.csv has no rows")
        self.plot = self.summary.get("plot", {})
        self.tracked = [s for s, _ in self.plot.get("tracked", [])]


def default_signal(metric, tracked):
    """The signal a finding's metric is about (the file comment lists them)."""
    if "violation" in metric:
        return "violation"
    if "rise_time" in metric:
        return "disturbance"
    if metric.startswith("cross_track"):
        return "cross_track"
    if "path" in metric:
        return "path"
    for s in tracked:
        if metric.startswith(s + "_error_"):
            return "error:" + s
    return "tracking_error"


def shorten(text, width):
    """`text` cut at a word boundary to at most `width` characters."""
    return textwrap.shorten(text, width=width, placeholder=" ...")


def spans(t, active):
    """The [start, end) times of the runs of True in `active`."""
    out, start = [], None
    for k, a in enumerate(active):
        if a and start is None:
            start = t[k]
        if not a and start is not None:
            out.append((start, t[k]))
            start = None
    if start is not None:
        out.append((start, t[-1]))
    return out


def mark_laps(ax, run):
    """Dotted lines where the lap changes (one legend entry); nothing for a single lap."""
    lap, t = run.cols.get("lap"), run.cols["t"]
    if lap is None:
        return
    changes = [t[k] for k in range(1, len(t)) if lap[k] != lap[k - 1] and lap[k] > 0]
    if not changes or len(changes) > 40:
        return
    for i, x in enumerate(changes):
        ax.axvline(x, color="0.6", ls=":", lw=0.7, label="lap start" if i == 0 else None)


def shade_region(ax, run):
    """Shades where the first run's disturbance acts, when it acts part of the time only (the
    region of region_* metrics; a field acting everywhere is not a region)."""
    t = run.cols["t"]
    names = [k for k in run.cols if k.startswith("dist_") and any(v != 0.0 for v in run.cols[k])]
    if not names:
        return
    active = [any(run.cols[k][i] != 0.0 for k in names) for i in range(len(t))]
    share = sum(active) / len(active)
    if share > 0.9:
        return
    for i, (a, b) in enumerate(spans(t, active)):
        ax.axvspan(a, b, color="orange", alpha=0.12, lw=0,
                   label=f"disturbance acting ({run.label})" if i == 0 else None)


def error_norm_panel(ax, runs, metric):
    unit = runs[0].plot.get("tracked_unit", "m")
    quantity = runs[0].plot.get("tracked_quantity", "position")
    if "region" in metric:
        shade_region(ax, runs[0])
    for r in runs:
        ax.plot(r.cols["t"], plot_run.tracking_error(r.cols, r.tracked), lw=0.8, label=r.label)
    ax.set_ylabel(f"|{quantity} error| [{unit}]")


def axis_error_panel(ax, runs, column):
    for r in runs:
        c = r.cols
        if column not in c or "ref_" + column not in c:
            raise ValueError(f"{r.dir}: no tracked column '{column}' with a reference")
        ax.plot(c["t"], [x - ref for x, ref in zip(c[column], c["ref_" + column])], lw=0.8,
                label=r.label)
    ax.axhline(0.0, color="k", lw=0.6)
    unit = plot_run.UNITS.get(column)
    ax.set_ylabel(f"{column} error [{unit}]" if unit else f"{column} error")


def cross_track_panel(ax, runs):
    for r in runs:
        c = r.cols
        rates = r.plot.get("rates", [])
        if len(r.tracked) < 2 or len(rates) != len(r.tracked):
            raise ValueError(f"{r.dir}: cross-track needs tracked positions and their rates")
        values = []
        for k in range(len(c["t"])):
            e = [c[s][k] - c["ref_" + s][k] for s in r.tracked]
            v = [c.get("ref_" + s, [0.0] * len(c["t"]))[k] for s in rates]
            vv = sum(x * x for x in v)
            along = sum(a * b for a, b in zip(e, v)) / vv if vv > 1e-12 else 0.0
            values.append(math.sqrt(sum((a - along * b) ** 2 for a, b in zip(e, v))))
        ax.plot(c["t"], values, lw=0.8, label=r.label)
    ax.set_ylabel(f"cross-track error [{runs[0].plot.get('tracked_unit', 'm')}]")


def constrained_columns(run, metric):
    """The bounded columns a violation metric is about."""
    bounds = run.plot.get("bounds", {})
    bounded = lambda names: [n for n in names if n in bounds and n in run.cols]  # noqa: E731
    if "velocity" in metric or "rate" in metric:
        names = bounded(run.plot.get("rates", []))
    elif "input" in metric or "torque" in metric or "force" in metric:
        names = bounded(run.plot.get("inputs", []))
    else:
        names = bounded(run.plot.get("states", [])) + bounded(run.plot.get("inputs", []))
    return names or bounded(run.plot.get("states", [])) + bounded(run.plot.get("inputs", []))


def column_panel(ax, runs, column):
    """One column of every run over time, the first run's reference and the bounds."""
    first = runs[0].cols
    if "ref_" + column in first:
        ax.plot(first["t"], first["ref_" + column], "k--", lw=0.9, label="reference")
    for r in runs:
        if column not in r.cols:
            raise ValueError(f"{r.dir}: log.csv has no column '{column}'")
        ax.plot(r.cols["t"], r.cols[column], lw=0.8, label=r.label)
    plot_run.draw_bounds(ax, runs[0].plot.get("bounds", {}).get(column, []))
    ax.set_ylabel(plot_run.label(column))


def disturbance_names(run):
    """(estimate column, truth column or None, unit) of every estimate the run logged.

    A force estimate whose force truth is zero throughout while the wind along its axis is not
    (a wind field acts through the drag, which the log does not hold as a force) gets the wind
    column as its truth: it is drawn on a second axis, in m/s."""
    out = []
    for loop in run.plot.get("loops", []):
        prefix = loop + "_est_"
        for name in sorted(k for k in run.cols if k.startswith(prefix)):
            suffix = name[len(prefix):]
            truth = "dist_" + suffix
            if truth not in run.cols and suffix[:1] == "f" and len(suffix) == 2:
                truth = "dist_force_" + suffix[1]
                wind = "dist_wind_" + suffix[1]
                silent = truth not in run.cols or not any(run.cols[truth])
                if silent and wind in run.cols and any(run.cols[wind]):
                    truth = wind
            unit = "N m" if suffix.startswith("tau") else "N" if suffix[:1] == "f" else ""
            out.append((name, truth if truth in run.cols else None, unit))
    return out


def disturbance_panels(plt, runs):
    """One panel per estimated component that any run estimates (nonzero), truth in grey."""
    components = {}
    for r in runs:
        for est, truth, unit in disturbance_names(r):
            if any(v != 0.0 for v in r.cols[est]):
                components.setdefault(est, (truth, unit))
    if not components:
        raise ValueError("no run logged a nonzero disturbance estimate")
    fig, axes = plt.subplots(len(components), 1, figsize=(9, 1.6 + 2.0 * len(components)),
                             sharex=True, squeeze=False)
    for ax, (est, (truth, unit)) in zip(axes[:, 0], components.items()):
        wind = truth is not None and truth.startswith("dist_wind_")
        truth_ax = ax.twinx() if wind else ax
        for i, r in enumerate(runs[:1] if wind else runs):
            if truth is not None and truth in r.cols:
                truth_ax.plot(r.cols["t"], r.cols[truth], color="0.55", lw=0.8,
                              ls="--" if wind else "-",
                              label=(f"wind at the vehicle ({r.label}, right axis)" if wind
                                     else "truth" if i == 0 else None))
        if wind:
            truth_ax.set_ylabel(f"{truth} [m/s]", fontsize=8, color="0.4")
            for h, lab in zip(*truth_ax.get_legend_handles_labels()):
                ax.plot([], [], color=h.get_color(), ls=h.get_linestyle(), lw=0.8, label=lab)
        for r in runs:
            if est in r.cols:
                ax.plot(r.cols["t"], r.cols[est], lw=0.8, label=r.label)
        ax.set_ylabel(f"{est} [{unit}]" if unit else est, fontsize=8)
    return fig, list(axes[:, 0])


def path_figure(plt, runs):
    first = runs[0]
    if len(first.tracked) < 2:
        raise ValueError(f"{first.dir}: a path needs two tracked positions")
    a, b = plot_run.plane_of_motion(first.cols, first.tracked)
    unit = first.plot.get("tracked_unit", "m")
    fig, ax = plt.subplots(figsize=(7, 6.5))
    ax.plot(first.cols["ref_" + a], first.cols["ref_" + b], "k--", lw=0.9, label="reference")
    for r in runs:
        ax.plot(r.cols[a], r.cols[b], lw=0.8, label=r.label)
    ax.set_xlabel(f"{a} [{unit}]")
    ax.set_ylabel(f"{b} [{unit}]")
    ax.set_aspect("equal", adjustable="datalim")
    return fig, [ax]


def time_figure(plt, runs, signal, metric):
    """The time-series signals: one panel each (several for violation and column lists)."""
    if signal == "violation":
        columns = constrained_columns(runs[0], metric)
        if not columns:
            raise ValueError(f"{runs[0].dir}: no bounded column for the metric {metric}")
    elif signal in ("tracking_error", "cross_track") or signal.startswith("error:"):
        columns = [signal]
    else:
        columns = [s.strip() for s in signal.split(",") if s.strip()]
    fig, axes = plt.subplots(len(columns), 1, figsize=(9, 1.8 + 2.2 * len(columns)), sharex=True,
                             squeeze=False)
    axes = list(axes[:, 0])
    for ax, column in zip(axes, columns):
        if column == "tracking_error":
            error_norm_panel(ax, runs, metric)
        elif column == "cross_track":
            cross_track_panel(ax, runs)
        elif column.startswith("error:"):
            axis_error_panel(ax, runs, column[len("error:"):])
        else:
            column_panel(ax, runs, column)
    return fig, axes


def overlay_figure(runs, metric, signal=None, title="", thesis=""):
    """The overlay of `runs` (a list of (label, run_dir)) as a matplotlib figure (Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loaded = [Run(label, d) for label, d in runs]
    if not loaded:
        raise ValueError("no run to draw")
    plot_run.UNITS = loaded[0].plot.get("units", {})
    signal = signal or default_signal(metric, loaded[0].tracked)
    if signal == "disturbance":
        fig, axes = disturbance_panels(plt, loaded)
    elif signal == "path":
        fig, axes = path_figure(plt, loaded)
    else:
        fig, axes = time_figure(plt, loaded, signal, metric)
    if signal != "path":
        for ax in axes:
            mark_laps(ax, loaded[0])
        axes[-1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    # One legend with every kind of line that appears in any panel.
    handles = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    # Beside the axes: the overlaid lines fill them.
    # (Past the right-hand axis when a panel has one: the wind of a disturbance panel.)
    right = 1.13 if len(fig.axes) > len(axes) else 1.01
    axes[0].legend(handles.values(), handles.keys(), loc="upper left", bbox_to_anchor=(right, 1.0),
                   fontsize=7, borderaxespad=0.0)
    seed = loaded[0].summary.get("seed")
    lines = [title or loaded[0].summary.get("scenario", "")]
    lines.append((f"finding's metric: {metric}; " if metric else "")
                 + f"seed {seed if seed is not None else '?'}"
                 + (f"; cf. thesis Fig. {thesis}" if thesis else ""))
    fig.suptitle("\n".join(textwrap.fill(s, 125) for s in lines if s), fontsize=9)
    fig.align_ylabels()
    fig.tight_layout()
    return fig


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out")
    p.add_argument("--title", default="")
    p.add_argument("--metric", default="",
                   help="the finding's metric (the default signal is derived from it)")
    p.add_argument("--signal", default=None)
    p.add_argument("--thesis", default="")
    p.add_argument("runs", nargs="+", metavar="LABEL=RUN_DIR")
    args = p.parse_args(argv)
    runs = []
    for item in args.runs:
        label, sep, run_dir = item.partition("=")
        if not sep or not label or not run_dir:
            p.error(f"expected LABEL=RUN_DIR, got '{item}'")
        runs.append((label, run_dir))
    args.runs = runs
    return args


def main(argv):
    args = parse_args(argv)
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("plot_overlay.py: python3-matplotlib is not installed; skipping", file=sys.stderr)
        return 0
    try:
        fig = overlay_figure(args.runs, args.metric, args.signal, args.title, args.thesis)
    except (OSError, ValueError, KeyError) as e:
        print(f"plot_overlay.py: {e}", file=sys.stderr)
        return 1
    # Written next to its final name and renamed: a reader never sees half a PNG.
    partial = args.out + ".partial.png"
    fig.savefig(partial, dpi=110)
    os.replace(partial, args.out)
    print(f"  wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
