"""The rewards' fast float kernel: value and reverse-mode (adjoint) gradient, batched.

`binsim_loop.planning.rewards` writes the two rewards once, generic over dual numbers, and
differentiates them in forward mode: every operation carries 3N derivative directions, and the
planner's time went into the Python overhead of those many small dual operations. This module
computes the same numbers on plain float arrays, with the gradient by a hand-written reverse
pass (the adjoint of each stage, in reverse order), so one value-and-gradient evaluation costs
about three value evaluations whatever N. It is checked against the dual-number reference to
~1e-9 relative (values and gradients) and against central finite differences
(``tests/test_planner_kernel.py``).

The stages, all batched over the leading axes of ``controls`` (sequences) and a trailing axis
of UKF trajectories:

- ``_future``: eq. (8)'s Gaussian approximation ``N(ẑ, C)`` of the next D ITDs, the prior's
  sigma points pushed through the motions of eq. (3) and h, ``C = L Lᵀ`` (Cholesky);
- ``_move``: the exact time update of eq. (3) on ``(m, P)``;
- ``_predict``: eqs. (5)-(6), the unscented ``ẑ``, ``S`` and ``P_xz`` of a 2-D belief;
- ``_update``: eq. (7), ``m + K ν``, ``P - P_xz P_xzᵀ / S``.

The adjoint of the rotation by φ uses ``dR(φ)/dφ = R(φ) Ω``: with ``x' = R(φ)ᵀ(x - T)`` and
``P' = R(φ)ᵀ P R(φ)``, ``dx'/dφ = Ωᵀ x' = (x'_z, -x'_y)`` and ``dP'/dφ = Ωᵀ P' + P' Ω``.
The adjoint of the Cholesky factor is Murray's (2016): ``C̄ = L⁻ᵀ Φ(Lᵀ L̄) L⁻¹``.

The arrays are tiny (a few sequences × a few trajectories × 5 sigma points), so a pass costs
per numpy call rather than per number: what does not depend on the controls is done once
per belief (`Belief`), factors and adjoints of size 1 and 2 are written out, sums are
products with ones (cheaper than reductions on tiny arrays), and zero adjoints are None
rather than arrays of zeros.

Supported: the two named rewards with any `binsim_loop.cues.itd_model.ItdModel` (closed-form
h̄' for Woodworth-Schlosberg and the sine series; a one-direction dual number through the
model's own function otherwise).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from binsim_loop import dual
from binsim_loop.constants import DEFAULT_HEAD_RADIUS_M, DEFAULT_SOUND_SPEED
from binsim_loop.cues.itd_model import sine_series_itd, woodworth_itd
from binsim_loop.estimation.ukf import UnscentedParams, entropy, sigma_points
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.rewards import REWARDS
from binsim_loop.planning.sigma_layout import filter_layout, paper_layout

__all__ = ["KERNEL_REWARDS", "Belief", "kernel_value", "kernel_value_and_gradient", "supports"]

LOG_2PI_E = float(np.log(2.0 * np.pi * np.e))
_VAR_FLOOR = float(np.finfo(float).eps)  # as in `binsim_loop.planning.rewards`

#: Rewards this kernel computes.
KERNEL_REWARDS = ("paper", "filter")


# ------------------------------------------------------------------------------------------------
# h̄ and its derivative
# ------------------------------------------------------------------------------------------------
def _itd_and_slope(measurement: MeasurementModel, theta: np.ndarray, slope: bool):
    """h̄(θ) (s) and, if ``slope``, dh̄/dθ (s/rad), elementwise (Woodworth: `_itd_of_points`).

    The sine series in closed form; any other model through a one-direction dual number.
    """
    model = measurement.itd_model
    if model.function is sine_series_itd:
        orders = np.asarray(model.parameters.get("orders", (1, 3, 5)), dtype=float)
        b = np.asarray(model.parameters["coefficients"], dtype=float)
        mt = theta[..., None] * orders
        z = np.sin(mt) @ b
        return z, (np.cos(mt) @ (b * orders) if slope else None)
    if not slope:
        return np.asarray(model(theta), dtype=float), None
    out = model(dual.Dual(theta, np.ones(theta.shape + (1,))))
    return np.asarray(dual.value(out), float), np.asarray(dual.derivative(out, 1))[..., 0]


def _itd_of_points(measurement: MeasurementModel, y: np.ndarray, z: np.ndarray, slope: bool):
    """h(x) of eq. (2) at head-frame points ``(y, z)`` (m) and, if ``slope``, ∂h/∂y, ∂h/∂z.

    ``θ = -atan2(y, z)``. For Woodworth-Schlosberg, ``θ_l = atan2(sin θ, |cos θ|)
    = arctan(-y/|z|)`` and ``sin θ = -y/ρ``: one arctangent (of one argument, half the cost
    of atan2 in numpy) instead of two and a sine and a cosine. Its slope
    ``(a/c)(sign(cos θ) + cos θ)`` takes ``sign(cos θ) = +1`` at ``z = 0``, as the dual-number
    reference does (``cos(±π/2) > 0`` in floating point).

    Returns
    -------
    itd : ndarray, s
    h_y, h_z : ndarray, s/m, or None
    """
    model = measurement.itd_model
    if model.function is woodworth_itd:
        k = model.parameters.get("head_radius_m", DEFAULT_HEAD_RADIUS_M) / model.parameters.get(
            "sound_speed", DEFAULT_SOUND_SPEED
        )
        rho2 = y * y + z * z
        rho = np.sqrt(rho2)
        # |z| + 1e-300 is |z| for any |z| > 1e-284, and keeps z = 0 finite: arctan(∓1e300) = ∓π/2
        itd = k * (np.arctan(-y / (np.abs(z) + 1e-300)) - y / rho)
        if not slope:
            return itd, None, None
        hp = k * (np.where(z < 0.0, -1.0, 1.0) + z / rho) / rho2
    else:
        itd, hp = _itd_and_slope(measurement, -np.arctan2(y, z), slope)
        if not slope:
            return itd, None, None
        hp = hp / (y * y + z * z)
    return itd, -hp * z, hp * y  # dθ/dy = -z/ρ², dθ/dz = y/ρ²


# ------------------------------------------------------------------------------------------------
# stages and their adjoints; a state is a tuple (m_y, m_z, P_00, P_10, P_11) of arrays (..., M)
# ------------------------------------------------------------------------------------------------
def _move(state, c, s, ty, tz):
    """Eq. (3) on (m, P): ``m' = R(φ)ᵀ (m - T)``, ``P' = R(φ)ᵀ P R(φ)``; c, s, ty, tz (..., 1)."""
    my, mz, p00, p10, p11 = state
    dy, dz = my - ty, mz - tz
    cc, ss, cs = c * c, s * s, c * s
    return (
        c * dy + s * dz,
        c * dz - s * dy,
        cc * p00 + 2.0 * cs * p10 + ss * p11,
        cs * (p11 - p00) + (cc - ss) * p10,
        ss * p00 - 2.0 * cs * p10 + cc * p11,
    )


def _move_back(moved, adj, c, s):
    """Adjoint of `_move`: the state's adjoint and (T̄_y, T̄_z, φ̄) summed over trajectories."""
    my, mz, p00, p10, p11 = moved
    gy, gz, g00, g10, g11 = adj
    cc, ss, cs = c * c, s * s, c * s
    dy = c * gy - s * gz
    dz = s * gy + c * gz
    phi = gy * mz - gz * my + 2.0 * p10 * (g00 - g11) + g10 * (p11 - p00)
    back = (
        dy,
        dz,
        cc * g00 - cs * g10 + ss * g11,
        2.0 * cs * (g00 - g11) + (cc - ss) * g10,
        ss * g00 + cs * g10 + cc * g11,
    )
    ones = np.ones(dy.shape[-1])  # sums over trajectories as products (cheaper on tiny arrays)
    return back, -(dy @ ones), -(dz @ ones), phi @ ones


