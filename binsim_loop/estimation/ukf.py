"""Square-root unscented Kalman filter (van der Merwe & Wan 2001) for the source position.

State ``x = (e_y, e_z)``: the source in the head frame (m), belief ``N(mean, S Sᵀ)`` carried by
its lower Cholesky factor ``S``. Everything here is a pure function of arrays, written against
the array namespace of `binsim_loop.dual`, so the same code runs on floats (the filter) and on
dual numbers (the planner differentiating eq. (9)).

- Sigma points: the 2n+1 points ``mean``, ``mean ± sqrt(n+λ) S[:, i]`` from the columns of the
  lower Cholesky factor, ``λ = α²(n+κ) - n``, with the usual mean and covariance weights
  (`UnscentedParams`; defaults α = 1, β = 2, κ = 0, whose weights are non-negative for n = 2:
  ``W0m = 0``, ``W0c = 2``, ``Wi = 1/4``).
- `predict`: the rigid motion of eq. (3) (or an injected motion) with additive noise ``Q``: the
  new factor is the triangular factor of the weighted sigma-point deviations and ``sqrt(Q)``
  (a QR, `binsim_loop.dual.tria`), followed by a Cholesky downdate if the zeroth covariance
  weight is negative.
- `update`: scalar measurement ``z = h(x) + v``, ``v ~ N(0, R)`` with an injected ``h`` (the
  ITD model of eq. (2), or the azimuth with the innovation wrapped to (-π, π]); the factor is
  downdated by the rank-one term ``K sqrt(S_z)`` (`binsim_loop.dual.cholupdate`), never by
  re-factorising a covariance.
- `entropy`: eq. (4), ``H = ½ log((2πe)^n det P) = (n/2) log(2πe) + Σ log S_ii`` (nats).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from binsim_loop import dual
from binsim_loop.dual import array_namespace
from binsim_loop.geometry import motion as rigid_motion  # eq. (3): its one implementation
from binsim_loop.geometry import wrap_angle

__all__ = [
    "Innovation",
    "MeasurementPrediction",
    "SigmaWeights",
    "UnscentedParams",
    "entropy",
    "gaussian_entropy",
    "nees",
    "predict",
    "predict_measurement",
    "predict_rigid",
    "rigid_motion",
    "sigma_points",
    "simulate_measurement",
    "update",
    "update_with_prediction",
    "wrap_innovation",
]

#: Relative floor on the squared diagonal in Cholesky downdates (see `dual.cholupdate`).
DOWNDATE_FLOOR = float(np.finfo(float).eps)

InnovationKind = Literal["plain", "angle"]


@dataclass(frozen=True)
class SigmaWeights:
    """Unscented-transform weights for dimension n.

    Attributes
    ----------
    mean : ndarray, shape (2n+1,)
        ``W0m = λ/(n+λ)``, ``Wim = 1/(2(n+λ))``.
    cov : ndarray, shape (2n+1,)
        ``W0c = W0m + 1 - α² + β``, ``Wic = Wim``.
    scale : float
        ``sqrt(n + λ)``, the spread of the sigma points in units of the factor's columns.
    """

    mean: np.ndarray
    cov: np.ndarray
    scale: float


@functools.lru_cache(maxsize=256)
def _weights(alpha: float, beta: float, kappa: float, n: int) -> SigmaWeights:
    lam = alpha * alpha * (n + kappa) - n
    if n + lam <= 0:
        raise ValueError(f"n + λ = {n + lam} must be positive (α={alpha}, κ={kappa}, n={n})")
    wm = np.full(2 * n + 1, 0.5 / (n + lam))
    wm[0] = lam / (n + lam)
    wc = wm.copy()
    wc[0] += 1.0 - alpha * alpha + beta
    wm.flags.writeable = False
    wc.flags.writeable = False
    return SigmaWeights(wm, wc, float(np.sqrt(n + lam)))


@dataclass(frozen=True)
class UnscentedParams:
    """Sigma-point parameters (α, β, κ) of the unscented transform.

    Parameters
    ----------
    alpha : float
        Spread of the sigma points, default 1.
    beta : float
        Prior-knowledge term in the zeroth covariance weight, default 2 (optimal for Gaussians).
    kappa : float
        Secondary scaling, default 0.
    """

    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0

    def lam(self, n: int) -> float:
        """``λ = α²(n + κ) - n`` for dimension n."""
        return self.alpha**2 * (n + self.kappa) - n

    def weights(self, n: int) -> SigmaWeights:
        """Mean and covariance weights and the sigma-point scale for dimension n."""
        return _weights(float(self.alpha), float(self.beta), float(self.kappa), int(n))


DEFAULT_PARAMS = UnscentedParams()


@dataclass(frozen=True)
class MeasurementPrediction:
    """Unscented prediction of a scalar measurement.

    Attributes
    ----------
    z_mean : ndarray or Dual, shape (...)
        Predicted measurement ẑ (unit of the measurement).
    variance : ndarray or Dual, shape (...)
        Predicted measurement variance ``S_z``, including R.
    cross_cov : ndarray or Dual, shape (..., n)
        Cross-covariance ``P_xz`` of state and measurement.
    """

    z_mean: Any
    variance: Any
    cross_cov: Any

    def log_likelihood(self, z: Any) -> Any:
        """``log N(z; ẑ, S_z)`` (plain innovation), e.g. for mixture weights."""
        xp = array_namespace(z, self.z_mean, self.variance)
        nu = z - self.z_mean
        return -0.5 * (xp.log(2.0 * np.pi * self.variance) + nu * nu / self.variance)


@dataclass(frozen=True)
class Innovation:
    """Statistics of one measurement update.

    Attributes
    ----------
    innovation : ndarray or Dual, shape (...)
        ``z - ẑ`` (wrapped to (-π, π] for angles).
    z_mean : ndarray or Dual, shape (...)
    variance : ndarray or Dual, shape (...)
        ``S_z``, including R.
    """

    innovation: Any
    z_mean: Any
    variance: Any

    @property
    def log_likelihood(self) -> Any:
        """``log N(ν; 0, S_z)``: the measurement's likelihood under the prediction."""
        xp = array_namespace(self.innovation, self.variance)
        nu = self.innovation
        return -0.5 * (xp.log(2.0 * np.pi * self.variance) + nu * nu / self.variance)


