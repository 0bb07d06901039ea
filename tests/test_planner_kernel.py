"""The float kernel with its adjoint gradient equals the dual-number reference and finite differences."""

import warnings

import numpy as np
import pytest

from binsim_loop import dual
from binsim_loop.cues.itd_model import ItdModel, fit_sine_series, woodworth_itd
from binsim_loop.estimation.ukf import DEFAULT_PARAMS, UnscentedParams
from binsim_loop.planning.kernel import kernel_value, kernel_value_and_gradient, supports
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.planner import (
    OptimiserSettings,
    plan_controls,
    random_admissible_controls,
)
from binsim_loop.planning.rewards import (
    expected_entropy,
    filter_expected_entropy,
    paper_expected_entropy,
    value_and_gradient,
)

# The kernel runs the same float operations as the reference in another order: values agree to
# rounding (1e-12 relative, with margin), gradients to 1e-9 of the gradient's norm (the adjoint
# and forward modes accumulate rounding differently; measured ~1e-13).
RTOL_VALUE = 1e-12
RTOL_GRADIENT = 1e-9
# Central differences of step H on controls ~0.1: truncation ~H² and rounding ~1e-15/H, as in
# test_planner_gradient.py.
H = 1e-6
RTOL_FD = 1e-6
R = (30e-6) ** 2
THETA_GRID = np.deg2rad(np.arange(-180.0, 180.0, 5.0))
SINE = ItdModel.sine(fit_sine_series(THETA_GRID, woodworth_itd(THETA_GRID, 0.1)))


def _custom(theta):
    # a model the kernel knows only through its function: a smooth odd series, generic
    xp = dual.array_namespace(theta)
    return 6e-4 * xp.sin(theta) + 5e-5 * xp.sin(3.0 * theta)


CUSTOM = ItdModel("custom", _custom)
MODELS = [ItdModel.woodworth(), SINE, CUSTOM]
MODEL_IDS = ["woodworth", "sine", "custom"]


def random_prior(rng):
    rho = rng.uniform(1.0, 3.0)
    bearing = rng.uniform(-np.pi, np.pi)
    mean = rho * np.array([-np.sin(bearing), np.cos(bearing)])
    a = rng.normal(size=(2, 2)) * rng.uniform(0.05, 0.3)
    return mean, np.linalg.cholesky(a @ a.T + 1e-3 * np.eye(2))


@pytest.mark.parametrize("model", MODELS, ids=MODEL_IDS)
@pytest.mark.parametrize("reward", ["paper", "filter"])
@pytest.mark.parametrize("horizon", [1, 2, 3, 5, 7])
def test_kernel_matches_the_dual_reference(horizon, reward, model):
    rng = np.random.default_rng(100 * horizon + len(reward))
    measurement = MeasurementModel(model, R)
    for _ in range(5):
        mean, sqrt_cov = random_prior(rng)
        u = random_admissible_controls(rng, (4, horizon), 0.1, np.deg2rad(15.0))
        j_ref, g_ref = value_and_gradient(u, mean, sqrt_cov, measurement, reward=reward)
        j, g = kernel_value_and_gradient(u, mean, sqrt_cov, measurement, DEFAULT_PARAMS, reward)
        j_only = kernel_value(u, mean, sqrt_cov, measurement, DEFAULT_PARAMS, reward)
        assert np.allclose(j, j_ref, rtol=RTOL_VALUE, atol=0)
        assert np.array_equal(j, j_only)
        scale = np.linalg.norm(g_ref, axis=(-2, -1), keepdims=True)
        assert np.max(np.abs(g - g_ref) / scale) <= RTOL_GRADIENT