_DEV_A = np.array([0.0, 1.0, 0.0, -1.0, 0.0])  # sigma points 0..4: m, m ± σ L[:, 0], ...
_DEV_D = np.array([0.0, 0.0, 1.0, 0.0, -1.0])  # ... m ± σ L[:, 1]
_ONES = np.ones(5)  # sums over the 5 sigma points as products (cheaper on tiny arrays)


def _predict(state, measurement, w2, slope):
    """Eqs. (5)-(6): ``ẑ``, ``S`` (with R), ``P_xz`` of 2-D beliefs, and the tape of the pass.

    The sigma points are those of `binsim_loop.estimation.ukf.sigma_points`, from the lower
    Cholesky factor ``[[a, 0], [b, d]]`` of P in closed form (the floor on ``d²`` as in
    `binsim_loop.planning.rewards`).
    """
    my, mz, p00, p10, p11 = state
    a = np.sqrt(p00)
    b = p10 / a
    q = p11 - b * b
    floor = _VAR_FLOOR * p11
    d = np.sqrt(np.maximum(q, floor))
    sa, sb, sd = w2.scale * a, w2.scale * b, w2.scale * d
    # the 5 points m, m ± σ L[:, 0], m ± σ L[:, 1] (`_DEV_A`, `_DEV_D`) along a last axis,
    # written in place (the state's 5 arrays share one shape)
    y = np.empty(my.shape + (5,))
    y[..., 0::2] = my[..., None]
    y[..., 1] = my + sa
    y[..., 3] = my - sa
    z = np.empty(y.shape)
    z[..., 0] = mz
    z[..., 1] = mz + sb
    z[..., 2] = mz + sd
    z[..., 3] = mz - sb
    z[..., 4] = mz - sd
    itd, h_y, h_z = _itd_of_points(measurement, y, z, slope)
    z_mean = itd @ w2.mean
    dz = itd - z_mean[..., None]
    variance = (dz * dz) @ w2.cov + measurement.noise_variance_s2
    # the four outer points share one weight: P_xz needs only the differences of their ITDs
    g1 = w2.cov[1] * (itd[..., 1] - itd[..., 3])
    g2 = w2.cov[1] * (itd[..., 2] - itd[..., 4])
    pxz_y = sa * g1
    pxz_z = sb * g1 + sd * g2
    use_q = None
    if slope:
        use_q = q >= floor
        use_q = None if use_q.all() else use_q  # None: no floor anywhere (nearly always)
    tape = (a, b, d, use_q, sa, sb, sd, h_y, h_z, dz, g1, g2) if slope else None
    return (z_mean, variance, pxz_y, pxz_z), tape


