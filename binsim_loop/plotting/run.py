"""Plots of a closed-loop run: the trajectory in the world frame and the entropy over time."""

from __future__ import annotations

import numpy as np
from matplotlib.legend_handler import HandlerBase, HandlerPatch
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse

from binsim_loop.plotting.base import new_axes, save_figure

__all__ = [
    "LEGEND_HANDLERS",
    "HeadMark",
    "draw_path",
    "ellipse_handle",
    "head_handle",
    "legend_outside",
    "plot_entropy",
    "plot_trajectory",
    "save_figure",
    "source_colours",
    "track_colours",
    "world_axes_ellipse",
]

#: χ²₂ quantile of a 99 % confidence ellipse.
CHI2_99 = 9.2103
#: Colours of the true sources of a scene of several, in their order; a believed source takes
#: the colour of the true one it is assigned to (grey: none).
SOURCE_COLOURS = ("C3", "C2", "C4", "C1", "C5", "C6", "C8", "C9")
#: The colour of a believed source assigned to no true one.
UNMATCHED = "0.5"


def source_colours(n: int) -> list[str]:
    """The colours of ``n`` true sources (`SOURCE_COLOURS`, repeated if need be)."""
    return [SOURCE_COLOURS[i % len(SOURCE_COLOURS)] for i in range(n)]


def track_colours(sources, k: int = -1) -> dict[int, str]:
    """Each believed source's colour at step ``k``: its true source's, or `UNMATCHED`.

    Parameters
    ----------
    sources : binsim_loop.simulation.sources.SourcesRecord
    k : int

    Returns
    -------
    dict
        Track label → colour.
    """
    colours = source_colours(len(sources.names))
    out = {label: UNMATCHED for label in sources.labels}
    for m in sources.matches(k):
        if m.label is not None:
            out[m.label] = colours[m.index]
    return out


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


# -- legend entries ---------------------------------------------------------------------------
class HeadMark:
    """A legend entry for the head's pose marks: a dot with its heading stick (see `draw_path`).

    Parameters
    ----------
    color : matplotlib colour
    dot : bool
        Draw the dot (False: the stick alone).
    """

    def __init__(self, color, dot: bool = True):
        self.color = color
        self.dot = dot


class _HeadMarkHandler(HandlerBase):
    """Draws a `HeadMark` as a short path with a dot and a stick towards the front (up)."""

    def create_artists(
        self, legend, orig_handle, xdescent, ydescent, width, height, fontsize, trans
    ):
        y0 = -ydescent + 0.2 * height
        x = -xdescent + width / 2
        artists = [
            Line2D([x, x], [y0, -ydescent + 1.1 * height], color=orig_handle.color, lw=0.8),
            Line2D([-xdescent, -xdescent + width], [y0, y0], color=orig_handle.color, lw=1.5),
        ]
        if orig_handle.dot:
            artists.append(Line2D([x], [y0], marker="o", ms=3, color=orig_handle.color, lw=0))
        for artist in artists:
            artist.set_transform(trans)
        return artists


def _legend_ellipse(legend, orig_handle, xdescent, ydescent, width, height, fontsize):
    return Ellipse(
        (width / 2 - xdescent, height / 2 - ydescent), 0.9 * width, 1.1 * height, angle=0
    )


#: ``handler_map`` for legends holding `head_handle` and `ellipse_handle` entries.
LEGEND_HANDLERS = {HeadMark: _HeadMarkHandler(), Ellipse: HandlerPatch(patch_func=_legend_ellipse)}


def head_handle(color, dot: bool = True) -> HeadMark:
    """A legend proxy for the head's path with its pose dots and heading sticks."""
    return HeadMark(color, dot)


def ellipse_handle(**kwargs) -> Ellipse:
    """A legend proxy drawn as an unfilled ellipse (``ec``, ``ls``, ``lw`` as for the plot)."""
    return Ellipse((0, 0), 1, 1, fill=False, **kwargs)


