"""planner.reward = "bayes": the expected entropy of the exact posterior after N steps."""

import numpy as np
import pytest
from scipy.special import logsumexp

from binsim_loop import Gaussian, load_scenario, run_scenario, shipped_scenario
from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.estimation import GridBelief, ItdMeasurement
from binsim_loop.geometry import pose_after_control, world_to_head
from binsim_loop.planning import MeasurementModel, Planner
from binsim_loop.planning.bayes import (
    bayes_draws,
    bayes_expected_entropy,
    bayes_grid,
    grid_points,
)
from binsim_loop.planning.rewards import value_and_gradient

MODEL = ItdModel.woodworth(0.0875, 343.0)
MEASUREMENT = MeasurementModel.from_noise_std(MODEL, 30e-6)
MEAN = np.array([1.06, 1.06])
COV = np.array([[0.126, 0.124], [0.124, 0.126]])
SQRT_COV = np.linalg.cholesky(COV)


def sequence(horizon, seed):
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.uniform(-0.07, 0.07, (horizon, 2)), rng.uniform(-0.25, 0.25, horizon)]
    )


def independent_rule(controls, mean, sqrt_cov, model, r):
    """The same rule (grid, draws), draw by draw: poses, then the posterior on the grid."""
    horizon = len(controls)
    grid, log_prior, cell_area, axes, sd = bayes_grid(mean, sqrt_cov, grid_points(horizon))
    source, noise = bayes_draws(horizon)
    poses, pose = [], np.zeros(3)
    for u in controls:
        pose = pose_after_control(pose, u)
        poses.append(pose)
    entropies = []
    for xi, eta in zip(source, noise, strict=True):
        truth = mean + axes @ (xi * sd)
        log_post = log_prior.copy()
        for k, pose in enumerate(poses):
            z = float(model.of_position(world_to_head(truth, pose))) + np.sqrt(r) * eta[k]
            log_post -= (z - model.of_position(world_to_head(grid, pose))) ** 2 / (2 * r)
        log_p = log_post - logsumexp(log_post)
        entropies.append(-np.sum(np.exp(log_p) * log_p) + np.log(cell_area))
    return float(np.mean(entropies))


@pytest.mark.parametrize("horizon", [1, 2, 7])
def test_bayes_reward_is_its_rule_evaluated_draw_by_draw(horizon):
    u = sequence(horizon, horizon)
    got = bayes_expected_entropy(u, MEAN, SQRT_COV, MEASUREMENT)
    want = independent_rule(u, MEAN, SQRT_COV, MODEL, MEASUREMENT.noise_variance_s2)
    assert abs(got - want) < 1e-6


@pytest.mark.parametrize("horizon", [1, 2, 7])
def test_bayes_gradient_matches_central_differences(horizon):
    u = sequence(horizon, 10 + horizon)
    batch = np.stack([u, sequence(horizon, 20 + horizon)])
    values, grads = value_and_gradient(batch, MEAN, SQRT_COV, MEASUREMENT, reward="bayes")
    assert np.allclose(
        values, [bayes_expected_entropy(b, MEAN, SQRT_COV, MEASUREMENT) for b in batch]
    )
    step = 1e-6
    for b in range(2):
        fd = np.zeros_like(u)
        for i in np.ndindex(u.shape):
            plus, minus = batch[b].copy(), batch[b].copy()
            plus[i] += step
            minus[i] -= step
            fd[i] = (
                bayes_expected_entropy(plus, MEAN, SQRT_COV, MEASUREMENT)
                - bayes_expected_entropy(minus, MEAN, SQRT_COV, MEASUREMENT)
            ) / (2 * step)
        np.testing.assert_allclose(grads[b], fd, atol=1e-4)


def test_bayes_reward_is_the_entropy_exact_bayes_reaches_on_average():
    """Monte Carlo: the grid belief's entropy after the same two steps, over truths drawn
    from the prior and noisy ITDs, averages to J_2 (the rule's 64 draws against 400)."""
    u = np.array([[0.08, 0.05, 0.15], [0.09, 0.02, 0.12]])
    want = bayes_expected_entropy(u, MEAN, SQRT_COV, MEASUREMENT)
    r = MEASUREMENT.noise_variance_s2
    rng = np.random.default_rng(7)
    reached = []
    for _ in range(400):
        truth = rng.multivariate_normal(MEAN, COV)
        belief, pose = GridBelief.from_gaussian(MEAN, COV, q_std_m=0.0), np.zeros(3)
        for step in u:
            pose = pose_after_control(pose, step)
            z = float(MODEL.of_position(world_to_head(truth, pose))) + np.sqrt(r) * rng.normal()
            belief = belief.predict(step).update(ItdMeasurement(z, MODEL.of_position, r))
        reached.append(belief.entropy)
    ci = 2.6 * np.std(reached) / np.sqrt(len(reached))
    assert abs(np.mean(reached) - want) < ci + 0.03  # + the rule's own quadrature error


def test_the_planner_plans_with_the_bayes_reward():
    plan = Planner(horizon=1, reward="bayes", measurement=MEASUREMENT).plan(
        Gaussian(MEAN, COV), rng=1
    )
    still = bayes_expected_entropy(np.zeros((1, 3)), MEAN, SQRT_COV, MEASUREMENT)
    assert plan.expected_entropy < still - 0.05  # moving beats staying put
    assert plan.expected_entropy == pytest.approx(
        bayes_expected_entropy(plan.controls, MEAN, SQRT_COV, MEASUREMENT), abs=1e-12
    )


def test_a_run_plans_with_the_bayes_reward():
    scenario = load_scenario(
        shipped_scenario("paper_fig3.toml"),
        ["planner.reward=bayes", "planner.horizon=1", "run.steps=2", "filter.kind=grid"],
    )
    record = run_scenario(scenario).record
    assert record.belief == "grid" and np.isfinite(record.expected_entropy[:-1]).all()