def _predict_back(tape, adj, w2):
    """Adjoint of `_predict`: from (ẑ̄, S̄, P̄_xz,y, P̄_xz,z) to the state's adjoint.

    None stands for a zero adjoint: ``ẑ̄``, or ``P̄_xz,y`` and ``P̄_xz,z`` together.
    """
    a, b, d, use_q, sa, sb, sd, h_y, h_z, dz, g1, g2 = tape
    zb, sbar, py, pz = adj
    if py is None:
        bar_dz = w2.cov * ((2.0 * sbar)[..., None] * dz)
    else:
        bar_g1 = py * sa + pz * sb
        bar_g2 = pz * sd
        # d̄z_s = w_c,s (2 S̄ dz_s + ḡ(s)), ḡ = (0, ḡ1, ḡ2, -ḡ1, -ḡ2)
        bar_dz = w2.cov * (
            (2.0 * sbar)[..., None] * dz + bar_g1[..., None] * _DEV_A + bar_g2[..., None] * _DEV_D
        )
    total = bar_dz @ _ONES
    if zb is None:
        bar_z = bar_dz - total[..., None] * w2.mean
    else:
        bar_z = bar_dz + (zb - total)[..., None] * w2.mean
    bar_y = bar_z * h_y
    bar_zc = bar_z * h_z
    bar_sa = bar_y @ _DEV_A
    bar_sb = bar_zc @ _DEV_A
    bar_sd = bar_zc @ _DEV_D
    if py is not None:
        bar_sa = py * g1 + bar_sa
        bar_sb = pz * g1 + bar_sb
        bar_sd = pz * g2 + bar_sd
    bar_a, bar_b, bar_d = w2.scale * bar_sa, w2.scale * bar_sb, w2.scale * bar_sd
    bar_v = bar_d / (2.0 * d)
    if use_q is None:
        bar_q = bar_p11 = bar_v
    else:
        bar_q = np.where(use_q, bar_v, 0.0)
        bar_p11 = bar_q + np.where(use_q, 0.0, _VAR_FLOOR * bar_v)
    bar_b = bar_b - 2.0 * b * bar_q
    bar_p10 = bar_b / a
    bar_a = bar_a - bar_b * b / a
    bar_p00 = bar_a / (2.0 * a)
    return (bar_y @ _ONES, bar_zc @ _ONES, bar_p00, bar_p10, bar_p11)


