"""The azimuth mixture: a pseudo-likelihood on the circle summarised as Gaussian components.

`mixture_summary` splits the circular grid into the basins of the likelihood's local maxima
(watershed at the minima between them), merges basins lighter than ``min_weight`` into a
neighbour, moment-matches a Gaussian to each (wrap-aware) and splits the components that fit
badly until the total variation to the likelihood is small: an `AzimuthMixture`, the type the
Gaussian-mixture filter (`binsim_loop.estimation.gmukf`) is seeded and updated with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binsim_loop.constants import TINY
from binsim_loop.geometry import wrap_angle

__all__ = ["AzimuthMixture", "azimuth_grid", "front_back_peaks", "mixture_summary"]

#: Modes lighter than this are merged into a neighbour by `mixture_summary`.
MIN_MODE_WEIGHT = 1e-3
#: Total variation between a mixture summary and its likelihood below which no mode is split.
MIXTURE_TOLERANCE = 0.04
#: Most components of a mixture summary.
MAX_COMPONENTS = 8
#: EM iterations after each split of a mixture component.
EM_ITERATIONS = 25
#: EM stops early when no mean or spread moves by more than this, rad ...
EM_TOLERANCE_RAD = 1e-5
#: ... and no weight by more than this.
EM_TOLERANCE_WEIGHT = 1e-5


def azimuth_grid(step_deg: float = 1.0) -> np.ndarray:
    """The likelihood grid over [-180°, 180°).

    Parameters
    ----------
    step_deg : float, deg
        Grid step; 360 must be a multiple of it.

    Returns
    -------
    ndarray, shape (360 / step_deg,), rad
        ``-π, -π + step, …, π - step``.
    """
    n = int(round(360.0 / step_deg))
    if not np.isclose(n * step_deg, 360.0):
        raise ValueError(f"360 deg is not a multiple of the grid step {step_deg:g} deg")
    return np.deg2rad(-180.0 + step_deg * np.arange(n))


@dataclass(frozen=True)
class AzimuthMixture:
    """A Gaussian mixture on the circle of azimuths (each component wrapped).

    Attributes
    ----------
    means : ndarray, shape (m,), rad
        Component means θ, in (-π, π], sorted by decreasing weight.
    variances : ndarray, shape (m,), rad²
    weights : ndarray, shape (m,)
        Probability mass of each mode, summing to 1.
    """

    means: np.ndarray
    variances: np.ndarray
    weights: np.ndarray

    def __len__(self) -> int:
        return len(self.means)

    def nearest(self, theta: float) -> tuple[int, float]:
        """The component whose mean is nearest an azimuth, on the circle.

        Parameters
        ----------
        theta : float, rad

        Returns
        -------
        index : int
        offset : float, rad
            Its mean minus ``theta``, wrapped to (-π, π].
        """
        offsets = wrap_angle(self.means - theta)
        index = int(np.argmin(np.abs(offsets)))
        return index, float(offsets[index])

    def density(self, theta, n_wraps: int = 2) -> np.ndarray:
        """Probability density of the wrapped mixture.

        Parameters
        ----------
        theta : float or ndarray, shape (n,), rad
        n_wraps : int
            Images ``θ + 2πk``, ``|k| ≤ n_wraps``, summed for each component.

        Returns
        -------
        ndarray, shape (n,), 1/rad
        """
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        d = wrap_angle(theta[:, None] - self.means[None, :])
        shifts = 2 * np.pi * np.arange(-n_wraps, n_wraps + 1)
        x = d[..., None] + shifts
        var = self.variances[None, :, None]
        g = np.exp(-0.5 * x**2 / var) / np.sqrt(2 * np.pi * var)
        return g.sum(axis=-1) @ self.weights

    def cell_masses(self, grid: np.ndarray) -> np.ndarray:
        """Probability of each grid cell ``[θ_i - Δ/2, θ_i + Δ/2)`` of a uniform circular grid.

        Parameters
        ----------
        grid : ndarray, shape (n,), rad
            Uniform grid covering the circle (e.g. `azimuth_grid`).

        Returns
        -------
        ndarray, shape (n,)
            Sums to 1 (up to the wrapped tails beyond ±(2 n_wraps + 1)π).
        """
        from scipy.special import ndtr

        step = 2 * np.pi / len(grid)
        d = wrap_angle(grid[:, None] - self.means[None, :])
        shifts = 2 * np.pi * np.arange(-2, 3)
        sigma = np.sqrt(self.variances)[None, :, None]
        upper = ndtr((d[..., None] + shifts + step / 2) / sigma)
        lower = ndtr((d[..., None] + shifts - step / 2) / sigma)
        return (upper - lower).sum(axis=-1) @ self.weights


def mixture_summary(
    grid: np.ndarray,
    likelihood: np.ndarray,
    min_weight: float = MIN_MODE_WEIGHT,
    tolerance: float = MIXTURE_TOLERANCE,
    max_components: int = MAX_COMPONENTS,
) -> AzimuthMixture:
    """Summarise a pseudo-likelihood on the circle as a Gaussian mixture, one component per mode.

    1. **Modes.** The circular grid is split into the basins of attraction of the local maxima
       (boundaries at the lowest point between two neighbouring maxima); a basin whose mass is
       below ``min_weight`` is merged into the neighbour it shares the higher boundary with.
       Each basin gives a component: weight = its mass, mean and variance = its moments
       measured from its peak (so the wrap at ±π does not matter), then refined by weighted EM
       on the grid (far, light tails of a basin would otherwise inflate its variance).
    2. **Fit.** The likelihood is read as samples of a density, so the mixture's density times
       the grid step should match it. While their total variation exceeds ``tolerance`` (a
       mode that is not Gaussian: the flat-topped, skewed lump where the front and back modes
       merge near ±90°), the component with the largest share of the misfit is split in two
       (means ``μ ± σ/√2``, variances ``σ²/2``: the same first two moments) and the mixture is
       refitted by weighted EM on the grid, up to ``max_components``.

    Variances are at least ``(Δ/2)²`` for a grid step Δ.

    Parameters
    ----------
    grid : ndarray, shape (n,), rad
        Uniform circular grid, ascending (e.g. `azimuth_grid`).
    likelihood : ndarray, shape (n,)
        Non-negative, not all zero (any normalisation).
    min_weight : float
        Smallest mass of a mode.
    tolerance : float
        Total variation at which the fit stops splitting components.
    max_components : int
        Most components of the result (at least the number of modes found).

    Returns
    -------
    AzimuthMixture
        Components sorted by decreasing weight; weights sum to 1.
    """
    grid = np.asarray(grid, dtype=float)
    p = np.asarray(likelihood, dtype=float)
    if p.shape != grid.shape or np.any(p < 0) or not np.any(p > 0):
        raise ValueError("the likelihood must be non-negative, not all zero, one value per angle")
    p = p / p.sum()
    step = 2 * np.pi / len(p)
    if np.all(p == p[0]):  # constant likelihood: one component, the uniform's moments
        return AzimuthMixture(np.array([0.0]), np.array([np.pi**2 / 3]), np.array([1.0]))
    means, variances, weights = _basin_components(grid, p, min_weight)
    # the basins' moments are inflated by far, light tails: EM first, split only if still poor
    means, variances, weights = _em_on_grid(grid, p, means, variances, weights, step)
    for _ in range(max(max_components - len(means), 0)):
        misfit = np.abs(_sampled_components(grid, means, variances, weights).sum(axis=1) - p)
        if 0.5 * misfit.sum() <= tolerance:
            break
        owner = np.argmax(_sampled_components(grid, means, variances, weights), axis=1)
        j = int(np.argmax(np.bincount(owner, weights=misfit, minlength=len(means))))
        half = np.sqrt(variances[j] / 2)
        means = np.concatenate([means, [wrap_angle(means[j] + half)]])
        means[j] = wrap_angle(means[j] - half)
        variances = np.concatenate([variances, [variances[j] / 2]])
        variances[j] /= 2
        weights = np.concatenate([weights, [weights[j] / 2]])
        weights[j] /= 2
        means, variances, weights = _em_on_grid(grid, p, means, variances, weights, step)
    keep = weights >= min_weight * 1e-3
    order = np.argsort(weights[keep])[::-1]
    weights = weights[keep][order]
    return AzimuthMixture(
        means=wrap_angle(means[keep][order]).reshape(-1),
        variances=variances[keep][order],
        weights=weights / weights.sum(),
    )


def _sampled_components(grid, means, variances, weights) -> np.ndarray:
    """``w_j N(θ_i; μ_j, σ_j²) Δ`` (nearest image), shape (n_grid, m)."""
    step = 2 * np.pi / len(grid)
    d = wrap_angle(grid[:, None] - means[None, :]).reshape(len(grid), -1)
    return weights * np.exp(-0.5 * d**2 / variances) / np.sqrt(2 * np.pi * variances) * step


def _em_on_grid(grid, p, means, variances, weights, step, iterations: int = EM_ITERATIONS):
    """Weighted EM of a circular Gaussian mixture to grid probabilities ``p`` (nearest image)."""
    floor = (step / 2) ** 2
    for _ in range(iterations):
        g = _sampled_components(grid, means, variances, weights)
        resp = g / np.maximum(g.sum(axis=1, keepdims=True), TINY) * p[:, None]
        mass = np.maximum(resp.sum(axis=0), TINY)
        d = wrap_angle(grid[:, None] - means[None, :]).reshape(len(grid), -1)
        shift = (resp * d).sum(axis=0) / mass
        means = wrap_angle(means + shift).reshape(-1)
        new_variances = np.maximum((resp * (d - shift) ** 2).sum(axis=0) / mass, floor)
        new_weights = mass / mass.sum()
        converged = (
            np.max(np.abs(shift)) < EM_TOLERANCE_RAD
            and np.max(np.abs(new_weights - weights)) < EM_TOLERANCE_WEIGHT
            and np.max(np.abs(np.sqrt(new_variances) - np.sqrt(variances))) < EM_TOLERANCE_RAD
        )
        variances, weights = new_variances, new_weights
        if converged:
            break
    return means, variances, weights


def _basin_components(grid: np.ndarray, p: np.ndarray, min_weight: float):
    """One moment-matched component per basin of attraction of the maxima of ``p`` (sum 1)."""
    n = len(p)
    step = 2 * np.pi / n
    # roll so the global minimum comes first: no basin then crosses the ends of the array
    shift = int(np.argmin(p))
    q = np.roll(p, -shift)
    is_peak = (q > np.roll(q, 1)) & (q >= np.roll(q, -1))
    peaks = list(np.flatnonzero(is_peak))
    if not peaks:  # constant likelihood: one component, the uniform distribution's moments
        return np.array([0.0]), np.array([np.pi**2 / 3]), np.array([1.0])
    # basin j spans [starts[j], starts[j + 1]); boundaries at the minima between peaks
    pairs = zip(peaks[:-1], peaks[1:], strict=True)
    starts = [0] + [a + 1 + int(np.argmin(q[a + 1 : b])) for a, b in pairs]
    csum = np.concatenate([[0.0], np.cumsum(q)])

    def mass(j):
        end = starts[j + 1] if j + 1 < len(starts) else n
        return csum[end] - csum[starts[j]]

    while len(peaks) > 1:
        masses = [mass(j) for j in range(len(peaks))]
        j = int(np.argmin(masses))
        if masses[j] >= min_weight:
            break
        # saddle heights on either side (the ends of the array are the global minimum)
        left = q[starts[j] - 1] if j > 0 else -1.0
        right = q[starts[j + 1]] if j + 1 < len(starts) else -1.0
        other = j - 1 if left >= right else j + 1
        keep = other if q[peaks[other]] >= q[peaks[j]] else j
        lo, hi = min(j, other), max(j, other)
        peaks[lo] = peaks[keep]
        del peaks[hi]
        del starts[hi]

    means, variances, weights = [], [], []
    idx = np.arange(n)
    for j, peak in enumerate(peaks):
        end = starts[j + 1] if j + 1 < len(starts) else n
        w = q[starts[j] : end]
        d = (idx[starts[j] : end] - peak) * step
        weight = w.sum()
        if weight <= 0:
            continue
        mean_d = np.dot(w, d) / weight
        means.append(wrap_angle(grid[(peak + shift) % n] + mean_d))
        variances.append(max(np.dot(w, (d - mean_d) ** 2) / weight, (step / 2) ** 2))
        weights.append(weight)
    return np.asarray(means), np.asarray(variances), np.asarray(weights) / np.sum(weights)


def front_back_peaks(grid: np.ndarray, likelihood: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The best azimuth of each likelihood and its front/back counterpart.

    ``best`` is the global maximum; ``mirror`` the highest local maximum on the other side of
    the interaural axis (``cos θ`` of the other sign; θ = ±90° counts as front), which for a
    real head sits near, not exactly at, ``π - best``. Both are refined by a parabola through
    the log-likelihood at the grid point and its neighbours.

    Parameters
    ----------
    grid : ndarray, shape (n_grid,), rad
        Uniform circular grid.
    likelihood : ndarray, shape (..., n_grid)
        Non-negative.

    Returns
    -------
    best, mirror : ndarray, shape (...), rad
        In (-π, π]; ``mirror`` is NaN where the other side holds no local maximum.
    """
    p = np.asarray(likelihood, dtype=float)
    step = 2 * np.pi / len(grid)
    log_p = np.log(np.maximum(p, TINY))
    up, down = np.roll(log_p, -1, axis=-1), np.roll(log_p, 1, axis=-1)
    peaks = (log_p > down) & (log_p >= up)
    best = np.argmax(log_p, axis=-1)
    front = np.cos(grid) >= -1e-12
    other = front[None, :] != front[best][..., None] if p.ndim > 1 else front != front[best]
    candidates = np.where(peaks & other, log_p, -np.inf)
    mirror = np.argmax(candidates, axis=-1)
    has_mirror = np.isfinite(np.take_along_axis(candidates, mirror[..., None], axis=-1)[..., 0])

    def refine(i):
        ii = i[..., None]
        a = np.take_along_axis(down, ii, axis=-1)[..., 0]
        b = np.take_along_axis(log_p, ii, axis=-1)[..., 0]
        c = np.take_along_axis(up, ii, axis=-1)[..., 0]
        second = a - 2 * b + c
        offset = np.where(second < 0, 0.5 * (a - c) / np.where(second < 0, second, -1.0), 0.0)
        return wrap_angle(grid[i] + np.clip(offset, -0.5, 0.5) * step)

    return refine(best), np.where(has_mirror, refine(mirror), np.nan)
