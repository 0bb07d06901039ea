"""The forward-mode gradient of J_N equals central finite differences."""

import numpy as np
import pytest

from binsim_loop.cues.itd_model import ItdModel, fit_sine_series, woodworth_itd
from binsim_loop.planning import (
    expected_entropy,
    random_admissible_controls,
    value_and_gradient,
)
from binsim_loop.planning.measurement import MeasurementModel

# Central differences with H = 1e-6 (m or rad, controls of size ~0.1) have truncation error
# ~H² |J'''| ≲ 1e-9 and rounding error ~1e-15 / H ≈ 1e-9 relative to gradients of order 1;
# the requirement is 1e-6 on the relative error of the whole gradient vector.
H = 1e-6
RTOL = 1e-6
N_POINTS = 50
R = (30e-6) ** 2
THETA_GRID = np.deg2rad(np.arange(-180.0, 180.0, 5.0))
SINE = ItdModel.sine(fit_sine_series(THETA_GRID, woodworth_itd(THETA_GRID, 0.1)))


def random_prior(rng):
    rho = rng.uniform(1.0, 3.0)
    bearing = rng.uniform(-np.pi, np.pi)
    mean = rho * np.array([-np.sin(bearing), np.cos(bearing)])
    a = rng.normal(size=(2, 2)) * rng.uniform(0.05, 0.3)
    return mean, a @ a.T + 1e-3 * np.eye(2)


@pytest.mark.parametrize("model", [ItdModel.woodworth(), SINE], ids=["woodworth", "sine"])
@pytest.mark.parametrize("horizon", [1, 2, 3, 4, 5])
def test_gradient_matches_finite_differences(horizon, model):
    rng = np.random.default_rng(7000 + horizon)
    worst = 0.0
    for _ in range(N_POINTS):
        mean, cov = random_prior(rng)
        sqrt_cov = np.linalg.cholesky(cov)
        u = random_admissible_controls(rng, (horizon,), 0.1, np.deg2rad(15.0))
        measurement = MeasurementModel(model, R)
        _, grad = value_and_gradient(u, mean, sqrt_cov, measurement)
        eye = np.eye(3 * horizon).reshape(3 * horizon, horizon, 3)
        j = expected_entropy(
            np.concatenate([u + H * eye, u - H * eye]), mean, sqrt_cov, measurement
        )
        fd = ((j[: 3 * horizon] - j[3 * horizon :]) / (2 * H)).reshape(horizon, 3)
        assert np.all(np.isfinite(grad))
        worst = max(worst, np.linalg.norm(grad - fd) / np.linalg.norm(fd))
    assert worst <= RTOL


def test_gradient_is_finite_at_the_woodworth_kink():
    # the prior mean straight to the right with a sigma point exactly on θ = 90°
    mean = np.array([0.0, 0.0]) + np.array([-2.0, 0.0])
    sqrt_cov = np.diag([0.1, 0.2])
    j, grad = value_and_gradient(
        np.zeros((3, 3)), mean, sqrt_cov, MeasurementModel(ItdModel.woodworth(), R)
    )
    assert np.isfinite(j) and np.all(np.isfinite(grad))