def _step_back(ptape, moved, ctrl, bar_pred, bar_state, w2, grad, step):
    """Adjoint of one step's motion (eq. (3)) and time update: the prior state's adjoint.

    ``bar_pred`` and ``bar_state`` are the adjoints of the step's predicted quantities and of
    the moved state (None, or None entries: zero); the control's part, d/du_step, is added into
    ``grad[..., step, :]``.
    """
    back = _predict_back(ptape, bar_pred, w2)
    if bar_state is None:
        bar_moved = back
    else:
        bar_moved = tuple(x if y is None else x + y for x, y in zip(back, bar_state, strict=True))
    bar_prior, gty, gtz, gphi = _move_back(moved, bar_moved, *ctrl[:2])
    grad[..., step, 0] += gty
    grad[..., step, 1] += gtz
    grad[..., step, 2] += gphi
    return bar_prior


def _update(state, pred, z):
    """Eq. (7): ``m + K (z - ẑ)``, ``P - P_xz P_xzᵀ / S``, ``K = P_xz / S``."""
    my, mz, p00, p10, p11 = state
    z_mean, variance, py, pz = pred
    ky, kz = py / variance, pz / variance
    nu = z - z_mean
    return (my + ky * nu, mz + kz * nu, p00 - ky * py, p10 - kz * py, p11 - kz * pz), (ky, kz, nu)


def _update_back(state_adj, pred, tape):
    """Adjoint of `_update`: adjoints of the prior state, of the prediction and of z.

    The mean's adjoint ``(m̄_y, m̄_z)`` may be None (zero): then so are those of ẑ and z.
    """
    gy, gz, g00, g10, g11 = state_adj
    _, variance, py, pz = pred
    ky, kz, nu = tape
    if gy is None:
        bar_py = (-(2.0 * g00 * py) - g10 * pz) / variance
        bar_pz = (-(g10 * py) - 2.0 * g11 * pz) / variance
        bar_s = g00 * ky * ky + g10 * ky * kz + g11 * kz * kz
        return state_adj, (None, bar_s, bar_py, bar_pz), None
    bar_ky, bar_kz = gy * nu, gz * nu
    bar_nu = gy * ky + gz * kz
    bar_py = (bar_ky - 2.0 * g00 * py - g10 * pz) / variance
    bar_pz = (bar_kz - g10 * py - 2.0 * g11 * pz) / variance
    bar_s = -(bar_ky * ky + bar_kz * kz) / variance + g00 * ky * ky + g10 * ky * kz + g11 * kz * kz
    return state_adj, (-bar_nu, bar_s, bar_py, bar_pz), bar_nu


def _future(controls, c, s, belief, n_steps, slope):
    """Eq. (8): ``ẑ`` (..., D) and the Cholesky factor L (..., D, D) of C, and the tape."""
    w2, measurement = belief.w2, belief.measurement
    py, pz = belief.sigma[:, 0], belief.sigma[:, 1]
    y = np.empty(controls.shape[:-2] + (5, n_steps))  # the points after each motion, m
    z = np.empty(y.shape)
    for step in range(n_steps):
        dy = py - controls[..., step, 0, None]
        dz = pz - controls[..., step, 1, None]
        cs, sn = c[..., step, None], s[..., step, None]
        py, pz = cs * dy + sn * dz, cs * dz - sn * dy
        y[..., step] = py
        z[..., step] = pz
    itd, h_y, h_z = _itd_of_points(measurement, y, z, slope)
    z_hat = w2.mean @ itd
    dev = itd - z_hat[..., None, :]
    cov = np.swapaxes(dev * w2.cov[:, None], -1, -2) @ dev  # Σ_s W^c_s dev_s dev_sᵀ
    r = measurement.noise_variance_s2
    if n_steps == 1:  # a 1 × 1 factor is a square root (LAPACK's call costs more)
        chol = np.sqrt(cov + r)
    elif n_steps == 2:  # 2 × 2: in closed form, the operations of LAPACK's unblocked potrf
        l00 = np.sqrt(cov[..., 0, 0] + r)
        l10 = cov[..., 1, 0] * (1.0 / l00)
        chol = np.zeros(cov.shape)
        chol[..., 0, 0] = l00
        chol[..., 1, 0] = l10
        chol[..., 1, 1] = np.sqrt((cov[..., 1, 1] + r) - l10 * l10)
    else:
        chol = np.linalg.cholesky(cov + r * np.eye(n_steps))
    tape = (y, z, h_y, h_z, dev, chol) if slope else None
    return z_hat, chol, tape


