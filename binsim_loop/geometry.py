"""Frames, signs and the rigid motion of the head: the conventions of DESIGN.md in code.

Head frame F_k: origin between the ears, **y** towards the left ear, **z** frontwards.
Plane coordinates are ``(y, z)`` in metres. The azimuth of a point ``(e_y, e_z)`` of the
head frame is ``θ = -atan2(e_y, e_z)``: radians, 0 in front, **positive to the right**.
SOFA's azimuth (counter-clockwise, 90° = left) is ``-θ``.

A control ``u = (T_y, T_z, φ)`` translates the head by ``T`` (in the current head frame) and
then turns it by ``φ`` (positive = to the right). The source seen from the new frame is
eq. (3): ``x_{k+1} = R(φ)^T (x_k - T)`` with ``R(φ) = [[cos φ, -sin φ], [sin φ, cos φ]]``
acting on ``(y, z)``.

World frame = F_0. A head pose in the world is ``(y, z, heading)``, heading in radians,
positive when the head is turned to the right.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binsim_loop.dual import Dual, array_namespace

__all__ = [
    "Rectangle",
    "azimuth",
    "head_to_world",
    "motion",
    "pose_after_control",
    "rotation",
    "sofa_azimuth_to_theta",
    "step",
    "theta_to_sofa_azimuth",
    "walk",
    "world_to_head",
    "wrap_angle",
]


def wrap_angle(angle):
    """Wrap angles to (-π, π], generic over dual numbers.

    ``angle - 2π ⌈(angle - π) / 2π⌉``: the shift is piecewise constant, so a dual's derivative
    passes unchanged.

    Parameters
    ----------
    angle : float, ndarray or Dual, rad

    Returns
    -------
    same type, rad
        The same angle in (-π, π].
    """
    if type(angle) is Dual:
        return angle - (2.0 * np.pi) * np.ceil((angle.value - np.pi) / (2.0 * np.pi))
    angle = np.asarray(angle, dtype=float)
    wrapped = angle - (2.0 * np.pi) * np.ceil((angle - np.pi) / (2.0 * np.pi))
    return wrapped if wrapped.ndim else float(wrapped)


def rotation(phi):
    """Rotation matrix R(φ) of eq. (3), acting on (y, z).

    Parameters
    ----------
    phi : float, rad

    Returns
    -------
    ndarray, shape (2, 2)
    """
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def azimuth(e_y, e_z):
    """Azimuth θ of a point of the head frame: ``-atan2(e_y, e_z)``, generic over duals.

    Parameters
    ----------
    e_y, e_z : float, ndarray or Dual, m
        Coordinates in the head frame (y to the left ear, z to the front).

    Returns
    -------
    same type, rad
        Positive to the right, 0 in front, in [-π, π] (straight behind is π, or -π for
        ``e_y = +0``: the same direction).
    """
    return -array_namespace(e_y, e_z).arctan2(e_y, e_z)


def motion(x, u):
    """Source position after the head's control, eq. (3): ``R(φ)^T (x - T)``.

    The one implementation of eq. (3): the filter (`binsim_loop.estimation.ukf.rigid_motion`
    is this function) and the planner (its rotations are this map applied to the basis
    vectors) use it. Generic over dual numbers (`binsim_loop.dual.array_namespace`), so the
    planner can differentiate through it, and broadcasting over batches of points and controls.

    Parameters
    ----------
    x : array_like or Dual, shape (..., 2), m
        Source in the current head frame, ``(e_y, e_z)``.
    u : array_like or Dual, shape (..., 3)
        Control ``(T_y, T_z, φ)`` in metres, metres, radians (φ > 0 turns the head to the
        right); its leading axes broadcast against those of ``x``.

    Returns
    -------
    ndarray or Dual, shape (..., 2), m
        Source in the next head frame.
    """
    if type(x) is not Dual:
        x = np.asarray(x, dtype=float)
    if type(u) is not Dual:
        u = np.asarray(u, dtype=float)
    xp = array_namespace(x, u)
    phi = u[..., 2]
    c, s = xp.cos(phi), xp.sin(phi)
    d_y = x[..., 0] - u[..., 0]
    d_z = x[..., 1] - u[..., 1]
    # R^T d = [[c, s], [-s, c]] d
    return xp.stack([c * d_y + s * d_z, c * d_z - s * d_y], axis=-1)


def pose_after_control(pose, u):
    """Head pose in the world after applying control ``u`` from ``pose``.

    Parameters
    ----------
    pose : array_like, shape (3,)
        ``(y, z, heading)`` in the world frame, metres and radians.
    u : array_like, shape (3,)
        ``(T_y, T_z, φ)`` in the head frame of ``pose``.

    Returns
    -------
    ndarray, shape (3,)
        The new pose. The heading is not wrapped, so it can be interpolated.
    """
    y, z, heading = pose
    t_world = rotation(heading) @ np.asarray(u[:2], dtype=float)
    return np.array([y + t_world[0], z + t_world[1], heading + u[2]])


def step(y, z, heading, t_y, t_z, phi):
    """One control from a pose: move by ``T`` in the head's frame, then turn by ``φ``.

    ``p' = p + R(ψ) T``, ``ψ' = ψ + φ`` (eq. (3) seen from the world), generic over dual
    numbers (`walk`); `pose_after_control` is the same on one float pose (by a matrix
    product, whose rounding the recorded runs keep).

    Parameters
    ----------
    y, z : float, ndarray or Dual, m
        The head's position.
    heading : float, ndarray or Dual, rad
        ψ, positive = turned right.
    t_y, t_z, phi : float, ndarray or Dual
        The control ``(T_y, T_z, φ)``, m, m, rad.

    Returns
    -------
    y, z, heading
        The pose after the control (the heading not wrapped).
    """
    xp = array_namespace(heading, t_y, t_z)
    c, s = xp.cos(heading), xp.sin(heading)
    return y + (c * t_y - s * t_z), z + (s * t_y + c * t_z), heading + phi


def walk(controls):
    """The head's poses after each control of a sequence, from the origin facing +z.

    Parameters
    ----------
    controls : ndarray or Dual, shape (..., N, 3)
        ``(T_y, T_z, φ)`` rows, m, m, rad.

    Yields
    ------
    y, z, heading : ndarray or Dual, shape (...)
        After controls 0 … i, for i = 0 … N - 1 (`step` by `step`).
    """
    y = z = heading = 0.0
    for i in range(controls.shape[-2]):
        y, z, heading = step(y, z, heading, *(controls[..., i, j] for j in range(3)))
        yield y, z, heading


def world_to_head(points, pose):
    """Express world points in the head frame of ``pose``.

    Parameters
    ----------
    points : ndarray, shape (..., 2), m
        Points in the world frame F_0.
    pose : array_like, shape (3,) or (..., 3)
        Head pose(s) ``(y, z, heading)``; broadcast against ``points``.

    Returns
    -------
    ndarray, shape (..., 2), m

    Notes
    -----
    This is eq. (3) with the pose as the control: from F_0, the head moved by ``(y, z)`` and
    turned by its heading (`motion`).
    """
    return motion(points, pose)


def head_to_world(points, pose):
    """Express head-frame points of ``pose`` in the world frame (inverse of `world_to_head`).

    Parameters
    ----------
    points : ndarray, shape (..., 2), m
    pose : array_like, shape (3,) or (..., 3)

    Returns
    -------
    ndarray, shape (..., 2), m
    """
    points = np.asarray(points, dtype=float)
    pose = np.asarray(pose, dtype=float)
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    y = c * points[..., 0] - s * points[..., 1]
    z = s * points[..., 0] + c * points[..., 1]
    return np.stack([y, z], axis=-1) + pose[..., :2]


def sofa_azimuth_to_theta(azimuth_deg):
    """SOFA azimuth (degrees, counter-clockwise, 90° = left) to θ (rad, right-positive).

    Parameters
    ----------
    azimuth_deg : float or ndarray, deg

    Returns
    -------
    float or ndarray, rad, in (-π, π]
    """
    return wrap_angle(-np.deg2rad(azimuth_deg))


def theta_to_sofa_azimuth(theta):
    """θ (rad, right-positive) to SOFA azimuth in degrees in [0, 360).

    Parameters
    ----------
    theta : float or ndarray, rad

    Returns
    -------
    float or ndarray, deg
    """
    return np.mod(-np.rad2deg(theta), 360.0)


@dataclass(frozen=True)
class Rectangle:
    """A rectangle of the plane: the points ``corner + a·axes[0] + b·axes[1]``, ``0 ≤ a, b ≤ extent``.

    Parameters
    ----------
    corner : ndarray, shape (2,), m
        ``(y, z)`` in the world frame.
    axes : ndarray, shape (2, 2)
        The two edge directions (rows), orthonormal, in the world frame.
    extent : ndarray, shape (2,), m
        The edges' lengths.
    """

    corner: np.ndarray
    axes: np.ndarray
    extent: np.ndarray

    def _local(self, points) -> np.ndarray:
        return (np.asarray(points, dtype=float) - self.corner) @ np.asarray(self.axes).T

    def contains(self, points, tol: float = 1e-9):
        """Whether points ``(..., 2)`` (m, world frame) lie in the rectangle (``tol`` m)."""
        a = self._local(points)
        return np.all((a >= -tol) & (a <= np.asarray(self.extent) + tol), axis=-1)

    def reach(self, start, end) -> float:
        """The largest ``t`` in [0, 1] with ``start + t·(end - start)`` in the rectangle.

        Parameters
        ----------
        start : array_like, shape (2,), m
            In the rectangle.
        end : array_like, shape (2,), m

        Returns
        -------
        float
            1 when the whole segment lies inside.
        """
        a = self._local(start)
        d = self._local(end) - a
        t = 1.0
        for i in range(2):
            if d[i] > 0:
                t = min(t, (self.extent[i] - a[i]) / d[i])
            elif d[i] < 0:
                t = min(t, -a[i] / d[i])
        return float(np.clip(t, 0.0, 1.0))
