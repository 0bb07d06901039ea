"""The "bayes" reward: the expected entropy of the exact posterior after N steps.

The paper's J_N and the "filter" reward score a control sequence by what a UKF would make of
the next N ITDs. This reward scores it by what Bayes' rule makes of them: from the Gaussian
belief ``N(x̂_k, P_k)`` (head frame F_k, the planner's hand-off) and the measurement model of
eq. (2), the expected differential entropy of ``p(x | z_1 … z_N)``::

    J_N = E_{x ~ N(x̂_k, P_k), v ~ N(0, R I)} [ H(p(· | z_1..N)) ],   z_i = h(x_i) + v_i,

``x_i`` the source seen from the head after the motions ``u_k … u_{k+i-1}`` (eq. (3), Q = 0 as
in the paper's planner).

**The posterior, on a grid.** `bayes_grid`: ``n²`` points over ±`BAYES_SPAN` standard
deviations of the belief's principal axes, ``n`` from 31 at N = 1 to 51 at N ≥ 6
(`grid_points`: the posterior of a longer plan is narrower inside the prior's grid). At each point the log posterior is
``log N(x; x̂_k, P_k) - Σ_i (z_i - h(x_i))² / 2R``; its entropy is that of the gridded density
(``-Σ p log p + log ΔA``), as the grid belief's (`binsim_loop.estimation.exact`).

**The draws, a fixed rule.** `bayes_draws`: ``BAYES_DRAWS`` points of a scrambled Sobol sequence
in 2 + N dimensions (fixed seed `BAYES_SOBOL_SEED`) mapped to standard normals: the first two
give the source ``x = x̂_k + σ-scaled axes``, the others the N noises. A quasi-random set, not
the sigma points of the joint Gaussian of the ITDs: the posterior's entropy is far from
quadratic in z (it jumps where a front/back mirror comes in), which sigma points integrate
badly, and the set is the same for every sequence, so J_N is a smooth, deterministic function of
the controls (common random numbers) that the optimiser can descend.

**The gradient.** The ITDs of every grid point and every draw along the path are computed on the
dual numbers of the controls (`binsim_loop.dual`, through eq. (3) and h); the posterior's
entropy is then closed by its adjoint, ``∂H/∂l_g = -p_g (l_g - Σ p l)`` for the log posterior
``l``, so the (draws × grid points) arrays stay floats.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.special import ndtri
from scipy.stats import qmc

from binsim_loop import dual
from binsim_loop.estimation.ukf import DEFAULT_PARAMS, UnscentedParams
from binsim_loop.geometry import motion
from binsim_loop.planning.measurement import MeasurementModel

__all__ = [
    "BAYES_DRAWS",
    "BAYES_POINTS",
    "BAYES_SPAN",
    "bayes_draws",
    "bayes_expected_entropy",
    "bayes_grid",
    "grid_points",
]

#: Grid points per axis of the posterior at N = 1; four more per further step (a longer plan
#: shrinks the posterior further inside the prior's grid), at most `BAYES_MAX_POINTS`.
BAYES_POINTS = 31
BAYES_MAX_POINTS = 51
#: The grid reaches this many standard deviations along each principal axis of the belief.
BAYES_SPAN = 5.0
#: Draws of the source and the noises (a power of two: a whole Sobol block).
BAYES_DRAWS = 64
#: Seed of the scrambled Sobol sequence (fixed: the rule is part of the reward).
BAYES_SOBOL_SEED = 20170924


def grid_points(horizon: int) -> int:
    """Points per axis of the posterior's grid for an N-step plan."""
    return min(BAYES_POINTS + 4 * (horizon - 1), BAYES_MAX_POINTS)


def bayes_grid(mean: np.ndarray, sqrt_cov: np.ndarray, n: int = BAYES_POINTS):
    """The grid the posterior is computed on.

    Parameters
    ----------
    mean : ndarray, shape (2,), m
    sqrt_cov : ndarray, shape (2, 2), m
        Lower Cholesky factor of the belief's covariance.
    n : int
        Points per axis (`grid_points`).

    Returns
    -------
    points : ndarray, shape (G, 2), m
        ``G = n²`` points, head frame.
    log_prior : ndarray, shape (G,)
        ``log N(x; mean, cov)`` up to a constant.
    cell_area : float, m²
    axes, sd : ndarray, shapes (2, 2) and (2,)
        The principal axes (columns) and standard deviations (m).
    """
    cov = sqrt_cov @ sqrt_cov.T
    var, axes = np.linalg.eigh(cov)
    sd = np.sqrt(var)
    t = np.linspace(-BAYES_SPAN, BAYES_SPAN, n)
    local = np.stack(np.meshgrid(t, t, indexing="ij"), axis=-1).reshape(-1, 2)  # in σ
    points = mean + (local * sd) @ axes.T
    cell_area = float(np.prod(2 * BAYES_SPAN * sd / (n - 1)))
    return points, -0.5 * np.sum(local**2, axis=-1), cell_area, axes, sd


