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
    error_ax=None,
    confidence_ax=None,
    heard: np.ndarray | None = None,
):
    """ITD of every frame over time; below it, its error and its confidence.

    The confidence of a clean recording stays close to 1 (0.8-1 for a 40 dB SNR render), so
    it is not drawn as a colour on a 0-1 scale (all one colour) but in its own panel with its
    own range, where its dips stand out; the error panel shows how far each frame's ITD is
    from the calibrated ITD of the true azimuth.

    Parameters
    ----------
    times_s : ndarray, shape (n_frames,), s
        Frame centres.
    itd_s : ndarray, shape (n_frames,), s
        Positive when the right ear leads.
    confidence : ndarray, shape (n_frames,), optional
        In [0, 1] (normalised correlation of the ears at the frame's ITD).
    true_itd_s : ndarray, shape (n_frames,), optional, s
        The calibrated ITD of the true azimuth, drawn as a line.
    ax : matplotlib Axes, optional
        For the ITD. When None, a new figure holds the ITD and, below it, the error (when
        ``true_itd_s`` is given) and the confidence (when ``confidence`` is given).
    error_ax, confidence_ax : matplotlib Axes, optional
        Where to draw the error and the confidence when ``ax`` is given (not drawn if None).
    heard : ndarray of bool, shape (n_frames,), optional
        Which frames heard a source (`binsim_loop.cues.presence`): the others are drawn hollow
        and grey.

    Returns
    -------
    matplotlib Axes
        The ITD's.
    """
    if ax is None:
        rows = (
            ["itd"]
            + ["error"] * (true_itd_s is not None)
            + ["confidence"] * (confidence is not None)
        )
        axes = new_axes(
            (8, 2.5 + 1.4 * len(rows)),
            nrows=len(rows),
            sharex=True,
            squeeze=False,
            height_ratios=[3] + [1.3] * (len(rows) - 1),
        )[:, 0]
        panels = dict(zip(rows, axes, strict=True))
        ax = panels["itd"]
        error_ax, confidence_ax = panels.get("error"), panels.get("confidence")
    heard = np.ones(len(times_s), dtype=bool) if heard is None else np.asarray(heard, bool)
    ax.plot(times_s[heard], itd_s[heard] * 1e6, ".", ms=3, color="C0", label="frame ITD")
    if not heard.all():
        ax.plot(
            times_s[~heard],
            itd_s[~heard] * 1e6,
            "o",
            ms=3,
            mfc="none",
            mec="0.6",
            mew=0.6,
            label="frame that heard no source (noise alone)",
        )
    if true_itd_s is not None:
        ax.plot(times_s, true_itd_s * 1e6, "r-", lw=1, label="calibrated ITD of the true azimuth")
    ax.set_ylabel("ITD (µs),\n> 0: right ear leads")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    last = ax
    if true_itd_s is not None and error_ax is not None:
        error_us = (itd_s - true_itd_s) * 1e6
        error_ax.axhline(0, color="r", lw=1)
        error_ax.plot(times_s[heard], error_us[heard], ".", ms=2.5, color="C0")
        error_ax.plot(times_s[~heard], error_us[~heard], "o", ms=2.5, mfc="none", mec="0.6")
        rms = float(np.sqrt(np.mean(error_us[heard] ** 2))) if heard.any() else float("nan")
        error_ax.set_ylabel("error (µs)")
        error_ax.grid(True, alpha=0.3)
        error_ax.text(
            0.01,
            0.95,
            f"RMS {rms:.1f} µs" + ("" if heard.all() else " (frames that heard a source)"),
            transform=error_ax.transAxes,
            va="top",
            fontsize=8,
        )
        last = error_ax
    if confidence is not None and confidence_ax is not None:
        confidence_ax.plot(times_s, confidence, ".", ms=2.5, color="0.3")
        confidence_ax.set_ylabel("confidence")
        confidence_ax.grid(True, alpha=0.3)
        confidence_ax.text(
            0.01,
            0.05,
            "normalised correlation of the ears at the frame's ITD (1: one clean source)",
            transform=confidence_ax.transAxes,
            fontsize=7,
            color="0.3",
        )
        last = confidence_ax
    last.set_xlabel("time (s)")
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
        from matplotlib import patheffects

        # a light line in a dark outline: visible on the black background and on the bright
        # bands it runs along; the legend goes under the axes, where it covers nothing
        outline = [patheffects.withStroke(linewidth=2.0, foreground="black")]
        mirror = np.angle(-np.exp(-1j * np.asarray(true_azimuth)))  # π - θ, wrapped
        for angle, style, label in (
            (true_azimuth, "-", "true azimuth"),
            (mirror, (0, (3, 2)), "its front/back mirror π - θ"),
        ):
            t, a = _wrapped_line(times_s, np.rad2deg(angle))
            ax.plot(t, a, ls=style, color="#3cf0ff", lw=0.7, label=label, path_effects=outline)
        ax.legend(
            loc="upper center",
            bbox_to_anchor=(0.5, -0.11),
            ncols=2,
            fontsize="small",
        )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("azimuth θ (deg), > 0: right")
    ax.set_yticks(np.arange(-180, 181, 45))
    ax.set_ylim(-180, 180)
    return ax
