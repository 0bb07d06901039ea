"""Plots of a batch of runs: entropy quantiles over time and the final errors."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import MaxNLocator

from binsim_loop.plotting.base import new_axes, save_figure

__all__ = ["plot_batch", "plot_comparison", "plot_entropy_band", "save_figure"]


def plot_entropy_band(records, ax=None, label=None, color=None):
    """Median entropy over time with its 25-75 % and 5-95 % bands, each its own legend entry.

    Parameters
    ----------
    records : list of RunRecord
    ax : matplotlib Axes, optional
    label, color : optional

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        ax = new_axes((6, 4))
    h = np.array([r.entropy for r in records])
    t = records[0].t_s
    q05, q25, q50, q75, q95 = np.quantile(h, [0.05, 0.25, 0.5, 0.75, 0.95], axis=0)
    line = ax.plot(t, q50, color=color, label=f"{label}: median" if label else "median")[0]
    ax.fill_between(
        t, q25, q75, color=line.get_color(), alpha=0.3, lw=0, label="25-75 % of the runs"
    )
    ax.fill_between(
        t, q05, q95, color=line.get_color(), alpha=0.12, lw=0, label="5-95 % of the runs"
    )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("entropy (nats)")
    ax.grid(True, alpha=0.3)
    return ax


def plot_batch(records, title=""):
    """Two panels: entropy quantiles over time, and the histogram of final errors.

    Returns
    -------
    matplotlib Axes
        The first panel (its figure holds both).
    """
    ax1, ax2 = new_axes((10, 4), ncols=2)
    plot_entropy_band(records, ax=ax1)
    ax1.legend(fontsize=8)
    ax1.set_title(f"{title}: entropy over {len(records)} runs")
    err = np.array([r.final_error_m for r in records]) * 100
    ax2.hist(err, bins=30, color="0.4")
    ax2.set_xlabel("final error (cm)")
    ax2.set_ylabel("runs")
    ax2.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts: whole runs
    fb = np.mean([r.front_back_correct for r in records]) * 100
    ax2.set_title(f"final error (median {np.median(err):.1f} cm), front/back right {fb:.0f} %")
    return ax1


def plot_comparison(grouped: dict):
    """Final errors (box plots) and mean entropy over time, per (condition, strategy).

    Each strategy keeps one colour in both panels and every condition (its boxes and lines);
    a condition is told by its line style (solid, dashed, dotted in the order given) and its
    boxes' hatching. Every run's final error is drawn as a dot over its box.

    Parameters
    ----------
    grouped : dict
        ``(condition, strategy) → list of RunRecord``.

    Returns
    -------
    matplotlib Axes
        The first panel.
    """
    ax1, ax2 = new_axes((12.5, 4.2), ncols=2)
    strategies = list(dict.fromkeys(strategy for _, strategy in grouped))
    conditions = list(dict.fromkeys(condition for condition, _ in grouped))
    color = {strategy: f"C{i % 10}" for i, strategy in enumerate(strategies)}
    style = {c: ("-", "--", ":", "-.")[i % 4] for i, c in enumerate(conditions)}
    hatch = {c: ("", "//", "..", "xx")[i % 4] for i, c in enumerate(conditions)}
    labels = [f"{c}\n{s}" for c, s in grouped]
    errors = [np.array([r.final_error_m for r in recs]) for recs in grouped.values()]
    boxes = ax1.boxplot(
        errors, whis=(5, 95), showfliers=False, patch_artist=True, medianprops={"color": "k"}
    )
    for i, (box, (condition, strategy)) in enumerate(zip(boxes["boxes"], grouped, strict=True)):
        box.set(facecolor=color[strategy], alpha=0.5, hatch=hatch[condition])
        # every run as a dot (spread sideways by rank, no randomness), so a few runs show too
        spread = np.linspace(-0.12, 0.12, len(errors[i])) if len(errors[i]) > 1 else [0.0]
        x = i + 1 + np.asarray(spread)[np.argsort(np.argsort(errors[i]))]
        ax1.plot(x, errors[i], ".", color=color[strategy], ms=7, alpha=0.8, mec="k", mew=0.4)
    ax1.set_xticks(np.arange(1, len(labels) + 1), labels, fontsize=7)
    ax1.set_ylabel("final error (m)")
    ax1.set_yscale("log")
    ax1.grid(True, axis="y", alpha=0.3)
    ax1.set_title("final error (boxes 25-75 %, whiskers 5-95 %, dots: runs)")
    # lines that coincide (two strategies that never move, say) stay visible: each line has
    # markers, staggered along it, so a line drawn over another still shows the other's
    n_lines = len(grouped)
    markers = ("o", "s", "^", "v", "D", "P", "X", "*")
    for i, ((condition, strategy), recs) in enumerate(grouped.items()):
        h = np.array([r.entropy for r in recs])
        every = max(n_lines, len(recs[0].t_s) // 8)
        ax2.plot(
            recs[0].t_s,
            h.mean(axis=0),
            ls=style[condition],
            color=color[strategy],
            marker=markers[i % len(markers)],
            ms=4.5,
            mfc="none",
            markevery=(int(i * every / n_lines) % every, every),
            label=f"{strategy} ({condition})",
        )
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("mean entropy (nats)")
    ax2.grid(True, alpha=0.3)
    ax2.legend(  # beside the panel, where it covers no line
        fontsize=7,
        title="markers staggered:\ncoinciding lines show both",
        title_fontsize=7,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
    )
    return ax1
