"""A noiseless head motion moves the belief exactly by eq. (3) and keeps its entropy."""

import numpy as np

from binsim_loop.estimation.ukf import (
    UnscentedParams,
    entropy,
    gaussian_entropy,
    predict,
    predict_rigid,
)
from binsim_loop.geometry import motion, rotation

# Exact maps up to rounding on O(1) numbers.
ATOL = 1e-12


def test_pure_motion_is_eq3_and_keeps_entropy():
    rng = np.random.default_rng(11)
    mean = np.array([1.06, 1.06])
    cov = np.array([[0.126, 0.124], [0.124, 0.126]])
    sqrt_cov = np.linalg.cholesky(cov)
    h0 = entropy(sqrt_cov)
    np.testing.assert_allclose(h0, gaussian_entropy(cov), atol=ATOL)
    for _ in range(20):
        u = np.array([*rng.uniform(-0.07, 0.07, 2), rng.uniform(-0.26, 0.26)])
        expected_mean = motion(mean, u)
        rot = rotation(u[2])
        expected_cov = rot.T @ (sqrt_cov @ sqrt_cov.T) @ rot
        mean_r, sqrt_r = predict_rigid(mean, sqrt_cov, u)
        for params in (UnscentedParams(), UnscentedParams(0.3, 2.0, 1.0)):
            m2, s2 = predict(mean, sqrt_cov, u, None, params)
            np.testing.assert_allclose(m2, expected_mean, atol=ATOL)
            np.testing.assert_allclose(s2 @ s2.T, expected_cov, atol=ATOL)
            np.testing.assert_allclose(s2, sqrt_r, atol=ATOL)
        np.testing.assert_allclose(mean_r, expected_mean, atol=ATOL)
        mean, sqrt_cov = mean_r, sqrt_r
        np.testing.assert_allclose(entropy(sqrt_cov), h0, atol=ATOL)
