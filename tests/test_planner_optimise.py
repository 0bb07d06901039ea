"""The optimiser returns admissible plans, never worse than standing still, near the best."""

import numpy as np
import pytest

from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.gaussian import Gaussian
from binsim_loop.planning import (
    ControlLimits,
    MeasurementModel,
    OptimiserSettings,
    Planner,
    admissible,
    expected_entropy,
    plan_controls,
    random_admissible_controls,
)
from binsim_loop.planning.optimiser import screen

ADMISSIBLE_TOL = 1e-9
# requirement: within 0.005 nats of the best of a dense random search
SEARCH_TOL_NATS = 0.005
N_SEARCH = 20_000
R_MAX, PHI_MAX, ITD_NOISE_S = 0.1, np.deg2rad(15.0), 30e-6
MODEL = MeasurementModel.from_noise_std(ItdModel.woodworth(), ITD_NOISE_S)
LIMITS = ControlLimits(R_MAX, PHI_MAX)

PRIORS = [
    (np.array([1.06, 1.06]), np.array([[0.126, 0.124], [0.124, 0.126]])),  # the paper's
    (np.array([-1.5, 0.1]), np.array([[0.05, 0.0], [0.0, 0.02]])),  # lateral right
    (np.array([0.3, 2.0]), np.array([[0.01, 0.0], [0.0, 0.2]])),  # in front, range unknown
]


@pytest.mark.parametrize("prior", range(len(PRIORS)))
@pytest.mark.parametrize("horizon", [1, 2, 3, 5])
def test_plan_is_admissible_and_never_worse_than_zero(horizon, prior):
    mean, cov = PRIORS[prior]
    plan = plan_controls(mean, cov, horizon, MODEL, LIMITS)
    assert plan.controls.shape == (horizon, 3)
    assert admissible(plan.controls, R_MAX, PHI_MAX, ADMISSIBLE_TOL)
    sqrt_cov = np.linalg.cholesky(cov)
    j = expected_entropy(plan.controls, mean, sqrt_cov, MODEL)
    j0 = expected_entropy(np.zeros((horizon, 3)), mean, sqrt_cov, MODEL)
    assert abs(j - plan.expected_entropy) < 1e-9
    assert j <= j0
    assert plan.entropy == pytest.approx(0.5 * np.log((2 * np.pi * np.e) ** 2 * np.linalg.det(cov)))


@pytest.mark.parametrize("prior", range(len(PRIORS)))
@pytest.mark.parametrize("horizon", [1, 2])
def test_plan_is_close_to_dense_random_search(horizon, prior):
    mean, cov = PRIORS[prior]
    rng = np.random.default_rng(555 + 10 * horizon + prior)
    candidates = random_admissible_controls(rng, (N_SEARCH, horizon), R_MAX, PHI_MAX)
    best = float(np.min(expected_entropy(candidates, mean, np.linalg.cholesky(cov), MODEL)))
    plan = plan_controls(mean, cov, horizon, MODEL, LIMITS)
    assert plan.expected_entropy <= best + SEARCH_TOL_NATS, (plan.expected_entropy, best)


@pytest.mark.parametrize("horizon", [1, 3])
def test_warm_start_is_never_lost(horizon):
    # the closed loop passes the previous plan shifted by one step: the result is at least as
    # good as that sequence (it is always one of the starts and J only decreases along a run)
    mean, cov = PRIORS[0]
    warm = random_admissible_controls(np.random.default_rng(3), (horizon,), R_MAX, PHI_MAX)
    j_warm = float(expected_entropy(warm, mean, np.linalg.cholesky(cov), MODEL))
    plan = plan_controls(
        mean,
        cov,
        horizon,
        MODEL,
        LIMITS,
        initial_controls=warm,
        settings=OptimiserSettings(n_starts=0),
    )
    assert plan.expected_entropy <= j_warm
    assert admissible(plan.controls, R_MAX, PHI_MAX, ADMISSIBLE_TOL)


LATERAL_PRIORS = [
    (np.array([-1.5, 0.1]), np.array([[0.05, 0.0], [0.0, 0.02]])),
    (np.array([1.2, -0.2]), np.array([[0.08, 0.01], [0.01, 0.03]])),
    (np.array([-0.8, -0.5]), np.array([[0.02, 0.0], [0.0, 0.05]])),
]


@pytest.mark.parametrize("prior", range(len(LATERAL_PRIORS)))
def test_n2_near_random_search_on_lateral_beliefs_for_any_seed(prior):
    """Regression: with a 512-sequence screen, 9 of 48 (prior, seed) pairs missed the 20 000-
    sample search by up to 0.07 nats (sigma points crossing the Woodworth kink crease J_N)."""
    mean, cov = LATERAL_PRIORS[prior]
    rng = np.random.default_rng(7)
    candidates = random_admissible_controls(rng, (N_SEARCH, 2), R_MAX, PHI_MAX)
    best = float(np.min(expected_entropy(candidates, mean, np.linalg.cholesky(cov), MODEL)))
    for seed in range(4):
        plan = plan_controls(mean, cov, 2, MODEL, LIMITS, seed=seed)
        assert plan.expected_entropy <= best + SEARCH_TOL_NATS, (seed, plan.expected_entropy, best)
        assert admissible(plan.controls, R_MAX, PHI_MAX, ADMISSIBLE_TOL)


@pytest.mark.parametrize("horizon", [1, 3])
@pytest.mark.parametrize("warm", [False, True])
def test_screen_with_gradients_gives_the_same_starts(horizon, warm):
    # up to N = 3 the screen's pass also gives the starts' gradients (`SCREEN_GRADIENT_MAX_N`):
    # the same starts as the value-only screen, in the same order (a warm start first), with
    # the values and gradients of the objective at them
    mean, cov = PRIORS[1]
    planner = Planner(horizon=horizon, limits=LIMITS, measurement=MODEL)
    objective = planner.objective(Gaussian(mean, cov))
    pool = np.concatenate(
        [
            np.zeros((1, horizon, 3)),
            random_admissible_controls(np.random.default_rng(5), (64, horizon), R_MAX, PHI_MAX),
        ]
    )
    extra = None
    if warm:
        extra = random_admissible_controls(np.random.default_rng(2), (horizon,), R_MAX, PHI_MAX)
    plain = screen(pool, 3, objective, extra=extra)
    fused = screen(pool, 3, objective, objective.with_gradient, extra)
    assert plain.at_starts is None and np.array_equal(fused.starts, plain.starts)
    assert fused.pool_values[0] == plain.pool_values[0]  # the zero sequence: "do nothing"
    if warm:
        assert np.array_equal(fused.starts[0], extra)
    j, g = fused.at_starts
    j_ref, g_ref = objective.with_gradient(plain.starts)
    assert np.allclose(j, j_ref, rtol=1e-12, atol=0)
    assert np.allclose(g, g_ref, rtol=0, atol=1e-9 * np.abs(g_ref).max())