#: The wrap of an angular innovation to (-π, π] (`binsim_loop.geometry.wrap_angle`).
wrap_innovation = wrap_angle


def sigma_points(mean: Any, sqrt_cov: Any, params: UnscentedParams = DEFAULT_PARAMS) -> Any:
    """The 2n+1 sigma points from the columns of the lower Cholesky factor.

    Parameters
    ----------
    mean : ndarray or Dual, shape (..., n)
    sqrt_cov : ndarray or Dual, shape (..., n, n)
        Lower Cholesky factor S, ``P = S Sᵀ``.
    params : UnscentedParams

    Returns
    -------
    ndarray or Dual, shape (..., 2n+1, n)
        Row 0 the mean, rows 1..n ``mean + scale S[:, i]``, rows n+1..2n ``mean - scale S[:, i]``.
    """
    xp = array_namespace(mean, sqrt_cov)
    n = np.shape(dual.value(mean))[-1]
    w = params.weights(n)
    spread = w.scale * xp.swapaxes(sqrt_cov, -1, -2)  # row i = column i of S
    center = mean[..., None, :]
    plus = center + spread
    first = xp.broadcast_to(center, tuple(plus.shape[:-2]) + (1, n))
    return xp.concatenate([first, plus, center - spread], axis=-2)


def predict(
    mean: Any,
    sqrt_cov: Any,
    u: Any,
    sqrt_q: np.ndarray | None = None,
    params: UnscentedParams = DEFAULT_PARAMS,
    motion_fn: Callable[[Any, Any], Any] = rigid_motion,
) -> tuple[Any, Any]:
    """SrUKF time update through the motion of eq. (1)/(3) with additive noise Q.

    Parameters
    ----------
    mean : ndarray or Dual, shape (..., n), m
    sqrt_cov : ndarray or Dual, shape (..., n, n), m
        Lower Cholesky factor of the covariance.
    u : ndarray or Dual, shape (..., 3)
        Control ``(T_y, T_z, φ)`` (m, m, rad), broadcast against ``mean``'s batch axes.
    sqrt_q : ndarray, shape (n, n), m, optional
        Any square root of the dynamic-noise covariance Q (``Q = sqrt_q sqrt_qᵀ``). None: Q = 0.
    params : UnscentedParams
    motion_fn : callable, optional
        ``motion_fn(x, u)`` with x of shape (..., 2n+1, n) and u of shape (..., 1, 3); default
        `rigid_motion` (eq. (3)).

    Returns
    -------
    mean : ndarray or Dual, shape (..., n), m
    sqrt_cov : ndarray or Dual, shape (..., n, n), m
        Lower-triangular with positive diagonal.
    """
    if type(u) is not dual.Dual:
        u = np.asarray(u, dtype=float)
    xp = array_namespace(mean, sqrt_cov, u)
    n = np.shape(dual.value(mean))[-1]
    w = params.weights(n)
    x = sigma_points(mean, sqrt_cov, params)
    y = motion_fn(x, u[..., None, :])
    new_mean = xp.einsum("s,...si->...i", w.mean, y)
    dev = y - new_mean[..., None, :]
    # columns of the compound matrix [sqrt(Wc_i) (Y_i - mean), sqrt(Q)], stored as rows here
    blocks = [dev[..., 1:, :] * np.sqrt(w.cov[1:])[:, None]]
    if w.cov[0] > 0:
        blocks.append(dev[..., :1, :] * np.sqrt(w.cov[0]))
    if sqrt_q is not None:
        sq = np.asarray(sqrt_q, dtype=float).T
        blocks.append(np.broadcast_to(sq, tuple(blocks[0].shape[:-2]) + sq.shape))
    compound = xp.concatenate(blocks, axis=-2) if len(blocks) > 1 else blocks[0]
    new_sqrt = dual.tria(xp.swapaxes(compound, -1, -2))
    if w.cov[0] < 0:
        new_sqrt = dual.cholupdate(
            new_sqrt, dev[..., 0, :] * np.sqrt(-w.cov[0]), -1.0, floor=DOWNDATE_FLOOR
        )
    return new_mean, new_sqrt


