"""The admissible set of each plan, eq. (14), with walls and a keep-out disc, and its projection.

**Eq. (14).** Per step, ``|T| ≤ r_max`` and ``|φ| ≤ φ_max`` (`ControlLimits`): a disc × interval
set whose Euclidean projection is the radial shrink of ``T`` and the clip of ``φ``
(`project_controls`). In the scaled variables ``(T_y/r_max, T_z/r_max, φ/φ_max)`` of the descent
it is the unit disc × [-1, 1], and the projection is unchanged (the set is a product and the
scaling isotropic on T).

**Walls.** In a room the head's centre must stay `binsim_loop.audio.room.WALL_CLEARANCE_M` from
every wall: on a rectangle of the floor plan (`binsim_loop.geometry.Rectangle`, world frame;
`FloorInFrame` in the head frame where a plan starts). The admissible set of one step is then the
disc ``|T| ≤ r_max`` intersected with that rectangle as seen from the step's predicted pose; the
projection of eq. (14) becomes, step after step along the horizon, the Euclidean projection of
``T_i`` onto that convex set (`project_box_disc`), with the poses predicted from the controls
already projected (the rotation is clipped to ``|φ| ≤ φ_max`` as before). Without a floor this
is the disc × interval projection of eq. (14) exactly.

**Keep-out.** Left alone, the planner may drive the head onto the source: the expected entropy
keeps falling as the head comes closer (the ITD changes fastest with the head's motion there),
so nothing in eqs. (6)-(9) stops it, and the run ends with the head inside the loudspeaker,
where the far-field HRIRs, the azimuth of the estimate and the front/back verdict mean nothing.
A robot keeps its distance from what it believes is there (``planner.min_source_distance_m``).
Each step's admissible set becomes the set above minus the open disc of radius ρ around the
belief's mean (`KeepOut`): not convex, but its Euclidean projection is still the nearest of a
few candidates (`avoid_disc`). The same pass as the walls' applies it, with or without a floor.

The optimiser, the planner and the simulation share this module; of the planning layer it
imports only the head's walk along a sequence (`binsim_loop.planning.goal.head_positions`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from binsim_loop.geometry import Rectangle, rotation, world_to_head
from binsim_loop.planning.goal import head_positions

__all__ = [
    "ControlLimits",
    "FloorInFrame",
    "KeepOut",
    "admissible",
    "avoid_disc",
    "project_box_disc",
    "project_controls",
    "project_on_floor",
    "random_admissible_controls",
    "stays_admissible",
    "stays_clear",
    "stays_on_floor",
]


@dataclass(frozen=True)
class ControlLimits:
    """The admissible set of eq. (14): ``|T| ≤ r_max``, ``|φ| ≤ phi_max`` per step.

    In a room, also: every step keeps the head on the ``floor``. With a ``keep_out``, every step
    also keeps the head out of a disc around the believed source.

    Parameters
    ----------
    r_max : float, m
        Largest translation per step (paper: 0.1 m).
    phi_max : float, rad
        Largest rotation per step (paper: 15°).
    floor : FloorInFrame or Rectangle, optional
        Where the head's centre may go, in the head frame the plan starts from (or in the world
        frame, seen from the head's pose by `seen_from`); None: the plane is unbounded.
    keep_out : KeepOut, optional
        The disc around the believed source the head's centre keeps out of, in the head frame
        the plan starts from, as the belief is; None: none.

    Examples
    --------
    >>> import numpy as np
    >>> from binsim_loop.planning import ControlLimits
    >>> limits = ControlLimits(r_max=0.1, phi_max=np.deg2rad(15.0))
    >>> limits.project(np.array([[[0.3, 0.4, 1.0]]]))  # one sequence of one step
    array([[[0.06      , 0.08      , 0.26179939]]])
    """

    r_max: float = 0.1
    phi_max: float = float(np.deg2rad(15.0))
    floor: FloorInFrame | Rectangle | None = None
    keep_out: KeepOut | None = None

    def seen_from(self, pose: np.ndarray) -> ControlLimits:
        """These limits with a world-frame ``floor`` seen from the head at ``pose``.

        Parameters
        ----------
        pose : ndarray, shape (3,)
            The head's pose in the world frame F_0: ``(y, z)`` in m, heading in rad.

        Returns
        -------
        ControlLimits
            ``floor`` in the head frame of ``pose`` (`FloorInFrame.of`); the rest unchanged.
        """
        if self.floor is None:
            return self
        return dataclasses.replace(self, floor=FloorInFrame.of(self.floor, pose))

    def project(self, controls: np.ndarray) -> np.ndarray:
        """The projection of eq. (14) onto this set (composed along the horizon with walls).

        Parameters
        ----------
        controls : ndarray, shape (..., N, 3)
            m, m, rad.

        Returns
        -------
        ndarray, shape (..., N, 3)
        """
        if not self.bounded:
            return project_controls(controls, self.r_max, self.phi_max)
        return project_on_floor(controls, self.r_max, self.phi_max, self.floor, self.keep_out)

    def project_scaled(self, v: np.ndarray) -> np.ndarray:
        """`project` in the scaled variables ``v = u / (r_max, r_max, φ_max)`` of the descent.

        Without walls in reach it is eq. (14)'s projection onto the unit disc × [-1, 1],
        computed in those variables (bit for bit the plane's).
        """
        plain = project_controls(v, 1.0, 1.0)
        if not self.bounded:
            return plain
        admitted = stays_admissible(plain * self.scale, self.floor, self.keep_out)
        if np.all(admitted):
            return plain
        bounded = project_on_floor(
            v * self.scale, self.r_max, self.phi_max, self.floor, self.keep_out
        )
        return np.where(admitted[..., None, None], plain, bounded / self.scale)

    @property
    def bounded(self) -> bool:
        """Whether walls or a keep-out disc cut into eq. (14)'s set."""
        return self.floor is not None or self.keep_out is not None

    def __post_init__(self) -> None:
        for name in ("r_max", "phi_max"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive number, got {value!r}")
            object.__setattr__(self, name, value)

    @property
    def scale(self) -> np.ndarray:
        """``(r_max, r_max, phi_max)``: the unit of each control's scaled variables."""
        return np.array([self.r_max, self.r_max, self.phi_max])


def project_controls(controls: np.ndarray, r_max: float, phi_max: float) -> np.ndarray:
    """Eq. (14): Euclidean projection of each control onto the disc × interval set.

    Parameters
    ----------
    controls : ndarray, shape (..., 3)
        ``(T_y, T_z, φ)``, m, m, rad.
    r_max : float, m
    phi_max : float, rad

    Returns
    -------
    ndarray, shape (..., 3)
    """
    controls = np.asarray(controls, dtype=float)
    t = controls[..., :2]
    norm = np.sqrt(np.sum(t * t, axis=-1, keepdims=True))
    shrink = np.minimum(1.0, r_max / np.maximum(norm, 1e-300))
    return np.concatenate([t * shrink, np.clip(controls[..., 2:], -phi_max, phi_max)], axis=-1)


def admissible(controls: np.ndarray, r_max: float, phi_max: float, tol: float = 1e-9) -> bool:
    """Whether every control lies in the admissible set (within ``tol``)."""
    controls = np.asarray(controls, dtype=float)
    radius = np.hypot(controls[..., 0], controls[..., 1])
    return bool(np.all(radius <= r_max + tol) and np.all(np.abs(controls[..., 2]) <= phi_max + tol))


def random_admissible_controls(
    rng: np.random.Generator, size: tuple[int, ...], r_max: float, phi_max: float
) -> np.ndarray:
    """Controls drawn uniformly from the disc × interval set.

    Parameters
    ----------
    rng : numpy.random.Generator
    size : tuple of int
        Leading shape, e.g. ``(n_sequences, N)``.
    r_max : float, m
    phi_max : float, rad

    Returns
    -------
    ndarray, shape size + (3,)
    """
    radius = r_max * np.sqrt(rng.uniform(size=size))
    angle = rng.uniform(-np.pi, np.pi, size=size)
    phi = rng.uniform(-phi_max, phi_max, size=size)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle), phi], axis=-1)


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
        A disc around the believed source the head's centre keeps out of (`avoid_disc`), in
        the same frame.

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