def _future_back(tape, bar_zhat, bar_chol, c, s, w2, grad):
    """Adjoint of `_future`; adds the controls' adjoints into ``grad`` (..., N, 3)."""
    y, z, h_y, h_z, dev, chol = tape
    n_steps = chol.shape[-1]
    if n_steps == 1:  # L = sqrt(C): C̄ = L̄ / (2 L), counted twice below as C̄ + C̄ᵀ
        bar_cov = bar_chol / chol
    elif n_steps == 2:  # Murray's formula below, written out for L = [[a, 0], [b, c]]
        bar_cov = _murray_2x2(chol, bar_chol)
    else:
        linv = np.linalg.inv(chol)
        phi = np.tril(np.swapaxes(chol, -1, -2) @ bar_chol)
        idx = np.arange(n_steps)
        phi[..., idx, idx] *= 0.5
        bar_cov = np.swapaxes(linv, -1, -2) @ phi @ linv  # Murray (2016)
        bar_cov = bar_cov + np.swapaxes(bar_cov, -1, -2)
    bar_dev = w2.cov[:, None] * (dev @ bar_cov)  # (C̄ symmetric)
    total = bar_zhat - _ONES @ bar_dev
    bar_itd = bar_dev + w2.mean[:, None] * total[..., None, :]
    bar_y = bar_itd * h_y
    bar_z = bar_itd * h_z
    gy, gz = bar_y[..., -1], bar_z[..., -1]
    ones = np.ones(gy.shape[-1])
    for step in range(n_steps - 1, -1, -1):
        if step < n_steps - 1:
            gy = gy + bar_y[..., step]
            gz = gz + bar_z[..., step]
        cs, sn = c[..., step, None], s[..., step, None]
        grad[..., step, 2] += (gy * z[..., step] - gz * y[..., step]) @ ones
        gy, gz = cs * gy - sn * gz, sn * gy + cs * gz
        grad[..., step, 0] -= gy @ ones
        grad[..., step, 1] -= gz @ ones


def _murray_2x2(chol, bar_chol):
    """``C̄ + C̄ᵀ`` of Murray's ``C̄ = L⁻ᵀ Φ(Lᵀ L̄) L⁻¹`` for 2 × 2 factors, elementwise.

    ``Φ`` keeps the lower triangle and halves the diagonal; with ``L = [[a, 0], [b, c]]``,
    ``L⁻¹ = [[p, 0], [q, r]]``, ``p = 1/a``, ``r = 1/c``, ``q = -b p r`` (L̄'s upper entry
    meets ``L_01 = 0`` and drops out). Shapes (..., 2, 2).
    """
    a, b, c = chol[..., 0, 0], chol[..., 1, 0], chol[..., 1, 1]
    p, r = 1.0 / a, 1.0 / c
    q = -b * p * r
    phi00 = 0.5 * (a * bar_chol[..., 0, 0] + b * bar_chol[..., 1, 0])
    phi10 = c * bar_chol[..., 1, 0]
    phi11 = 0.5 * c * bar_chol[..., 1, 1]
    low = phi10 * p + phi11 * q  # (Φ L⁻¹)_10
    out = np.empty(chol.shape)
    out[..., 0, 0] = 2.0 * (p * phi00 * p + q * low)
    out[..., 0, 1] = out[..., 1, 0] = q * phi11 * r + r * low
    out[..., 1, 1] = 2.0 * (r * phi11 * r)
    return out


@functools.lru_cache(maxsize=64)
def _selection(columns: tuple, n_steps: int) -> np.ndarray:
    """One-hot (M, D): trajectory m takes its offsets from column ``columns[m]`` of L."""
    out = np.zeros((len(columns), n_steps))
    out[np.arange(len(columns)), list(columns)] = 1.0
    out.flags.writeable = False  # cached: shared by every caller
    return out


