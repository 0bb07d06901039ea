"""Walls in the planner: the projection onto disc ∩ floor, checked against a dense search and
the geometry of the scene."""

import numpy as np
import pytest

from binsim_loop.geometry import Rectangle, pose_after_control
from binsim_loop.planning.admissible import FloorInFrame, project_box_disc, project_on_floor

#: The dense search's resolution limits the comparison: 2e-3 m grid → distances within 2e-3.
GRID_TOL = 2e-3


def dense_projection(y, hi, center, radius, n=801):
    """The nearest point of a fine grid of the set (an independent reference)."""
    gy, gz = np.meshgrid(np.linspace(0, hi[0], n), np.linspace(0, hi[1], n))
    grid = np.stack([gy.ravel(), gz.ravel()], -1)
    grid = grid[np.linalg.norm(grid - center, axis=-1) <= radius]
    return grid[np.argmin(np.linalg.norm(grid - y, axis=-1))]


def test_projection_onto_box_and_disc_is_the_nearest_point():
    rng = np.random.default_rng(0)
    for _ in range(40):
        hi = rng.uniform(0.2, 1.0, 2)
        center = rng.uniform(0, 1, 2) * hi  # inside the box: the set is not empty
        radius = rng.uniform(0.05, 0.6)
        y = center + rng.normal(size=2) * 0.5
        got = project_box_disc(y, hi, center, radius)
        ref = dense_projection(y, hi, center, radius)
        assert np.all(got >= -1e-12) and np.all(got <= hi + 1e-12)
        assert np.linalg.norm(got - center) <= radius + 1e-12
        assert np.linalg.norm(got - y) <= np.linalg.norm(ref - y) + 1e-12
        assert np.linalg.norm(got - ref) < 3 * GRID_TOL


def test_inside_points_are_kept_and_batches_agree():
    hi, center = np.array([1.0, 1.0]), np.array([0.5, 0.5])
    inside = np.array([0.55, 0.45])
    np.testing.assert_array_equal(project_box_disc(inside, hi, center, 0.1), inside)
    ys = np.random.default_rng(1).normal(size=(7, 2))
    batch = project_box_disc(ys, hi, center, 0.3)
    for y, b in zip(ys, batch, strict=True):
        np.testing.assert_allclose(project_box_disc(y, hi, center, 0.3), b)


def test_without_walls_in_reach_it_is_the_disc_projection():
    floor = Rectangle(np.array([-50.0, -50.0]), np.eye(2), np.array([100.0, 100.0]))
    controls = np.random.default_rng(2).normal(size=(5, 3, 3))
    got = project_on_floor(controls, 0.1, 0.2, FloorInFrame.of(floor, np.zeros(3)))
    norm = np.linalg.norm(controls[..., :2], axis=-1, keepdims=True)
    np.testing.assert_allclose(got[..., :2], controls[..., :2] * np.minimum(1, 0.1 / norm))
    np.testing.assert_allclose(got[..., 2], np.clip(controls[..., 2], -0.2, 0.2))


def test_a_head_facing_a_near_wall_never_crosses_it():
    # floor: y in [-2, 2], z in [-2, 0.3] in the world; the head at the origin faces +z (the
    # wall 0.3 m ahead), heading turned by 30° to the right, at pose (0.1, 0, 30°)
    floor = Rectangle(np.array([-2.0, -2.0]), np.eye(2), np.array([4.0, 2.3]))
    pose = np.array([0.1, 0.0, np.deg2rad(30)])
    frame = FloorInFrame.of(floor, pose)
    forward = np.tile([0.0, 0.1, np.deg2rad(-10)], (6, 1))  # straight at the wall, 6 steps
    plan = project_on_floor(forward, 0.1, np.deg2rad(15), frame)
    p = pose
    for u in plan:
        assert np.hypot(u[0], u[1]) <= 0.1 + 1e-12
        p = pose_after_control(p, u)
        assert floor.contains(p[:2], tol=1e-9)
    assert p[1] == pytest.approx(0.3, abs=1e-9)  # it walks up to the wall, along it after
