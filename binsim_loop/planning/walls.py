"""Walls the planner knows: each step's translation kept on the floor, composed along the horizon.

In a room the head's centre must stay `binsim_loop.audio.room.WALL_CLEARANCE_M` from every
wall: on a rectangle of the floor plan (`binsim_loop.geometry.Rectangle`, world frame). The
admissible set of one step is then the disc ``|T| ≤ r_max`` intersected with that rectangle as
seen from the step's predicted pose; the projection of eq. (14) becomes, step after step along
the horizon, the Euclidean projection of ``T_i`` onto that convex set (`project_box_disc`),
with the poses predicted from the controls already projected (the rotation is clipped to
``|φ| ≤ φ_max`` as before). Without a floor this is the disc × interval projection of eq. (14)
exactly. The same pass also keeps the head out of the disc around the believed source
(`binsim_loop.planning.keepout`), with or without a floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binsim_loop.geometry import Rectangle
from binsim_loop.planning.keepout import KeepOut, avoid_disc, stays_clear

__all__ = [
    "FloorInFrame",
    "project_box_disc",
    "project_on_floor",
    "stays_admissible",
    "stays_on_floor",
]


def _clip_to_box(y: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.clip(y, 0.0, hi)


def project_box_disc(
    y: np.ndarray, hi: np.ndarray, center: np.ndarray, radius: float, tol: float = 1e-12
) -> np.ndarray:
    """Euclidean projection onto ``[0, hi₀] × [0, hi₁] ∩ {|q - center| ≤ radius}``, batched.

    The set is convex and assumed non-empty. Its projection is the nearest of a few candidates
    that lie in the set: the projection onto the box (if in the disc), onto the disc (if in the
    box), onto each edge of the box within the disc, and the points where the circle crosses
    the box's edges.

    Parameters
    ----------
    y : ndarray, shape (..., 2)
        Points, in the box's frame.
    hi : ndarray, shape (..., 2)
        The box's extent (its corner is the origin).
    center : ndarray, shape (..., 2)
        The disc's centre.
    radius : float
    tol : float
        Slack of the membership tests.

    Returns
    -------
    ndarray, shape (..., 2)
    """
    y, hi, center = np.broadcast_arrays(
        np.asarray(y, float), np.asarray(hi, float), np.asarray(center, float)
    )
    r = float(radius)
    candidates = [_clip_to_box(y, hi)]
    d = y - center
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    candidates.append(center + d * np.minimum(1.0, r / np.maximum(norm, 1e-300)))
    for axis in (0, 1):
        other = 1 - axis
        for value in (np.zeros(y.shape[:-1]), hi[..., axis]):
            # the edge q[axis] = value, q[other] in [0, hi[other]], intersected with the disc
            offset = value - center[..., axis]
            half = np.sqrt(np.maximum(r * r - offset * offset, 0.0))
            lo_t = np.maximum(0.0, center[..., other] - half)
            hi_t = np.minimum(hi[..., other], center[..., other] + half)
            t = np.clip(y[..., other], lo_t, hi_t)
            point = np.empty_like(y)
            point[..., axis] = value
            point[..., other] = t
            # an edge the disc does not reach gives no candidate (marked outside below)
            point[(np.abs(offset) > r) | (lo_t > hi_t)] = np.inf
            candidates.append(point)
    stack = np.stack(candidates, axis=-2)  # (..., c, 2)
    inside_box = np.all((stack >= -tol) & (stack <= hi[..., None, :] + tol), axis=-1)
    inside_disc = np.linalg.norm(stack - center[..., None, :], axis=-1) <= r * (1 + 1e-12) + tol
    distance = np.where(
        inside_box & inside_disc, np.linalg.norm(stack - y[..., None, :], axis=-1), np.inf
    )
    best = np.argmin(distance, axis=-1)
    out = np.take_along_axis(stack, best[..., None, None], axis=-2)[..., 0, :]
    # an empty set (the pose itself off the floor) has no candidate: stay put instead
    return np.where(np.isfinite(distance.min(axis=-1))[..., None], out, 0.0 * y + center)


@dataclass(frozen=True, eq=False)
class FloorInFrame:
    """The floor's rectangle in the head frame F_k where a plan starts.

    Attributes
    ----------
    corner : ndarray, shape (2,), m
        ``(y, z)`` in F_k.
    axes : ndarray, shape (2, 2)
        The edges' directions (rows, orthonormal) in F_k.
    extent : ndarray, shape (2,), m
    """

    corner: np.ndarray
    axes: np.ndarray
    extent: np.ndarray

    @classmethod
    def of(cls, floor: Rectangle, pose: np.ndarray) -> FloorInFrame:
        """``floor`` (world frame) seen from the head at ``pose = (y, z, heading)``."""
        from binsim_loop.geometry import rotation, world_to_head

        rot = rotation(pose[2])
        return cls(
            world_to_head(np.asarray(floor.corner, float), pose),
            np.asarray(floor.axes, float) @ rot,  # a world direction d is Rᵀd in F_k
            np.asarray(floor.extent, float),
        )


def project_on_floor(
    controls: np.ndarray,
    r_max: float,
    phi_max: float,
    floor: FloorInFrame | None,
    keep_out: KeepOut | None = None,
) -> np.ndarray:
    """Project control sequences onto the admissible set with walls, step after step.

    Parameters
    ----------
    controls : ndarray, shape (..., N, 3)
        ``(T_y, T_z, φ)`` per step (m, m, rad), each in the head frame of its step.
    r_max : float, m
    phi_max : float, rad
    floor : FloorInFrame or None
        Where the head's centre may be, in the frame of the plan's first pose; None: anywhere.
    keep_out : KeepOut, optional
        A disc around the believed source the head's centre keeps out of
        (`binsim_loop.planning.keepout`), in the same frame.

    Returns
    -------
    ndarray, shape (..., N, 3)
        Each ``T_i`` the nearest point of the disc ``|T| ≤ r_max`` that keeps the head on the
        floor (and out of ``keep_out``) from the pose the projected ``T_0 … T_{i-1}``,
        ``φ_0 … φ_{i-1}`` lead to; each ``φ_i`` clipped to ``[-φ_max, φ_max]``. A sequence
        whose disc × interval projection (eq. (14)) already keeps the head on the floor and
        clear is that projection, bit for bit (then it is also the nearest point of the smaller
        set): far from the walls and the source, plans are those of the plane.
    """
    from binsim_loop.planning.planner import project_controls

    plain = project_controls(controls, r_max, phi_max)
    admitted = stays_admissible(plain, floor, keep_out)
    if np.all(admitted):
        return plain
    controls = np.asarray(controls, dtype=float)
    out = _project_step_by_step(controls, r_max, phi_max, floor, keep_out)
    return np.where(admitted[..., None, None], plain, out)


def stays_admissible(
    controls: np.ndarray, floor: FloorInFrame | None, keep_out: KeepOut | None = None
) -> np.ndarray:
    """Whether each sequence keeps the head on the floor (and clear of ``keep_out``), shape (...)."""
    from binsim_loop.planning.goal import head_positions

    positions = head_positions(controls)
    admitted = np.ones(controls.shape[:-2], dtype=bool)
    if floor is not None:
        admitted &= stays_on_floor(positions, floor)
    if keep_out is not None:
        admitted &= stays_clear(positions, keep_out)
    return admitted


def stays_on_floor(positions: np.ndarray, floor: FloorInFrame, tol: float = 1e-12) -> np.ndarray:
    """Whether each sequence keeps the head's centre on the floor at every step.

    Parameters
    ----------
    positions : ndarray, shape (..., N, 2), m
        The head's position after each step (`binsim_loop.planning.goal.head_positions`).
    floor : FloorInFrame
    tol : float, m

    Returns
    -------
    ndarray of bool, shape (...)
    """
    local = (positions - floor.corner) @ floor.axes.T
    return np.all((local >= -tol) & (local <= floor.extent + tol), axis=(-2, -1))


def _project_step_by_step(
    controls: np.ndarray,
    r_max: float,
    phi_max: float,
    floor: FloorInFrame | None,
    keep_out: KeepOut | None,
) -> np.ndarray:
    """`project_on_floor`'s sequential projection, for every sequence.

    Each step is projected in the floor's own coordinates (F_k itself without a floor), where
    the floor is the box ``[0, extent]``.
    """
    from binsim_loop.planning.planner import project_controls

    corner = np.zeros(2) if floor is None else floor.corner
    floor_axes = np.eye(2) if floor is None else floor.axes
    if keep_out is not None:
        keep_center = (keep_out.center - corner) @ floor_axes.T
    out = np.empty_like(controls)
    batch = controls.shape[:-2]
    position = np.zeros(batch + (2,))
    heading = np.zeros(batch)
    for i in range(controls.shape[-2]):
        c, s = np.cos(heading), np.sin(heading)
        # the step's frame: R(ψ) maps it to F_k, so the floor's local coordinates of a point q
        # of the step's frame are (position + R(ψ) q - corner) · axes; row a of the floor's
        # axes seen in the step's frame is R(ψ)ᵀ axes[a]
        rot_t = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)  # (..., 2, 2)
        axes = np.einsum("...ij,aj->...ai", rot_t, floor_axes)
        origin = np.einsum("...j,aj->...a", position - corner, floor_axes)
        local = origin + np.einsum("...ai,...i->...a", axes, controls[..., i, :2])
        if floor is None:  # eq. (14)'s disc about the step's start
            flat = np.concatenate([local - origin, np.zeros(batch + (1,))], -1)
            projected = origin + project_controls(flat, r_max, phi_max)[..., :2]
        else:
            projected = project_box_disc(local, floor.extent, origin, r_max)
        if keep_out is not None:
            hi = None if floor is None else floor.extent
            step = (origin, r_max)
            projected = avoid_disc(local, projected, (keep_center, keep_out.radius), step, hi)
        t = np.einsum("...ai,...a->...i", axes, projected - origin)  # back to the step's frame
        out[..., i, :2] = t
        out[..., i, 2] = np.clip(controls[..., i, 2], -phi_max, phi_max)
        position = position + np.stack(
            [c * t[..., 0] - s * t[..., 1], s * t[..., 0] + c * t[..., 1]], -1
        )
        heading = heading + out[..., i, 2]
    return out
