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
    # a weight whose runs never reached the goal is drawn past the end of the run
    steps = np.where(never, run_steps + 2, table["steps_to_goal_median"])
    for ax, key, scale, label in (
        (ax1, "final_error_m_median", 100.0, "median final error (cm)"),
        (ax2, "final_entropy_nats_mean", 1.0, "mean final entropy (nats)"),
    ):
        y = table[key] * scale
        ax.plot(steps[~never], y[~never], "-o", color="C0", label="goal reached")
        if never.any():
            ax.plot(
                steps[never], y[never], "x", color="C3", ms=9, label=f"not in {run_steps} steps"
            )
        weights, rates = table["goal_weight"], table["reached_rate"]
        for x, v, w, rate in zip(steps, y, weights, rates, strict=True):
            note = f"λ = {w:g}" + ("" if rate == 1 else f" ({rate * 100:.0f} % reached)")
            ax.annotate(note, (x, v), textcoords="offset points", xytext=(6, 4), fontsize=8)
        ax.set_xlabel("steps to reach the goal (median of the runs that did)")
        ax.set_ylabel(label)
        ax.margins(x=0.3, y=0.12)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    ax1.set_title(f"{title}: localization against reaching the goal")
    ax2.set_title("more weight: the goal sooner, the source less well")
    return ax1
