"""Plots of a closed-loop run: the trajectory in the world frame and the entropy over time."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

__all__ = ["plot_entropy", "plot_trajectory", "save_figure", "world_axes_ellipse"]

#: χ²₂ quantile of a 99 % confidence ellipse.
CHI2_99 = 9.2103


def world_axes_ellipse(mean, cov, prob_scale=CHI2_99, **kwargs) -> Ellipse:
    """The confidence ellipse ``(x-m)ᵀ P⁻¹ (x-m) = prob_scale`` drawn with z right, y up.

    The plots show the world frame with **z (front at k = 0) to the right and y (left) up**, so
    a turn to the right is clockwise on the page, as seen from above.
    """
    cov_zy = np.asarray(cov)[::-1, ::-1]
    values, vectors = np.linalg.eigh(cov_zy)
    angle = np.degrees(np.arctan2(vectors[1, -1], vectors[0, -1]))
    w, h = 2 * np.sqrt(prob_scale * values[::-1])
    return Ellipse((mean[1], mean[0]), w, h, angle=angle, fill=False, **kwargs)


def plot_trajectory(
    records,
    source_world,
    ax=None,
    label=None,
    color=None,
    ellipses_every=5,
    initial_ellipse=True,
    heading_every=1,
):
    """Head path with heading marks, the true source and 99 % belief ellipses (world frame).

    Parameters
    ----------
    records : list of StepRecord
    source_world : ndarray, shape (2,), m
    ax : matplotlib Axes, optional
    label : str, optional
    color : optional
    ellipses_every : int
        Draw the belief's ellipse every this many steps (0: none but the initial one).
    initial_ellipse : bool
    heading_every : int

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 5))
    poses = np.array([r.pose for r in records])
    line = ax.plot(poses[:, 1], poses[:, 0], "-o", ms=2.5, color=color, label=label)[0]
    color = line.get_color()
    # heading marks: a short stick from each pose towards the front (z axis of the head)
    front = np.stack([-np.sin(poses[:, 2]), np.cos(poses[:, 2])], axis=1) * 0.06
    for p, f in list(zip(poses, front, strict=True))[::heading_every]:
        ax.plot([p[1], p[1] + f[1]], [p[0], p[0] + f[0]], color=color, lw=1)
    if initial_ellipse:
        first = records[0]
        ax.add_patch(
            world_axes_ellipse(first.estimate_world, first.cov_world, ec="0.4", ls="--", lw=1)
        )
    if ellipses_every:
        for r in records[ellipses_every::ellipses_every]:
            ax.add_patch(
                world_axes_ellipse(r.estimate_world, r.cov_world, ec=color, lw=0.8, alpha=0.8)
            )
    ax.plot(
        source_world[1], source_world[0], "k*", ms=12, label="source" if label is None else None
    )
    ax.set_xlabel("z (m), front at k = 0")
    ax.set_ylabel("y (m), left at k = 0")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    return ax


def plot_entropy(records, ax=None, label=None, color=None, expected_lead_s=None):
    """Entropy of the filtered belief (eq. (4), nats) against time.

    The solid line is the planner's Gaussian (the hand-off); where the belief is a mixture of
    several, a dashed line gives the entropy of the Gaussian moment-matched to all of it.

    Parameters
    ----------
    records : list of StepRecord
    ax : matplotlib Axes, optional
    label : str, optional
    color : optional
    expected_lead_s : float, optional
        Also draw the planner's expected entropy ``J_N``, at the time it is about: ``N·dt``
        after the step where it was computed.

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    t = np.array([r.t_s for r in records])
    h = np.array([r.entropy for r in records])
    line = ax.plot(t, h, "-", lw=1.5, color=color, label=label)[0]
    if any(r.components > 1 for r in records):
        ax.plot(
            t,
            [r.mixture_entropy for r in records],
            "--",
            color=line.get_color(),
            lw=1,
            label="whole mixture (moment-matched)",
        )
    if expected_lead_s is not None:
        j = np.array([r.expected_entropy for r in records])
        ax.plot(
            t + expected_lead_s,
            j,
            ":",
            color=line.get_color(),
            lw=1,
            label=f"expected by the planner {expected_lead_s:g} s earlier",
        )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("entropy (nats)")
    ax.grid(True, alpha=0.3)
    return ax


def save_figure(ax, path) -> None:
    """Save the figure of ``ax`` atomically (temporary name, then rename) and close it."""
    from binsim_loop.outputs import replacing

    fig = ax.figure
    fig.tight_layout()
    try:
        with replacing(path) as tmp:
            fig.savefig(tmp, dpi=130, format=Path(path).suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
