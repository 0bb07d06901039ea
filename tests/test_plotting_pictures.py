"""The pictures of run, figures, compare, montecarlo and cues: what each must show (issue 15).

Checked on the figure's artists after drawing (the Agg canvas), against facts computed here
from the inputs: the time span of the run, the colour a strategy was given, the axes' box.
"""

import numpy as np
import pytest

from binsim_loop.plotting.batch import plot_batch, plot_comparison
from binsim_loop.plotting.cues import plot_itd, plot_likelihood
from binsim_loop.plotting.figures import plot_fig2a, plot_fig3
from binsim_loop.plotting.run import plot_entropy, plot_trajectory
from binsim_loop.simulation.records import RunRecord

#: Pixels a legend may overlap its axes by (its frame's anti-aliased edge).
OVERLAP_PX = 1.0


def make_record(steps=10, dt=1.0, seed=0, final_error=0.05) -> RunRecord:
    """A small record of a head walking forward while the belief shrinks (no simulation)."""
    rng = np.random.default_rng(seed)
    k = np.arange(steps + 1)
    pose = np.column_stack([0.02 * k, 0.1 * k, np.deg2rad(5.0) * k])
    cov = np.array([np.diag([0.1, 0.02]) * 0.7**i for i in k])
    entropy = 0.5 * np.log((2 * np.pi * np.e) ** 2 * np.linalg.det(cov))
    error = np.linspace(0.5, final_error, steps + 1)
    return RunRecord(
        t_s=k * dt,
        pose=pose,
        control=np.zeros((steps + 1, 3)),
        step_cut=np.zeros(steps + 1, bool),
        estimate_world=np.column_stack([1.5 - error, np.full(steps + 1, 1.5)]),
        cov_world=cov,
        entropy=entropy + rng.normal(0, 0.01, steps + 1),
        expected_entropy=np.append(entropy[1:] - 0.1, np.nan),
        true_azimuth=np.zeros(steps + 1),
        error_m=error,
        planner_ms=np.ones(steps + 1),
        components=np.ones(steps + 1, int),
        mixture_entropy=entropy,
        source_world=[1.5, 1.5],
    )


def _drawn(ax):
    ax.figure.canvas.draw()
    return ax.figure.canvas.get_renderer()


def _legend_outside(ax):
    """The legend's box and the axes' box (display pixels) do not overlap."""
    renderer = _drawn(ax)
    legend = ax.get_legend().get_window_extent(renderer)
    box = ax.get_window_extent(renderer)
    overlap_x = min(legend.x1, box.x1) - max(legend.x0, box.x0)
    overlap_y = min(legend.y1, box.y1) - max(legend.y0, box.y0)
    return overlap_x <= OVERLAP_PX or overlap_y <= OVERLAP_PX


def test_trajectory_legend_explains_every_mark_and_covers_nothing():
    ax = plot_trajectory(make_record(), ellipses_every=5)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("heading" in label for label in labels)
    assert "initial belief (99 %)" in labels
    assert any(label.startswith("belief (99 %) every 5 steps") for label in labels)
    assert "source (truth)" in labels
    assert _legend_outside(ax)


def test_entropy_expected_line_stops_at_the_end_of_the_run():
    record = make_record(steps=25)
    lead = 3.0
    ax = plot_entropy(record, expected_lead_s=lead)
    (expected,) = [line for line in ax.get_lines() if line.get_linestyle() == ":"]
    x, y = expected.get_data()
    assert x.max() == pytest.approx(record.t_s[-1])
    # each drawn point is J_N decided at t - lead
    np.testing.assert_allclose(y, record.expected_entropy[: len(x)])
    np.testing.assert_allclose(x, record.t_s[: len(x)] + lead)
    assert len(x) == len(record.t_s) - 3


def test_fig2a_legend_beside_the_paths_with_start_and_final_ellipses():
    records = [make_record(seed=n) for n in (1, 2, 3, 5)]
    ax = plot_fig2a(records, (1, 2, 3, 5), np.array([1.5, 1.5]))
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "start of every path (k = 0)" in labels
    assert any(label.startswith("final belief (99 %)") for label in labels)
    assert "N = 3 steps" in labels
    assert _legend_outside(ax)


def test_fig3_x_axis_says_what_k_is():
    by_label = {"a": [make_record(steps=7, dt=0.5, seed=s) for s in range(3)]}
    ax = plot_fig3(by_label)
    label = ax.get_xlabel()
    assert "control step k" in label and "t = k·dt" in label and "dt = 0.5 s" in label


def _rgba(color):
    from matplotlib.colors import to_rgba

    return np.round(to_rgba(color)[:3], 3)


def test_comparison_gives_a_strategy_one_colour_in_every_condition():
    grouped = {
        (condition, strategy): [make_record(seed=s) for s in range(3)]
        for condition in ("anechoic", "room")
        for strategy in ("nstep:1", "static")
    }
    ax1 = plot_comparison(grouped)
    ax2 = ax1.figure.axes[1]
    colours = {}
    for line in ax2.get_lines():
        strategy = line.get_label().split(" (")[0]
        colours.setdefault(strategy, set()).add(tuple(_rgba(line.get_color())))
    assert all(len(c) == 1 for c in colours.values())
    assert len({next(iter(c)) for c in colours.values()}) == 2  # two strategies, two colours
    boxes = [p for p in ax1.patches]
    box_colours = [tuple(_rgba(p.get_facecolor())) for p in boxes]
    for (_, strategy), colour in zip(grouped, box_colours, strict=True):
        assert {colour} == colours[strategy]


