"""The goal sweep's picture: localization against reaching the goal, one point per weight λ."""

from __future__ import annotations

import numpy as np

from binsim_loop.plotting.base import new_axes, save_figure

__all__ = ["plot_goal_sweep", "save_figure"]


def plot_goal_sweep(columns: list[str], rows: list[list], title: str = ""):
    """Two panels: final error, and final entropy, against the steps taken to the goal.

    Parameters
    ----------
    columns, rows
        `binsim_loop.simulation.stats.goal_sweep_rows`.
    title : str

    Returns
    -------
    matplotlib Axes
        The first panel (its figure holds both).
    """
    table = {
        name: np.array([row[i] for row in rows], dtype=float) for i, name in enumerate(columns)
    }
    ax1, ax2 = new_axes((11, 4.2), ncols=2)
    run_steps = int(table["run_steps"].max())
    never = ~np.isfinite(table["steps_to_goal_median"])
    reached = table["steps_to_goal_median"][~never]
    # a weight whose runs never reached the goal has no steps to draw: it stands in its own
    # column beyond the axis, labelled so, not at a made-up number of steps
    never_x = (reached.max() if len(reached) else run_steps) + 3
    steps = np.where(never, never_x, table["steps_to_goal_median"])
    for ax, key, scale, label in (
        (ax1, "final_error_m_median", 100.0, "median final error (cm)"),
        (ax2, "final_entropy_nats_mean", 1.0, "mean final entropy (nats)"),
    ):
        y = table[key] * scale
        ax.plot(steps[~never], y[~never], "-o", color="C0", label="goal reached")
        if never.any():
            ax.plot(
                steps[never],
                y[never],
                "x",
                color="C3",
                ms=9,
                label=f"goal never reached in {run_steps} steps",
            )
            ax.axvline(never_x - 1.5, color="0.6", lw=0.8, ls=":")
        weights, rates = table["goal_weight"], table["reached_rate"]
        for x, v, w, rate in zip(steps, y, weights, rates, strict=True):
            note = f"λ = {w:g}" + ("" if rate in (0, 1) else f" ({rate * 100:.0f} % reached)")
            ax.annotate(note, (x, v), textcoords="offset points", xytext=(6, 4), fontsize=8)
        ax.set_xlabel("steps to reach the goal (median of the runs that did)")
        ax.set_ylabel(label)
        ax.margins(x=0.3, y=0.12)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        if never.any():
            from matplotlib.ticker import FixedLocator

            ticks = [t for t in ax.get_xticks() if t < never_x - 1.5] + [never_x]
            ax.xaxis.set_major_locator(FixedLocator(ticks))
            ax.set_xticklabels([f"{t:g}" for t in ticks[:-1]] + ["never\nreached"])
    ax1.set_title(f"{title}: localization against reaching the goal" if title else None)
    # the right panel's title says what its data show
    order = np.argsort(table["goal_weight"])
    w, h = table["goal_weight"][order], table["final_entropy_nats_mean"][order]
    ax2.set_title(
        f"mean final entropy {h[0]:.2f} nats at λ = {w[0]:g}, {h[-1]:.2f} at λ = {w[-1]:g}"
        if len(w) > 1
        else None
    )
    return ax1