def predict_rigid(mean: Any, sqrt_cov: Any, u: Any) -> tuple[Any, Any]:
    """SrUKF time update for a noiseless rigid motion, eq. (3), in closed form.

    The unscented transform is exact for affine maps, so `predict` with ``sqrt_q=None`` and
    the rigid motion returns ``mean' = R(φ)ᵀ (mean - T)`` and ``P' = R(φ)ᵀ P R(φ)`` for any
    (α, β, κ). This computes the same thing directly: the lower factor of
    ``M = R(φ)ᵀ S`` from its first row and ``det M = det S = S_00 S_11`` (a rotation keeps the
    determinant, so the second diagonal entry needs no subtraction). It is the prediction used
    inside the planner, where Q = 0 (tests check it against `predict`).

    Parameters
    ----------
    mean : ndarray or Dual, shape (..., 2), m
    sqrt_cov : ndarray or Dual, shape (..., 2, 2), m
        Lower Cholesky factor.
    u : ndarray or Dual, shape (..., 3)
        ``(T_y, T_z, φ)``, m, m, rad.

    Returns
    -------
    mean : ndarray or Dual, shape (..., 2), m
    sqrt_cov : ndarray or Dual, shape (..., 2, 2), m
    """
    if type(u) is not dual.Dual:
        u = np.asarray(u, dtype=float)
    xp = array_namespace(mean, sqrt_cov, u)
    new_mean = rigid_motion(mean, u)
    phi = u[..., 2]
    c, s = xp.cos(phi), xp.sin(phi)
    a, b, d = sqrt_cov[..., 0, 0], sqrt_cov[..., 1, 0], sqrt_cov[..., 1, 1]
    # M = Rᵀ S = [[c a + s b, s d], [c b - s a, c d]]
    m00, m01 = c * a + s * b, s * d
    m10, m11 = c * b - s * a, c * d
    l00 = xp.sqrt(m00 * m00 + m01 * m01)
    l10 = (m00 * m10 + m01 * m11) / l00
    l11 = (a * d) / l00
    return new_mean, dual.assemble([[l00, 0.0], [l10, l11]])


