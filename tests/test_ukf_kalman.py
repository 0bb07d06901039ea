"""With a linear measurement and the (affine) rigid motion the srUKF is the Kalman filter."""

import numpy as np
import pytest

from binsim_loop.estimation.ukf import UnscentedParams, predict, update
from binsim_loop.geometry import rotation

# The unscented transform is exact for affine maps, so the only differences are rounding in
# ~10 steps of 2×2 arithmetic on O(1) numbers: 1e-10 absolute leaves a wide margin.
ATOL = 1e-10


def kalman_predict(x, p, u, q):
    rot = rotation(u[2])
    return rot.T @ (x - u[:2]), rot.T @ p @ rot + q


def kalman_update(x, p, z, c, r):
    s = c @ p @ c + r
    k = p @ c / s
    return x + k * (z - c @ x), p - np.outer(k, k) * s


@pytest.mark.parametrize(
    "params",
    [
        UnscentedParams(),
        UnscentedParams(alpha=0.5, beta=2.0, kappa=0.0),  # W0c < 0: downdate
        UnscentedParams(alpha=1.0, beta=0.0, kappa=1.0),
    ],
)
def test_srukf_equals_kalman_filter_with_linear_models(params):
    rng = np.random.default_rng(4)
    c = np.array([0.7, -0.3])  # h(x) = c·x
    r = 0.02
    sqrt_q = np.array([[0.05, 0.0], [0.01, 0.03]])
    q = sqrt_q @ sqrt_q.T
    x_kf = np.array([1.0, 1.5])
    p_kf = np.array([[0.3, 0.1], [0.1, 0.2]])
    mean, sqrt_cov = x_kf.copy(), np.linalg.cholesky(p_kf)
    for _ in range(10):
        u = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.3, 0.3)])
        x_kf, p_kf = kalman_predict(x_kf, p_kf, u, q)
        mean, sqrt_cov = predict(mean, sqrt_cov, u, sqrt_q, params)
        np.testing.assert_allclose(mean, x_kf, atol=ATOL)
        np.testing.assert_allclose(sqrt_cov @ sqrt_cov.T, p_kf, atol=ATOL)
        z = rng.normal(c @ x_kf, 0.3)
        x_kf, p_kf = kalman_update(x_kf, p_kf, z, c, r)
        mean, sqrt_cov, stats = update(mean, sqrt_cov, z, lambda x: x @ c, r, params)
        np.testing.assert_allclose(mean, x_kf, atol=ATOL)
        np.testing.assert_allclose(sqrt_cov @ sqrt_cov.T, p_kf, atol=ATOL)
        assert np.allclose(np.triu(sqrt_cov, 1), 0.0) and np.all(np.diag(sqrt_cov) > 0)


def test_square_root_ukf_belief_is_the_kalman_filter_with_linear_models():
    """The public belief object (`binsim_loop.SquareRootUKF`) over the same closed form: its
    mean, covariance and entropy after each of 10 predict/update pairs."""
    from binsim_loop import SquareRootUKF
    from binsim_loop.estimation import FilterSettings, ItdMeasurement

    rng = np.random.default_rng(11)
    c, r, q_std = np.array([0.4, 0.9]), 0.05, 0.02
    settings = FilterSettings(q_std_m=q_std)
    x_kf, p_kf = np.array([-0.5, 2.0]), np.array([[0.2, -0.05], [-0.05, 0.4]])
    belief = SquareRootUKF.from_gaussian(x_kf, p_kf, settings)
    for _ in range(10):
        u = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.5, 0.5)])
        x_kf, p_kf = kalman_predict(x_kf, p_kf, u, q_std**2 * np.eye(2))
        z = rng.normal(c @ x_kf, 0.2)
        x_kf, p_kf = kalman_update(x_kf, p_kf, z, c, r)
        belief = belief.predict(u).update(ItdMeasurement(z, lambda x: x @ c, r))
        np.testing.assert_allclose(belief.mean, x_kf, atol=ATOL)
        np.testing.assert_allclose(belief.cov, p_kf, atol=ATOL)
        entropy = 0.5 * np.log((2 * np.pi * np.e) ** 2 * np.linalg.det(p_kf))
        assert belief.entropy == pytest.approx(entropy, abs=1e-9)
        np.testing.assert_allclose(belief.gaussian().cov, p_kf, atol=ATOL)
