"""A disc the head keeps out of: the believed source, ``planner.min_source_distance_m`` around it.

Left alone, the planner may drive the head onto the source: the expected entropy keeps falling
as the head comes closer (the ITD changes fastest with the head's motion there), so nothing in
eqs. (6)-(9) stops it, and the run ends with the head inside the loudspeaker, where the
far-field HRIRs, the azimuth of the estimate and the front/back verdict mean nothing. A robot
keeps its distance from what it believes is there. Each step's admissible set becomes the set
of eq. (14) (and the floor, `binsim_loop.planning.walls`) minus the open disc of radius ρ
around the belief's mean: not convex, but its Euclidean projection is still the nearest of a
few candidates (`avoid_disc`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["KeepOut", "avoid_disc", "stays_clear"]


@dataclass(frozen=True, eq=False)
class KeepOut:
    """The open disc the head's centre keeps out of, in the head frame where a plan starts.

    Attributes
    ----------
    center : ndarray, shape (2,), m
        ``(y, z)`` in F_k: the belief's mean.
    radius : float, m
    """

    center: np.ndarray
    radius: float


def _circle_crossings(center_a, radius_a, center_b, radius_b):
    """The two points where circle a meets circle b, shape (..., 2, 2); inf where they do not."""
    d = center_b - center_a
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    safe = np.maximum(dist, 1e-300)
    along = (radius_a**2 - radius_b**2 + dist**2) / (2.0 * safe)
    half_sq = radius_a**2 - along**2
    half = np.sqrt(np.maximum(half_sq, 0.0))
    unit = d / safe
    normal = np.stack([-unit[..., 1], unit[..., 0]], -1)
    foot = center_a + along * unit
    points = np.stack([foot + half * normal, foot - half * normal], -2)
    meet = (half_sq >= 0.0) & (dist > 0.0)
    return np.where(meet[..., None], points, np.inf)


def _line_crossings(center, radius, axis, value):
    """The two points where a circle meets the line ``q[axis] = value``, shape (..., 2, 2)."""
    offset = value - center[..., axis]
    half_sq = radius**2 - offset**2
    half = np.sqrt(np.maximum(half_sq, 0.0))
    points = np.empty(center.shape[:-1] + (2, 2))
    points[..., axis] = value[..., None]
    points[..., 1 - axis] = center[..., 1 - axis, None] + np.stack([half, -half], -1)
    return np.where((half_sq >= 0.0)[..., None, None], points, np.inf)


def avoid_disc(
    y: np.ndarray,
    nearest: np.ndarray,
    keep_out: tuple[np.ndarray, float],
    step: tuple[np.ndarray, float],
    hi: np.ndarray | None = None,
    tol: float = 1e-12,
) -> np.ndarray:
    """Euclidean projection onto ``C ∖ K``: a convex step set C minus an open disc K, batched.

    C is the step's disc ``|q - step centre| ≤ r`` (intersected with the box ``[0, hi]`` when
    ``hi`` is given). If C's own projection ``nearest`` lies outside K it is the answer.
    Otherwise the answer lies on K's circle, within C: on one of the arcs of the circle in C,
    the nearest point to ``y`` is the radial projection of ``y`` or an end of the arc, where the
    circle crosses C's boundary (the step's circle or the box's edges). The nearest of those
    candidates that lie in C is returned. When the circle has no point in C (C lies inside K:
    the head already too close), the point of C farthest out along the line from K's centre
    through the step's centre is returned instead.

    Parameters
    ----------
    y : ndarray, shape (..., 2), m
        The points to project.
    nearest : ndarray, shape (..., 2), m
        Their projections onto C.
    keep_out : (ndarray of shape (..., 2), float)
        K's centre and radius, m.
    step : (ndarray of shape (..., 2), float)
        The step disc's centre (where the head is) and radius ``r_max``, m.
    hi : ndarray, shape (..., 2), optional
        The box's extent (its corner at the origin), m; None: C is the disc alone.
    tol : float, m
        Slack of the membership tests.

    Returns
    -------
    ndarray, shape (..., 2), m
    """
    from binsim_loop.planning.walls import project_box_disc

    k, rho = keep_out
    c, r = step
    y, nearest, k, c = np.broadcast_arrays(*(np.asarray(a, float) for a in (y, nearest, k, c)))
    clear = np.linalg.norm(nearest - k, axis=-1, keepdims=True) >= rho
    if np.all(clear):
        return nearest
    # the radial direction of y from K's centre (of the step's centre where y is at it)
    at_center = np.linalg.norm(y - k, axis=-1, keepdims=True) <= 1e-12
    away = np.where(at_center, _unit_away(c, k), _unit_away(y, k))
    candidates = [(k + rho * away)[..., None, :], _circle_crossings(k, rho, c, r)]
    if hi is not None:
        hi = np.broadcast_to(hi, y.shape)
        for axis in (0, 1):
            for value in (np.zeros(y.shape[:-1]), hi[..., axis]):
                candidates.append(_line_crossings(k, rho, axis, value))
    stack = np.concatenate(candidates, axis=-2)  # (..., m, 2)
    inside = np.linalg.norm(stack - c[..., None, :], axis=-1) <= r * (1 + 1e-12) + tol
    if hi is not None:
        inside &= np.all((stack >= -tol) & (stack <= hi[..., None, :] + tol), axis=-1)
    distance = np.where(inside, np.linalg.norm(stack - y[..., None, :], axis=-1), np.inf)
    best = np.take_along_axis(stack, np.argmin(distance, axis=-1)[..., None, None], -2)[..., 0, :]
    farthest = c + r * _unit_away(c, k)
    if hi is not None:
        farthest = project_box_disc(farthest, hi, c, r)
    out = np.where(np.isfinite(distance.min(axis=-1))[..., None], best, farthest)
    return np.where(clear, nearest, out)


def _unit_away(point: np.ndarray, center: np.ndarray) -> np.ndarray:
    """The unit vector from ``center`` towards ``point`` (+z where they coincide)."""
    d = point - center
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    return np.where(norm > 1e-12, d / np.maximum(norm, 1e-300), np.array([0.0, 1.0]))


def stays_clear(positions: np.ndarray, keep_out: KeepOut, tol: float = 1e-9) -> np.ndarray:
    """Whether each sequence keeps the head's centre out of the disc at every step.

    Parameters
    ----------
    positions : ndarray, shape (..., N, 2), m
        The head's position after each step (`binsim_loop.planning.goal.head_positions`).
    keep_out : KeepOut
    tol : float, m

    Returns
    -------
    ndarray of bool, shape (...)
    """
    distance = np.linalg.norm(positions - keep_out.center, axis=-1)
    return np.all(distance >= keep_out.radius - tol, axis=-1)
