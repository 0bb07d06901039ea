"""The srUKF is consistent in model mode: its NEES is χ²₂-distributed on average."""

import numpy as np
from scipy import stats

from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.estimation.ukf import nees, predict, simulate_measurement, update
from binsim_loop.planning.planner import random_admissible_controls

N_RUNS = 500
N_STEPS = 25
ITD_NOISE_S = 30e-6
# 95 % band of the mean of N_RUNS independent χ²₂ variates (their sum is χ² with 2·N_RUNS dof)
BAND = stats.chi2.ppf([0.025, 0.975], 2 * N_RUNS) / N_RUNS
# per-step tests at 95 % fail by chance about once in 20: require 80 % of the steps in band
MIN_FRACTION_IN_BAND = 0.8


def test_average_nees_lies_in_chi2_band():
    rng = np.random.default_rng(2017)
    model = ItdModel.woodworth()
    r = ITD_NOISE_S**2
    mean0 = np.array([1.2, 1.6])  # 2 m, 37° to the left
    cov0 = np.array([[0.004, 0.001], [0.001, 0.003]])  # a few cm: modest, one-sided
    x_true = rng.multivariate_normal(mean0, cov0, size=N_RUNS)
    mean = np.broadcast_to(mean0, (N_RUNS, 2)).copy()
    sqrt_cov = np.broadcast_to(np.linalg.cholesky(cov0), (N_RUNS, 2, 2)).copy()
    per_step = []
    for _ in range(N_STEPS):
        u = random_admissible_controls(rng, (N_RUNS,), 0.1, np.deg2rad(15.0))
        mean, sqrt_cov = predict(mean, sqrt_cov, u)
        c, s = np.cos(u[:, 2]), np.sin(u[:, 2])
        d = x_true - u[:, :2]
        x_true = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=-1)
        z = simulate_measurement(x_true, model, r, rng)
        mean, sqrt_cov, _ = update(mean, sqrt_cov, z, model.of_position, r)
        cov = sqrt_cov @ np.swapaxes(sqrt_cov, -1, -2)
        per_step.append(nees(x_true, mean, cov).mean())
    per_step = np.array(per_step)
    in_band = (per_step >= BAND[0]) & (per_step <= BAND[1])
    assert in_band.mean() >= MIN_FRACTION_IN_BAND, per_step
    assert BAND[0] <= per_step.mean() <= BAND[1], per_step
    assert BAND[0] <= per_step[-1] <= BAND[1], per_step