def legend_outside(ax, handles, labels, ncols: int = 1, loc: str = "right", **kwargs):
    """A legend beside the axes (``loc="right"``) or under them (``"below"``): it covers no data.

    The figure's constrained layout makes room for it.

    Returns
    -------
    matplotlib Legend
    """
    if loc == "right":
        place = {"loc": "upper left", "bbox_to_anchor": (1.02, 1.0)}
    else:
        place = {"loc": "upper center", "bbox_to_anchor": (0.5, -0.14)}
    options = {"fontsize": 8, "title_fontsize": 8, "borderaxespad": 0.0, **place, **kwargs}
    return ax.legend(handles, labels, ncols=ncols, handler_map=LEGEND_HANDLERS, **options)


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
    from matplotlib.collections import LineCollection

    poses = np.asarray(poses, dtype=float)
    style = f"-{marker}" if marker else "-"
    line = ax.plot(poses[:, 1], poses[:, 0], style, ms=2.5, lw=1.5, color=color, label=label)[0]
    color = line.get_color()
    front = np.stack([-np.sin(poses[:, 2]), np.cos(poses[:, 2])], axis=1) * heading_m
    p, f = poses[::heading_every, :2], front[::heading_every]
    sticks = np.stack([p[:, ::-1], (p + f)[:, ::-1]], axis=1)  # (n, 2 ends, (z, y))
    ax.add_collection(LineCollection(sticks, colors=color, linewidths=0.8), autolim=True)
    return color


def plot_trajectory(
    record,
    ax=None,
    label=None,
    color=None,
    ellipses_every=5,
    initial_ellipse=True,
    heading_every=1,
    legend=True,
):
    """Head path with heading marks, the true source and 99 % belief ellipses (world frame).

    Parameters
    ----------
    record : RunRecord
    ax : matplotlib Axes, optional
    label : str, optional
        The path's legend entry (default: "head path: a dot per step, its heading").
    color : optional
    ellipses_every : int
        Draw the belief's ellipse every this many steps (0: none but the initial one), each in
        the colour of its step (a colour bar, left of the map, reads it).
    initial_ellipse : bool
    heading_every : int
    legend : bool
        Add a legend beside the axes explaining every mark.

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        ax = new_axes((7.5, 5))
    if getattr(record, "sources", None) is not None:
        args = (label, color, ellipses_every, heading_every, legend)
        return _plot_sources_trajectory(record, ax, *args)
    color = draw_path(ax, record.pose, color, heading_every=heading_every)
    handles = [head_handle(color)]
    labels = [label or "head path: a dot per step,\nstick towards its front (heading)"]
    if initial_ellipse:
        style = {"ec": "0.4", "ls": "--", "lw": 1}
        ax.add_patch(world_axes_ellipse(record.estimate_world[0], record.cov_world[0], **style))
        handles.append(ellipse_handle(**style))
        labels.append("initial belief (99 %)")
    steps = range(ellipses_every, len(record.t_s), ellipses_every) if ellipses_every else ()
    if len(steps):
        # each ellipse in the colour of its step, read on the colour bar
        from matplotlib import colormaps
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        last = len(record.t_s) - 1
        shade = ScalarMappable(Normalize(0, last), colormaps["viridis"])
        for k in steps:
            ax.add_patch(
                world_axes_ellipse(
                    record.estimate_world[k], record.cov_world[k], ec=shade.to_rgba(k), lw=1.0
                )
            )
        bar = ax.figure.colorbar(shade, ax=ax, location="left", shrink=0.8, pad=0.02)
        bar.set_label("step k of a belief's ellipse")
        bar.set_ticks(list(steps) if len(steps) <= 12 else bar.get_ticks())
        handles.append(ellipse_handle(ec=shade.to_rgba(last / 2), lw=1.0))
        dt = record.t_s[1] - record.t_s[0]
        labels.append(
            f"belief (99 %) every {ellipses_every} steps\n({ellipses_every * dt:g} s), "
            "coloured by step"
        )
    source = record.source_world
    handles.append(ax.plot(source[1], source[0], "k*", ms=12)[0])
    labels.append("source (truth)")
    return _floor_axes(ax, handles, labels, legend)


def _floor_axes(ax, handles, labels, legend: bool):
    """The floor plan's axes, in F_0 at k = 0 (z across, y up), and the legend outside."""
    ax.set_xlabel("z (m), front at k = 0")
    ax.set_ylabel("y (m), left at k = 0")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    if legend:
        legend_outside(ax, handles, labels)
    return ax


