"""The frozen `Planner`: the same plans as the functions it replaces, from any belief it takes.

Every comparison here is exact (``array_equal``, ``==``): `Planner.plan` and `plan_controls` run
the same operations in the same order, so a difference of one rounding is a change of result.
"""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from binsim_loop import Gaussian, Planner
from binsim_loop.geometry import Rectangle, pose_after_control, world_to_head
from binsim_loop.planning import (
    ControlLimits,
    FloorInFrame,
    Goal,
    KeepOut,
    MeasurementModel,
    OptimiserSettings,
    expected_entropy,
    plan_controls,
    plan_controls_mixture,
)

MEAN = np.array([1.0, 1.2])
COV = np.array([[0.1, 0.02], [0.02, 0.1]])
MODEL = MeasurementModel.default()


def same_plan(a, b):
    """Whether two plans agree in every number but the time taken."""
    return (
        np.array_equal(a.controls, b.controls)
        and np.array_equal(a.gradient, b.gradient)
        and a.expected_entropy == b.expected_entropy
        and a.entropy == b.entropy
        and a.iterations == b.iterations
        and a.goal_cost == b.goal_cost
        and (a.value_evaluations, a.gradient_evaluations)
        == (b.value_evaluations, b.gradient_evaluations)
    )


@pytest.mark.parametrize("reward", ["paper", "filter"])
@pytest.mark.parametrize("horizon", [1, 2, 3])
def test_a_gaussian_plans_as_plan_controls(horizon, reward):
    planner = Planner(reward=reward, horizon=horizon, measurement=MODEL)
    own = planner.plan(Gaussian(MEAN, COV), rng=5)
    assert same_plan(own, plan_controls(MEAN, COV, horizon, MODEL, reward=reward, seed=5))
    assert own.reward == reward


def test_a_generator_gives_the_seed_the_loop_draws_from_it():
    planner = Planner(horizon=3)
    rng = np.random.default_rng(11)
    own = planner.plan(Gaussian(MEAN, COV), rng=rng)
    twin = np.random.default_rng(11)
    seed = int(twin.integers(2**31))
    assert same_plan(own, plan_controls(MEAN, COV, 3, seed=seed))
    assert rng.integers(2**31) == twin.integers(2**31)  # one draw, no more


def test_no_rng_is_the_seed_zero():
    planner = Planner(horizon=2)
    assert same_plan(planner.plan(Gaussian(MEAN, COV)), plan_controls(MEAN, COV, 2, seed=0))


def test_a_one_component_mixture_plans_exactly_as_its_gaussian():
    # the mixture carries the Cholesky factor the Gaussian's covariance gives; any weight
    sqrt_cov = np.linalg.cholesky(COV)
    mixture = SimpleNamespace(weights=np.array([2.5]), means=MEAN[None], sqrt_covs=sqrt_cov[None])
    for reward in ("paper", "filter"):
        planner = Planner(reward=reward, horizon=3)
        a = planner.plan(Gaussian(MEAN, COV), rng=4)
        b = planner.plan(mixture, rng=4)
        assert same_plan(a, b)


def test_a_mixture_plans_as_plan_controls_mixture():
    sqrt = np.linalg.cholesky(np.array([[0.02, 0.0], [0.0, 0.01]]))
    d = np.array([0.6, 0.8])
    mixture = SimpleNamespace(
        weights=np.array([0.7, 0.3]),
        means=np.stack([1.0 * d, 3.0 * d]),
        sqrt_covs=np.stack([sqrt, sqrt]),
    )
    planner = Planner(reward="filter", horizon=2)
    assert same_plan(
        planner.plan(mixture, rng=1), plan_controls_mixture(mixture, 2, reward="filter", seed=1)
    )


