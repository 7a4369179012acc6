"""scripts/plot_overlay.py on two rows of a shipped scenario, as `epc reproduce` calls it: the PNG,
one line per controller in one axes, a legend naming them, and the limit lines of a violation."""
import os
import subprocess
import sys

import pytest

from conftest import run_cli

SCRIPTS = os.path.join(os.environ.get("EPC_SOURCE_DIR", os.path.join(os.path.dirname(__file__),
                                                                     "..", "..")), "scripts")
sys.path.insert(0, SCRIPTS)
import matplotlib  # noqa: E402  (missing is a failure, as numpy is: this test is about plots)
matplotlib.use("Agg")
import plot_overlay  # noqa: E402

ROWS = ("robust_epc", "l1_adaptive")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two rows of ch5_back_and_forth_noise over 1.5 s (the velocity limit is in their logs)."""
    out = tmp_path_factory.mktemp("overlay")
    for row in ROWS:
        run_cli("run", "ch5_back_and_forth_noise", "--variant", row, "--seed", "2", "--set",
                "duration_s=1.5", "--out", str(out / row), "--quiet")
    return out


def _lines(ax):
    return [line.get_label() for line in ax.get_lines()]


def test_the_script_writes_the_png(runs):
    png = runs / "overlay_1.png"
    p = subprocess.run([sys.executable, os.path.join(SCRIPTS, "plot_overlay.py"), str(png),
                        "--title", "ch5_back_and_forth_noise: a claim",
                        "--metric", "velocity_violation_count"]
                       + [f"{r}={runs / r}" for r in ROWS], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert png.exists() and png.stat().st_size > 10000
    assert not (runs / "overlay_1.png.partial.png").exists()


def test_tracking_error_has_one_line_per_controller_and_a_legend(runs):
    fig = plot_overlay.overlay_figure([(r, str(runs / r)) for r in ROWS],
                                      "position_rmse_m", title="t", thesis="5.6")
    ax = fig.axes[0]
    assert len(fig.axes) == 1
    curves = [lab for lab in _lines(ax) if lab in ROWS]
    assert curves == list(ROWS)
    legend = ax.get_legend()
    assert legend is not None
    assert set(ROWS) <= {t.get_text() for t in legend.get_texts()}
    assert ax.get_ylabel() == "|position error| [m]" and ax.get_xlabel() == "t [s]"
    title = fig._suptitle.get_text()
    assert "seed 2" in title and "Fig. 5.6" in title and "position_rmse_m" in title
    # The two rows are different controllers: their error curves differ.
    a, b = (line.get_ydata() for line in ax.get_lines() if line.get_label() in ROWS)
    assert any(abs(x - y) > 1e-9 for x, y in zip(a, b))


def test_a_violation_metric_draws_the_constrained_state_with_its_limit(runs):
    fig = plot_overlay.overlay_figure([(r, str(runs / r)) for r in ROWS],
                                      "velocity_violation_count")
    ax = fig.axes[0]
    assert ax.get_ylabel() == "vy [m/s]"  # the bounded rate of the metric, with its unit
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    assert {"robust_epc", "l1_adaptive", "reference", "limit"} <= labels
    limits = sorted(line.get_ydata()[0] for line in ax.get_lines() if line.get_linestyle() == "--"
                    and line.get_color() == "r")
    assert limits == [-2.5, 2.5]


def test_signals_derived_from_the_metric():
    tracked = ["px", "py", "pz"]
    assert plot_overlay.default_signal("region_position_error_peak_mean_second_half_m",
                                       tracked) == "tracking_error"
    assert plot_overlay.default_signal("py_error_abs_mean_m", tracked) == "error:py"
    assert plot_overlay.default_signal("max_violation_velocity_mps", tracked) == "violation"
    assert plot_overlay.default_signal("disturbance_rise_time_s_last", tracked) == "disturbance"
    assert plot_overlay.default_signal("cross_track_std_m", tracked) == "cross_track"
    assert plot_overlay.default_signal("controllers_learned", tracked) == "tracking_error"


def test_columns_signal_gives_one_panel_per_column(runs):
    fig = plot_overlay.overlay_figure([(r, str(runs / r)) for r in ROWS], "py_error_abs_mean_m",
                                      signal="py,pz")
    assert [ax.get_ylabel() for ax in fig.axes] == ["py [m]", "pz [m]"]
    for ax in fig.axes:
        assert [lab for lab in _lines(ax) if lab in ROWS] == list(ROWS)
        assert "reference" in _lines(ax)
    with pytest.raises(ValueError, match="no column 'nope'"):
        plot_overlay.overlay_figure([(ROWS[0], str(runs / ROWS[0]))], "m", signal="nope")


def test_a_wind_field_is_the_truth_of_the_force_estimates(tmp_path):
    """ch4_line_fans' wind acts through the drag (no force truth is logged): the force estimates of
    the four controllers are drawn against the wind along each axis, on a right-hand axis."""
    rows = ("l1_adaptive", "epc_lwpr")
    for row in rows:
        run_cli("run", "ch4_line_fans", "--variant", row, "--seed", "1", "--set",
                "duration_s=3", "--out", str(tmp_path / row), "--quiet")
    run = plot_overlay.Run("l1_adaptive", str(tmp_path / "l1_adaptive"))
    names = {est: truth for est, truth, _ in plot_overlay.disturbance_names(run)}
    assert names["outer_est_fx"] == "dist_wind_x"
    fig = plot_overlay.overlay_figure([(r, str(tmp_path / r)) for r in rows], "", "disturbance",
                                      title="t", thesis="4.15")
    panels = [ax for ax in fig.axes if ax.get_ylabel().startswith("outer_est_")]
    assert panels and panels[0].get_ylabel() == "outer_est_fx [N]"
    assert [lab for lab in _lines(panels[0]) if lab in rows] == list(rows)
    right = [ax for ax in fig.axes if ax.get_ylabel() == "dist_wind_x [m/s]"]
    assert len(right) == 1 and any(v != 0.0 for v in right[0].get_lines()[0].get_ydata())
    labels = {t.get_text() for t in fig.axes[0].get_legend().get_texts()}
    assert any(lab.startswith("wind at the vehicle") for lab in labels)
    assert "finding's metric" not in fig._suptitle.get_text()  # a figure no finding decides
