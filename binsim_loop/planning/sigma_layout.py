"""Which sigma point, weight and column of ``L`` each UKF trajectory of a reward follows.

Both rewards (`binsim_loop.planning.rewards`, on dual numbers, and `binsim_loop.planning.kernel`,
on floats) expand the expectation over future measurements into UKF trajectories, one per
sigma point ``Z_j`` of non-zero weight. Which trajectories there are depends only on the horizon
and the sigma-point parameters (α, β, κ), so both read the same static layout from here.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from binsim_loop.estimation.ukf import UnscentedParams

__all__ = ["PaperLayout", "filter_layout", "paper_layout"]


@dataclass(frozen=True)
class PaperLayout:
    """The UKF trajectories of J_N (eqs. (8)-(9)) for a horizon N: one per ``(i, j)``, i ≥ 2.

    Attributes
    ----------
    weight : ndarray, shape (M,)
        W_j of each trajectory, ordered by decreasing i (the horizon ``i`` of its ``F_i``).
    column : ndarray of int, shape (M,)
        The column of ``L`` (Cholesky factor of eq. (8)'s ``C``) giving the sigma point's offset.
    coefficient : ndarray, shape (M, N-1)
        ``± sqrt(d + λ_d)``, masked to the first ``d = i - 1`` entries (0 for the centre).
    n_ge : tuple of int, length N + 2
        ``n_ge[l]``: the number of trajectories with ``i ≥ l``; the trajectories still needed at
        step l are the first ``n_ge[l + 1]``.
    """

    weight: np.ndarray
    column: np.ndarray
    coefficient: np.ndarray
    n_ge: tuple[int, ...]


@functools.lru_cache(maxsize=64)
def paper_layout(horizon: int, alpha: float, beta: float, kappa: float) -> PaperLayout:
    """The layout of J_N's trajectories for a horizon and sigma-point parameters (cached).

    Parameters
    ----------
    horizon : int
        N ≥ 1.
    alpha, beta, kappa : float
        The sigma-point parameters (`binsim_loop.estimation.ukf.UnscentedParams`).

    Returns
    -------
    PaperLayout
        Its arrays are read-only (shared by every caller).
    """
    params = UnscentedParams(alpha, beta, kappa)
    weights, columns, coefs, horizons = [], [], [], []
    for i in range(horizon, 1, -1):
        d = i - 1
        w = params.weights(d)
        for j in range(2 * d + 1):
            if w.mean[j] == 0.0:
                continue  # eq. (8) term with zero weight: skipped, exactly
            coef = np.zeros(horizon - 1)
            col = 0
            if j > 0:
                col = (j - 1) % d
                coef[:d] = (1.0 if j <= d else -1.0) * w.scale
            weights.append(w.mean[j])
            columns.append(col)
            coefs.append(coef)
            horizons.append(i)
    horizons_arr = np.array(horizons, dtype=int)
    n_ge = tuple(int(np.sum(horizons_arr >= lvl)) for lvl in range(horizon + 2))
    arrays = (
        np.array(weights, dtype=float),
        np.array(columns, dtype=int),
        np.array(coefs, dtype=float).reshape(len(weights), horizon - 1),
    )
    for array in arrays:
        array.flags.writeable = False  # cached: shared by every caller
    return PaperLayout(*arrays, n_ge)


@functools.lru_cache(maxsize=64)
def filter_layout(
    horizon: int, alpha: float, beta: float, kappa: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The non-zero-weight sigma points of dimension N of the filter reward (cached).

    Parameters
    ----------
    horizon : int
        N ≥ 1.
    alpha, beta, kappa : float
        The sigma-point parameters (`binsim_loop.estimation.ukf.UnscentedParams`).

    Returns
    -------
    weights : ndarray, shape (B,)
        Their mean weights ``W^m_j``.
    columns : ndarray of int, shape (B,)
        The column of ``L`` (Cholesky factor of ``C``) giving each offset (0 for the centre).
    coefficients : ndarray, shape (B,)
        ``± sqrt(N + λ)``, 0 for the centre. All three read-only (shared by every caller).
    """
    w = UnscentedParams(alpha, beta, kappa).weights(horizon)
    weights, columns, coefs = [], [], []
    for j in range(2 * horizon + 1):
        if w.mean[j] == 0.0:
            continue  # zero weight: no term, no gradient
        weights.append(w.mean[j])
        columns.append(0 if j == 0 else (j - 1) % horizon)
        coefs.append(0.0 if j == 0 else (1.0 if j <= horizon else -1.0) * w.scale)
    arrays = np.array(weights), np.array(columns, dtype=int), np.array(coefs)
    for array in arrays:
        array.flags.writeable = False  # cached: shared by every caller
    return arrays