@pytest.mark.parametrize("reward", ["paper", "filter"])
@pytest.mark.parametrize("horizon", [1, 2, 4])
def test_kernel_gradient_matches_finite_differences(horizon, reward):
    rng = np.random.default_rng(7100 + horizon)
    measurement = MeasurementModel(ItdModel.woodworth(), R)
    worst = 0.0
    for _ in range(20):
        mean, sqrt_cov = random_prior(rng)
        u = random_admissible_controls(rng, (horizon,), 0.1, np.deg2rad(15.0))
        _, grad = kernel_value_and_gradient(u, mean, sqrt_cov, measurement, DEFAULT_PARAMS, reward)
        eye = np.eye(3 * horizon).reshape(3 * horizon, horizon, 3)
        j = kernel_value(
            np.concatenate([u + H * eye, u - H * eye]),
            mean,
            sqrt_cov,
            measurement,
            DEFAULT_PARAMS,
            reward,
        )
        fd = ((j[: 3 * horizon] - j[3 * horizon :]) / (2 * H)).reshape(horizon, 3)
        worst = max(worst, np.linalg.norm(grad - fd) / np.linalg.norm(fd))
    assert worst <= RTOL_FD


def test_kernel_with_other_sigma_point_parameters():
    # α ≠ 1 gives the centre sigma point a non-zero mean weight: every term is evaluated
    params = UnscentedParams(alpha=0.8, beta=2.0, kappa=1.0)
    measurement = MeasurementModel(ItdModel.woodworth(), R)
    rng = np.random.default_rng(3)
    mean, sqrt_cov = random_prior(rng)
    u = random_admissible_controls(rng, (3, 4), 0.1, np.deg2rad(15.0))
    for reward in ("paper", "filter"):
        j_ref, g_ref = value_and_gradient(u, mean, sqrt_cov, measurement, params, reward)
        j, g = kernel_value_and_gradient(u, mean, sqrt_cov, measurement, params, reward)
        assert np.allclose(j, j_ref, rtol=RTOL_VALUE, atol=0)
        assert np.max(np.abs(g - g_ref)) <= RTOL_GRADIENT * np.max(np.abs(g_ref))


def test_kernel_is_finite_at_the_woodworth_kink():
    # a sigma point exactly on θ = 90° (z = 0: the kernel's arctan(-y/|z|) must not divide by
    # zero): the value is the reference's, the slope there too (a subgradient), no warning
    mean, sqrt_cov = np.array([-2.0, 0.0]), np.diag([0.1, 0.2])
    measurement = MeasurementModel(ItdModel.woodworth(), R)
    for reward in ("paper", "filter"):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            j, g = kernel_value_and_gradient(
                np.zeros((3, 3)), mean, sqrt_cov, measurement, DEFAULT_PARAMS, reward
            )
        j_ref, g_ref = value_and_gradient(
            np.zeros((3, 3)), mean, sqrt_cov, measurement, reward=reward
        )
        assert np.isfinite(j) and np.all(np.isfinite(g))
        assert np.allclose(j, j_ref, rtol=RTOL_VALUE, atol=0)
        assert np.allclose(g, g_ref, rtol=0, atol=RTOL_GRADIENT * np.abs(g_ref).max())


def test_kernel_names_the_rewards_it_computes():
    assert supports("paper") == "paper" and supports(filter_expected_entropy) == "filter"
    assert supports(paper_expected_entropy) == "paper"
    assert supports(lambda *a: expected_entropy(*a)) is None


@pytest.mark.parametrize("reward", ["paper", "filter"])
def test_plans_on_the_kernel_equal_plans_on_the_duals(reward):
    # the same optimiser on both: the same plan up to rounding differences that the
    # optimiser's comparisons may amplify only when two candidates tie (not in these priors)
    measurement = MeasurementModel(ItdModel.woodworth(), R)
    rng = np.random.default_rng(11)
    for horizon in (1, 3):
        mean, sqrt_cov = random_prior(rng)
        cov = sqrt_cov @ sqrt_cov.T
        fast = plan_controls(mean, cov, horizon, measurement, reward=reward, seed=4)
        ref = plan_controls(
            mean,
            cov,
            horizon,
            measurement,
            reward=reward,
            seed=4,
            settings=OptimiserSettings(fast_kernel=False),
        )
        assert abs(fast.expected_entropy - ref.expected_entropy) <= 1e-6