def bayes_draws(horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """The fixed standard-normal draws of the source and the noises.

    Returns
    -------
    source : ndarray, shape (BAYES_DRAWS, 2)
        In standard deviations along the belief's principal axes.
    noise : ndarray, shape (BAYES_DRAWS, horizon)
        In units of √R.
    """
    sobol = qmc.Sobol(2 + horizon, scramble=True, seed=BAYES_SOBOL_SEED)
    u = sobol.random_base2(int(np.log2(BAYES_DRAWS)))
    normal = ndtri(np.clip(u, 1e-12, 1 - 1e-12))
    return normal[:, :2], normal[:, 2:]


def bayes_expected_entropy(
    controls: Any,
    mean: np.ndarray,
    sqrt_cov: np.ndarray,
    measurement: MeasurementModel,
    params: UnscentedParams = DEFAULT_PARAMS,
) -> Any:
    """The expected entropy of the exact posterior after N steps (nats), batched, on duals.

    Parameters
    ----------
    controls : ndarray or Dual, shape (..., N, 3)
        ``(T_y, T_z, φ)`` (m, m, rad); leading axes are a batch.
    mean : ndarray, shape (2,), m
    sqrt_cov : ndarray, shape (2, 2), m
    measurement : MeasurementModel
        h and R of eq. (2).
    params : UnscentedParams
        Unused (the reward has no unscented transform); kept for the rewards' signature.

    Returns
    -------
    ndarray or Dual, shape (...), nats
        A Dual when ``controls`` is: its derivatives along the controls' directions.
    """
    is_dual = type(controls) is dual.Dual
    if not is_dual:
        controls = np.asarray(controls, dtype=float)
    mean = np.asarray(mean, dtype=float)
    horizon = controls.shape[-2]
    sqrt_cov = np.asarray(sqrt_cov, dtype=float)
    grid, log_prior, cell_area, axes, sd = bayes_grid(mean, sqrt_cov, grid_points(horizon))
    source, noise = bayes_draws(horizon)
    truths = mean + (source * sd) @ axes.T
    r = measurement.noise_variance_s2
    n_grid = len(grid)
    points = np.concatenate([grid, truths])  # (P, 2): the grid, then the draws' sources
    itds, slopes = [], []
    for i in range(horizon):
        points = motion(points, controls[..., i : i + 1, :])  # (..., P, 2)
        h = measurement.h(points)  # (..., P)
        itds.append(dual.value(h))
        slopes.append(h.deriv if is_dual else None)
    z = [itd[..., n_grid:] + np.sqrt(r) * noise[:, i] for i, itd in enumerate(itds)]  # (..., M)
    log_post = log_prior + 0.0
    for i in range(horizon):
        residual = z[i][..., :, None] - itds[i][..., None, :n_grid]  # (..., M, G)
        log_post = log_post - 0.5 * residual * residual / r
    top = log_post.max(axis=-1, keepdims=True)
    e = np.exp(log_post - top)
    total = e.sum(axis=-1, keepdims=True)
    p = e / total
    mean_log = np.sum(p * log_post, axis=-1)  # (..., M)
    entropy = top[..., 0] + np.log(total[..., 0]) - mean_log + np.log(cell_area)
    value = entropy.mean(axis=-1)
    if not is_dual:
        return value
    # the adjoint of the entropy in the log posterior, averaged over the draws
    adjoint = -p * (log_post - mean_log[..., None]) / entropy.shape[-1]  # (..., M, G)
    deriv = 0.0
    for i in range(horizon):
        residual = z[i][..., :, None] - itds[i][..., None, :n_grid]
        weighted = adjoint * residual / r  # ∂J/∂h_grid = +, ∂J/∂z = -
        d_grid, d_draw = slopes[i][..., :n_grid, :], slopes[i][..., n_grid:, :]
        deriv = (
            deriv
            + np.einsum("...g,...gd->...d", weighted.sum(axis=-2), d_grid)
            - np.einsum("...m,...md->...d", weighted.sum(axis=-1), d_draw)
        )
    return dual.Dual(value, np.broadcast_to(deriv, value.shape + (controls.n_directions,)))