def test_a_warm_start_is_that_of_plan_controls():
    warm = np.array([[0.05, 0.05, 0.1], [0.0, 0.1, -0.2], [0.02, 0.0, 0.0]])
    settings = OptimiserSettings(n_starts=1)
    own = Planner(horizon=3, optimiser=settings).plan(Gaussian(MEAN, COV), warm=warm, rng=2)
    ref = plan_controls(MEAN, COV, 3, settings=settings, initial_controls=warm, seed=2)
    assert same_plan(own, ref)
    j_warm = float(expected_entropy(warm, MEAN, np.linalg.cholesky(COV), MODEL))
    assert own.expected_entropy <= j_warm


def test_floor_and_goal_are_seen_from_the_pose_as_the_loop_sees_them():
    # a floor and a goal in the world frame, the head off the origin and turned, a keep-out
    # disc around the belief's mean (head frame): both sets cut into the plan of the plane
    floor = Rectangle(np.array([-0.6, -0.5]), np.eye(2), np.array([1.5, 1.05]))
    pose = np.array([0.3, 0.4, np.deg2rad(20.0)])
    goal_world = np.array([0.8, 0.6])
    keep_out = KeepOut(MEAN, 1.45)
    limits = ControlLimits(floor=floor, keep_out=keep_out)
    planner = Planner(horizon=3, limits=limits, goal=Goal(goal_world, 1.0))
    own = planner.plan(Gaussian(MEAN, COV), pose=pose, rng=3)
    # the head-frame limits and goal the closed loop builds for plan_controls at that pose
    seen = ControlLimits(limits.r_max, limits.phi_max, FloorInFrame.of(floor, pose), keep_out)
    goal = Goal(world_to_head(goal_world, pose), 1.0)
    assert same_plan(own, plan_controls(MEAN, COV, 3, limits=seen, goal=goal, seed=3))
    free = dataclasses.replace(planner, limits=ControlLimits()).plan(
        Gaussian(MEAN, COV), pose=pose, rng=3
    )
    assert not np.allclose(own.controls, free.controls, atol=1e-3)
    # the plan keeps the head on the floor (in the world) and out of the disc (in F_k)
    head, positions = pose, []
    for u in own.controls:
        head = pose_after_control(head, u)
        positions.append(world_to_head(head[:2], pose))
        assert floor.contains(head[:2], tol=1e-9)
    assert np.all(np.linalg.norm(np.array(positions) - MEAN, axis=-1) >= 1.45 - 1e-9)


def test_the_objective_is_the_cost_plan_minimises():
    planner = Planner(horizon=3, goal=Goal(np.array([0.3, 0.2]), 0.5))
    belief = Gaussian(MEAN, COV)
    plan = planner.plan(belief, rng=6)
    cost = planner.objective(belief)
    assert float(cost(plan.controls)) == pytest.approx(
        plan.expected_entropy + plan.goal_cost, abs=1e-12
    )
    reward = float(expected_entropy(plan.controls, MEAN, np.linalg.cholesky(COV), MODEL))
    assert plan.expected_entropy == pytest.approx(reward, abs=1e-9)


def test_a_planner_is_frozen_and_checks_what_it_is_given():
    planner = Planner()
    with pytest.raises(dataclasses.FrozenInstanceError):
        planner.horizon = 5  # type: ignore[misc]
    with pytest.raises(ValueError, match="horizon must be >= 1"):
        Planner(horizon=0)
    with pytest.raises(ValueError, match="reward must be one of"):
        Planner(reward="entropy")
    with pytest.raises(TypeError, match="belief must be a Gaussian"):
        planner.plan(np.array([1.0, 1.0]))


def test_gaussian_checks_its_shapes_and_keeps_its_own_copy():
    mean = np.array([1.0, 2.0])
    belief = Gaussian(mean, np.eye(2))
    mean[0] = 5.0
    assert belief.mean[0] == 1.0 and not belief.mean.flags.writeable
    with pytest.raises(ValueError, match=r"mean must have shape \(2,\)"):
        Gaussian([1.0, 2.0, 3.0], np.eye(2))
    with pytest.raises(ValueError, match=r"cov must have shape \(2, 2\)"):
        Gaussian([1.0, 2.0], np.eye(3))
