"""Planning on a whole mixture: the weight-averaged reward of its components."""

import dataclasses

import numpy as np

from binsim_loop.estimation.beliefs import GaussianMixtureUKF
from binsim_loop.estimation.gmukf import Mixture, mixture_from_gaussian
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.planner import plan_controls, plan_controls_mixture
from binsim_loop.planning.rewards import expected_entropy
from binsim_loop.scenario import load_scenario, shipped_scenario
from binsim_loop.simulation.build import strategy_from_scenario

# The same floating-point operations in the same order: equal to rounding.
ATOL = 1e-12
MODEL = MeasurementModel.default()
MEAN, COV = np.array([1.06, 1.06]), np.array([[0.126, 0.124], [0.124, 0.126]])


def two_ranges():
    """Two range hypotheses on one bearing, as a listen prior gives."""
    d = np.array([0.6, 0.8])
    sqrt = np.linalg.cholesky(np.array([[0.02, 0.0], [0.0, 0.01]]))
    return Mixture(np.array([0.7, 0.3]), np.stack([1.0 * d, 3.0 * d]), np.stack([sqrt, sqrt]))


def test_one_component_mixture_plans_as_the_gaussian():
    for reward in ("paper", "filter"):
        a = plan_controls(MEAN, COV, 3, MODEL, reward=reward, seed=4)
        b = plan_controls_mixture(mixture_from_gaussian(MEAN, COV), 3, MODEL, reward=reward, seed=4)
        np.testing.assert_allclose(b.controls, a.controls, atol=ATOL)
        assert abs(a.expected_entropy - b.expected_entropy) <= ATOL


def test_mixture_value_is_the_weight_averaged_reward():
    mixture = two_ranges()
    plan = plan_controls_mixture(mixture, 2, MODEL, reward="filter", seed=1)
    parts = [
        float(expected_entropy(plan.controls, m, s, MODEL, reward="filter"))
        for m, s in zip(mixture.means, mixture.sqrt_covs, strict=True)
    ]
    assert abs(plan.expected_entropy - np.dot(mixture.weights, parts)) <= ATOL
    # it is the best of what it tried, hence no worse than either component's own plan
    for m, s in zip(mixture.means, mixture.sqrt_covs, strict=True):
        own = plan_controls(m, s @ s.T, 2, MODEL, reward="filter", seed=1).controls
        value = np.dot(
            mixture.weights,
            [
                float(expected_entropy(own, mm, ss, MODEL, reward="filter"))
                for mm, ss in zip(mixture.means, mixture.sqrt_covs, strict=True)
            ],
        )
        assert plan.expected_entropy <= value + 1e-3


def test_nstep_plans_on_the_mixture_when_asked():
    """NStep hands the planner the whole mixture, or its hand-off Gaussian."""
    scenario = load_scenario(shipped_scenario("paper_fig3.toml"), ["planner.belief=mixture"])
    strategy = strategy_from_scenario(scenario)
    assert strategy.plan_on == "mixture"
    belief = GaussianMixtureUKF(two_ranges())
    on_mixture = strategy.controls(belief, np.zeros(3), 0)
    expected = plan_controls_mixture(
        two_ranges(), strategy.planner.horizon, strategy.planner.measurement, seed=0
    )
    np.testing.assert_array_equal(on_mixture.controls, expected.controls)
    handoff = dataclasses.replace(strategy, plan_on="handoff")
    on_gaussian = handoff.controls(belief, np.zeros(3), 0)
    mean, cov = belief.gaussian().mean, belief.gaussian().cov
    alone = plan_controls(mean, cov, strategy.planner.horizon, strategy.planner.measurement, seed=0)
    np.testing.assert_array_equal(on_gaussian.controls, alone.controls)
