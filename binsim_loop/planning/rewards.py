"""The planner's two rewards: the expected entropy after N steps, batched, generic over duals.

From a Gaussian belief ``N(x̂_k, P_k)`` on the source (head frame, m), the measurement model
``z = h(x) + v``, ``v ~ N(0, R)`` of eq. (2) (`MeasurementModel`) and control sequences
``ū_N = (u_k, …, u_{k+N-1})``, ``u = (T_y, T_z, φ)`` (m, m, rad):

**"paper"** — J_N of eqs. (8)-(9), the constant K'_N of eq. (9) made explicit by Lemmas 1-2
(DESIGN.md, "The planner, precisely")::

    J_N = H(x_k|z_{1:k}) + (N/2) log(2πe R) - F_1(ū_1) - Σ_{i=2..N} Σ_j W_j F_i(ū_i, Z_j)

``F_i = ½ log(2πe S_{k+i})`` (eqs. (6)-(7)), ``S_{k+i}`` the UKF-predicted variance of
``z_{k+i}`` after the motions ``u_k … u_{k+i-1}`` and the UKF updates with
``z_{k+1} … z_{k+i-1}``. Eq. (8): the expectation over those measurements uses the 2(i-1)+1
sigma points ``Z_j`` of their Gaussian approximation ``N(ẑ, C)``: the unscented transform of
``N(x̂_k, P_k)`` through the motions and h, plus ``R·I``. The sigma points of dimension
d = i-1 are ``ẑ``, ``ẑ ± sqrt(d+λ_d) L_{:,c}`` with ``C = L Lᵀ`` (Cholesky), weighted by the
unscented *mean* weights of dimension d (they sum to one, as an expectation must). The UT of
dimension d is that of the leading block of the (N-1)-dimensional ``C`` and the Cholesky factor
of a leading block is the leading block of the factor, so one factorisation serves every i.

**"filter"** — the entropy the UKF will have: push the sigma points of
``N(x̂_k, P_k)`` through the N motions and predict their ITDs; form the joint Gaussian
``N(ẑ_{1:N}, C)``, ``C = Σ W^c (Z-ẑ)(Z-ẑ)ᵀ + R I_N``; take its 2N+1 sigma points (n = N, the
same α, β, κ); for each, run the N UKF steps (motion, then update with that ``z_i``) from
``(x̂_k, P_k)``; average the posterior entropies ``½ log((2πe)² det P_N)`` (eq. (4)) with the
mean weights. Unlike J_N, it only counts what the UKF's covariance update will take from the
measurements.

**The UKF inside.** Both rewards run the equations of `binsim_loop.estimation.ukf` (sigma points
from the lower Cholesky factor, the same weights, Q = 0 as in the paper) on a state vector
``(m_y, m_z, P_00, P_10, P_11)`` per trajectory: the time update of eq. (3) is exact for the
rigid motion (cf. `binsim_loop.estimation.ukf.predict_rigid`), ``m' = R(φ)ᵀ(m - T)``,
``P' = R(φ)ᵀ P R(φ)``, one 5 × 5 linear map per step whose rotation is `binsim_loop.geometry.motion`
applied to the basis vectors; the update is ``m' = m + K ν``, ``P' = P - P_xz P_xzᵀ / S``.
Sigma points of weight exactly 0 (the centre, with the default α = 1, κ = 0) are not evaluated:
their term is 0 with a zero gradient.

**Batching.** Leading axes of ``controls`` are a batch of sequences (several starts, the trials
of a line search, a random search). All UKF trajectories of one reward run together along one
array axis; for "paper" they are ordered by decreasing i, so those still needed at step l are a
prefix. Each step is one batched pass.

**Gradient.** `value_and_gradient` seeds the 3N controls as dual numbers (`binsim_loop.dual.seed`):
one forward pass of the same code gives the value and its gradient (eqs. (10)-(12)). At the
Woodworth kink (a sigma point exactly at θ = ±90°) the derivative is that of
`binsim_loop.cues.itd_model.lateral_angle`, a subgradient, never NaN.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from binsim_loop import dual
from binsim_loop.constants import REWARD_NAMES
from binsim_loop.dual import array_namespace
from binsim_loop.estimation.ukf import DEFAULT_PARAMS, UnscentedParams, entropy, sigma_points
from binsim_loop.geometry import motion
from binsim_loop.planning.bayes import bayes_expected_entropy
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.sigma_layout import filter_layout, paper_layout

__all__ = [
    "REWARDS",
    "Reward",
    "expected_entropy",
    "filter_expected_entropy",
    "paper_expected_entropy",
    "reward_function",
    "motion_maps",
    "time_update",
    "value_and_gradient",
]

LOG_2PI_E = float(np.log(2.0 * np.pi * np.e))
#: Relative floor on the conditional variance in the closed-form 2 × 2 Cholesky factor.
_VAR_FLOOR = float(np.finfo(float).eps)

#: ``reward(controls, mean, sqrt_cov, measurement, params) -> expected entropy (nats)``.
Reward = Callable[[Any, np.ndarray, np.ndarray, MeasurementModel, UnscentedParams], Any]


# ------------------------------------------------------------------------------------------------
# the UKF on the state vector (m_y, m_z, P_00, P_10, P_11)
# ------------------------------------------------------------------------------------------------
def motion_maps(controls: Any, xp: Any) -> tuple[Any, Any]:
    """The time update of every step as ``s' = A (s - t)`` on the state vector.

    Parameters
    ----------
    controls : ndarray or Dual, shape (..., N, 3)
        ``(T_y, T_z, φ)`` per step, m, m, rad.
    xp : module
        The array namespace of ``controls`` (`binsim_loop.dual.array_namespace`).

    Returns
    -------
    maps : ndarray or Dual, shape (..., N, 5, 5)
        Block-diagonal: ``R(φ)ᵀ`` on the mean, and ``P ↦ R(φ)ᵀ P R(φ)`` on the covariance's
        entries ``(P_00, P_10, P_11)``.
    shifts : ndarray or Dual, shape (..., N, 5)
        ``(T_y, T_z, 0, 0, 0)``.
    """
    # R(φ)ᵀ e_0 = (c, -s) by eq. (3) itself (geometry.motion with T = 0): one convention
    turn = controls * np.array([0.0, 0.0, 1.0])
    first_column = motion(np.array([1.0, 0.0]), turn)  # (..., N, 2)
    c, s = first_column[..., 0], -first_column[..., 1]
    cc, ss, cs = c * c, s * s, c * s
    cs2, c2s2 = 2.0 * cs, cc - ss
    maps = _sparse_matrix(
        [
            ((0, 0), c), ((0, 1), s), ((1, 0), -s), ((1, 1), c),
            ((2, 2), cc), ((2, 3), cs2), ((2, 4), ss),
            ((3, 2), -cs), ((3, 3), c2s2), ((3, 4), cs),
            ((4, 2), ss), ((4, 3), -cs2), ((4, 4), cc),
        ],
        5,
    )  # fmt: skip
    shape = tuple(np.shape(dual.value(controls))[:-1]) + (3,)
    shifts = xp.concatenate([controls[..., :2], np.zeros(shape)], axis=-1)
    return maps, shifts


def _sparse_matrix(entries: list, size: int) -> Any:
    """A stack of ``size × size`` matrices, zero but for ``entries`` ``((i, j), x)``.

    ``x`` are arrays or duals of one shape S; the result has shape S + (size, size).
    """
    first = entries[0][1]
    shape = np.shape(dual.value(first))
    out = np.zeros(shape + (size, size))
    if type(first) is not dual.Dual:
        for (i, j), x in entries:
            out[..., i, j] = x
        return out
    deriv = np.zeros(shape + (size, size, first.n_directions))
    for (i, j), x in entries:
        out[..., i, j] = x.value
        deriv[..., i, j, :] = x.deriv
    return dual.Dual(out, deriv)


def time_update(state: Any, maps: Any, shifts: Any) -> Any:
    """Eq. (3) on the state vector: ``m' = R(φ)ᵀ (m - T)``, ``P' = R(φ)ᵀ P R(φ)`` (Q = 0).

    Parameters
    ----------
    state : ndarray or Dual, shape (..., M, 5)
        ``(m_y, m_z, P_00, P_10, P_11)`` of M trajectories (m, m²).
    maps : ndarray or Dual, shape (..., 5, 5)
        One step of `motion_maps`.
    shifts : ndarray or Dual, shape (..., 5)

    Returns
    -------
    ndarray or Dual, shape (..., M, 5)
    """
    xp = array_namespace(state, maps, shifts)
    return xp.einsum("...ij,...mj->...mi", maps, state - shifts[..., None, :])


def _measurement_prediction(state: Any, h: Callable, r: float, w2: Any) -> tuple:
    """Eqs. (5)-(6): unscented ẑ, ``S = var(z)`` (with R) and ``P_xz`` of 2-D beliefs.

    The sigma points are those of `binsim_loop.estimation.ukf.sigma_points`: the columns of the
    lower Cholesky factor of P, here in closed form for 2 × 2. For duals the derivatives come by
    the chain rule through the local Jacobian with respect to the 5 state entries
    (`binsim_loop.dual.chained`): the 5 sigma points and h then carry 5 directions, not 3N.

    Parameters
    ----------
    state : ndarray or Dual, shape (..., 5)
    h : callable
        Positions (..., 2) (m) → ITDs (...) (s).
    r : float, s²
    w2 : SigmaWeights
        Weights of dimension 2.

    Returns
    -------
    z_mean : shape (...), s
    variance : shape (...), s²
    cross_cov : shape (..., 2), m·s
    """
    packed = dual.chained(lambda s: _packed_prediction(s, h, r, w2), state)
    return packed[..., 0], packed[..., 1], packed[..., 2:]


def _packed_prediction(state: Any, h: Callable, r: float, w2: Any) -> Any:
    """`_measurement_prediction` as one array ``(ẑ, S, P_xz,y, P_xz,z)``, shape (..., 4)."""
    xp = array_namespace(state)
    p00, p10, p11 = state[..., 2], state[..., 3], state[..., 4]
    a = xp.sqrt(p00)
    b = p10 / a
    # the floor keeps the factor real where rounding makes a thin P numerically singular
    d = xp.sqrt(xp.maximum(p11 - b * b, _VAR_FLOOR * p11))
    spread = dual.assemble([[a, b], [0.0, d]]) * w2.scale  # row i = scale · column i of L
    dev = xp.concatenate([spread, -spread], axis=-2)  # X_s - m, s = 1..4
    center = state[..., None, :2]
    z = h(xp.concatenate([center, center + dev], axis=-2))  # (..., 5)
    z_mean = xp.einsum("s,...s->...", w2.mean, z)
    dz = z - z_mean[..., None]
    wdz = dz * w2.cov
    variance = xp.sum(wdz * dz, axis=-1) + r
    cross_cov = xp.einsum("...s,...si->...i", wdz[..., 1:], dev)
    return xp.concatenate([xp.stack([z_mean, variance], axis=-1), cross_cov], axis=-1)


def _measurement_update(state: Any, z: Any, z_mean: Any, variance: Any, cross_cov: Any, xp: Any):
    """Eq. (7): the Kalman update of the state vector with the measurement z, shape (...)."""
    gain = cross_cov / variance[..., None]
    step = xp.concatenate(
        [
            gain * (z - z_mean)[..., None],
            -(gain[..., :1] * cross_cov[..., :1]),
            -(gain[..., 1:] * cross_cov),
        ],
        axis=-1,
    )  # (K ν, -P_xz P_xzᵀ / S entries 00, 10, 11)
    return state + step


def _future_measurements(
    controls: Any,
    mean: np.ndarray,
    sqrt_cov: np.ndarray,
    h: Callable,
    r: float,
    params: UnscentedParams,
    maps: Any,
    shifts: Any,
    n_measurements: int,
    xp: Any,
) -> tuple[Any, Any]:
    """Gaussian approximation ``N(ẑ, C)`` of the next measurements (eq. (8)), by the UT.

    The sigma points of ``N(x̂_k, P_k)`` are moved through the first ``n_measurements``
    motions (no dynamic noise) and h; ``C`` gets ``R·I``.

    Returns
    -------
    z_hat : ndarray or Dual, shape (..., d), s
    chol : ndarray or Dual, shape (..., d, d), s
        Lower Cholesky factor of C.
    """
    w2 = params.weights(2)
    x = sigma_points(mean, sqrt_cov, params)  # (5, 2)
    xs = []
    for step in range(n_measurements):
        # the points' motion: the mean part of the 5 × 5 map (eq. (3))
        rot = maps[..., step, :2, :2]
        x = xp.einsum("...ij,...sj->...si", rot, x - shifts[..., step, None, :2])
        xs.append(x)
    # (..., 5, d): one call for all steps, differentiated through h's local Jacobian
    z_sigma = dual.chained(lambda x: h(x)[..., None], xp.stack(xs, axis=-2))[..., 0]
    z_hat = xp.einsum("s,...sl->...l", w2.mean, z_sigma)
    dev = z_sigma - z_hat[..., None, :]
    cov = xp.einsum("...sa,...sb->...ab", dev * w2.cov[:, None], dev)
    return z_hat, dual.cholesky(cov + r * np.eye(n_measurements))


def _initial_state(mean: np.ndarray, sqrt_cov: np.ndarray) -> np.ndarray:
    cov = sqrt_cov @ sqrt_cov.T
    return np.array([mean[0], mean[1], cov[0, 0], cov[1, 0], cov[1, 1]], dtype=float)


# ------------------------------------------------------------------------------------------------
# the paper's reward, eqs. (8)-(9)
# ------------------------------------------------------------------------------------------------
def paper_expected_entropy(
    controls: Any,
    mean: np.ndarray,
    sqrt_cov: np.ndarray,
    measurement: MeasurementModel,
    params: UnscentedParams = DEFAULT_PARAMS,
) -> Any:
    """J_N of eqs. (8)-(9): the paper's expected posterior entropy after N steps (nats).

    Parameters
    ----------
    controls : ndarray or Dual, shape (..., N, 3)
        Control sequences ``(T_y, T_z, φ)`` (m, m, rad); leading axes are a batch.
    mean : ndarray, shape (2,), m
        Belief mean x̂_k (head frame).
    sqrt_cov : ndarray, shape (2, 2), m
        Lower Cholesky factor of the belief covariance P_k.
    measurement : MeasurementModel
        h and R of eq. (2).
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
    lay = paper_layout(horizon, float(params.alpha), float(params.beta), float(params.kappa))
    h, r = measurement.h, measurement.noise_variance_s2
    w2 = params.weights(2)
    mean = np.asarray(mean, dtype=float)
    sqrt_cov = np.asarray(sqrt_cov, dtype=float)
    const = float(entropy(sqrt_cov)) + 0.5 * horizon * np.log(2.0 * np.pi * np.e * r)
    maps, shifts = motion_maps(controls, xp)

    if horizon >= 2:
        # eq. (8): UT of N(x̂_k, P_k) through the motions and h, for z_{k+1..k+N-1}
        z_hat, chol = _future_measurements(
            controls, mean, sqrt_cov, h, r, params, maps, shifts, horizon - 1, xp
        )
        offsets = xp.swapaxes(chol[..., :, lay.column], -1, -2)  # (..., M, N-1)
        z_points = z_hat[..., None, :] + lay.coefficient * offsets  # Z_j, (..., M, N-1)

    # F_1: after the first motion, before any update (the same for every trajectory)
    state = time_update(_initial_state(mean, sqrt_cov)[None], maps[..., 0, :, :], shifts[..., 0, :])
    z_mean, variance, cross_cov = _measurement_prediction(state, h, r, w2)
    reward = 0.5 * (LOG_2PI_E + xp.log(variance[..., 0]))
    for step in range(1, horizon):
        keep = lay.n_ge[step + 1]  # trajectories with i > step
        if step == 1:  # the one trajectory of F_1 branches into those of every i ≥ 2
            ones = np.ones((keep, 1))
            state, z_mean, variance = state * ones, z_mean * ones[:, 0], variance * ones[:, 0]
            cross_cov = cross_cov * ones
        else:
            state = state[..., :keep, :]
            z_mean, variance, cross_cov = (
                z_mean[..., :keep],
                variance[..., :keep],
                cross_cov[..., :keep, :],
            )
        # eq. (7): update with the sigma-point measurement z_{k+step} of each trajectory
        state = _measurement_update(
            state, z_points[..., :keep, step - 1], z_mean, variance, cross_cov, xp
        )
        state = time_update(state, maps[..., step, :, :], shifts[..., step, :])
        z_mean, variance, cross_cov = _measurement_prediction(state, h, r, w2)
        # F_{step+1} for the trajectories that end here (i = step+1), weighted by W_j
        lo, hi = lay.n_ge[step + 2], lay.n_ge[step + 1]
        f_i = 0.5 * (LOG_2PI_E + xp.log(variance[..., lo:hi]))
        reward = reward + xp.einsum("m,...m->...", lay.weight[lo:hi], f_i)
    return const - reward


