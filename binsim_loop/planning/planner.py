"""N-step-ahead information-based planner: J_N of eq. (9) and its projected-gradient minimum.

From a Gaussian belief ``N(x̂_k, P_k)`` on the source position (head frame, m), an ITD model
h̄ (eq. (2), noise variance R) and a control sequence ``ū_N = (u_k, …, u_{k+N-1})``,
``u = (T_y, T_z, φ)`` (m, m, rad), the expected posterior entropy after N steps is
(DESIGN.md, "The planner, precisely"; Lemmas 1-2 make the constant K'_N of eq. (9) explicit)::

    J_N = H(x_k|z_{1:k}) + (N/2) log(2πe R) - F_1(ū_1) - Σ_{i=2..N} Σ_j W_j F_i(ū_i, Z_j)

- ``F_i = ½ log(2πe S_{k+i})`` (eqs. (6)-(7)), with ``S_{k+i}`` the UKF-predicted variance of
  ``z_{k+i}``, after the motions ``u_k … u_{k+i-1}`` and the UKF updates with
  ``z_{k+1} … z_{k+i-1}``, with Q = 0 (the paper's assumption of a lossless rigid motion,
  which is also what makes ``H(x_{k+1}|z_{1:k}) = H(x_k|z_{1:k})``). These are the equations
  of `binsim_loop.estimation.ukf` (sigma points from the lower Cholesky factor, the same weights), written
  here as a kernel specialised to the 2-D state for speed: the covariance is carried by its
  three entries, the time update is the exact ``P' = R(φ)ᵀ P R(φ)`` (the unscented transform
  is exact for the affine motion of eq. (3), cf. `binsim_loop.estimation.ukf.predict_rigid`), the
  update is ``P' = P - P_xz P_xzᵀ / S`` and the 2 × 2 Cholesky factor of the sigma points is
  written out. Tests check it against a loop-by-loop covariance-form reference (1e-9 nats).
- Eq. (8): the expectation over ``z_{k+1:k+i-1}`` uses the 2(i-1)+1 sigma points ``Z_j`` of
  the Gaussian approximation ``N(ẑ, C)`` of the future measurements. ``ẑ`` and ``C`` are the
  unscented transform of ``N(x̂_k, P_k)`` pushed through the motions (no dynamic noise) and
  h, plus ``R·I``. The sigma points of dimension d = i-1 are ``ẑ``, ``ẑ ± sqrt(d+λ_d) L_{:,c}``
  with ``C = L Lᵀ`` (Cholesky) and ``λ_d = α²(d+κ) - d``, the same (α, β, κ) as the filter.
  **Weights W_j**: the unscented *mean* weights of dimension d, ``W_0 = λ_d/(d+λ_d)``,
  ``W_j = 1/(2(d+λ_d))`` — they sum to one, as an expectation must (the covariance weights,
  whose zeroth carries ``1 - α² + β``, do not). With the defaults α = 1, κ = 0, ``W_0 = 0``
  and the 2d outer points share the mass equally; sigma points of weight exactly 0 are not
  evaluated (their term is 0 with a zero gradient).
- Because the UT of dimension d = i-1 is that of the leading block of the full
  (N-1)-dimensional ``C``, and the Cholesky factor of a leading block is the leading block of
  the Cholesky factor, one factorisation serves every i.

**Batching.** All ``1 + Σ_{i≥2} (2(i-1)+1)`` UKF trajectories (one per (i, j)) run together as
one array axis, ordered by decreasing i, so the trajectories still needed at step l are a
prefix; each UKF step is one batched call. Leading axes of ``controls`` are a batch of control
sequences (several starts, or a random search) evaluated in the same pass.

**Gradient.** ``expected_entropy_and_gradient`` seeds the 3N controls as dual numbers
(`binsim_loop.dual.seed`): one forward pass gives J_N and its gradient (eqs. (10)-(12)).
At the Woodworth kink (a sigma point exactly at θ = ±90°, i.e. ``cos θ = 0``) the derivative
used is that of `binsim_loop.cues.itd_model.lateral_angle` — the mean of the one-sided
derivatives — so the gradient is finite (never NaN) but is only a subgradient there; since
sigma points land exactly on the kink with probability zero, in practice it is the one-sided
derivative of the side the point is on.

**Optimisation**, eqs. (13)-(14): minimise J_N (maximise the reward) over
``(T × R)^N``, ``T = {|T| ≤ r_max}``, ``R = {|φ| ≤ φ_max}``, by projected gradient descent with
Armijo backtracking along the projection arc (Bertsekas 1976), in scaled variables
``(T_y/r_max, T_z/r_max, φ/φ_max)`` where the admissible set is the unit disc × [-1, 1] and the
projection of eq. (14) is unchanged (the set is a product and the scaling isotropic on T).
Each iteration tries, in one batched float pass, steps ``t = 1, ½, …`` on two projected arcs:
the Barzilai-Borwein gradient step (spectral projected gradient) and a variable-metric step
``-H g`` (``H`` a BFGS inverse-Hessian approximation built on the free variables, i.e. without
the gradient components the projection cancels), each followed by the same projection; the
lowest trial satisfying the (non-monotone) Armijo condition is taken (`_projected_gradient`).
**Starts**: the previous plan (``initial_controls``) if given, towards the belief and ± full
rotation, and the best of a screen of the zero and seeded random sequences (one batched float
pass), all run in lockstep as one batch; every few iterations the worst start is dropped.
**Stopping rule**: stop when the best J_N over all starts improved by less than ``ftol_nats``
(default 1e-5 nats) over the last ``n_stall`` (3) iterations, or after ``max_iterations``
(40). The returned plan is never worse than the zero sequence (checked explicitly).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from binsim_loop import dual
from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.dual import array_namespace
from binsim_loop.estimation.ukf import (
    DEFAULT_PARAMS,
    UnscentedParams,
    entropy,
    rigid_motion,
    sigma_points,
)

__all__ = [
    "Plan",
    "admissible",
    "expected_entropy",
    "expected_entropy_and_gradient",
    "plan_controls",
    "project_controls",
    "random_admissible_controls",
]

LOG_2PI_E = float(np.log(2.0 * np.pi * np.e))
#: Relative floor on the conditional variance in the closed-form 2 × 2 Cholesky factor.
_VAR_FLOOR = float(np.finfo(float).eps)


@dataclass(frozen=True)
class Plan:
    """Result of one planning call.

    Attributes
    ----------
    controls : ndarray, shape (N, 3)
        Optimal sequence ``(T_y, T_z, φ)`` per step, m, m, rad; admissible.
    expected_entropy : float, nats
        J_N of the returned sequence: the expected entropy of the belief after N steps.
    entropy : float, nats
        Entropy of the prior belief, eq. (4).
    iterations : int
        Projected-gradient iterations (of the start that won).
    ms : float
        Wall-clock time of the call, milliseconds.
    gradient : ndarray, shape (N, 3)
        ∂J_N/∂u at the returned controls (nats per m, per m, per rad).
    """

    controls: np.ndarray
    expected_entropy: float
    entropy: float
    iterations: int
    ms: float
    gradient: np.ndarray


@dataclass(frozen=True)
class _Layout:
    """Static description of the UKF trajectories of J_N for a horizon N (cached)."""

    horizon: int
    weight: np.ndarray  # (M,) W_j of each trajectory i >= 2 (i descending)
    column: np.ndarray  # (M,) column of L giving the offset of the sigma point
    coefficient: np.ndarray  # (M, N-1) ± sqrt(d+λ_d), masked to the first d = i-1 entries
    n_ge: tuple[int, ...]  # n_ge[l] = number of trajectories with i >= l, l = 0..N+1


@functools.lru_cache(maxsize=64)
def _layout(horizon: int, alpha: float, beta: float, kappa: float) -> _Layout:
    params = UnscentedParams(alpha, beta, kappa)
    weights, columns, coefs, horizons = [], [], [], []
    for i in range(horizon, 1, -1):
        d = i - 1
        w = params.weights(d)
        for j in range(2 * d + 1):
            if w.mean[j] == 0.0:
                continue  # eq. (8) term with zero weight: skipped, exactly
            coef = np.zeros(horizon - 1)
            if j == 0:
                col = 0
            else:
                col = (j - 1) % d
                sgn = 1.0 if j <= d else -1.0
                coef[:d] = sgn * w.scale
            weights.append(w.mean[j])
            columns.append(col)
            coefs.append(coef)
            horizons.append(i)
    horizons_arr = np.array(horizons, dtype=int)
    n_ge = tuple(int(np.sum(horizons_arr >= lvl)) for lvl in range(horizon + 2))
    return _Layout(
        horizon,
        np.array(weights, dtype=float),
        np.array(columns, dtype=int),
        np.array(coefs, dtype=float).reshape(len(weights), horizon - 1),
        n_ge,
    )


def _rotations(controls: Any, xp: Any) -> tuple[Any, tuple[Any, ...]]:
    """``R(φ)ᵀ`` of eq. (3) for every step and the coefficients of ``P ↦ R(φ)ᵀ P R(φ)``.

    Returns
    -------
    rot : shape (..., N, 2, 2)
        ``R(φ_l)ᵀ = [[c, s], [-s, c]]``, acting on (y, z) columns.
    coefficients : tuple of 5 arrays of shape (..., N)
        ``c², s², 2cs, cs, c² - s²``.
    """
    phi = controls[..., 2]
    c, s = xp.cos(phi), xp.sin(phi)
    cc, ss, cs = c * c, s * s, c * s
    return dual.assemble([[c, s], [-s, c]]), (cc, ss, 2.0 * cs, cs, cc - ss)


def _rotate_cov(p: tuple, k: tuple) -> tuple:
    """Time update of the covariance for the rigid motion of eq. (3), ``P' = R(φ)ᵀ P R(φ)``.

    Parameters
    ----------
    p : tuple (P_00, P_10, P_11), each shape (...), m²
    k : tuple (c², s², 2cs, cs, c² - s²) of `_rotations`, broadcast against ``p``

    Returns
    -------
    tuple (P'_00, P'_10, P'_11), m²
    """
    p00, p10, p11 = p
    cc, ss, cs2, cs, c2s2 = k
    return (
        cc * p00 + cs2 * p10 + ss * p11,
        cs * (p11 - p00) + c2s2 * p10,
        ss * p00 - cs2 * p10 + cc * p11,
    )


def _predict_measurement(m: Any, p: tuple, h: Any, r: float, w: Any, xp: Any) -> tuple:
    """Eq. (5)-(6): unscented ẑ, ``S = var(z)`` (with R) and ``P_xz`` of a 2-D belief.

    The sigma points are those of `binsim_loop.estimation.ukf.sigma_points` (columns of the lower
    Cholesky factor of ``p``, here in closed form for 2 × 2).

    Parameters
    ----------
    m : ndarray or Dual, shape (..., 2), m
    p : tuple (P_00, P_10, P_11) of ndarray or Dual, shape (...), m²
        The covariance's independent entries.
    h : callable
        h(x) of eq. (2), positions (..., 2) → ITDs (...), s.
    r : float, s²
    w : SigmaWeights
        Weights of dimension 2.
    xp : module

    Returns
    -------
    z_mean : shape (...), s
    variance : shape (...), s²
    cross_cov : shape (..., 2), m·s
    """
    p00, p10, p11 = p
    a = xp.sqrt(p00)
    b = p10 / a
    # the floor keeps the factor real where rounding makes a thin P numerically singular
    d = xp.sqrt(xp.maximum(p11 - b * b, _VAR_FLOOR * p11))
    spread = dual.assemble([[a, b], [0.0, d]]) * w.scale  # row i = scale · column i of L
    dev = xp.concatenate([spread, -spread], axis=-2)  # X_s - m, s = 1..4
    center = m[..., None, :]
    x = xp.concatenate([center, center + dev], axis=-2)  # (..., 5, 2)
    z = h(x)
    z_mean = xp.einsum("s,...s->...", w.mean, z)
    dz = z - z_mean[..., None]
    wdz = dz * w.cov
    variance = xp.sum(wdz * dz, axis=-1) + r
    cross_cov = xp.einsum("...s,...si->...i", wdz[..., 1:], dev)
    return z_mean, variance, cross_cov


def expected_entropy(
    controls: Any,
    mean: np.ndarray,
    sqrt_cov: np.ndarray,
    itd_model: ItdModel,
    r: float,
    params: UnscentedParams = DEFAULT_PARAMS,
) -> Any:
    """J_N of eq. (9) (expected posterior entropy after N steps, nats), batched.

    Parameters
    ----------
    controls : ndarray or Dual, shape (..., N, 3)
        Control sequences ``(T_y, T_z, φ)`` (m, m, rad); leading axes are a batch.
    mean : ndarray, shape (2,), m
        Belief mean x̂_k (head frame).
    sqrt_cov : ndarray, shape (2, 2), m
        Lower Cholesky factor of the belief covariance P_k.
    itd_model : ItdModel
        h̄ of eq. (2).
    r : float, s²
        Measurement-noise variance R.
    params : UnscentedParams
        Sigma-point parameters of every unscented transform inside J_N.

    Returns
    -------
    ndarray or Dual, shape (...), nats
    """
    if type(controls) is not dual.Dual:
        controls = np.asarray(controls, dtype=float)
    xp = array_namespace(controls)
    horizon = controls.shape[-2]
    lay = _layout(horizon, float(params.alpha), float(params.beta), float(params.kappa))
    h = itd_model.of_position
    w2 = params.weights(2)
    mean = np.asarray(mean, dtype=float)
    sqrt_cov = np.asarray(sqrt_cov, dtype=float)
    const = float(entropy(sqrt_cov)) + 0.5 * horizon * np.log(2.0 * np.pi * np.e * r)
    rot, (cc, ss, cs2, cs, c2s2) = _rotations(controls, xp)  # R(φ_l)ᵀ, (..., N, 2, 2)
    shift = controls[..., :2]  # T_l, (..., N, 2)

    if horizon >= 2:
        # eq. (8): UT of N(x̂_k, P_k) through the motions (eq. (3)) and h, for z_{k+1..k+N-1}
        x = sigma_points(mean, sqrt_cov, params)  # (5, 2)
        xs = []
        for step in range(horizon - 1):
            x = xp.einsum("...ij,...sj->...si", rot[..., step, :, :], x - shift[..., step, None, :])
            xs.append(x)
        z_sigma = h(xp.stack(xs, axis=-2))  # (..., 5, N-1): one call for all steps
        z_hat = xp.einsum("s,...sl->...l", w2.mean, z_sigma)
        dev = z_sigma - z_hat[..., None, :]
        cov = xp.einsum("...sa,...sb->...ab", dev * w2.cov[:, None], dev) + r * np.eye(horizon - 1)
        chol = dual.cholesky(cov)  # C = L Lᵀ, (..., N-1, N-1)
        offsets = xp.swapaxes(chol[..., :, lay.column], -1, -2)  # (..., M, N-1)
        z_points = z_hat[..., None, :] + lay.coefficient * offsets  # Z_j, (..., M, N-1)

    # F_1: after the first motion, before any update (the same for every trajectory).
    # Time update with Q = 0, exact for the rigid motion: m' = Rᵀ(m - T), P' = Rᵀ P R.
    cov0 = sqrt_cov @ sqrt_cov.T
    m = xp.einsum("...ij,...j->...i", rot[..., 0, :, :], mean - shift[..., 0, :])[..., None, :]
    p = _rotate_cov(
        (cov0[0, 0], cov0[1, 0], cov0[1, 1]),
        tuple(q[..., None, 0] for q in (cc, ss, cs2, cs, c2s2)),
    )
    z_mean, variance, cross_cov = _predict_measurement(m, p, h, r, w2, xp)
    reward = 0.5 * (LOG_2PI_E + xp.log(variance[..., 0]))
    for step in range(1, horizon):
        keep = lay.n_ge[step + 1]  # trajectories with i > step
        if step > 1:
            z_mean, variance, cross_cov = (
                z_mean[..., :keep],
                variance[..., :keep],
                cross_cov[..., :keep, :],
            )
            m, p = m[..., :keep, :], tuple(q[..., :keep] for q in p)
        # eq. (7): Kalman update with the sigma-point measurement z_{k+step} of each trajectory
        gain = cross_cov / variance[..., None]
        m = m + gain * (z_points[..., :keep, step - 1] - z_mean)[..., None]
        g0, g1 = gain[..., 0], gain[..., 1]
        c0, c1 = cross_cov[..., 0], cross_cov[..., 1]
        p = (p[0] - g0 * c0, p[1] - g1 * c0, p[2] - g1 * c1)
        # time update through u_{k+step}
        r_l = rot[..., None, step, :, :]
        m = xp.einsum("...ij,...j->...i", r_l, m - shift[..., None, step, :])
        p = _rotate_cov(p, tuple(q[..., None, step] for q in (cc, ss, cs2, cs, c2s2)))
        z_mean, variance, cross_cov = _predict_measurement(m, p, h, r, w2, xp)
        # F_{step+1} for the trajectories that end here (i = step+1), weighted by W_j
        lo, hi = lay.n_ge[step + 2], lay.n_ge[step + 1]
        f_i = 0.5 * (LOG_2PI_E + xp.log(variance[..., lo:hi]))
        reward = reward + xp.einsum("m,...m->...", lay.weight[lo:hi], f_i)
    return const - reward


def expected_entropy_and_gradient(
    controls: np.ndarray,
    mean: np.ndarray,
    sqrt_cov: np.ndarray,
    itd_model: ItdModel,
    r: float,
    params: UnscentedParams = DEFAULT_PARAMS,
) -> tuple[np.ndarray, np.ndarray]:
    """J_N and its gradient with respect to all 3N controls, by forward-mode AD.

    Parameters
    ----------
    controls : ndarray, shape (..., N, 3)
        m, m, rad; leading axes are a batch of independent sequences.
    mean, sqrt_cov, itd_model, r, params
        As in `expected_entropy`.

    Returns
    -------
    value : ndarray, shape (...), nats
    gradient : ndarray, shape (..., N, 3)
        ∂J_N/∂u, nats per m (translations) and per rad (rotations).
    """
    controls = np.asarray(controls, dtype=float)
    variables = dual.seed(controls, batch_ndim=controls.ndim - 2)
    j = expected_entropy(variables, mean, sqrt_cov, itd_model, r, params)
    return np.asarray(j.value), j.deriv.reshape(controls.shape)


def project_controls(controls: np.ndarray, r_max: float, phi_max: float) -> np.ndarray:
    """Eq. (14): Euclidean projection of each control onto the disc × interval set.

    Parameters
    ----------
    controls : ndarray, shape (..., 3)
        ``(T_y, T_z, φ)``, m, m, rad.
    r_max : float, m
    phi_max : float, rad

    Returns
    -------
    ndarray, shape (..., 3)
    """
    controls = np.asarray(controls, dtype=float)
    t = controls[..., :2]
    norm = np.sqrt(np.sum(t * t, axis=-1, keepdims=True))
    shrink = np.minimum(1.0, r_max / np.maximum(norm, 1e-300))
    return np.concatenate([t * shrink, np.clip(controls[..., 2:], -phi_max, phi_max)], axis=-1)


def admissible(controls: np.ndarray, r_max: float, phi_max: float, tol: float = 1e-9) -> bool:
    """Whether every control lies in the admissible set (within ``tol``)."""
    controls = np.asarray(controls, dtype=float)
    radius = np.hypot(controls[..., 0], controls[..., 1])
    return bool(np.all(radius <= r_max + tol) and np.all(np.abs(controls[..., 2]) <= phi_max + tol))


def random_admissible_controls(
    rng: np.random.Generator, size: tuple[int, ...], r_max: float, phi_max: float
) -> np.ndarray:
    """Controls drawn uniformly from the disc × interval set.

    Parameters
    ----------
    rng : numpy.random.Generator
    size : tuple of int
        Leading shape, e.g. ``(n_sequences, N)``.
    r_max : float, m
    phi_max : float, rad

    Returns
    -------
    ndarray, shape size + (3,)
    """
    radius = r_max * np.sqrt(rng.uniform(size=size))
    angle = rng.uniform(-np.pi, np.pi, size=size)
    phi = rng.uniform(-phi_max, phi_max, size=size)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle), phi], axis=-1)


def _towards_belief(mean: np.ndarray, horizon: int, r_max: float, phi_max: float) -> np.ndarray:
    # translate by r_max towards the estimate and turn towards its azimuth, step after step
    x = np.asarray(mean, dtype=float)
    out = np.zeros((horizon, 3))
    for step in range(horizon):
        dist = float(np.hypot(*x))
        t = x * min(r_max, 0.5 * dist) / max(dist, 1e-12)
        rest = x - t
        phi = float(np.clip(-np.arctan2(rest[0], rest[1]), -phi_max, phi_max))
        out[step] = (t[0], t[1], phi)
        x = rigid_motion(x, out[step])
    return out


def _starts(
    mean: np.ndarray,
    horizon: int,
    r_max: float,
    phi_max: float,
    n_random: int,
    n_screen: int,
    rng: np.random.Generator,
    objective: Any,
    extra: np.ndarray | None = None,
) -> tuple[np.ndarray, float]:
    """Starting sequences: fixed ones, then the best of a screen (one batched float pass).

    The fixed starts are ``extra`` (e.g. the previous plan shifted), towards the belief and
    ± full rotation at every step; then come the ``n_random`` lowest-J_N of the zero sequence
    and ``n_screen`` seeded random admissible sequences.

    Returns
    -------
    starts : ndarray, shape (n_fixed + n_random, N, 3)
        m, m, rad.
    j_zero : float, nats
        J_N of the zero sequence (the "do nothing" reference).
    """
    fixed = [
        _towards_belief(mean, horizon, r_max, phi_max)[None],
        np.tile([0.0, 0.0, phi_max], (1, horizon, 1)),
        np.tile([0.0, 0.0, -phi_max], (1, horizon, 1)),
    ]
    if extra is not None:
        fixed.insert(0, extra.reshape(1, horizon, 3))
    pool = np.concatenate(
        [
            np.zeros((1, horizon, 3)),
            random_admissible_controls(rng, (n_screen, horizon), r_max, phi_max),
        ]
    )
    j_pool = np.asarray(objective(pool))
    # the fixed starts lie in different basins (J_N is multimodal), the screen adds the best
    # of the zero and the random sequences
    order = np.argsort(j_pool, kind="stable")[:n_random]
    return np.concatenate(fixed + [pool[order]]), float(j_pool[0])


def _bfgs_inverse_update(h_inv: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """BFGS update of inverse-Hessian approximations, batched; pairs with ``sᵀy ≤ 0`` skipped.

    Parameters
    ----------
    h_inv : ndarray, shape (b, n, n)
    s, y : ndarray, shape (b, n)
        Steps and gradient changes.

    Returns
    -------
    ndarray, shape (b, n, n)
    """
    sy = np.einsum("bi,bi->b", s, y)
    yy = np.einsum("bi,bi->b", y, y)
    ok = sy > 1e-10 * np.sqrt(np.einsum("bi,bi->b", s, s) * yy)
    if not ok.any():
        return h_inv
    h, s, y, sy = h_inv[ok], s[ok], y[ok], sy[ok]
    rho = 1.0 / sy
    hy = np.einsum("bij,bj->bi", h, y)
    yhy = np.einsum("bi,bi->b", y, hy)
    # H' = H - ρ (H y sᵀ + s yᵀ H) + (ρ² yᵀHy + ρ) s sᵀ   (H symmetric)
    h = (
        h
        - rho[:, None, None] * (hy[:, :, None] * s[:, None, :] + s[:, :, None] * hy[:, None, :])
        + (rho * rho * yhy + rho)[:, None, None] * s[:, :, None] * s[:, None, :]
    )
    out = h_inv.copy()
    out[ok] = h
    return out


def _reduced_gradient(v: np.ndarray, g: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """The gradient without its components that the projection of eq. (14) cancels.

    Where a translation lies on the unit circle and ``-g`` points out of the disc, the radial
    component of ``g`` is dropped (only the tangential one can move the point); where
    ``|φ| = 1`` and ``-g`` points out of the interval, the φ component is dropped. This is the
    gradient on the free variables that the scaled step of `_projected_gradient` uses.

    Parameters
    ----------
    v : ndarray, shape (..., N, 3)
        Scaled controls (unit disc × [-1, 1]).
    g : ndarray, shape (..., N, 3)
        Gradient with respect to ``v``.

    Returns
    -------
    ndarray, shape (..., N, 3)
    """
    t, gt = v[..., :2], g[..., :2]
    radius = np.sqrt(np.sum(t * t, axis=-1, keepdims=True))
    unit = t / np.maximum(radius, 1e-300)
    radial = np.sum(gt * unit, axis=-1, keepdims=True)
    bound = (radius >= 1.0 - tol) & (radial < 0.0)
    gt = np.where(bound, gt - radial * unit, gt)
    gp = g[..., 2:]
    gp = np.where((np.abs(v[..., 2:]) >= 1.0 - tol) & (gp * v[..., 2:] < 0.0), 0.0, gp)
    return np.concatenate([gt, gp], axis=-1)


def _projected_gradient(
    v: np.ndarray,
    scale: np.ndarray,
    objective: Any,
    objective_and_gradient: Any,
    max_iterations: int,
    ftol_nats: float,
    n_stall: int,
    n_backtracks: int,
    armijo: float,
    n_memory: int,
    n_newton_trials: int,
    prune_every: int,
    trace: list | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Projected gradient with a quasi-Newton arc, in scaled variables, starts in lockstep.

    Every iteration of every start evaluates, in one batched float pass, two projected arcs
    of eq. (14) from the current point ``v`` with gradient ``g``:

    - the spectral projected-gradient arc ``P(v - t·β·g)``, ``β`` the Barzilai-Borwein step,
      ``t = 1, ½, ¼, …`` (Birgin, Martínez & Raydan 2000);
    - the scaled arc ``P(v - t·H g)``, ``H`` a BFGS approximation of the inverse Hessian of
      J_N built from the accepted steps (a variable-metric gradient step, then the same
      projection).

    The accepted point is the lowest of the trials that satisfy the Armijo condition along the
    projection arc (Bertsekas 1976), ``J(trial) ≤ J_ref - σ gᵀ(v - trial)`` with
    ``gᵀ(v - trial) > 0`` and ``J_ref`` the largest of the last ``n_memory`` values (the
    non-monotone rule of Grippo et al.). The gradient arc alone is a convergent projected
    gradient method; the scaled arc only ever replaces it by a lower acceptable point.

    Parameters
    ----------
    v : ndarray, shape (B, N, 3)
        Starts in scaled variables (admissible set: unit disc × [-1, 1] per step).
    scale : ndarray, shape (3,)
        ``(r_max, r_max, φ_max)``: controls are ``v * scale``.
    objective : callable
        J_N on controls of shape (..., N, 3) (floats, batched).
    objective_and_gradient : callable
        (J_N, ∂J_N/∂u) on controls of shape (B', N, 3).
    max_iterations, ftol_nats, n_stall, n_backtracks, armijo, n_memory
        See `plan_controls`.
    n_newton_trials : int
        Trial steps ``t = 1, ½, …`` on the quasi-Newton arc (0: plain spectral projected
        gradient).
    prune_every : int
        Every ``prune_every`` iterations the active start with the highest J stops, until one
        is left.
    trace : list, optional
        If given, the best J of every start is appended after each iteration.

    Returns
    -------
    v : ndarray, shape (B, N, 3)
        Best point of each start (scaled).
    j : ndarray, shape (B,)
    grad : ndarray, shape (B, N, 3)
        Gradient with respect to the scaled variables.
    iterations : ndarray, shape (B,)
    """
    v = project_controls(v, 1.0, 1.0)
    n_starts, horizon = v.shape[:2]
    n = 3 * horizon
    active = np.ones(n_starts, dtype=bool)
    iterations = np.zeros(n_starts, dtype=int)
    j_val, grad = objective_and_gradient(v * scale)
    grad = grad * scale
    best_v, best_j, best_g, best_it = v.copy(), j_val.copy(), grad.copy(), iterations.copy()
    history = np.tile(j_val[:, None], (1, n_memory))  # last J values (non-monotone rule)
    overall = [float(best_j.min())]  # best J over all starts, after each iteration
    # first trial step: a move of 0.5 (in units of the limits) along the steepest descent
    step = 0.5 / np.maximum(np.sqrt(np.sum(grad * grad, axis=(1, 2))), 1e-12)
    h_inv = step[:, None, None] * np.eye(n)
    fresh = np.ones(n_starts, dtype=bool)  # H not yet updated: scale it at the first pair
    shrink = 0.5 ** np.arange(n_backtracks)
    for iteration in range(max_iterations):
        if iteration > 0 and iteration % prune_every == 0 and np.count_nonzero(active) > 1:
            # keep the most promising starts only: the cost of a pass scales with the batch
            active[np.argmax(np.where(active, best_j, -np.inf))] = False
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        g = grad[idx]
        steps = step[idx, None] * shrink[None, :]  # (b, K)
        g_free = _reduced_gradient(v[idx], g)
        newton = -np.einsum("bij,bj->bi", h_inv[idx], g_free.reshape(-1, n)).reshape(g.shape)
        directions = np.concatenate(
            [
                -steps[..., None, None] * g[:, None],
                shrink[None, :n_newton_trials, None, None] * newton[:, None],
            ],
            axis=1,
        )
        trial = project_controls(v[idx, None] + directions, 1.0, 1.0)  # (b, 2K, N, 3)
        j_trial = np.asarray(objective(trial * scale))  # (b, 2K)
        decrease = np.sum(g[:, None] * (v[idx, None] - trial), axis=(-2, -1))
        reference = history[idx].max(axis=1)
        ok = (j_trial <= reference[:, None] - armijo * decrease) & (decrease > 0)
        has = ok.any(axis=1)
        pick = np.argmin(np.where(ok, j_trial, np.inf), axis=1)
        # no acceptable step: shrink further next time, stop once the steps are negligible
        failed = idx[~has]
        step[failed] = steps[~has, -1] * 0.5
        h_inv[failed] *= shrink[-1] * 0.5
        active[failed[step[failed] < 1e-8]] = False
        moved = idx[has]
        if moved.size > 0:
            sel = np.flatnonzero(has)
            v_new = trial[sel, pick[sel]]
            s_vec = v_new - v[moved]
            v[moved] = v_new
            iterations[moved] += 1
            jv, g_new = objective_and_gradient(v_new * scale)
            g_new = g_new * scale
            y_vec = g_new - grad[moved]
            y_free = _reduced_gradient(v_new, g_new) - _reduced_gradient(v_new - s_vec, grad[moved])
            sy = np.sum(s_vec * y_vec, axis=(1, 2))
            ss = np.sum(s_vec * s_vec, axis=(1, 2))
            # Barzilai-Borwein trial step for the next iteration (spectral projected gradient)
            taken = np.where(
                pick[sel] < n_backtracks, steps[sel, pick[sel] % n_backtracks], step[moved]
            )
            bb = np.where(sy > 0, ss / np.where(sy > 0, sy, 1.0), 4.0 * taken)
            step[moved] = np.clip(bb, 1e-6, 1e3)
            # inverse-Hessian approximation: scaled by sᵀy/yᵀy before its first update
            sy_free = np.sum(s_vec * y_free, axis=(1, 2))
            yy_free = np.sum(y_free * y_free, axis=(1, 2))
            first = fresh[moved] & (sy_free > 0)
            if first.any():
                h_inv[moved[first]] = (sy_free[first] / yy_free[first])[:, None, None] * np.eye(n)
                fresh[moved[first]] = False
            h_inv[moved] = _bfgs_inverse_update(
                h_inv[moved], s_vec.reshape(-1, n), y_free.reshape(-1, n)
            )
            history[moved] = np.concatenate([history[moved, 1:], jv[:, None]], axis=1)
            better = jv < best_j[moved]
            bm = moved[better]
            best_v[bm], best_j[bm], best_g[bm] = v_new[better], jv[better], g_new[better]
            best_it[bm] = iterations[bm]
            j_val[moved] = jv
            grad[moved] = g_new
            active[moved[ss < 1e-16]] = False  # a negligible move: converged
        # stopping rule: the best J over all starts improved by less than ftol_nats over the
        # last n_stall iterations
        overall.append(float(best_j.min()))
        if len(overall) > n_stall and overall[-1 - n_stall] - overall[-1] < ftol_nats:
            break
        if trace is not None:
            trace.append(best_j.copy())

    return best_v, best_j, best_g, best_it


#: Random sequences screened for N = 2 (about 15 ms; 48 of 48 lateral cases within 0.005 nats
#: of a 20 000-sample search, against 9 of 48 with the general rule).
SCREEN_N2 = 8192
#: Samples per round of the derivative-free polish (`_polish`), used by default for N = 2.
POLISH_SAMPLES = 512
#: Radii of its rounds, in units of (r_max, r_max, φ_max); two rounds each.
POLISH_RADII = (0.3, 0.1, 0.03, 0.01)


def _polish(controls, j_best, scale, objective, rng, r_max, phi_max, n_samples):
    """Batched random search around the gradient's answer, in shrinking neighbourhoods.

    Where sigma points cross the Woodworth kink (lateral beliefs) J_N is a landscape of creases
    whose minimum often sits on a crease, where projected gradient zig-zags short of it (by up
    to 0.07 nats at N = 2). A few batched evaluations around the point find the crease's
    bottom; every candidate is projected onto the admissible set, so the result stays
    admissible and is never worse than its start.

    Returns
    -------
    controls : ndarray, shape (N, 3)
    j : float, nats
    """
    v = controls / scale
    for radius in POLISH_RADII:
        for _ in range(2):
            cand = v + radius * rng.standard_normal((n_samples,) + v.shape)
            cand = project_controls(cand * scale, r_max, phi_max)
            j = np.asarray(objective(cand))
            i = int(np.argmin(j))
            if j[i] < j_best:
                v, j_best = cand[i] / scale, float(j[i])
    return project_controls(v * scale, r_max, phi_max), j_best


def plan_controls(
    mean: np.ndarray,
    cov: np.ndarray,
    horizon: int,
    itd_model: ItdModel | None = None,
    itd_noise_s: float = 30e-6,
    r_max: float = 0.1,
    phi_max: float = float(np.deg2rad(15.0)),
    params: UnscentedParams = DEFAULT_PARAMS,
    seed: int | np.random.Generator | None = 0,
    *,
    n_random_starts: int = 2,
    n_screen: int | None = None,
    max_iterations: int = 40,
    ftol_nats: float = 1e-5,
    n_stall: int | None = None,
    initial_controls: np.ndarray | None = None,
    n_backtracks: int = 6,
    n_newton_trials: int = 2,
    armijo: float = 1e-4,
    n_memory: int = 5,
    prune_every: int = 3,
    n_polish: int | None = None,
) -> Plan:
    """Receding-horizon planning: the admissible sequence minimising J_N, eqs. (13)-(14).

    Parameters
    ----------
    mean : array_like, shape (2,), m
        Belief mean x̂_k in the head frame.
    cov : array_like, shape (2, 2), m²
        Belief covariance P_k.
    horizon : int
        N ≥ 1.
    itd_model : ItdModel, optional
        h̄ of eq. (2); default Woodworth with a = 0.0875 m, c = 343 m/s.
    itd_noise_s : float, s
        Standard deviation of v in eq. (2) (R = itd_noise_s²).
    r_max : float, m
        Maximum translation per step.
    phi_max : float, rad
        Maximum rotation per step.
    params : UnscentedParams
    seed : int, Generator or None
        Randomness of the random candidates.
    n_random_starts : int
        Starts added to the fixed ones (``initial_controls`` if given, towards the belief,
        ± full rotation): the lowest-J_N of the zero sequence and ``n_screen`` seeded random
        admissible sequences, screened in one batched float pass.
    n_screen : int, optional
        Random sequences screened; default `SCREEN_N2` for N = 2, else
        ``min(1024, max(32, 4096 // N³))`` (J_N is rugged where sigma
        points cross the Woodworth kink, so a cheap global screen matters most for short
        horizons).
    max_iterations : int
        Projected-gradient iterations at most.
    ftol_nats : float, nats
        Stopping rule: the runs stop when the best J_N over all starts improved by less than
        ``ftol_nats`` over the last ``n_stall`` iterations (a run also stops when its steps
        become negligible).
    n_stall : int, optional
        Window of the stopping rule, iterations; default 2 for N = 1 (three variables: the
        quasi-Newton steps have converged by then, and it keeps N = 1 under 5 ms), else 3.
    initial_controls : ndarray, shape (N, 3), optional
        A warm start (e.g. the previous plan shifted by one step), m, m, rad; projected onto
        the admissible set.
    n_backtracks : int
        Step sizes tried per iteration on the projected-gradient arc (halving).
    n_newton_trials : int
        Step sizes tried per iteration on the quasi-Newton arc (0 disables it); all trials of
        an iteration are evaluated in one batched pass.
    armijo : float
        Sufficient-decrease constant σ of the Armijo rule.
    n_memory : int
        Length of the non-monotone Armijo reference (max of the last J values); 1 makes the
        line search monotone.
    prune_every : int
        Every ``prune_every`` iterations the start with the highest J_N stops, until one is
        left (the cost of an iteration grows with the number of starts).
    n_polish : int, optional
        Samples per round of a derivative-free polish of the answer (`_polish`); default
        `POLISH_SAMPLES` for N = 2 (about 8 ms; it closes gaps of up to 0.07 nats on
        lateral beliefs) and none otherwise (N = 1 does not need it; for N ≥ 3 it would cost
        the speed targets).

    Returns
    -------
    Plan
        Never worse than the zero sequence (doing nothing).
    """
    t0 = time.perf_counter()
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    itd_model = ItdModel.woodworth() if itd_model is None else itd_model
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    mean = np.asarray(mean, dtype=float)
    sqrt_cov = np.linalg.cholesky(np.asarray(cov, dtype=float))
    r = float(itd_noise_s) ** 2
    scale = np.array([r_max, r_max, phi_max])

    def objective(u: np.ndarray) -> np.ndarray:
        return np.asarray(expected_entropy(u, mean, sqrt_cov, itd_model, r, params))

    def objective_and_gradient(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return expected_entropy_and_gradient(u, mean, sqrt_cov, itd_model, r, params)

    if n_stall is None:
        n_stall = 2 if horizon == 1 else 3
    if n_screen is None:
        # N = 2 is cheap to evaluate in bulk and, on lateral beliefs, creased enough that a
        # small screen misses the best basin (by up to 0.07 nats); see `_polish`
        n_screen = SCREEN_N2 if horizon == 2 else min(1024, max(32, 4096 // horizon**3))
    extra = None
    if initial_controls is not None:
        extra = project_controls(
            np.asarray(initial_controls, float).reshape(horizon, 3), r_max, phi_max
        )
    starts, j_zero = _starts(
        mean, horizon, r_max, phi_max, max(0, n_random_starts), n_screen, rng, objective, extra
    )

    v, j_val, grad, iterations = _projected_gradient(
        starts / scale,
        scale,
        objective,
        objective_and_gradient,
        max_iterations,
        ftol_nats,
        n_stall,
        n_backtracks,
        armijo,
        n_memory,
        n_newton_trials,
        prune_every,
    )
    best = int(np.argmin(j_val))
    controls = project_controls(v[best] * scale, r_max, phi_max)
    j_best, g_best, it_best = float(j_val[best]), grad[best] / scale, int(iterations[best])
    if n_polish is None:
        n_polish = POLISH_SAMPLES if horizon == 2 else 0
    if n_polish:
        polished, j_polished = _polish(
            controls, j_best, scale, objective, rng, r_max, phi_max, n_polish
        )
        if j_polished < j_best:
            j_new, g_new = objective_and_gradient(polished)
            controls, j_best, g_best = polished, float(j_new), g_new
    if j_best > j_zero:
        # never worse than doing nothing (the zero sequence is screened but may not be a start)
        controls = np.zeros((horizon, 3))
        j0, g0 = objective_and_gradient(controls)
        j_best, g_best, it_best = float(j0), g0, 0
    return Plan(
        controls=controls,
        expected_entropy=j_best,
        entropy=float(entropy(sqrt_cov)),
        iterations=it_best,
        ms=1e3 * (time.perf_counter() - t0),
        gradient=g_best,
    )