def _plot_sources_trajectory(record, ax, label, color, ellipses_every, heading_every, legend):
    """`plot_trajectory` of a run with several believed sources: a colour per source.

    Each believed source takes the colour of the true source it was assigned to at its last
    step (`track_colours`).
    """
    from matplotlib.lines import Line2D

    sources = record.sources
    color = draw_path(ax, record.pose, color or "0.25", heading_every=heading_every)
    handles = [head_handle(color)]
    labels = [label or "head path: a dot per step,\nstick towards its front (heading)"]
    colours = source_colours(len(sources.names))
    for name, position, c in zip(sources.names, sources.positions, colours, strict=True):
        handles.append(ax.plot(position[1], position[0], "*", color=c, ms=14, mec="k")[0])
        labels.append(f"{name} (truth)")
    steps = np.arange(0, len(record.t_s), ellipses_every) if ellipses_every else np.array([])
    for j, number in enumerate(sources.labels):
        alive = np.flatnonzero(np.isfinite(sources.existence[:, j]))
        last = int(alive[-1])
        c = track_colours(sources, last)[number]
        path = sources.estimate_world[alive, j]
        ax.plot(path[:, 1], path[:, 0], ":", color=c, lw=0.8)
        for k in np.intersect1d(steps, alive):
            mean, cov = sources.estimate_world[k, j], sources.cov_world[k, j]
            ax.add_patch(world_axes_ellipse(mean, cov, ec=c, lw=0.7, alpha=0.6))
        end = sources.estimate_world[last, j]
        ax.plot(end[1], end[0], "+", color=c, ms=11, mew=2)
        ax.add_patch(world_axes_ellipse(end, sources.cov_world[last, j], ec=c, lw=1.6))
        ax.annotate(
            str(number), (end[1], end[0]), xytext=(4, 4), textcoords="offset points", color=c
        )
    every = f", and every {ellipses_every} steps" if ellipses_every else ""
    handles += [
        Line2D([], [], marker="+", color="0.2", ms=10, mew=2, lw=0),
        ellipse_handle(ec="0.2", lw=1.6),
        Line2D([], [], ls=":", color="0.2", lw=0.8),
        Line2D([], [], marker="+", color=UNMATCHED, ms=10, mew=2, lw=0),
    ]
    labels += [
        "believed source (its number):\nlast estimate, in its true source's colour",
        f"its belief (99 %){every}",
        "its estimate over time",
        "believed source matching none",
    ]
    return _floor_axes(ax, handles, labels, legend)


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
        after the step where it was computed. Only the predictions about times within the run
        are drawn (those of the last N steps are about the state after its end).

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
        about = t + expected_lead_s
        inside = about <= t[-1] + 1e-9 * max(1.0, abs(t[-1]))
        ax.plot(
            about[inside],
            record.expected_entropy[inside],
            ":",
            color=line.get_color(),
            lw=1,
            label=f"expected by the planner {expected_lead_s:g} s earlier",
        )
    sources = getattr(record, "sources", None)
    if sources is not None:  # every believed source in its colour, and their sum
        colours = track_colours(sources, -1)
        for j, label_j in enumerate(sources.labels):
            name = f"believed source {label_j}"
            ax.plot(t, sources.entropy[:, j], "-", color=colours[label_j], lw=1, label=name)
        name = "believed sources, summed"
        ax.plot(t, sources.entropy_sum, "-", color="k", lw=1.2, alpha=0.7, label=name)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("entropy (nats)")
    ax.grid(True, alpha=0.3)
    return ax