def test_montecarlo_histogram_counts_runs_in_whole_numbers():
    records = [make_record(seed=s, final_error=0.01 * (1 + s)) for s in range(3)]
    ax1 = plot_batch(records, title="t")
    hist = ax1.figure.axes[1]
    _drawn(ax1)
    ticks = hist.get_yticks()
    assert np.allclose(ticks, np.round(ticks)) and len(ticks) >= 2


def test_itd_shows_confidence_on_its_own_range_and_the_error_without_a_colour_bar():
    t = np.linspace(0, 1, 50)
    true_itd = 600e-6 * np.sin(t)
    itd = true_itd + 5e-6 * np.cos(7 * t)
    confidence = 0.9 + 0.09 * np.cos(3 * t)
    ax = plot_itd(t, itd, confidence, true_itd)
    figure = ax.figure
    assert len(figure.axes) == 3  # ITD, error, confidence: no colour bar
    error_ax, confidence_ax = figure.axes[1], figure.axes[2]
    low, high = confidence_ax.get_ylim()
    assert 0.8 < low < 0.91 and 0.99 < high < 1.01  # its own range, not 0-1
    (points,) = [line for line in error_ax.get_lines() if line.get_marker() == "."]
    np.testing.assert_allclose(points.get_ydata(), (itd - true_itd) * 1e6)


def test_likelihood_truth_outlined_and_legend_outside():
    grid = np.deg2rad(np.arange(-180, 180, 1.0))
    t = np.linspace(0, 2, 9)
    truth = np.deg2rad(20 * t)
    likelihood = np.exp(-0.5 * ((grid[None, :] - truth[:, None]) / 0.05) ** 2) + 1e-6
    ax = plot_likelihood(t, grid, likelihood, truth)
    lines = [line for line in ax.get_lines() if line.get_label() == "true azimuth"]
    assert len(lines) == 1 and lines[0].get_path_effects()
    assert _legend_outside(ax)


def test_trajectory_ellipses_are_coloured_by_step_with_a_colour_bar():
    from matplotlib import colormaps
    from matplotlib.patches import Ellipse

    record = make_record(steps=20)
    ax = plot_trajectory(record, ellipses_every=5)
    ellipses = [p for p in ax.patches if isinstance(p, Ellipse)][1:]  # after the initial one
    expected = [colormaps["viridis"](k / 20) for k in (5, 10, 15, 20)]
    assert [tuple(_rgba(e.get_edgecolor())) for e in ellipses] == [
        tuple(_rgba(c)) for c in expected
    ]
    bars = [a for a in ax.figure.axes if a is not ax]
    assert len(bars) == 1 and "step k" in bars[0].get_ylabel()


def test_fig2a_zooms_onto_the_source_and_the_final_ellipses():
    # 30 steps: final ellipses about 4 mm across
    records = [make_record(steps=30, seed=n, final_error=0.002) for n in (1, 2, 3, 5)]
    source = np.array([1.5, 1.5])
    ax = plot_fig2a(records, (1, 2, 3, 5), source)
    (inset,) = ax.child_axes
    (z0, z1), (y0, y1) = inset.get_xlim(), inset.get_ylim()
    assert z0 < source[1] < z1 and y0 < source[0] < y1
    # millimetres, not the map's metres: the final estimates 2 mm off are inside, well apart
    assert 0.004 < z1 - z0 < 0.05
    assert any(line.get_marker() == "*" for line in inset.get_lines())


def test_coinciding_comparison_lines_stay_visible():
    same = [make_record(seed=s) for s in range(3)]
    grouped = {("anechoic", "static"): same, ("anechoic", "rotate_toward"): same}
    ax2 = plot_comparison(grouped).figure.axes[1]
    lines = [line for line in ax2.get_lines() if line.get_label().startswith(("static", "rot"))]
    np.testing.assert_array_equal(lines[0].get_ydata(), lines[1].get_ydata())
    # the upper line's markers do not cover the lower one's
    shown = [set(np.asarray(line.get_xdata())[_marked(line)]) for line in lines]
    assert shown[0] and shown[1] and not shown[0] & shown[1]
    assert {line.get_marker() for line in lines} >= {"o", "s"}


def _marked(line):
    start, step = line.get_markevery()
    return slice(start, None, step)


def test_montecarlo_legend_has_one_entry_per_band():
    ax1 = plot_batch([make_record(seed=s) for s in range(5)], title="t")
    labels = [t.get_text() for t in ax1.get_legend().get_texts()]
    assert labels == ["median", "25-75 % of the runs", "5-95 % of the runs"]


def test_sweep_shows_never_reached_as_such_and_a_title_from_the_data():
    from binsim_loop.plotting.goal import plot_goal_sweep

    columns = ["goal_weight", "reached_rate", "steps_to_goal_median", "final_error_m_median"]
    columns += ["final_entropy_nats_mean", "run_steps"]
    rows = [
        [0.0, 0.0, float("nan"), 0.006, -6.1, 40],
        [2.0, 1.0, 33.0, 0.065, -3.3, 40],
        [4.0, 1.0, 32.0, 0.124, -3.2, 40],
    ]
    ax1 = plot_goal_sweep(columns, rows, "g")
    ax2 = ax1.figure.axes[1]
    _drawn(ax1)
    for ax in (ax1, ax2):
        labels = [t.get_text() for t in ax.get_xticklabels()]
        assert labels[-1] == "never\nreached"
        (never,) = [line for line in ax.get_lines() if line.get_marker() == "x"]
        assert ax.get_xticks()[-1] == never.get_xdata()[0]  # the mark stands at that label
        assert all(float(x) < never.get_xdata()[0] - 1 for x in labels[:-1])
    assert ax2.get_title() == "mean final entropy -6.10 nats at λ = 0, -3.20 at λ = 4"
