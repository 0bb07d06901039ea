"""Gaussian-mixture square-root UKF (GMsrUKF): the belief on the source, front/back kept apart.

The belief is a weighted sum of Gaussian components in the head frame, each carried by a
square-root UKF (`binsim_loop.estimation.ukf`, the same code as the planner's). What is heard is the
azimuth pseudo-likelihood summarised as a Gaussian mixture in θ, ``Σ_j π_j N(θ; μ_j, σ_j²)``
(`binsim_loop.cues`). Bayes' rule with a mixture prior and a mixture likelihood is a mixture of
every pair (Gaussian-sum filter, Alspach & Sorenson 1972): component i updated with mode j
(srUKF update with the measurement μ_j of the azimuth, noise σ_j², innovation wrapped to
(-π, π]) gets the weight ``w_i π_j N(μ_j; θ̂_ij, S_ij)``, with θ̂_ij and S_ij the UKF-predicted
azimuth and its variance (σ_j² included). Then negligible components are pruned, close ones
merged by moment matching, and the number capped.

`initial_mixture` builds the belief from the first pseudo-likelihood when the range is unknown:
components along each azimuth mode at ranges spread log-uniformly over ``range_m``, with a
radial spread about the spacing and a tangential spread ``r σ_θ``. `handoff` gives the planner
one Gaussian: the heaviest component or the moment-matched mixture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binsim_loop.cues import AzimuthMixture
from binsim_loop.cues.itd_model import position_azimuth
from binsim_loop.estimation import ukf
from binsim_loop.geometry import wrap_angle

__all__ = [
    "Mixture",
    "MixtureSettings",
    "handoff",
    "initial_mixture",
    "mixture_from_gaussian",
    "moment_match",
    "pairwise_update",
    "predict",
    "reduce",
    "unheard_mixture",
    "update",
]


@dataclass(frozen=True)
class Mixture:
    """A Gaussian mixture on the source position in the head frame.

    Attributes
    ----------
    weights : ndarray, shape (c,)
        Sum to one.
    means : ndarray, shape (c, 2), m
    sqrt_covs : ndarray, shape (c, 2, 2), m
        Lower Cholesky factors of the covariances.
    """

    weights: np.ndarray
    means: np.ndarray
    sqrt_covs: np.ndarray

    @property
    def covs(self) -> np.ndarray:
        """Covariances, shape (c, 2, 2), m²."""
        return self.sqrt_covs @ np.swapaxes(self.sqrt_covs, -1, -2)

    def __len__(self) -> int:
        return len(self.weights)


@dataclass(frozen=True)
class MixtureSettings:
    """How the mixture is kept small, and the sigma points of its srUKFs.

    Attributes
    ----------
    prune_below : float
        Components lighter than this are dropped (after renormalising).
    merge_distance : float
        Components whose means are closer than this Mahalanobis distance (under the heavier
        one's covariance) are merged by moment matching.
    max_components : int
        At most this many components are kept (the heaviest).
    params : ukf.UnscentedParams
    """

    prune_below: float = 1e-3
    merge_distance: float = 0.5
    max_components: int = 16
    params: ukf.UnscentedParams = ukf.DEFAULT_PARAMS


def mixture_from_gaussian(mean: np.ndarray, cov: np.ndarray) -> Mixture:
    """A one-component mixture.

    Parameters
    ----------
    mean : ndarray, shape (2,), m
    cov : ndarray, shape (2, 2), m²

    Returns
    -------
    Mixture
    """
    mean = np.asarray(mean, dtype=float)
    return Mixture(np.ones(1), mean[None, :], np.linalg.cholesky(np.asarray(cov, float))[None])


def initial_mixture(
    modes: AzimuthMixture, range_m: tuple[float, float], n_ranges: int, settings: MixtureSettings
) -> Mixture:
    """The belief after a first listen, when the range is unknown.

    For each azimuth mode j and each of ``n_ranges`` ranges ``r_k`` log-spaced over
    ``range_m``: a component at ``r_k`` in the direction μ_j with weight ``π_j / n_ranges``,
    radial standard deviation the local spacing of the ranges, tangential ``r_k σ_j``.

    Parameters
    ----------
    modes : AzimuthMixture
    range_m : (float, float), m
    n_ranges : int
    settings : MixtureSettings

    Returns
    -------
    Mixture
    """
    r_lo, r_hi = range_m
    if n_ranges == 1:
        ranges = np.array([np.sqrt(r_lo * r_hi)])
        spacing = np.array([(r_hi - r_lo) / 2])
    else:
        ranges = np.geomspace(r_lo, r_hi, n_ranges)
        ratio = ranges[1] / ranges[0]
        spacing = ranges * (np.sqrt(ratio) - 1 / np.sqrt(ratio))  # width of each range's cell
    theta = modes.means[:, None]
    # unit vectors along the bearing and across it, head frame (y to the left, z to the front)
    radial = np.stack([-np.sin(theta), np.cos(theta)], axis=-1)  # (m, 1, 2)
    tangential = np.stack([-np.cos(theta), -np.sin(theta)], axis=-1)
    means = ranges[None, :, None] * radial
    sd_r = np.broadcast_to(spacing[None, :], means.shape[:2])
    sd_t = ranges[None, :] * np.sqrt(modes.variances)[:, None]
    # covariance = sd_r² a aᵀ + sd_t² b bᵀ with (a, b) orthonormal
    radial = np.broadcast_to(radial, means.shape)
    tangential = np.broadcast_to(tangential, means.shape)
    covs = (sd_r**2)[..., None, None] * radial[..., :, None] * radial[..., None, :]
    covs = covs + (sd_t**2)[..., None, None] * tangential[..., :, None] * tangential[..., None, :]
    weights = np.repeat(modes.weights[:, None] / n_ranges, n_ranges, axis=1)
    mixture = Mixture(
        weights.reshape(-1) / weights.sum(),
        means.reshape(-1, 2),
        np.linalg.cholesky(covs.reshape(-1, 2, 2)),
    )
    return reduce(mixture, settings)


#: Azimuths of the belief before anything was heard (`unheard_mixture`).
UNHEARD_AZIMUTHS = 8


def unheard_mixture(range_m: tuple[float, float], settings: MixtureSettings) -> Mixture:
    """The belief of a ``listen`` prior before its first window hears the source.

    Uniform in azimuth and over the ranges, within the cap on components: `UNHEARD_AZIMUTHS`
    equally weighted directions (each a mode half their spacing wide), times as many ranges
    of ``range_m`` as ``settings.max_components`` allows (`initial_mixture`). The loop builds
    the listen prior from the first window that hears the source (the posterior of a
    uniform-azimuth prior), so this belief only stands in until then.

    Parameters
    ----------
    range_m : (float, float), m
    settings : MixtureSettings

    Returns
    -------
    Mixture
    """
    n = min(UNHEARD_AZIMUTHS, settings.max_components)
    spacing = 2 * np.pi / n
    modes = AzimuthMixture(
        means=wrap_angle(-np.pi + spacing * (np.arange(n) + 0.5)),
        variances=np.full(n, (spacing / 2) ** 2),
        weights=np.full(n, 1.0 / n),
    )
    return initial_mixture(modes, range_m, max(settings.max_components // n, 1), settings)


def predict(mixture: Mixture, u: np.ndarray, sqrt_q: np.ndarray | None, params) -> Mixture:
    """Every component through the head's motion, eq. (1)/(3), with additive Q.

    Parameters
    ----------
    mixture : Mixture
    u : ndarray, shape (3,)
        ``(T_y, T_z, φ)``, m, m, rad.
    sqrt_q : ndarray, shape (2, 2), m, or None
    params : ukf.UnscentedParams

    Returns
    -------
    Mixture
        Same weights.
    """
    means, sqrt_covs = ukf.predict(
        mixture.means, mixture.sqrt_covs, np.asarray(u, float), sqrt_q, params
    )
    return Mixture(mixture.weights, means, sqrt_covs)


def pairwise_update(mixture: Mixture, modes: AzimuthMixture, params):
    """Every component updated with every mode's azimuth, by the srUKF (c·m updates at once).

    Parameters
    ----------
    mixture : Mixture
        c components.
    modes : AzimuthMixture
        m modes.
    params
        The srUKF's sigma-point parameters.

    Returns
    -------
    means : ndarray, shape (c, m, 2), m
    sqrt_covs : ndarray, shape (c, m, 2, 2), m
    stats
        `binsim_loop.estimation.ukf.update`'s, its ``log_likelihood`` of shape (c, m).
    """
    c, m = len(mixture), len(modes.means)
    means = np.broadcast_to(mixture.means[:, None, :], (c, m, 2))
    sqrt_covs = np.broadcast_to(mixture.sqrt_covs[:, None], (c, m, 2, 2))
    z = np.broadcast_to(modes.means[None, :], (c, m))
    r = np.broadcast_to(modes.variances[None, :], (c, m))
    return ukf.update(means, sqrt_covs, z, position_azimuth, r, params, innovation="angle")


def update(mixture: Mixture, modes: AzimuthMixture, settings: MixtureSettings) -> Mixture:
    """Gaussian-sum update with an azimuth mixture, then `reduce`.

    Parameters
    ----------
    mixture : Mixture
        c components.
    modes : AzimuthMixture
        m modes of the pseudo-likelihood.
    settings : MixtureSettings

    Returns
    -------
    Mixture
        Up to c·m components before reduction; weights ``∝ w_i π_j N(μ_j; θ̂_ij, S_ij)``.
    """
    new_means, new_sqrt, stats = pairwise_update(mixture, modes, settings.params)
    log_w = (
        np.log(np.maximum(mixture.weights, 1e-300))[:, None]
        + np.log(np.maximum(modes.weights, 1e-300))[None, :]
        + stats.log_likelihood
    )
    log_w = log_w.reshape(-1)
    weights = np.exp(log_w - log_w.max())
    updated = Mixture(weights / weights.sum(), new_means.reshape(-1, 2), new_sqrt.reshape(-1, 2, 2))
    return reduce(updated, settings)


def moment_match(mixture: Mixture) -> tuple[np.ndarray, np.ndarray]:
    """The Gaussian with the mixture's mean and covariance.

    Parameters
    ----------
    mixture : Mixture

    Returns
    -------
    mean : ndarray, shape (2,), m
    cov : ndarray, shape (2, 2), m²
    """
    w = mixture.weights / mixture.weights.sum()
    mean = w @ mixture.means
    d = mixture.means - mean
    cov = np.einsum("c,cij->ij", w, mixture.covs) + np.einsum("c,ci,cj->ij", w, d, d)
    return mean, 0.5 * (cov + cov.T)


def reduce(mixture: Mixture, settings: MixtureSettings) -> Mixture:
    """Prune light components, merge close ones (moment matching), cap the number.

    Parameters
    ----------
    mixture : Mixture
    settings : MixtureSettings

    Returns
    -------
    Mixture
        Sorted by decreasing weight, weights summing to one.
    """
    w = mixture.weights / mixture.weights.sum()
    order = np.argsort(-w, kind="stable")
    keep = order[w[order] >= settings.prune_below]
    if len(keep) == 0:
        keep = order[:1]
    w, means, sqrt_covs = w[keep], mixture.means[keep], mixture.sqrt_covs[keep]
    # greedy merging around the heaviest remaining component
    merged_w, merged_m, merged_s = [], [], []
    left = np.ones(len(w), dtype=bool)
    while left.any():
        i = int(np.flatnonzero(left)[0])
        d = np.linalg.solve(sqrt_covs[i], (means - means[i]).T)  # whitened by component i
        close = left & (np.sum(d**2, axis=0) < settings.merge_distance**2)
        close[i] = True
        group = Mixture(w[close], means[close], sqrt_covs[close])
        if close.sum() == 1:
            merged_m.append(means[i])
            merged_s.append(sqrt_covs[i])
        else:
            mean, cov = moment_match(group)
            merged_m.append(mean)
            merged_s.append(np.linalg.cholesky(cov))
        merged_w.append(w[close].sum())
        left &= ~close
    w = np.array(merged_w)
    order = np.argsort(-w, kind="stable")[: settings.max_components]
    w = w[order]
    return Mixture(w / w.sum(), np.array(merged_m)[order], np.array(merged_s)[order])


def handoff(mixture: Mixture, kind: str = "max_weight") -> tuple[np.ndarray, np.ndarray]:
    """The Gaussian given to the planner.

    Parameters
    ----------
    mixture : Mixture
    kind : {"max_weight", "moment_matched"}

    Returns
    -------
    mean : ndarray, shape (2,), m
    cov : ndarray, shape (2, 2), m²
    """
    if kind == "moment_matched":
        return moment_match(mixture)
    if kind != "max_weight":
        raise ValueError(f"handoff must be 'max_weight' or 'moment_matched', not {kind!r}")
    i = int(np.argmax(mixture.weights))
    return mixture.means[i].copy(), mixture.covs[i]
