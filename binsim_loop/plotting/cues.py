"""Plots of binaural cues: the ITD over time and the azimuth pseudo-likelihood as an image.

Each function takes ``ax=None`` (a new figure on the Agg canvas is made) and returns the axes.
Azimuths are shown in degrees, θ convention (positive to the right, 0 in front).
"""

from __future__ import annotations

import numpy as np

from binsim_loop.plotting.base import new_axes

__all__ = ["plot_itd", "plot_likelihood"]


def _wrapped_line(times_s: np.ndarray, azimuth_deg: np.ndarray):
    """Break a curve of azimuths where it wraps around ±180°, so no line crosses the image."""
    jumps = np.flatnonzero(np.abs(np.diff(azimuth_deg)) > 180) + 1
    return np.insert(times_s, jumps, np.nan), np.insert(azimuth_deg, jumps, np.nan)


def plot_itd(
    times_s: np.ndarray,
    itd_s: np.ndarray,
    confidence: np.ndarray | None = None,
    true_itd_s: np.ndarray | None = None,
    ax=None,
):
    """ITD of every frame over time.

    Parameters
    ----------
    times_s : ndarray, shape (n_frames,), s
        Frame centres.
    itd_s : ndarray, shape (n_frames,), s
        Positive when the right ear leads.
    confidence : ndarray, shape (n_frames,), optional
        In [0, 1]; used as the colour of each point.
    true_itd_s : ndarray, shape (n_frames,), optional, s
        The calibrated ITD of the true azimuth, drawn as a line.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib Axes
    """
    ax = new_axes((8, 3.5)) if ax is None else ax
    if confidence is None:
        ax.plot(times_s, itd_s * 1e6, ".", ms=3, label="frame ITD")
    else:
        points = ax.scatter(
            times_s,
            itd_s * 1e6,
            c=confidence,
            s=6,
            cmap="viridis",
            vmin=0,
            vmax=1,
            label="frame ITD",
        )
        ax.figure.colorbar(points, ax=ax, label="confidence")
    if true_itd_s is not None:
        ax.plot(times_s, true_itd_s * 1e6, "r-", lw=1, label="calibrated ITD of the true azimuth")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("ITD (µs), > 0: right ear leads")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return ax


def plot_likelihood(
    times_s: np.ndarray,
    grid: np.ndarray,
    likelihood: np.ndarray,
    true_azimuth: np.ndarray | None = None,
    floor: float = 1e-3,
    ax=None,
):
    """The pseudo-likelihood over time as an image (time × azimuth).

    Each column is normalised to its own maximum and shown on a logarithmic scale down to
    ``floor``, so a weak mirror mode stays visible next to a strong one. The true azimuth
    (solid) and its front/back mirror ``π - θ`` (dashed) are overlaid when given.

    Parameters
    ----------
    times_s : ndarray, shape (n_windows,), s
        Window centres, uniformly spaced.
    grid : ndarray, shape (n_grid,), rad
        Uniform azimuth grid.
    likelihood : ndarray, shape (n_windows, n_grid)
    true_azimuth : ndarray, shape (n_windows,), optional, rad
    floor : float
        Smallest ratio to the column's maximum shown (darkest colour).
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib Axes
    """
    from matplotlib.colors import LogNorm

    ax = new_axes((8, 5)) if ax is None else ax
    image = likelihood / np.maximum(likelihood.max(axis=1, keepdims=True), 1e-300)
    image = np.clip(image, floor, 1.0)
    dt = times_s[1] - times_s[0] if len(times_s) > 1 else 1.0
    step = np.rad2deg(grid[1] - grid[0])
    extent = (
        times_s[0] - dt / 2,
        times_s[-1] + dt / 2,
        np.rad2deg(grid[0]) - step / 2,
        np.rad2deg(grid[-1]) + step / 2,
    )
    shown = ax.imshow(
        image.T,
        origin="lower",
        aspect="auto",
        extent=extent,
        cmap="magma",
        norm=LogNorm(vmin=floor, vmax=1.0),
        interpolation="nearest",
    )
    ax.figure.colorbar(shown, ax=ax, label="pseudo-likelihood / its maximum")
    if true_azimuth is not None:
        mirror = np.angle(-np.exp(-1j * np.asarray(true_azimuth)))  # π - θ, wrapped
        for angle, style, label in (
            (true_azimuth, "-", "true azimuth"),
            (mirror, "--", "front/back mirror"),
        ):
            t, a = _wrapped_line(times_s, np.rad2deg(angle))
            ax.plot(t, a, style, color="cyan", lw=0.8, alpha=0.6, label=label)
        ax.legend(loc="upper right", fontsize="small")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("azimuth θ (deg), > 0: right")
    ax.set_yticks(np.arange(-180, 181, 45))
    ax.set_ylim(-180, 180)
    return ax