# ------------------------------------------------------------------------------------------------
# the filter-consistent reward
# ------------------------------------------------------------------------------------------------
def filter_expected_entropy(
    controls: Any,
    mean: np.ndarray,
    sqrt_cov: np.ndarray,
    measurement: MeasurementModel,
    params: UnscentedParams = DEFAULT_PARAMS,
) -> Any:
    """The entropy the UKF will have after N steps, expected over the measurements (nats).

    The sigma points ``Z_j`` of the UT approximation ``N(ẑ_{1:N}, C)`` of the N future ITDs
    (n = N, the same α, β, κ as the filter) each drive N UKF steps (motion of eq. (3), update
    of eq. (7)) from ``(x̂_k, P_k)``; the result is ``Σ_j W^m_j ½ log((2πe)² det P_N(Z_j))``.

    Parameters
    ----------
    controls : ndarray or Dual, shape (..., N, 3)
        m, m, rad; leading axes are a batch.
    mean : ndarray, shape (2,), m
    sqrt_cov : ndarray, shape (2, 2), m
        Lower Cholesky factor of P_k.
    measurement : MeasurementModel
    params : UnscentedParams

    Returns
    -------
    ndarray or Dual, shape (...), nats
    """
    if type(controls) is not dual.Dual:
        controls = np.asarray(controls, dtype=float)
    xp = array_namespace(controls)
    horizon = controls.shape[-2]
    weights, columns, coefs = filter_layout(
        horizon, float(params.alpha), float(params.beta), float(params.kappa)
    )
    h, r = measurement.h, measurement.noise_variance_s2
    w2 = params.weights(2)
    mean = np.asarray(mean, dtype=float)
    sqrt_cov = np.asarray(sqrt_cov, dtype=float)
    maps, shifts = motion_maps(controls, xp)
    z_hat, chol = _future_measurements(
        controls, mean, sqrt_cov, h, r, params, maps, shifts, horizon, xp
    )
    # Z_j = ẑ ± sqrt(N+λ) L[:, c], (..., B, N)
    z_points = z_hat[..., None, :] + coefs[:, None] * xp.swapaxes(chol[..., :, columns], -1, -2)
    state = np.broadcast_to(_initial_state(mean, sqrt_cov), (len(weights), 5))  # one per Z_j
    for step in range(horizon):
        state = time_update(state, maps[..., step, :, :], shifts[..., step, :])
        z_mean, variance, cross_cov = _measurement_prediction(state, h, r, w2)
        state = _measurement_update(state, z_points[..., step], z_mean, variance, cross_cov, xp)
    det = state[..., 2] * state[..., 4] - state[..., 3] * state[..., 3]
    posterior = LOG_2PI_E + 0.5 * xp.log(det)  # eq. (4), n = 2
    return xp.einsum("b,...b->...", weights, posterior)


