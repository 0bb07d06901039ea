"""The paper's Fig. 2 (trajectories, entropy over time) and Fig. 3 (entropy box plots)."""

from __future__ import annotations

import numpy as np

from binsim_loop.plotting.base import new_axes
from binsim_loop.plotting.run import (
    draw_path,
    ellipse_handle,
    head_handle,
    legend_outside,
    world_axes_ellipse,
)

__all__ = ["plot_fig2a", "plot_fig2b", "plot_fig3", "plot_fig3_rewards", "plot_predictions"]


def plot_fig2a(records, horizons, source_world, ax=None):
    """Fig. 2a: head trajectories for each horizon, the source, the initial 99 % ellipse.

    The legend sits beside the axes, so it covers no path.

    Parameters
    ----------
    records : list of RunRecord
        One per horizon.
    horizons : sequence of int
    source_world : array_like, shape (2,), m
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        ax = new_axes((8, 5.5))
    handles, labels, colors = [], [], []
    for n, rec in zip(horizons, records, strict=True):
        color = draw_path(ax, rec.pose, marker="", heading_m=0.05)
        colors.append(color)
        ax.add_patch(world_axes_ellipse(rec.estimate_world[-1], rec.cov_world[-1], ec=color, lw=1))
        handles.append(head_handle(color, dot=False))
        labels.append(f"N = {n} step{'s' if n > 1 else ''}")
    first = records[0]
    initial = {"ec": "0.3", "ls": "--", "lw": 1}
    ax.add_patch(world_axes_ellipse(first.estimate_world[0], first.cov_world[0], **initial))
    handles.append(ellipse_handle(ec="0.3", lw=1))
    labels.append("final belief (99 %),\nin its path's colour")
    handles.append(ellipse_handle(**initial))
    labels.append("initial belief (99 %)")
    handles.append(ax.plot(source_world[1], source_world[0], "k*", ms=13)[0])
    labels.append("source")
    handles.append(ax.plot(0, 0, "ks", ms=5)[0])
    labels.append("start of every path (k = 0)")
    ax.set_xlabel("z₀ (m): front of the head at k = 0")
    ax.set_ylabel("y₀ (m): left of the head at k = 0")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    legend_outside(ax, handles, labels, title="heading marks: the head's front")
    ax.set_title("Fig. 2a: head trajectories")
    _zoom_on_source(ax, records, colors, np.asarray(source_world, dtype=float))
    return ax


def _zoom_on_source(ax, records, colors, source_world: np.ndarray):
    """An inset, in the map's emptiest corner, that zooms onto the source and the final beliefs.

    The final 99 % ellipses are millimetres wide: on the map they all sit on the star.
    """
    from binsim_loop.plotting.run import CHI2_99

    ends = np.array([rec.estimate_world[-1] for rec in records])
    reach = [
        np.linalg.norm(end - source_world)
        + np.sqrt(CHI2_99 * np.linalg.eigvalsh(rec.cov_world[-1])[-1])
        for end, rec in zip(ends, records, strict=True)
    ]
    half = max(1.3 * max(reach), 2e-3)  # m
    # the corner of the map farthest from every path
    poses = np.concatenate([rec.pose[:, :2] for rec in records])
    (z0, z1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    corners = {
        (0.62, 0.04): (z1, y0),
        (0.04, 0.04): (z0, y0),
        (0.62, 0.6): (z1, y1),
        (0.04, 0.6): (z0, y1),
    }
    where = max(
        corners,
        key=lambda c: np.min(np.hypot(poses[:, 1] - corners[c][0], poses[:, 0] - corners[c][1])),
    )
    inset = ax.inset_axes([*where, 0.34, 0.34])
    for rec, color in zip(records, colors, strict=True):
        inset.add_patch(
            world_axes_ellipse(rec.estimate_world[-1], rec.cov_world[-1], ec=color, lw=1.2)
        )
        inset.plot(rec.estimate_world[-1][1], rec.estimate_world[-1][0], "+", color=color, ms=6)
    inset.plot(source_world[1], source_world[0], "k*", ms=11)
    inset.set_xlim(source_world[1] - half, source_world[1] + half)
    inset.set_ylim(source_world[0] - half, source_world[0] + half)
    inset.set_aspect("equal")
    inset.tick_params(labelsize=6)
    inset.set_title(f"zoom: ±{half * 1e3:.0f} mm, + final estimates", fontsize=7)
    ax.indicate_inset_zoom(inset, edgecolor="0.4")
    return inset


def plot_fig2b(records, horizons, ax=None):
    """Fig. 2b: entropy of the filtered belief against time for each horizon.

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        ax = new_axes((6.5, 4))
    markers = ("o", "s", "^", "D", "v", "P")
    for i, (n, rec) in enumerate(zip(horizons, records, strict=True)):
        every = max(len(records), len(rec.t_s) // 8)
        ax.plot(
            rec.t_s,
            rec.entropy,
            lw=1.5,
            marker=markers[i % len(markers)],
            ms=4,
            mfc="none",
            # staggered, so that where the curves coincide (the first steps) each still shows
            markevery=(int(i * every / len(records)) % every, every),
            label=f"active movement {n} step{'s' if n > 1 else ''}",
        )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("entropy (nats)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Fig. 2b: entropy of the filtered belief")
    return ax


def plot_fig3(by_label: dict, names: dict | None = None, ax=None, title=None):
    """Fig. 3: box plots of the entropy at k = 1..K per configuration, means as black dots.

    Boxes span the quartiles, whiskers the extreme values (as in the paper).

    Parameters
    ----------
    by_label : dict
        Configuration label → its `RunRecord` s.
    names : dict, optional
        Label → legend text.
    ax : matplotlib Axes, optional
    title : str, optional
        Default: the paper's caption with the number of runs.

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        ax = new_axes((9, 4.5))
    labels = list(by_label)
    n_cfg = len(labels)
    n_steps = len(by_label[labels[0]][0].entropy)
    width = 0.8 / n_cfg
    colors = [f"C{i}" for i in range(10)]
    for c, label in enumerate(labels):
        h = np.array([r.belief_entropy for r in by_label[label]])[:, 1:]
        pos = np.arange(1, n_steps) + (c - (n_cfg - 1) / 2) * width
        box = ax.boxplot(
            h,
            positions=pos,
            widths=width * 0.85,
            manage_ticks=False,
            whis=(0, 100),
            patch_artist=True,
            showfliers=False,
            medianprops={"color": "k"},
        )
        for patch in box["boxes"]:
            patch.set_facecolor(colors[c % len(colors)])
            patch.set_alpha(0.6)
        ax.plot(pos, h.mean(axis=0), "k.", ms=6)
        ax.plot(
            [],
            [],
            "s",
            color=colors[c % len(colors)],
            alpha=0.6,
            label=(names or {}).get(label, label),
        )
    ax.plot([], [], "k.", label="mean")
    ax.set_xticks(np.arange(1, n_steps))
    t = by_label[labels[0]][0].t_s
    dt = f"{t[1] - t[0]:g} s" if len(t) > 1 else "dt"
    ax.set_xlabel(f"control step k (after k motions and measurements; t = k·dt, dt = {dt})")
    ax.set_ylabel("entropy of the filtered belief (nats)")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    runs = len(by_label[labels[0]])
    ax.set_title(
        title
        or f"Fig. 3: entropy over {runs} runs per horizon (boxes: quartiles, whiskers: extremes)"
    )
    return ax


def plot_fig3_rewards(by_reward: dict, names: dict, protocol: str):
    """Fig. 3 under each reward, side by side on one entropy scale.

    Parameters
    ----------
    by_reward : dict
        Reward name → {configuration label → its `RunRecord` s}.
    names : dict
        Configuration label → legend text.
    protocol : str
        How the source was placed (the caption says it).

    Returns
    -------
    matplotlib Axes
        The first panel.
    """
    axes = np.atleast_1d(new_axes((7.5 * len(by_reward), 4.8), ncols=len(by_reward), sharey=True))
    for ax, (reward, by_label) in zip(axes, by_reward.items(), strict=True):
        runs = len(next(iter(by_label.values())))
        plot_fig3(
            by_label,
            names,
            ax=ax,
            title=f'reward "{reward}": {runs} runs per horizon',
        )
    axes[0].figure.suptitle(
        f"Fig. 3: entropy of the filtered belief (boxes: quartiles, whiskers: extremes, dots: "
        f"means); {protocol}",
        fontsize=10,
    )
    return axes[0]


def plot_predictions(columns: list[str], rows: list[list], ax=None):
    """The N = 7 plan's own predictions J_1..J_7 against the entropy reached, per reward.

    Parameters
    ----------
    columns, rows
        `binsim_loop.simulation.figures.prediction_rows`.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        ax = new_axes((7, 4.5))
    table = {name: [row[i] for row in rows] for i, name in enumerate(columns)}
    rewards = list(dict.fromkeys(table["reward"]))
    for c, reward in enumerate(rewards):
        idx = [i for i, r in enumerate(table["reward"]) if r == reward]
        k = np.array([table["k"][i] for i in idx])
        predicted = np.array([table["predicted_nats"][i] for i in idx])
        reached = np.array([table["reached_mean_nats"][i] for i in idx])
        ci = np.array([table["reached_ci95_nats"][i] for i in idx])
        color = f"C{c}"
        ax.plot(k, predicted, "--o", color=color, ms=4, label=f'"{reward}": predicted J_k')
        ax.errorbar(k, reached, yerr=ci, fmt="-s", color=color, ms=4, capsize=3,
                    label=f"\"{reward}\": mean entropy reached (95 % CI)")  # fmt: skip
    ax.set_xlabel("control step k of the N = 7 plan (planned once, applied open loop)")
    ax.set_ylabel("entropy (nats)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("what the N = 7 plan promised against what the filter reached")
    return ax