def predict_measurement(
    mean: Any,
    sqrt_cov: Any,
    measurement_fn: Callable[[Any], Any],
    r: float,
    params: UnscentedParams = DEFAULT_PARAMS,
    innovation: InnovationKind = "plain",
) -> MeasurementPrediction:
    """Unscented prediction of the scalar measurement: ẑ, ``S_z`` (with R) and ``P_xz``.

    Parameters
    ----------
    mean : ndarray or Dual, shape (..., n)
    sqrt_cov : ndarray or Dual, shape (..., n, n)
    measurement_fn : callable
        ``h(x)`` mapping positions of shape (..., n) to measurements of shape (...), e.g.
        `binsim_loop.cues.itd_model.ItdModel.of_position` (s) or an azimuth (rad).
    r : float
        Measurement-noise variance R (unit of the measurement, squared).
    params : UnscentedParams
    innovation : {"plain", "angle"}
        ``"angle"``: the measurement is an angle; ẑ is the weighted circular mean and the
        deviations are wrapped to (-π, π].

    Returns
    -------
    MeasurementPrediction
    """
    xp = array_namespace(mean, sqrt_cov)
    n = np.shape(dual.value(mean))[-1]
    w = params.weights(n)
    x = sigma_points(mean, sqrt_cov, params)
    z = measurement_fn(x)
    if innovation == "angle":
        z_mean = xp.arctan2(
            xp.einsum("s,...s->...", w.mean, xp.sin(z)), xp.einsum("s,...s->...", w.mean, xp.cos(z))
        )
        dz = wrap_innovation(z - z_mean[..., None])
    elif innovation == "plain":
        z_mean = xp.einsum("s,...s->...", w.mean, z)
        dz = z - z_mean[..., None]
    else:
        raise ValueError(f"innovation must be 'plain' or 'angle', not {innovation!r}")
    wdz = dz * w.cov
    variance = xp.sum(wdz * dz, axis=-1) + r
    cross_cov = xp.einsum("...s,...si->...i", wdz, x - mean[..., None, :])
    return MeasurementPrediction(z_mean, variance, cross_cov)


def update_with_prediction(
    mean: Any,
    sqrt_cov: Any,
    z: Any,
    prediction: MeasurementPrediction,
    innovation: InnovationKind = "plain",
) -> tuple[Any, Any, Innovation]:
    """SrUKF measurement update from an already computed `MeasurementPrediction`.

    ``K = P_xz / S_z``, ``mean' = mean + K ν``, and the factor is downdated by the rank-one term
    ``U = K sqrt(S_z) = P_xz / sqrt(S_z)``: ``S' S'ᵀ = S Sᵀ - U Uᵀ``.

    Parameters
    ----------
    mean : ndarray or Dual, shape (..., n)
    sqrt_cov : ndarray or Dual, shape (..., n, n)
    z : float, ndarray or Dual, shape (...)
        The measurement.
    prediction : MeasurementPrediction
        From `predict_measurement` on the same ``mean`` and ``sqrt_cov``.
    innovation : {"plain", "angle"}

    Returns
    -------
    mean : ndarray or Dual, shape (..., n)
    sqrt_cov : ndarray or Dual, shape (..., n, n)
    stats : Innovation
    """
    xp = array_namespace(mean, sqrt_cov, z, prediction.variance)
    nu = z - prediction.z_mean
    if innovation == "angle":
        nu = wrap_innovation(nu)
    gain = prediction.cross_cov / prediction.variance[..., None]
    new_mean = mean + gain * nu[..., None]
    u = prediction.cross_cov / xp.sqrt(prediction.variance)[..., None]
    new_sqrt = dual.cholupdate(sqrt_cov, u, -1.0, floor=DOWNDATE_FLOOR)
    return new_mean, new_sqrt, Innovation(nu, prediction.z_mean, prediction.variance)


