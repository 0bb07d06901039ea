"""Plots of a batch of runs: entropy quantiles over time and the final errors."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from binsim_loop.plotting.run import save_figure  # noqa: E402

__all__ = ["plot_batch", "plot_entropy_band", "save_figure"]


def plot_entropy_band(records, ax=None, label=None, color=None):
    """Median entropy over time with its 25-75 % and 5-95 % bands.

    Parameters
    ----------
    records : list of dict
        Batch records (`binsim_loop.batch.run_record`).
    ax : matplotlib Axes, optional
    label, color : optional

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    h = np.array([r["entropy_nats"] for r in records])
    t = np.array(records[0]["t_s"])
    q05, q25, q50, q75, q95 = np.quantile(h, [0.05, 0.25, 0.5, 0.75, 0.95], axis=0)
    line = ax.plot(t, q50, color=color, label=label)[0]
    ax.fill_between(t, q25, q75, color=line.get_color(), alpha=0.3, lw=0)
    ax.fill_between(t, q05, q95, color=line.get_color(), alpha=0.12, lw=0)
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
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    plot_entropy_band(records, ax=ax1, label="median, 25-75 %, 5-95 %")
    ax1.legend(fontsize=8)
    ax1.set_title(f"{title}: entropy over {len(records)} runs")
    err = np.array([r["final_error_m"] for r in records]) * 100
    ax2.hist(err, bins=30, color="0.4")
    ax2.set_xlabel("final error (cm)")
    ax2.set_ylabel("runs")
    fb = np.mean([r["front_back_correct"] for r in records]) * 100
    ax2.set_title(f"final error (median {np.median(err):.1f} cm), front/back right {fb:.0f} %")
    return ax1
