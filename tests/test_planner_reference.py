"""J_N equals a plain, loop-by-loop float implementation of its equations (written here)."""

import numpy as np
import pytest

from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.estimation.ukf import UnscentedParams
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.planner import expected_entropy, random_admissible_controls

# Both sides compute the same quantities in double precision, through different algorithms
# (covariance-form UKF with LAPACK Cholesky here, square-root factors there): agreement to
# 1e-9 nats leaves room for the rounding of ~N² small UKF steps and nothing else.
ATOL = 1e-9
A, C_SOUND, R = 0.0875, 343.0, (30e-6) ** 2


def woodworth_ref(theta):
    lateral = np.arcsin(np.sin(theta))  # the textbook formula, not the planner's atan2 form
    return A / C_SOUND * (lateral + np.sin(lateral))


def h_ref(x):
    return woodworth_ref(-np.arctan2(x[0], x[1]))


def move_ref(x, u):
    c, s = np.cos(u[2]), np.sin(u[2])
    rot = np.array([[c, -s], [s, c]])
    return rot.T @ (x - u[:2])


def weights_ref(d, alpha, beta, kappa):
    lam = alpha**2 * (d + kappa) - d
    wm = [lam / (d + lam)] + [1.0 / (2.0 * (d + lam))] * (2 * d)
    wc = list(wm)
    wc[0] += 1.0 - alpha**2 + beta
    return wm, wc, np.sqrt(d + lam)


def sigma_ref(m, p, scale):
    low = np.linalg.cholesky(p)
    pts = [m.copy()]
    for i in range(len(m)):
        pts.append(m + scale * low[:, i])
    for i in range(len(m)):
        pts.append(m - scale * low[:, i])
    return pts


def j_reference(controls, mean, cov, ut):
    alpha, beta, kappa = ut
    wm, wc, scale = weights_ref(2, alpha, beta, kappa)

    def predict(m, p, u):
        pts = [move_ref(x, u) for x in sigma_ref(m, p, scale)]
        mn = sum(w * y for w, y in zip(wm, pts, strict=True))
        pn = sum(w * np.outer(y - mn, y - mn) for w, y in zip(wc, pts, strict=True))
        return mn, pn

    def measure(m, p):
        pts = sigma_ref(m, p, scale)
        zs = [h_ref(x) for x in pts]
        zhat = sum(w * z for w, z in zip(wm, zs, strict=True))
        s = sum(w * (z - zhat) ** 2 for w, z in zip(wc, zs, strict=True)) + R
        pxz = sum(w * (x - m) * (z - zhat) for w, x, z in zip(wc, pts, zs, strict=True))
        return zhat, s, pxz

    def update(m, p, z):
        zhat, s, pxz = measure(m, p)
        k = pxz / s
        return m + k * (z - zhat), p - np.outer(k, k) * s

    n_steps = len(controls)
    j = 0.5 * np.log((2 * np.pi * np.e) ** 2 * np.linalg.det(cov))
    j += 0.5 * n_steps * np.log(2 * np.pi * np.e * R)
    m1, p1 = predict(mean, cov, controls[0])
    j -= 0.5 * np.log(2 * np.pi * np.e * measure(m1, p1)[1])
    for i in range(2, n_steps + 1):
        d = i - 1
        # UT of the future measurements z_{k+1..k+d} from the prior through the motions
        zs = []
        for x in sigma_ref(mean, cov, scale):
            traj = []
            for step in range(d):
                x = move_ref(x, controls[step])
                traj.append(h_ref(x))
            zs.append(np.array(traj))
        zhat = sum(w * z for w, z in zip(wm, zs, strict=True))
        cz = sum(w * np.outer(z - zhat, z - zhat) for w, z in zip(wc, zs, strict=True))
        cz = cz + R * np.eye(d)
        wd, _, scale_d = weights_ref(d, alpha, beta, kappa)
        for w_j, z_j in zip(wd, sigma_ref(zhat, cz, scale_d), strict=True):
            m, p = mean.copy(), cov.copy()
            for step in range(d):
                m, p = predict(m, p, controls[step])
                m, p = update(m, p, z_j[step])
            m, p = predict(m, p, controls[d])
            j -= w_j * 0.5 * np.log(2 * np.pi * np.e * measure(m, p)[1])
    return j


@pytest.mark.parametrize("ut", [(1.0, 2.0, 0.0), (0.8, 2.0, 1.0)])
@pytest.mark.parametrize("horizon", [1, 2, 3, 4])
def test_expected_entropy_matches_loop_reference(horizon, ut):
    rng = np.random.default_rng(100 + horizon)
    model = MeasurementModel(ItdModel.woodworth(A, C_SOUND), R)
    priors = [
        (np.array([1.06, 1.06]), np.array([[0.126, 0.124], [0.124, 0.126]])),
        (np.array([-0.8, 1.7]), np.array([[0.02, -0.005], [-0.005, 0.04]])),
    ]
    for mean, cov in priors:
        for _ in range(3):
            controls = random_admissible_controls(rng, (horizon,), 0.1, np.deg2rad(15))
            got = expected_entropy(
                controls, mean, np.linalg.cholesky(cov), model, UnscentedParams(*ut)
            )
            assert abs(got - j_reference(controls, mean, cov, ut)) <= ATOL