# ------------------------------------------------------------------------------------------------
# the two rewards
# ------------------------------------------------------------------------------------------------
def _paper(belief, controls, slope):
    horizon = controls.shape[-2]
    batch = controls.shape[:-2]
    params, measurement, w2 = belief.params, belief.measurement, belief.w2
    lay = paper_layout(horizon, float(params.alpha), float(params.beta), float(params.kappa))
    c, s = np.cos(controls[..., 2]), np.sin(controls[..., 2])
    const = belief.entropy + 0.5 * horizon * belief.log_2pie_r
    if horizon >= 2:
        z_hat, chol, fut_tape = _future(controls, c, s, belief, horizon - 1, slope)
        offsets = np.swapaxes(chol[..., :, lay.column], -1, -2)  # (..., M, N-1)
        z_points = z_hat[..., None, :] + lay.coefficient * offsets
    ctrl = [tuple(a[..., i, None] for a in (c, s, controls[..., 0], controls[..., 1]))
            for i in range(horizon)]  # fmt: skip
    state = _move(belief.state, *ctrl[0])
    pred, ptape = _predict(state, measurement, w2, slope)
    moved, preds, ptapes, utapes = [state], [pred], [ptape], [None]
    value = 0.5 * (LOG_2PI_E + np.log(pred[1][..., 0]))
    for step in range(1, horizon):
        keep = lay.n_ge[step + 1]
        if step > 1:  # (at step 1 the one trajectory of F_1 branches by broadcasting)
            state = tuple(x[..., :keep] for x in state)
            pred = tuple(x[..., :keep] for x in pred)
        state, utape = _update(state, pred, z_points[..., :keep, step - 1])
        state = _move(state, *ctrl[step])
        pred, ptape = _predict(state, measurement, w2, slope)
        lo, hi = lay.n_ge[step + 2], lay.n_ge[step + 1]
        f_i = 0.5 * (LOG_2PI_E + np.log(pred[1][..., lo:hi]))
        value = value + f_i @ lay.weight[lo:hi]
        moved.append(state)
        preds.append(pred)
        ptapes.append(ptape)
        utapes.append(utape)
    value = const - value
    if not slope:
        return value, None

    grad = np.zeros(controls.shape)
    carry = None  # the adjoints (ẑ̄, S̄, P̄_xz, then the state's) from the update of step + 1
    bar_points = np.zeros(z_points.shape) if horizon >= 2 else None
    for step in range(horizon - 1, -1, -1):
        pred = preds[step]
        if step == 0:  # F_1's one trajectory, which branched into all others
            bar_s = -0.5 / pred[1]
            if carry is None:
                bar_pred, bar_state = (None, bar_s, None, None), None
            else:
                sums = (np.stack(carry) @ np.ones(carry[0].shape[-1]))[..., None]
                bar_pred, bar_state = (sums[0], bar_s + sums[1], sums[2], sums[3]), sums[4:]
        else:
            lo, hi = lay.n_ge[step + 2], lay.n_ge[step + 1]
            bar_s = -0.5 * lay.weight[lo:hi] / pred[1][..., lo:hi]  # the F_i ending here
            if carry is None:  # (lo = 0: every trajectory ends here)
                bar_pred, bar_state = (None, bar_s, None, None), None
            else:  # trajectories 0..lo-1 go on to step + 1, lo..hi-1 end here
                bars = np.zeros((9,) + batch + (hi,))
                for acc, x in zip(bars, carry, strict=True):
                    acc[..., :lo] = x
                bars[1, ..., lo:] = bar_s
                bar_pred, bar_state = tuple(bars[:4]), tuple(bars[4:])
        bar_prior = _step_back(
            ptapes[step], moved[step], ctrl[step], bar_pred, bar_state, w2, grad, step
        )
        if step == 0:
            break
        keep = lay.n_ge[step + 1]
        prev = tuple(x[..., :keep] for x in preds[step - 1]) if step > 1 else preds[0]
        carry_state, carry_pred, bar_z = _update_back(bar_prior, prev, utapes[step])
        carry = carry_pred + carry_state
        bar_points[..., :keep, step - 1] += bar_z
    if horizon >= 2:
        bar_zhat = np.ones(bar_points.shape[-2]) @ bar_points
        sel = _selection(tuple(int(i) for i in lay.column), horizon - 1)
        bar_chol = np.swapaxes(bar_points * lay.coefficient, -1, -2) @ sel
        _future_back(fut_tape, bar_zhat, bar_chol, c, s, w2, grad)
    return value, grad


