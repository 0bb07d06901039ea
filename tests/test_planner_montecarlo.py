"""J_N predicts the Monte Carlo mean of the srUKF posterior entropy after N steps."""

import numpy as np
import pytest

from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.estimation.ukf import entropy, predict, simulate_measurement, update
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.planner import expected_entropy, plan_controls, random_admissible_controls

N_RUNS = 2000
# Requirement of the issue. The Monte Carlo standard error of the mean entropy is ≈ 0.005
# nats here, so 0.06 measures the sigma-point approximation of eq. (8), not the noise.
TOL_NATS = 0.06
ITD_NOISE_S = 30e-6
PHI_MAX = np.deg2rad(15.0)
MEASUREMENT = MeasurementModel.from_noise_std(ItdModel.woodworth(), ITD_NOISE_S)

# priors whose spread (largest standard deviation) is at most 15 % of the range
PRIORS = {
    "front-left": (np.array([1.2, 1.6]), np.array([[0.05, 0.035], [0.035, 0.04]])),
    "lateral-right": (np.array([-1.8, 0.3]), np.array([[0.06, 0.0], [0.0, 0.01]])),
    "behind": (np.array([0.5, -2.5]), np.array([[0.02, 0.01], [0.01, 0.09]])),
}


def monte_carlo_entropy(controls, mean, cov, model, rng):
    r = ITD_NOISE_S**2
    x_true = rng.multivariate_normal(mean, cov, size=N_RUNS)
    m = np.broadcast_to(mean, (N_RUNS, 2)).copy()
    s = np.broadcast_to(np.linalg.cholesky(cov), (N_RUNS, 2, 2)).copy()
    for u in controls:
        m, s = predict(m, s, u)
        c, sn = np.cos(u[2]), np.sin(u[2])
        d = x_true - u[:2]
        x_true = np.stack([c * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + c * d[:, 1]], axis=-1)
        z = simulate_measurement(x_true, model, r, rng)
        m, s, _ = update(m, s, z, model.of_position, r)
    return float(np.mean(entropy(s)))


@pytest.mark.parametrize("prior", list(PRIORS))
@pytest.mark.parametrize("horizon", [1, 2, 3])
def test_expected_entropy_matches_monte_carlo(prior, horizon):
    mean, cov = PRIORS[prior]
    assert np.sqrt(np.linalg.eigvalsh(cov).max()) <= 0.15 * np.linalg.norm(mean)
    model = ItdModel.woodworth()
    rng = np.random.default_rng(31 + horizon)
    sequences = [
        np.zeros((horizon, 3)),
        random_admissible_controls(rng, (horizon,), 0.1, PHI_MAX),
        plan_controls(mean, cov, horizon, MEASUREMENT).controls,
    ]
    for controls in sequences:
        j = float(expected_entropy(controls, mean, np.linalg.cholesky(cov), MEASUREMENT))
        mc = monte_carlo_entropy(controls, mean, cov, model, rng)
        assert abs(j - mc) <= TOL_NATS, (j, mc)
