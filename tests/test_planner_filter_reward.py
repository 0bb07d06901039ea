"""The filter-consistent reward: an independent loop-by-loop reference, the dual-number gradient
against central differences, and the Monte Carlo mean of the srUKF's posterior entropy.

Tolerances:

- VALUE_ATOL = 1e-6 nats (the issue's requirement). The reference below is written from the
  definition with plain loops, a covariance-form UKF and LAPACK Cholesky factors, so it shares no
  code with the batched square-root kernel; both are double precision, and they agree to ~1e-12
  in practice.
- GRAD_RTOL = 1e-4 on the relative error of the whole gradient vector (the requirement). Central
  differences with H = 1e-6 (m or rad) have truncation ~H² |J'''| ≲ 1e-10 and rounding
  ~1e-16 / H ≈ 1e-10 relative to gradients of order 0.1-10.
- Monte Carlo: N_MC = 4000 draws of the source from the prior and of the noise, the srUKF of
  `binsim_loop.estimation.ukf` run on each. The standard error of the mean posterior entropy is
  printed by the test (``-s``) and asserted below 0.015 nats (it is 0 for N = 1, where the
  posterior covariance does not depend on z, ≤ 0.0025 for the narrow priors, 0.011 for the
  planned N = 7 sequence at the wide prior). The reward is an unscented approximation of that
  mean, so the tolerances measure the approximation, not the noise: MC_TOL_NARROW = 0.03 nats
  for priors of ≤ 10 % spread (measured gaps ≤ 0.0013), MC_TOL_WIDE = 0.25 nats for the paper's
  wide prior (0.5 m along the bearing; measured ≤ 0.023 for zero and random sequences and
  −0.169 for the planned N = 7 sequence, −3.10 predicted against −2.93 reached: the optimiser
  seeks out where the approximation is most optimistic).
"""

import json

import numpy as np
import pytest

from binsim_loop.cli import main
from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.estimation.ukf import entropy, predict, simulate_measurement, update
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.planner import plan_controls, random_admissible_controls
from binsim_loop.planning.rewards import (
    expected_entropy,
    filter_expected_entropy,
    value_and_gradient,
)

VALUE_ATOL = 1e-6
GRAD_RTOL = 1e-4
H = 1e-6
N_MC = 4000
MC_TOL_NARROW = 0.03
MC_TOL_WIDE = 0.25
A, C_SOUND, R = 0.0875, 343.0, (30e-6) ** 2
R_MAX, PHI_MAX = 0.1, np.deg2rad(15.0)
MODEL = MeasurementModel(ItdModel.woodworth(A, C_SOUND), R)
WIDE = (np.array([1.06, 1.06]), np.array([[0.126, 0.124], [0.124, 0.126]]))
NARROW = {
    "front-left": (np.array([1.2, 1.6]), np.array([[0.02, 0.01], [0.01, 0.015]])),
    "lateral-right": (np.array([-1.8, 0.3]), np.array([[0.02, 0.0], [0.0, 0.005]])),
}


# ------------------------------------------------------------------------------------------------
# the reference: the definition of issue 13, loop by loop
# ------------------------------------------------------------------------------------------------
def h_ref(x):
    theta = -np.arctan2(x[0], x[1])
    lateral = np.arcsin(np.sin(theta))  # the textbook Woodworth formula
    return A / C_SOUND * (lateral + np.sin(lateral))


def move_ref(x, u):
    c, s = np.cos(u[2]), np.sin(u[2])
    return np.array([[c, -s], [s, c]]).T @ (x - u[:2])


def weights_ref(n, alpha=1.0, beta=2.0, kappa=0.0):
    lam = alpha**2 * (n + kappa) - n
    wm = [lam / (n + lam)] + [1.0 / (2.0 * (n + lam))] * (2 * n)
    wc = list(wm)
    wc[0] += 1.0 - alpha**2 + beta
    return wm, wc, np.sqrt(n + lam)


def sigma_ref(m, p, scale):
    low = np.linalg.cholesky(p)
    return (
        [m]
        + [m + scale * low[:, i] for i in range(len(m))]
        + [m - scale * low[:, i] for i in range(len(m))]
    )


def filter_reward_ref(controls, mean, cov):
    wm2, wc2, scale2 = weights_ref(2)
    n = len(controls)
    # 1. the prior's sigma points through the N motions, and their ITDs
    zs = []
    for x in sigma_ref(mean, cov, scale2):
        traj = []
        for u in controls:
            x = move_ref(x, u)
            traj.append(h_ref(x))
        zs.append(np.array(traj))
    # 2. the joint Gaussian of the N ITDs
    zhat = sum(w * z for w, z in zip(wm2, zs, strict=True))
    cz = sum(w * np.outer(z - zhat, z - zhat) for w, z in zip(wc2, zs, strict=True)) + R * np.eye(n)
    # 3. its 2N+1 sigma points, each driving N UKF steps from the prior
    wm_n, _, scale_n = weights_ref(n)
    total = 0.0
    for w_j, z_j in zip(wm_n, sigma_ref(zhat, cz, scale_n), strict=True):
        m, p = mean.copy(), cov.copy()
        for u, z in zip(controls, z_j, strict=True):
            pts = [move_ref(x, u) for x in sigma_ref(m, p, scale2)]
            m = sum(w * y for w, y in zip(wm2, pts, strict=True))
            p = sum(w * np.outer(y - m, y - m) for w, y in zip(wc2, pts, strict=True))
            pts = sigma_ref(m, p, scale2)
            zp = [h_ref(x) for x in pts]
            zm = sum(w * q for w, q in zip(wm2, zp, strict=True))
            s = sum(w * (q - zm) ** 2 for w, q in zip(wc2, zp, strict=True)) + R
            pxz = sum(w * (x - m) * (q - zm) for w, x, q in zip(wc2, pts, zp, strict=True))
            k = pxz / s
            m, p = m + k * (z - zm), p - np.outer(k, k) * s
        # 4. the posterior's entropy, eq. (4)
        total += w_j * 0.5 * np.log((2 * np.pi * np.e) ** 2 * np.linalg.det(p))
    return total