@functools.lru_cache(maxsize=64)
def _filter_points(horizon: int, alpha: float, beta: float, kappa: float) -> tuple:
    """The filter reward's distinct sigma points Z_j: weights (B,), columns of L (B,), ± scale (B,).

    The N-th measurement moves only the mean, which no term reads: the UT of z_1 … z_{N-1}
    suffices, and the leading block of C's factor is the factor of its leading block, so the
    sigma points of dimension N are ``ẑ ± sqrt(N+λ) L[:, c]`` there, and ẑ itself for
    ``c = N-1`` (and the centre). Those are one UKF trajectory, last, with their weights summed.
    """
    weights, columns, coefs = filter_layout(horizon, alpha, beta, kappa)
    centre = (coefs == 0.0) | (columns >= horizon - 1)
    arrays = (
        np.append(weights[~centre], weights[centre].sum()),
        np.append(columns[~centre], 0),
        np.append(coefs[~centre], 0.0),
    )
    for array in arrays:
        array.flags.writeable = False  # cached: shared by every caller
    return arrays


def _filter(belief, controls, slope):
    horizon = controls.shape[-2]
    params, measurement, w2 = belief.params, belief.measurement, belief.w2
    weights, cols, coefs = _filter_points(
        horizon, float(params.alpha), float(params.beta), float(params.kappa)
    )
    c, s = np.cos(controls[..., 2]), np.sin(controls[..., 2])
    n_used = horizon - 1  # measurements whose sigma points differ from ẑ (`_filter_points`)
    if n_used:
        z_hat, chol, fut_tape = _future(controls, c, s, belief, n_used, slope)
        offsets = np.swapaxes(chol[..., :, cols], -1, -2)  # (..., B, N-1)
        z_points = z_hat[..., None, :] + coefs[:, None] * offsets
    ctrl = [tuple(a[..., i, None] for a in (c, s, controls[..., 0], controls[..., 1]))
            for i in range(horizon)]  # fmt: skip
    state = belief.state  # branches into one per Z_j at step 0
    moved, preds, ptapes, utapes = [], [], [], []
    for step in range(horizon):
        state = _move(state, *ctrl[step])
        pred, ptape = _predict(state, measurement, w2, slope)
        moved.append(state)
        preds.append(pred)
        ptapes.append(ptape)
        z = z_points[..., step] if step < n_used else pred[0]  # (the last: ν = 0)
        state, utape = _update(state, pred, z)
        utapes.append(utape)
    _, _, p00, p10, p11 = state
    det = p00 * p11 - p10 * p10
    # eq. (4), n = 2 (for N = 1, P_N is one for all Z_j: the update does not read z)
    value = (LOG_2PI_E + 0.5 * np.log(det)) @ weights
    if not slope:
        return value, None

    grad = np.zeros(controls.shape)
    half = 0.5 * weights / det
    bar_state = (None, None, half * p11, -2.0 * half * p10, half * p00)  # eq. (4) reads P alone
    bar_points = np.zeros(z_points.shape) if n_used else None
    for step in range(horizon - 1, -1, -1):
        bar_state, bar_pred, bar_z = _update_back(bar_state, preds[step], utapes[step])
        if step < n_used:
            bar_points[..., step] = bar_z
        bar_state = _step_back(
            ptapes[step], moved[step], ctrl[step], bar_pred, bar_state, w2, grad, step
        )
    if n_used:
        bar_zhat = np.ones(bar_points.shape[-2]) @ bar_points
        sel = _selection(tuple(int(i) for i in cols), n_used)
        bar_chol = np.swapaxes(bar_points * coefs[:, None], -1, -2) @ sel
        _future_back(fut_tape, bar_zhat, bar_chol, c, s, w2, grad)
    return value, grad