def update(
    mean: Any,
    sqrt_cov: Any,
    z: Any,
    measurement_fn: Callable[[Any], Any],
    r: float,
    params: UnscentedParams = DEFAULT_PARAMS,
    innovation: InnovationKind = "plain",
) -> tuple[Any, Any, Innovation]:
    """SrUKF measurement update with a scalar measurement ``z = h(x) + v``, ``v ~ N(0, R)``.

    Parameters
    ----------
    mean : ndarray or Dual, shape (..., n)
    sqrt_cov : ndarray or Dual, shape (..., n, n)
    z : float, ndarray or Dual, shape (...)
    measurement_fn : callable
        ``h(x)``, positions (..., n) → measurements (...).
    r : float
        Noise variance R.
    params : UnscentedParams
    innovation : {"plain", "angle"}
        ``"angle"`` wraps the innovation (and the sigma-point deviations) to (-π, π].

    Returns
    -------
    mean : ndarray or Dual, shape (..., n)
    sqrt_cov : ndarray or Dual, shape (..., n, n)
    stats : Innovation
        Innovation, ẑ and ``S_z`` (for mixture weights ``N(z; ẑ, S_z)``).
    """
    pred = predict_measurement(mean, sqrt_cov, measurement_fn, r, params, innovation)
    return update_with_prediction(mean, sqrt_cov, z, pred, innovation)


def entropy(sqrt_cov: Any) -> Any:
    """Eq. (4): entropy of ``N(·, S Sᵀ)``, ``(n/2) log(2πe) + Σ_i log |S_ii|`` (nats).

    Parameters
    ----------
    sqrt_cov : ndarray or Dual, shape (..., n, n)
        Triangular factor.

    Returns
    -------
    ndarray or Dual, shape (...), nats
    """
    xp = array_namespace(sqrt_cov)
    n = np.shape(dual.value(sqrt_cov))[-1]
    total = 0.5 * n * np.log(2.0 * np.pi * np.e)
    for i in range(n):
        total = total + xp.log(xp.abs(sqrt_cov[..., i, i]))
    return total


def gaussian_entropy(cov: np.ndarray) -> np.ndarray:
    """Eq. (4) from a covariance: ``½ log((2πe)^n det P)`` (nats).

    Parameters
    ----------
    cov : ndarray, shape (..., n, n)

    Returns
    -------
    ndarray, shape (...), nats
    """
    cov = np.asarray(cov, dtype=float)
    n = cov.shape[-1]
    _, logdet = np.linalg.slogdet(cov)
    return 0.5 * (n * np.log(2.0 * np.pi * np.e) + logdet)


def simulate_measurement(
    x_true: np.ndarray, itd_model: Any, r: float, rng: np.random.Generator
) -> np.ndarray:
    """Model-mode measurement, eq. (2): ``z = h̄(θ(x_true)) + v``, ``v ~ N(0, R)``.

    Parameters
    ----------
    x_true : ndarray, shape (..., 2), m
        True source position(s) in the head frame.
    itd_model : ItdModel or callable
        An `binsim_loop.cues.itd_model.ItdModel` (its ``of_position`` is used) or any ``h(x)``.
    r : float, s²
        Noise variance R.
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (...), s
    """
    h = getattr(itd_model, "of_position", itd_model)
    clean = np.asarray(h(np.asarray(x_true, dtype=float)), dtype=float)
    return clean + np.sqrt(r) * rng.standard_normal(clean.shape)


def nees(x_true: np.ndarray, mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Normalised estimation error squared, ``(x - x̂)ᵀ P⁻¹ (x - x̂)``.

    Parameters
    ----------
    x_true, mean : ndarray, shape (..., n)
    cov : ndarray, shape (..., n, n)

    Returns
    -------
    ndarray, shape (...)
        χ²_n distributed for a consistent filter.
    """
    err = np.asarray(x_true, dtype=float) - np.asarray(mean, dtype=float)
    sol = np.linalg.solve(np.asarray(cov, dtype=float), err[..., None])[..., 0]
    return np.sum(err * sol, axis=-1)
