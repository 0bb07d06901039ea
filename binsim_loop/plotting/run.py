"""Plots of a closed-loop run: the trajectory in the world frame and the entropy over time."""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Ellipse

from binsim_loop.plotting.base import new_axes, save_figure

__all__ = ["draw_path", "plot_entropy", "plot_trajectory", "save_figure", "world_axes_ellipse"]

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


def draw_path(ax, poses, color=None, label=None, marker="o", heading_m=0.06, heading_every=1):
    """The head's path with a heading mark at every pose (world frame, z right, y up).

    Parameters
    ----------
    ax : matplotlib Axes
    poses : ndarray, shape (n, 3)
        ``(y, z, heading)`` in F_0 (m, m, rad).
    color, label : optional
    marker : str
        Marker of the poses ("" for none).
    heading_m : float, m
        Length of a heading mark: a stick from the pose towards the head's front.
    heading_every : int

    Returns
    -------
    str
        The colour used.
    """
    poses = np.asarray(poses, dtype=float)
    style = f"-{marker}" if marker else "-"
    line = ax.plot(poses[:, 1], poses[:, 0], style, ms=2.5, lw=1.5, color=color, label=label)[0]
    color = line.get_color()
    front = np.stack([-np.sin(poses[:, 2]), np.cos(poses[:, 2])], axis=1) * heading_m
    for p, f in list(zip(poses, front, strict=True))[::heading_every]:
        ax.plot([p[1], p[1] + f[1]], [p[0], p[0] + f[0]], color=color, lw=0.8)
    return color


def plot_trajectory(
    record,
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
    record : RunRecord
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
        ax = new_axes((6, 5))
    color = draw_path(ax, record.pose, color, label, heading_every=heading_every)
    if initial_ellipse:
        ax.add_patch(
            world_axes_ellipse(
                record.estimate_world[0], record.cov_world[0], ec="0.4", ls="--", lw=1
            )
        )
    if ellipses_every:
        for k in range(ellipses_every, len(record.t_s), ellipses_every):
            ax.add_patch(
                world_axes_ellipse(
                    record.estimate_world[k], record.cov_world[k], ec=color, lw=0.8, alpha=0.8
                )
            )
    source = record.source_world
    ax.plot(source[1], source[0], "k*", ms=12, label="source" if label is None else None)
    ax.set_xlabel("z (m), front at k = 0")
    ax.set_ylabel("y (m), left at k = 0")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    return ax


def plot_entropy(record, ax=None, label=None, color=None, expected_lead_s=None):
    """Entropy of the filtered belief (eq. (4), nats) against time.

    The solid line is the planner's Gaussian (the hand-off); where the belief is a mixture of
    several, a dashed line gives the entropy of the Gaussian moment-matched to all of it.

    Parameters
    ----------
    record : RunRecord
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
        ax = new_axes((6, 4))
    t, h = record.t_s, record.entropy
    line = ax.plot(t, h, "-", lw=1.5, color=color, label=label)[0]
    if np.any(record.components > 1):
        ax.plot(
            t,
            record.mixture_entropy,
            "--",
            color=line.get_color(),
            lw=1,
            label="whole mixture (moment-matched)",
        )
    if expected_lead_s is not None:
        j = record.expected_entropy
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
