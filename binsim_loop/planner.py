"""N-step-ahead information-based planner: J_N of eq. (9) and its projected-gradient minimum.

From a Gaussian belief ``N(x̂_k, P_k)`` on the source position (head frame, m), an ITD model
h̄ (eq. (2), noise variance R) and a control sequence ``ū_N = (u_k, …, u_{k+N-1})``,
``u = (T_y, T_z, φ)`` (m, m, rad), the expected posterior entropy after N steps is
(DESIGN.md, "The planner, precisely"; Lemmas 1-2 make the constant K'_N of eq. (9) explicit)::

    J_N = H(x_k|z_{1:k}) + (N/2) log(2πe R) - F_1(ū_1) - Σ_{i=2..N} Σ_j W_j F_i(ū_i, Z_j)

- ``F_i = ½ log(2πe S_{k+i})`` (eqs. (6)-(7)), with ``S_{k+i}`` the UKF-predicted variance of
  ``z_{k+i}``, after the motions ``u_k … u_{k+i-1}`` and the UKF updates with
  ``z_{k+1} … z_{k+i-1}``. The predictions and updates are those of `binsim_loop.ukf`, run on
  dual numbers, with Q = 0 (the paper's assumption of a lossless rigid motion, which is also
  what makes ``H(x_{k+1}|z_{1:k}) = H(x_k|z_{1:k})``); the time update is
  `binsim_loop.ukf.predict_rigid`, the closed form of `binsim_loop.ukf.predict` for Q = 0
  (the unscented transform is exact for the affine motion of eq. (3)).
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
used is that of `binsim_loop.itd_model.lateral_angle` — the mean of the one-sided
derivatives — so the gradient is finite (never NaN) but is only a subgradient there; since
sigma points land exactly on the kink with probability zero, in practice it is the one-sided
derivative of the side the point is on.

**Optimisation**, eqs. (13)-(14): minimise J_N (maximise the reward) over
``(T × R)^N``, ``T = {|T| ≤ r_max}``, ``R = {|φ| ≤ φ_max}``, by projected gradient descent with
Armijo backtracking along the projection arc (Bertsekas 1976), in scaled variables
``(T_y/r_max, T_z/r_max, φ/φ_max)`` where the admissible set is the unit disc × [-1, 1] and the
projection of eq. (14) is unchanged (the set is a product and the scaling isotropic on T).
Several starts run in lockstep in one batch: zero, towards the belief, ± full rotation at every
step and a few seeded random admissible sequences. The returned plan is never worse than the
zero sequence.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from binsim_loop import dual
from binsim_loop.dual import array_namespace
from binsim_loop.itd_model import ItdModel
from binsim_loop.ukf import (
    DEFAULT_PARAMS,
    UnscentedParams,
    entropy,
    predict_measurement,
    predict_rigid,
    rigid_motion,
    sigma_points,
    update_with_prediction,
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
    mean = np.asarray(mean, dtype=float)
    sqrt_cov = np.asarray(sqrt_cov, dtype=float)
    const = float(entropy(sqrt_cov)) + 0.5 * horizon * np.log(2.0 * np.pi * np.e * r)

    if horizon >= 2:
        # eq. (8): UT of N(x̂_k, P_k) through the motions and h, for z_{k+1..k+N-1}
        w2 = params.weights(2)
        x = sigma_points(mean, sqrt_cov, params)  # (5, 2)
        zs = []
        for step in range(horizon - 1):
            x = rigid_motion(x, controls[..., step : step + 1, :])
            zs.append(h(x))
        z_sigma = xp.stack(zs, axis=-1)  # (..., 5, N-1)
        z_hat = xp.einsum("s,...sl->...l", w2.mean, z_sigma)
        dev = z_sigma - z_hat[..., None, :]
        cov = xp.einsum("...sa,...sb->...ab", dev * w2.cov[:, None], dev) + r * np.eye(
            horizon - 1
        )
        chol = dual.cholesky(cov)  # C = L Lᵀ, (..., N-1, N-1)
        offsets = xp.swapaxes(chol[..., :, lay.column], -1, -2)  # (..., M, N-1)
        z_points = z_hat[..., None, :] + lay.coefficient * offsets  # Z_j, (..., M, N-1)

    # F_1: after the first motion, before any update (the same for every trajectory)
    m, s = predict_rigid(mean, sqrt_cov, controls[..., 0, :])
    m, s = m[..., None, :], s[..., None, :, :]
    pred = predict_measurement(m, s, h, r, params)
    reward = 0.5 * (LOG_2PI_E + xp.log(pred.variance[..., 0]))
    for step in range(1, horizon):
        keep = lay.n_ge[step + 1]  # trajectories with i > step
        # eq. (7): update with the sigma-point measurement z_{k+step} of each trajectory
        if step > 1:
            pred = type(pred)(pred.z_mean[..., :keep], pred.variance[..., :keep],
                              pred.cross_cov[..., :keep, :])
            m, s = m[..., :keep, :], s[..., :keep, :, :]
        m, s, _ = update_with_prediction(m, s, z_points[..., :keep, step - 1], pred)
        m, s = predict_rigid(m, s, controls[..., None, step, :])
        pred = predict_measurement(m, s, h, r, params)
        # F_{step+1} for the trajectories that end here (i = step+1), weighted by W_j
        lo, hi = lay.n_ge[step + 2], lay.n_ge[step + 1]
        f_i = 0.5 * (LOG_2PI_E + xp.log(pred.variance[..., lo:hi]))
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


def _starts(mean, horizon, r_max, phi_max, n_random, n_screen, rng, objective) -> np.ndarray:
    starts = [
        np.zeros((horizon, 3)),
        _towards_belief(mean, horizon, r_max, phi_max),
        np.tile([0.0, 0.0, phi_max], (horizon, 1)),
        np.tile([0.0, 0.0, -phi_max], (horizon, 1)),
    ]
    if n_random > 0:
        # the best of n_screen random admissible sequences, screened in one batched float pass
        pool = random_admissible_controls(rng, (max(n_screen, n_random), horizon), r_max,
                                          phi_max)
        order = np.argsort(objective(pool))
        starts.extend(pool[order[:n_random]])
    return np.stack(starts)


def _projected_gradient(
    v: np.ndarray,
    scale: np.ndarray,
    objective: Any,
    objective_and_gradient: Any,
    max_iterations: int,
    rtol: float,
    n_backtracks: int,
    armijo: float,
    n_memory: int,
    prune_after: int = 4,
    keep_best: int = 2,
    trace: list | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Spectral projected gradient in scaled variables, several starts in lockstep.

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
    max_iterations, rtol, n_backtracks, armijo, n_memory
        See `plan_controls`.
    prune_after, keep_best : int
        After ``prune_after`` iterations only the ``keep_best`` best starts go on.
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
    n_starts = v.shape[0]
    active = np.ones(n_starts, dtype=bool)
    iterations = np.zeros(n_starts, dtype=int)
    j_val, grad = objective_and_gradient(v * scale)
    grad = grad * scale
    best_v, best_j, best_g, best_it = v.copy(), j_val.copy(), grad.copy(), iterations.copy()
    history = np.tile(j_val[:, None], (1, n_memory))  # last J values (non-monotone rule)
    # first trial step: a move of 0.5 (in units of the limits) along the steepest descent
    step = 0.5 / np.maximum(np.sqrt(np.sum(grad * grad, axis=(1, 2))), 1e-12)
    shrink = 0.5 ** np.arange(n_backtracks)
    for iteration in range(max_iterations):
        if iteration == prune_after and np.count_nonzero(active) > keep_best:
            # keep the most promising starts only: the batch cost scales with their number
            ranked = np.argsort(np.where(active, best_j, np.inf))
            active[ranked[keep_best:]] = False
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        # Armijo backtracking on the projected arc (non-monotone reference of Grippo et al.),
        # all trial steps evaluated in one batched pass
        steps = step[idx, None] * shrink[None, :]  # (b, K)
        trial = project_controls(v[idx, None] - steps[..., None, None] * grad[idx, None], 1.0,
                                 1.0)
        j_trial = np.asarray(objective(trial * scale))  # (b, K)
        decrease = np.sum(grad[idx, None] * (v[idx, None] - trial), axis=(-2, -1))
        reference = history[idx].max(axis=1)
        ok = (j_trial <= reference[:, None] - armijo * decrease) & (decrease > 0)
        has = ok.any(axis=1)
        first = np.argmax(ok, axis=1)
        # no acceptable step: shrink further next time, stop once the steps are negligible
        failed = idx[~has]
        step[failed] = steps[~has, -1] * 0.5
        active[failed[step[failed] < 1e-8]] = False
        moved = idx[has]
        if moved.size == 0:
            continue
        sel = np.flatnonzero(has)
        v_new = trial[sel, first[sel]]
        s_vec = v_new - v[moved]
        v[moved] = v_new
        iterations[moved] += 1
        jv, g = objective_and_gradient(v_new * scale)
        g = g * scale
        # Barzilai-Borwein trial step for the next iteration (spectral projected gradient)
        y_vec = g - grad[moved]
        sy = np.sum(s_vec * y_vec, axis=(1, 2))
        ss = np.sum(s_vec * s_vec, axis=(1, 2))
        bb = np.where(sy > 0, ss / np.where(sy > 0, sy, 1.0), 4.0 * steps[sel, first[sel]])
        step[moved] = np.clip(bb, 1e-6, 1e3)
        history[moved] = np.concatenate([history[moved, 1:], jv[:, None]], axis=1)
        improvement = best_j[moved] - jv
        better = jv < best_j[moved]
        bm = moved[better]
        best_v[bm], best_j[bm], best_g[bm], best_it[bm] = v_new[better], jv[better], g[better], \
            iterations[bm]
        j_val[moved] = jv
        grad[moved] = g
        # stop on a small relative improvement of the best value or a negligible move
        small = (improvement >= 0) & (improvement <= rtol * np.maximum(1.0, np.abs(jv)))
        done = small | (ss < 1e-16)
        active[moved[done]] = False
        if trace is not None:
            trace.append(best_j.copy())

    return best_v, best_j, best_g, best_it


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
    n_random_starts: int = 3,
    n_screen: int | None = None,
    max_iterations: int = 40,
    rtol: float = 1e-6,
    initial_controls: np.ndarray | None = None,
    n_backtracks: int = 6,
    armijo: float = 1e-4,
    n_memory: int = 5,
    prune_after: int = 4,
    keep_best: int = 2,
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
        Randomness of the random starts.
    n_random_starts : int
        Random starts added to the four deterministic ones: the best of ``n_screen`` seeded
        random admissible sequences.
    n_screen : int, optional
        Random sequences screened (one batched float evaluation of J_N); default
        ``max(32, 4096 // N³)`` (J_N is rugged where sigma points cross the Woodworth kink, so a
        cheap global screen matters most for short horizons).
    max_iterations : int
        Projected-gradient iterations per start.
    rtol : float
        A start stops when an iteration improves J_N by less than ``rtol · max(1, |J_N|)``.
    initial_controls : ndarray, shape (N, 3), optional
        An extra start (e.g. the previous plan shifted by one step).
    n_backtracks : int
        Step sizes tried per iteration (halving), evaluated in one batched pass.
    armijo : float
        Sufficient-decrease constant σ of the Armijo rule.
    n_memory : int
        Length of the non-monotone Armijo reference (max of the last J values); 1 makes the
        line search monotone.
    prune_after, keep_best : int
        After ``prune_after`` iterations only the ``keep_best`` starts with the lowest J_N so
        far continue (the cost of an iteration grows with the number of starts).

    Returns
    -------
    Plan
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

    if n_screen is None:
        n_screen = max(32, 4096 // horizon**3)
    starts = _starts(mean, horizon, r_max, phi_max, n_random_starts, n_screen, rng, objective)
    if initial_controls is not None:
        extra = project_controls(np.asarray(initial_controls, float).reshape(1, horizon, 3),
                                 r_max, phi_max)
        starts = np.concatenate([starts, extra])

    v, j_val, grad, iterations = _projected_gradient(
        starts / scale, scale, objective, objective_and_gradient, max_iterations, rtol,
        n_backtracks, armijo, n_memory, prune_after, keep_best)
    best = int(np.argmin(j_val))
    # never worse than doing nothing: start 0 is the zero sequence, and J only decreases
    controls = project_controls(v[best] * scale, r_max, phi_max)
    return Plan(
        controls=controls,
        expected_entropy=float(j_val[best]),
        entropy=float(entropy(sqrt_cov)),
        iterations=int(iterations[best]),
        ms=1e3 * (time.perf_counter() - t0),
        gradient=grad[best] / scale,
    )
