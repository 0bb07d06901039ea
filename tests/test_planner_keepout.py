"""The head keeps its distance from the believed source: the projection onto a step's set minus
a disc, against a dense search; plans and runs against the geometry of the scene."""

import numpy as np
import pytest

from binsim_loop.geometry import Rectangle, pose_after_control
from binsim_loop.planning.admissible import (
    FloorInFrame,
    KeepOut,
    avoid_disc,
    project_box_disc,
    project_on_floor,
)
from binsim_loop.planning.planner import ControlLimits, plan_controls

GRID_TOL = 2e-3  # the dense search's grid step, m


def dense_projection(y, step_center, r, keep_center, rho, hi=None, n=501):
    """The nearest point of a fine grid of (disc ∩ box) ∖ keep-out (an independent reference)."""
    lo = step_center - r if hi is None else np.zeros(2)
    top = step_center + r if hi is None else hi
    gy, gz = np.meshgrid(np.linspace(lo[0], top[0], n), np.linspace(lo[1], top[1], n))
    grid = np.stack([gy.ravel(), gz.ravel()], -1)
    keep = np.linalg.norm(grid - step_center, axis=-1) <= r
    keep &= np.linalg.norm(grid - keep_center, axis=-1) >= rho
    grid = grid[keep]
    if len(grid) == 0:
        return None
    return grid[np.argmin(np.linalg.norm(grid - y, axis=-1))]


@pytest.mark.parametrize("with_box", [False, True])
def test_projection_outside_a_disc_is_the_nearest_point(with_box):
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(60):
        hi = rng.uniform(0.3, 1.0, 2) if with_box else None
        step_center = rng.uniform(0.1, 0.9, 2) * (hi if with_box else 1.0)
        r = rng.uniform(0.1, 0.3)
        keep_center = step_center + rng.normal(size=2) * 0.2
        rho = rng.uniform(0.05, 0.3)
        y = step_center + rng.normal(size=2) * 0.3
        ref = dense_projection(y, step_center, r, keep_center, rho, hi)
        if ref is None:  # the step's whole set inside the keep-out: checked below
            continue
        nearest = (
            project_box_disc(y, hi, step_center, r)
            if with_box
            else step_center + (y - step_center) * min(1, r / np.linalg.norm(y - step_center))
        )
        got = avoid_disc(y, nearest, (keep_center, rho), (step_center, r), hi)
        assert np.linalg.norm(got - step_center) <= r + 1e-9
        assert np.linalg.norm(got - keep_center) >= rho - 1e-9
        if with_box:
            assert np.all(got >= -1e-9) and np.all(got <= hi + 1e-9)
        assert np.linalg.norm(got - y) <= np.linalg.norm(ref - y) + 1e-9
        assert np.linalg.norm(got - y) >= np.linalg.norm(ref - y) - 2 * GRID_TOL
        checked += 1
    assert checked > 30


def test_a_step_set_inside_the_disc_backs_off_as_far_as_it_can():
    got = avoid_disc(
        np.array([0.0, 0.05]), np.array([0.0, 0.05]), (np.array([0.0, 0.2]), 1.0),
        (np.zeros(2), 0.1),
    )  # fmt: skip
    np.testing.assert_allclose(got, [0.0, -0.1], atol=1e-12)


def test_plans_keep_the_head_out_and_are_unchanged_where_it_does_not_bind():
    mean, cov = np.array([0.0, 0.6]), np.diag([0.04, 0.01])  # the source 0.6 m ahead
    free = plan_controls(mean, cov, 7, seed=1).controls
    kept = plan_controls(
        mean, cov, 7, seed=1, limits=ControlLimits(keep_out=KeepOut(mean, 0.5))
    ).controls
    far = plan_controls(
        mean, cov, 7, seed=1, limits=ControlLimits(keep_out=KeepOut(mean, 0.05))
    ).controls

    def closest(controls):
        pose, d = np.zeros(3), []
        for u in controls:
            pose = pose_after_control(pose, u)
            d.append(np.linalg.norm(pose[:2] - mean))
        return min(d)

    assert closest(free) < 0.5  # the free plan walks into the disc ...
    assert closest(kept) >= 0.5 - 1e-9  # ... the kept one does not
    if closest(free) > 0.05:
        np.testing.assert_array_equal(far, free)  # not binding: bit for bit the plane's


def test_walls_and_keep_out_together():
    # floor y in [-2, 2], z in [-2, 0.3]: a wall 0.3 m ahead; the source believed 0.25 m to the left
    floor = Rectangle(np.array([-2.0, -2.0]), np.eye(2), np.array([4.0, 2.3]))
    frame = FloorInFrame.of(floor, np.zeros(3))
    keep = KeepOut(np.array([0.25, 0.2]), 0.2)
    moves = np.tile([0.1, 0.1, 0.0], (6, 1))  # up and to the left: into the wall and the disc
    plan = project_on_floor(moves, 0.1, np.deg2rad(15), frame, keep)
    pose = np.zeros(3)
    for u in plan:
        assert np.hypot(u[0], u[1]) <= 0.1 + 1e-12
        pose = pose_after_control(pose, u)
        assert floor.contains(pose[:2], tol=1e-9)
        assert np.linalg.norm(pose[:2] - keep.center) >= keep.radius - 1e-9


@pytest.mark.parametrize("distance", [0.0, 0.6])
def test_a_run_keeps_its_distance_from_the_estimate(distance):
    from binsim_loop.scenario import load_scenario, shipped_scenario
    from binsim_loop.simulation.scene import run_scenario

    scenario = load_scenario(
        shipped_scenario("paper_fig2.toml"),
        ["run.measurement=model", "run.steps=40", f"planner.min_source_distance_m={distance}"],
    )
    record = run_scenario(scenario).record
    head, estimate = record.pose[:, :2], record.estimate_world
    gaps = np.linalg.norm(
        head[1:] - estimate[:-1], axis=-1
    )  # each step from the belief it planned on
    if distance == 0:
        assert gaps.min() < 0.3  # left alone, the head walks up to the source
    else:
        assert gaps.min() >= distance - 1e-6
