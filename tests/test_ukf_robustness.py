"""Ten thousand updates with a nearly noiseless ITD keep the factor positive definite, and the
covariance it stands for consistent with the actual error."""

import numpy as np

from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.estimation.ukf import entropy, predict, simulate_measurement, update

N_UPDATES = 10_000
R_TINY = (1e-10) ** 2  # s², far below any physical ITD noise (30 µs)
#: 99.9 % quantile of χ² with 2 degrees of freedom: the squared Mahalanobis distance of a
#: consistent filter's error passes it once in a thousand runs; a factor that collapsed (an
#: overconfident covariance) puts the error far beyond it.
CHI2_2_999 = 13.815510557964274


def test_tiny_noise_keeps_covariance_positive_definite():
    rng = np.random.default_rng(99)
    model = ItdModel.woodworth()
    x_true = np.array([1.0, 1.8])
    mean = np.array([1.1, 1.6])
    sqrt_cov = np.linalg.cholesky(np.array([[0.05, 0.01], [0.01, 0.05]]))
    for k in range(N_UPDATES):
        if k % 2 == 0:  # move every other step, stay still otherwise (rank-deficient info)
            u = np.array([*rng.uniform(-0.05, 0.05, 2), rng.uniform(-0.2, 0.2)])
            mean, sqrt_cov = predict(mean, sqrt_cov, u)
            c, s = np.cos(u[2]), np.sin(u[2])
            d = x_true - u[:2]
            x_true = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        z = simulate_measurement(x_true, model, R_TINY, rng)
        mean, sqrt_cov, _ = update(mean, sqrt_cov, z, model.of_position, R_TINY)
        assert np.all(np.isfinite(mean)) and np.all(np.isfinite(sqrt_cov))
        assert sqrt_cov[0, 0] > 0 and sqrt_cov[1, 1] > 0 and sqrt_cov[0, 1] == 0.0
    cov = sqrt_cov @ sqrt_cov.T
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    error = mean - x_true
    assert error @ np.linalg.solve(cov, error) < CHI2_2_999
    assert np.isfinite(entropy(sqrt_cov))
    assert np.linalg.norm(mean - x_true) < 0.05