#: The rewards by name (`binsim_loop.constants.REWARD_NAMES`, in that order).
REWARDS: dict[str, Reward] = dict(
    zip(
        REWARD_NAMES,
        (paper_expected_entropy, filter_expected_entropy, bayes_expected_entropy),
        strict=True,
    )
)


def reward_function(reward: str | Reward) -> Reward:
    """The reward named ``"paper"``, ``"filter"`` or ``"bayes"`` (`REWARDS`), or a callable."""
    if callable(reward):
        return reward
    try:
        return REWARDS[reward]
    except KeyError:
        raise ValueError(f"reward must be one of {sorted(REWARDS)}, got {reward!r}") from None


def expected_entropy(
    controls: Any,
    mean: np.ndarray,
    sqrt_cov: np.ndarray,
    measurement: MeasurementModel,
    params: UnscentedParams = DEFAULT_PARAMS,
    reward: str | Reward = "paper",
) -> Any:
    """The expected entropy after N steps under ``reward`` (nats), batched over sequences.

    Parameters
    ----------
    controls : ndarray or Dual, shape (..., N, 3)
        m, m, rad.
    mean : ndarray, shape (2,), m
    sqrt_cov : ndarray, shape (2, 2), m
        Lower Cholesky factor of the belief covariance.
    measurement : MeasurementModel
    params : UnscentedParams
    reward : {"paper", "filter", "bayes"} or callable
        `paper_expected_entropy` (J_N, eqs. (8)-(9)), `filter_expected_entropy`, or
        `binsim_loop.planning.bayes.bayes_expected_entropy` (the exact posterior's).

    Returns
    -------
    ndarray or Dual, shape (...), nats
    """
    return reward_function(reward)(controls, mean, sqrt_cov, measurement, params)


def value_and_gradient(
    controls: np.ndarray,
    mean: np.ndarray,
    sqrt_cov: np.ndarray,
    measurement: MeasurementModel,
    params: UnscentedParams = DEFAULT_PARAMS,
    reward: str | Reward = "paper",
) -> tuple[np.ndarray, np.ndarray]:
    """The expected entropy and its gradient with respect to all 3N controls (forward-mode AD).

    Parameters
    ----------
    controls : ndarray, shape (..., N, 3)
        m, m, rad; leading axes are a batch of independent sequences.
    mean, sqrt_cov, measurement, params, reward
        As in `expected_entropy`.

    Returns
    -------
    value : ndarray, shape (...), nats
    gradient : ndarray, shape (..., N, 3)
        nats per m (translations) and per rad (rotations).
    """
    controls = np.asarray(controls, dtype=float)
    variables = dual.seed(controls, batch_ndim=controls.ndim - 2)
    j = reward_function(reward)(variables, mean, sqrt_cov, measurement, params)
    return np.asarray(j.value), j.deriv.reshape(controls.shape)