_KERNELS = {"paper": _paper, "filter": _filter}


class Belief:
    """A Gaussian belief and the models, with what every evaluation of a reward reads done once.

    The planner evaluates the same belief's reward at many control sequences; the prior's
    sigma points, its entropy (eq. (4)) and its state ``(m_y, m_z, P_00, P_10, P_11)`` do not
    depend on them.

    Parameters
    ----------
    mean : ndarray, shape (2,), m
    sqrt_cov : ndarray, shape (2, 2), m
        Lower Cholesky factor of the belief covariance.
    measurement : MeasurementModel
    params : UnscentedParams

    Attributes
    ----------
    sigma : ndarray, shape (5, 2), m
        The prior's sigma points (`binsim_loop.estimation.ukf.sigma_points`), eq. (8)'s UT.
    entropy : float, nats
        Eq. (4) of the prior.
    log_2pie_r : float
        ``log(2πe R)`` (R in s²), of eq. (9)'s constant.
    state : tuple of 5 floats
        ``(m_y, m_z, P_00, P_10, P_11)`` of the prior, m and m².
    """

    def __init__(
        self,
        mean: np.ndarray,
        sqrt_cov: np.ndarray,
        measurement: MeasurementModel,
        params: UnscentedParams,
    ) -> None:
        mean, sqrt_cov = np.asarray(mean, float), np.asarray(sqrt_cov, float)
        self.measurement, self.params = measurement, params
        self.w2 = params.weights(2)
        self.sigma = sigma_points(mean, sqrt_cov, params)
        self.entropy = float(entropy(sqrt_cov))
        self.log_2pie_r = np.log(2.0 * np.pi * np.e * measurement.noise_variance_s2)
        cov = sqrt_cov @ sqrt_cov.T
        self.state = tuple(float(x) for x in (mean[0], mean[1], cov[0, 0], cov[1, 0], cov[1, 1]))

    def value(self, controls: np.ndarray, reward: str) -> np.ndarray:
        """`kernel_value` of this belief: nats, shape (...) for controls (..., N, 3)."""
        return _KERNELS[reward](self, np.asarray(controls, dtype=float), False)[0]

    def value_and_gradient(
        self, controls: np.ndarray, reward: str
    ) -> tuple[np.ndarray, np.ndarray]:
        """`kernel_value_and_gradient` of this belief: (..., ) nats and (..., N, 3) nats/m, /rad."""
        return _KERNELS[reward](self, np.asarray(controls, dtype=float), True)


def kernel_value(
    controls: np.ndarray,
    mean: np.ndarray,
    sqrt_cov: np.ndarray,
    measurement: MeasurementModel,
    params: UnscentedParams,
    reward: str,
) -> np.ndarray:
    """The reward ``"paper"`` (J_N, eqs. (8)-(9)) or ``"filter"`` on floats, batched.

    Parameters
    ----------
    controls : ndarray, shape (..., N, 3)
        m, m, rad.
    mean : ndarray, shape (2,), m
    sqrt_cov : ndarray, shape (2, 2), m
        Lower Cholesky factor of the belief covariance.
    measurement : MeasurementModel
    params : UnscentedParams
    reward : {"paper", "filter"}

    Returns
    -------
    ndarray, shape (...), nats
    """
    return Belief(mean, sqrt_cov, measurement, params).value(controls, reward)


def kernel_value_and_gradient(
    controls: np.ndarray,
    mean: np.ndarray,
    sqrt_cov: np.ndarray,
    measurement: MeasurementModel,
    params: UnscentedParams,
    reward: str,
) -> tuple[np.ndarray, np.ndarray]:
    """`kernel_value` and its gradient with respect to all 3N controls (reverse mode).

    Returns
    -------
    value : ndarray, shape (...), nats
    gradient : ndarray, shape (..., N, 3)
        nats per m (translations) and per rad (rotations).
    """
    return Belief(mean, sqrt_cov, measurement, params).value_and_gradient(controls, reward)


def supports(reward: Any) -> str | None:
    """The kernel's name for ``reward`` (a name or one of the rewards' functions), or None."""
    if isinstance(reward, str):
        return reward if reward in _KERNELS else None
    for name, fn in REWARDS.items():
        if reward is fn:
            return name if name in _KERNELS else None
    return None