@pytest.mark.parametrize("horizon", range(1, 8))
def test_value_matches_the_loop_reference(horizon):
    rng = np.random.default_rng(40 + horizon)
    for mean, cov in [WIDE, *NARROW.values()]:
        for _ in range(2):
            u = random_admissible_controls(rng, (horizon,), R_MAX, PHI_MAX)
            got = float(filter_expected_entropy(u, mean, np.linalg.cholesky(cov), MODEL))
            assert abs(got - filter_reward_ref(u, mean, cov)) <= VALUE_ATOL


@pytest.mark.parametrize("horizon", range(1, 8))
def test_gradient_matches_central_differences(horizon):
    rng = np.random.default_rng(70 + horizon)
    for mean, cov in [WIDE, *NARROW.values()]:
        sqrt_cov = np.linalg.cholesky(cov)
        u = random_admissible_controls(rng, (horizon,), R_MAX, PHI_MAX)
        _, grad = value_and_gradient(u, mean, sqrt_cov, MODEL, reward="filter")
        eye = np.eye(3 * horizon).reshape(3 * horizon, horizon, 3)
        j = expected_entropy(
            np.concatenate([u + H * eye, u - H * eye]), mean, sqrt_cov, MODEL, reward="filter"
        )
        fd = ((j[: 3 * horizon] - j[3 * horizon :]) / (2 * H)).reshape(horizon, 3)
        assert np.all(np.isfinite(grad))
        assert np.linalg.norm(grad - fd) <= GRAD_RTOL * np.linalg.norm(fd)


def test_cli_reward_filter_equals_the_reference(capsys):
    given = [[0.05, -0.03, 10.0], [0.0, 0.1, -15.0], [-0.07, 0.07, 3.0], [0.1, 0.0, 15.0]]
    status = main(
        ["plan", "--mean", "1.06", "1.06", "--cov", "0.126", "0.124", "0.126", "--horizon", "4",
         "--controls", json.dumps(given), "--reward", "filter", "--json"]
    )  # fmt: skip
    assert status == 0
    result = json.loads(capsys.readouterr().out)
    assert result["reward"] == "filter"
    u = np.array(given)
    u[:, 2] = np.deg2rad(u[:, 2])
    assert abs(result["expected_entropy"] - filter_reward_ref(u, *WIDE)) <= VALUE_ATOL


def monte_carlo(controls, mean, cov, rng):
    """Mean and standard error of the srUKF posterior entropy, source and noise drawn."""
    x_true = rng.multivariate_normal(mean, cov, size=N_MC)
    m = np.broadcast_to(mean, (N_MC, 2)).copy()
    s = np.broadcast_to(np.linalg.cholesky(cov), (N_MC, 2, 2)).copy()
    for u in controls:
        m, s = predict(m, s, u)
        c, sn = np.cos(u[2]), np.sin(u[2])
        d = x_true - u[:2]
        x_true = np.stack([c * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + c * d[:, 1]], axis=-1)
        z = simulate_measurement(x_true, MODEL.itd_model, R, rng)
        m, s, _ = update(m, s, z, MODEL.h, R)
    h = np.asarray(entropy(s))
    return float(h.mean()), float(h.std(ddof=1) / np.sqrt(N_MC))


@pytest.mark.parametrize(
    ("prior", "tol"),
    [(NARROW["front-left"], MC_TOL_NARROW), (NARROW["lateral-right"], MC_TOL_NARROW),
     (WIDE, MC_TOL_WIDE)],
    ids=["narrow-front-left", "narrow-lateral-right", "wide-paper"],
)  # fmt: skip
@pytest.mark.parametrize("horizon", [1, 3, 7])
def test_mean_matches_monte_carlo_of_the_srukf(prior, tol, horizon):
    mean, cov = prior
    rng = np.random.default_rng(90 + horizon)
    planned = plan_controls(mean, cov, horizon, MODEL, reward="filter").controls
    for u in [
        np.zeros((horizon, 3)),
        random_admissible_controls(rng, (horizon,), R_MAX, PHI_MAX),
        planned,  # where the approximation is most optimistic: the optimiser seeks that out
    ]:
        j = float(filter_expected_entropy(u, mean, np.linalg.cholesky(cov), MODEL))
        mc, se = monte_carlo(u, mean, cov, rng)
        print(f"N={horizon} reward {j:.4f} MC {mc:.4f} ± {se:.4f} (gap {j - mc:+.4f})")
        assert se < 0.015
        assert abs(j - mc) <= tol, (j, mc, se)
