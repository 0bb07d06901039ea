"""The goal term of the planner: the head's position after a plan, its smoothed distance to the
goal, and the gradient through dual numbers against central differences."""

import numpy as np
import pytest

from binsim_loop import dual
from binsim_loop.geometry import pose_after_control
from binsim_loop.planning.goal import GOAL_SMOOTHING_M, Goal, goal_cost, head_position_after

#: Central differences with h = 1e-6 are good to about 1e-8 here.
FD_TOL = 1e-7


def test_position_after_a_plan_follows_the_poses():
    rng = np.random.default_rng(0)
    controls = rng.normal(size=(4, 5, 3)) * [0.1, 0.1, 0.3]
    got = head_position_after(controls)
    for plan, p in zip(controls, got, strict=True):
        pose = np.zeros(3)
        for u in plan:
            pose = pose_after_control(pose, u)
        np.testing.assert_allclose(p, pose[:2], atol=1e-14)


def test_goal_cost_is_the_smoothed_distance():
    goal = Goal(np.array([0.3, 0.4]), weight=2.0)
    assert goal_cost(np.zeros((1, 3)), goal) == pytest.approx(
        2.0 * (np.hypot(0.5, GOAL_SMOOTHING_M) - GOAL_SMOOTHING_M)
    )
    at_goal = np.array([[0.0, 0.5, -np.arctan2(0.3, 0.4)]])  # 0.5 m along z: not the goal
    assert goal_cost(at_goal, goal) > 0
    # within ε of the distance everywhere
    d = np.linspace(0, 2, 50)
    smooth = np.sqrt(d**2 + GOAL_SMOOTHING_M**2) - GOAL_SMOOTHING_M
    assert np.all(np.abs(smooth - d) <= GOAL_SMOOTHING_M)


def test_gradient_through_duals_matches_central_differences():
    rng = np.random.default_rng(1)
    goal = Goal(np.array([-0.4, 1.2]), weight=1.5)
    for _ in range(10):
        u = rng.normal(size=(3, 3)) * [0.1, 0.1, 0.3]
        grad = dual.derivative(goal_cost(dual.seed(u), goal)).reshape(u.shape)
        fd = np.zeros_like(u)
        for idx in np.ndindex(u.shape):
            e = np.zeros_like(u)
            e[idx] = 1e-6
            fd[idx] = (goal_cost(u + e, goal) - goal_cost(u - e, goal)) / 2e-6
        np.testing.assert_allclose(grad, fd, atol=FD_TOL)
