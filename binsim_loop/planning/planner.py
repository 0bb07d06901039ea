"""The N-step-ahead planner: the admissible sequence minimising an expected entropy, eqs. (13)-(14).

The rewards (`binsim_loop.planning.rewards`: the paper's J_N of eqs. (8)-(9), or the entropy
the UKF will have) are minimised over ``(T × R)^N``, ``T = {|T| ≤ r_max}``,
``R = {|φ| ≤ φ_max}`` (`ControlLimits`), by projected gradient descent with Armijo
backtracking along the projection arc (Bertsekas 1976), in scaled variables
``(T_y/r_max, T_z/r_max, φ/φ_max)`` where the admissible set is the unit disc × [-1, 1] and the
projection of eq. (14) is unchanged (the set is a product and the scaling isotropic on T).
Values and gradients come from the float kernel with its reverse-mode gradient
(`binsim_loop.planning.kernel`); the forward-mode dual numbers through the reward's own code
(`binsim_loop.planning.rewards.value_and_gradient`) are the reference it is tested against,
and what a callable reward runs on.

Each iteration evaluates, with their gradients and in one batched pass, projected points:
the quasi-Newton point ``P(v - H g)`` (``H`` a BFGS inverse-Hessian approximation built on the
free variables, i.e. without the gradient components the projection cancels) and the
Barzilai-Borwein gradient point (spectral projected gradient), each at a few multiples of its
move for N ≠ 2 (`TRIAL_SCALES`: a pass costs per operation, hardly per sequence); the lowest
of those satisfying the (non-monotone) Armijo condition is taken, and only when none does are
shorter steps tried, in one float pass (`_minimise`).
**Starts**: the previous plan (``initial_controls``) if given, and the lowest of a screen of
the zero sequence, towards the belief, ± full rotation and seeded random sequences (one
batched float pass, which for N ≤ 3 also gives the starts' gradients), run in lockstep as one
batch; after ``keep_after`` iterations only the best goes on.
**Stopping rules** (`OptimiserSettings`): the best value improved by less than ``ftol_nats``
over the last ``n_stall`` iterations, or over the last one while the quasi-Newton model
promises less than ``ftol_nats`` more; at most ``max_iterations``. For N = 2 a derivative-free
polish follows (`_polish`). The returned plan is never worse than the zero sequence (checked
explicitly).

**Beliefs.** `plan_controls` plans from one Gaussian (the filter's hand-off);
`plan_controls_mixture` from a Gaussian mixture, scoring a sequence by the weight-averaged
reward of its components.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from binsim_loop import dual
from binsim_loop.estimation.gmukf import Mixture
from binsim_loop.estimation.ukf import DEFAULT_PARAMS, UnscentedParams, entropy
from binsim_loop.geometry import motion
from binsim_loop.planning import kernel
from binsim_loop.planning.admissible import (
    ControlLimits,
    admissible,
    project_controls,
    random_admissible_controls,
)
from binsim_loop.planning.goal import Goal, goal_cost
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.rewards import (
    Reward,
    expected_entropy,
    reward_function,
    value_and_gradient,
)

__all__ = [
    "ControlLimits",
    "OptimiserSettings",
    "Plan",
    "admissible",
    "expected_entropy",
    "expected_entropy_and_gradient",
    "plan_controls",
    "plan_controls_mixture",
    "project_controls",
    "random_admissible_controls",
]

#: `binsim_loop.planning.rewards.value_and_gradient` under its historical name.
expected_entropy_and_gradient = value_and_gradient

#: The paper's admissible set on an unbounded plane: 0.1 m and 15° per step.
PLANE = ControlLimits()


@dataclass(frozen=True)
class OptimiserSettings:
    """How the planner searches (defaults measured in ``benchmarks/planner.py``).

    Attributes
    ----------
    n_starts : int
        Starts of the local descent besides ``initial_controls`` (always one if given): the
        lowest of a screen of the zero sequence, towards the belief, ± full rotation and
        ``n_screen`` seeded random admissible sequences, in one batched float pass (with the
        gradients the descent starts from, for N ≤ `SCREEN_GRADIENT_MAX_N` and
        ``n_screen`` ≤ `SCREEN_GRADIENT_MAX`).
    n_screen : int or None
        Random sequences screened; None: `SCREEN_N2` for N = 2, else
        ``min(64, max(32, 4096 // N³))`` (the reward is rugged where sigma points cross the
        Woodworth kink, so a cheap global screen matters most for short horizons).
    max_iterations : int or None
        Projected-gradient iterations at most; None: `MAX_ITERATIONS_N2` for N = 2 (the
        polish that follows finds the bottom of the crease, measured in
        ``benchmarks/planner.py``), else `MAX_ITERATIONS`.
    ftol_nats : float or None, nats
        Stopping rule: stop when the best value over all starts improved by less than
        ``ftol_nats`` over the last ``n_stall`` iterations (a start also stops when its steps
        become negligible). None: `FTOL_SHORT` for N ≤ 2 (where the polish needs the descent
        converged), `FTOL_LONG` otherwise (measured in ``benchmarks/planner.py``: with six
        trial moves per iteration the looser rule ends, on average, lower than 1e-4 did with
        two).
    n_stall : int or None
        Window of the stopping rule, iterations; None: 2 for N = 1 (three variables: the
        quasi-Newton steps have converged by then), else 3. The run also stops when the last
        iteration gained less than ``ftol_nats`` and the quasi-Newton model of the leading
        start, ``½ g_fᵀ H g_f``, promises less than ``ftol_nats`` more.
    n_backtracks : int
        Shorter steps (halving) tried on each arc when neither full step is acceptable.
    armijo : float
        Sufficient-decrease constant σ of the Armijo rule.
    n_memory : int
        Length of the non-monotone Armijo reference (max of the last values); 1 makes the line
        search monotone.
    keep_after : int
        After this many iterations only the best start goes on (the cost of an iteration
        grows with the number of starts).
    n_polish : int or None
        Samples per round of a derivative-free polish of the answer (`_polish`); None:
        `POLISH_SAMPLES` for N = 2 (lateral beliefs put the minimum on creases of the reward,
        where the gradient steps zig-zag) and none otherwise.
    fast_kernel : bool
        Evaluate the named rewards on the float kernel with its reverse-mode gradient
        (`binsim_loop.planning.kernel`); False: on the dual-number reference (the same numbers
        to rounding, several times slower).
    """

    n_starts: int = 3
    n_screen: int | None = None
    max_iterations: int | None = None
    ftol_nats: float | None = None
    n_stall: int | None = None
    n_backtracks: int = 6
    armijo: float = 1e-4
    n_memory: int = 5
    keep_after: int = 3
    n_polish: int | None = None
    fast_kernel: bool = True


@dataclass(frozen=True)
class Plan:
    """Result of one planning call.

    Attributes
    ----------
    controls : ndarray, shape (N, 3)
        Optimal sequence ``(T_y, T_z, φ)`` per step, m, m, rad; admissible.
    expected_entropy : float, nats
        The reward's value at the returned sequence: the expected entropy after N steps.
    entropy : float, nats
        Entropy of the belief planned from, eq. (4) (for a mixture: the weight-averaged
        entropy of its components).
    iterations : int
        Projected-gradient iterations (of the start that won).
    ms : float
        Wall-clock time of the call, milliseconds.
    gradient : ndarray, shape (N, 3)
        Gradient of the reward at the returned controls (nats per m, per m, per rad).
    reward : str
        Name of the reward (``"paper"``, ``"filter"``, or a callable's name).
    value_evaluations : int
        Control sequences whose value alone was computed (screen, line searches, polish).
    gradient_evaluations : int
        Control sequences whose value and gradient were computed.
    goal_cost : float, nats
        The goal's share of the cost minimised (0 without a goal); ``expected_entropy`` is the
        reward alone.
    """

    controls: np.ndarray
    expected_entropy: float
    entropy: float
    iterations: int
    ms: float
    gradient: np.ndarray
    reward: str = "paper"
    value_evaluations: int = 0
    gradient_evaluations: int = 0
    goal_cost: float = 0.0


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
        x = motion(x, out[step])
    return out


def _starts(
    mean: np.ndarray,
    horizon: int,
    r_max: float,
    phi_max: float,
    n_starts: int,
    n_screen: int,
    rng: np.random.Generator,
    objective: Any,
    extra: np.ndarray | None = None,
    project: Any = None,
    with_gradient: Any = None,
) -> tuple[np.ndarray, float, tuple | None]:
    """Starting sequences: the warm start, then the best of a screen (one batched float pass).

    The screen holds the zero sequence, towards the belief, ± full rotation at every step and
    ``n_screen`` seeded random admissible sequences (projected by ``project``, if given: the
    walls); the ``n_starts`` lowest of them are started from, after ``extra`` (e.g. the
    previous plan shifted), which always is. With ``with_gradient`` (value and gradient on
    controls), the pass, ``extra`` included, also gives the starts' gradients.

    Returns
    -------
    starts : ndarray, shape (n_starts (+ 1), N, 3)
        m, m, rad.
    j_zero : float, nats
        The value of the zero sequence (the "do nothing" reference).
    at_starts : (ndarray (B,), ndarray (B, N, 3)) or None
        With ``with_gradient``: the value (nats) and gradient (nats per m, m, rad) at the starts.
    """
    pool = np.concatenate(
        [
            np.zeros((1, horizon, 3)),
            _towards_belief(mean, horizon, r_max, phi_max)[None],
            np.tile([0.0, 0.0, phi_max], (1, horizon, 1)),
            np.tile([0.0, 0.0, -phi_max], (1, horizon, 1)),
            random_admissible_controls(rng, (n_screen, horizon), r_max, phi_max),
        ]
    )
    if project is not None:  # walls: the screen's sequences kept on the floor
        pool = project(pool)
    n_pool = len(pool)
    if extra is not None:
        extra = extra.reshape(1, horizon, 3)
    at_starts = None
    if with_gradient is None:
        j_pool = np.asarray(objective(pool))
    else:  # the warm start in the same pass
        j_all, g_all = with_gradient(pool if extra is None else np.concatenate([pool, extra]))
        j_pool = j_all[:n_pool]
    order = np.argsort(j_pool, kind="stable")[: max(1, n_starts)]
    starts = pool[order]
    if extra is not None:
        starts = np.concatenate([extra, starts])
    if with_gradient is not None:
        rows = order if extra is None else np.concatenate([[n_pool], order])
        at_starts = (j_all[rows], g_all[rows])
    return starts, float(j_pool[0]), at_starts


def _bfgs_inverse_update(
    h_inv: np.ndarray, s: np.ndarray, y: np.ndarray, sy: np.ndarray, ss: np.ndarray
) -> np.ndarray:
    """BFGS update of inverse-Hessian approximations, batched; pairs with ``sᵀy ≤ 0`` skipped.

    Parameters
    ----------
    h_inv : ndarray, shape (b, n, n)
    s, y : ndarray, shape (b, n)
        Steps and gradient changes.
    sy, ss : ndarray, shape (b,)
        ``sᵀy`` and ``sᵀs`` (the caller has them).

    Returns
    -------
    ndarray, shape (b, n, n)
    """
    ok = sy > 1e-10 * np.sqrt(ss * (y * y).sum(axis=1))
    if not ok.any():
        return h_inv
    every = ok.all()
    h, s, y, sy = (h_inv, s, y, sy) if every else (h_inv[ok], s[ok], y[ok], sy[ok])
    rho = 1.0 / sy
    hy = (h @ y[:, :, None])[:, :, 0]
    yhy = (y * hy).sum(axis=1)
    # H' = H - ρ (H y sᵀ + s yᵀ H) + (ρ² yᵀHy + ρ) s sᵀ   (H symmetric)
    hys = hy[:, :, None] * s[:, None, :]
    h = (
        h
        - rho[:, None, None] * (hys + hys.transpose(0, 2, 1))
        + (rho * rho * yhy + rho)[:, None, None] * (s[:, :, None] * s[:, None, :])
    )
    if every:
        return h
    out = h_inv.copy()
    out[ok] = h
    return out


def _reduced_gradient(v: np.ndarray, g: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """The gradient without its components that the projection of eq. (14) cancels.

    Where a translation lies on the unit circle and ``-g`` points out of the disc, the radial
    component of ``g`` is dropped (only the tangential one can move the point); where
    ``|φ| = 1`` and ``-g`` points out of the interval, the φ component is dropped. This is the
    gradient on the free variables that the scaled step of `_minimise` uses.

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
    ty, tz, phi = v[..., 0], v[..., 1], v[..., 2]
    gy, gz, gp = g[..., 0], g[..., 1], g[..., 2]
    radius = np.sqrt(ty * ty + tz * tz)
    safe = np.maximum(radius, 1e-300)
    uy, uz = ty / safe, tz / safe
    radial = gy * uy + gz * uz
    # the radial part off where the point is on the circle and -g points out of the disc
    cut = radial * ((radius >= 1.0 - tol) & (radial < 0.0))
    out = np.empty(np.shape(g))
    out[..., 0] = gy - cut * uy
    out[..., 1] = gz - cut * uz
    out[..., 2] = np.where((np.abs(phi) >= 1.0 - tol) & (gp * phi < 0.0), 0.0, gp)
    return out


def _minimise(
    v: np.ndarray,
    scale: np.ndarray,
    objective: Any,
    objective_and_gradient: Any,
    settings: OptimiserSettings,
    n_stall: int,
    trace: list | None = None,
    project: Any = None,
    trial_scales: tuple | None = None,
    initial: tuple | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Projected quasi-Newton descent in scaled variables, several starts in lockstep.

    Every iteration of every active start evaluates, **with their gradients in one batched
    pass**, points of eq. (14)'s projection from the current point ``v`` with gradient ``g``:

    - the quasi-Newton point ``P(v - H g_f)``, ``H`` a BFGS approximation of the inverse
      Hessian built from the accepted steps on the free variables (``g_f``: the gradient
      without the components the projection cancels, `_reduced_gradient`);
    - the spectral projected-gradient point ``P(v - β g)``, ``β`` the Barzilai-Borwein step
      (Birgin, Martínez & Raydan 2000).

    The lower of those satisfying the (non-monotone, Grippo et al.) Armijo condition along the
    projection arc (Bertsekas 1976), ``J(trial) ≤ J_ref - σ gᵀ(v - trial)`` with
    ``gᵀ(v - trial) > 0``, is taken. Only when neither is acceptable are shorter steps
    ``t = ½, ¼, …`` of both arcs tried, in one batched float pass, followed by the gradient at
    the accepted point. The gradient arc alone is a convergent projected-gradient method; the
    quasi-Newton point only ever replaces it by a lower acceptable point. Near a minimum the
    quasi-Newton point is accepted at once, so an iteration costs one batched value-and-gradient
    pass.

    After ``settings.keep_after`` iterations only the best start goes on.

    Parameters
    ----------
    v : ndarray, shape (B, N, 3)
        Starts in scaled variables (admissible set: unit disc × [-1, 1] per step).
    scale : ndarray, shape (3,)
        ``(r_max, r_max, φ_max)``: controls are ``v * scale``.
    objective : callable
        The reward on controls of shape (..., N, 3) (floats, batched).
    objective_and_gradient : callable
        (value, gradient) on controls of shape (..., N, 3).
    settings : OptimiserSettings
    n_stall : int
        Window of the stopping rule, iterations.
    trace : list, optional
        If given, the best value of every start is appended after each iteration.
    project : callable, optional
        The projection in scaled variables; default eq. (14)'s onto the unit disc × [-1, 1].
    trial_scales : (tuple of float, tuple of float), optional
        Multiples of the quasi-Newton move and of the Barzilai-Borwein move tried at each
        iteration (all in the one batched pass); default `TRIAL_SCALES_N2`, one of each.
    initial : (ndarray (B,), ndarray (B, N, 3)), optional
        The value and gradient (per m, m, rad) at the starts ``v * scale`` if known (the
        starts are admissible: their projection moves them by rounding at most).

    Returns
    -------
    v : ndarray, shape (B, N, 3)
        Best point of each start (scaled).
    j : ndarray, shape (B,)
    grad : ndarray, shape (B, N, 3)
        Gradient with respect to the scaled variables.
    iterations : ndarray, shape (B,)
    """
    s = settings
    newton_scales, gradient_scales = TRIAL_SCALES_N2 if trial_scales is None else trial_scales
    if project is None:

        def project(x):
            return project_controls(x, 1.0, 1.0)

    v = project(v)
    n_starts, horizon = v.shape[:2]
    n = 3 * horizon
    active = np.ones(n_starts, dtype=bool)
    iterations = np.zeros(n_starts, dtype=int)
    j_val, grad = objective_and_gradient(v * scale) if initial is None else initial
    grad = grad * scale
    best_v, best_j, best_g, best_it = v.copy(), j_val.copy(), grad.copy(), iterations.copy()
    history = np.tile(j_val[:, None], (1, s.n_memory))  # last values (non-monotone rule)
    overall = [float(best_j.min())]  # best value over all starts, after each iteration
    # first trial step: a move of 0.5 (in units of the limits) along the steepest descent
    step = 0.5 / np.maximum(np.sqrt(np.sum(grad * grad, axis=(1, 2))), 1e-12)
    h_inv = step[:, None, None] * np.eye(n)
    fresh = np.ones(n_starts, dtype=bool)  # H not yet updated: scale it at the first pair
    free = _reduced_gradient(v, grad)  # at the current points, kept with them
    shrink = 0.5 ** np.arange(1, s.n_backtracks + 1)
    # the step length of each trial move in units of the Barzilai-Borwein step (0: quasi-Newton)
    lengths = np.array([0.0] * len(newton_scales) + list(gradient_scales))
    newton_factors = np.array(newton_scales)[:, None, None]
    gradient_factors = np.array(gradient_scales)[:, None, None]
    eye = np.eye(n)
    rows = np.arange(n_starts)
    for iteration in range(s.max_iterations):
        if iteration == s.keep_after and np.count_nonzero(active) > 1:
            # the cost of a pass grows with the batch: only the most promising start goes on
            keep = np.argmin(np.where(active, best_j, np.inf))
            active[:] = False
            active[keep] = True
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        at = idx if idx.size < n_starts else slice(None)  # every start active: views
        g = grad[at]
        g_free = free[at]
        newton = -np.einsum("bij,bj->bi", h_inv[at], g_free.reshape(-1, n)).reshape(g.shape)
        gradient_step = -step[at, None, None] * g
        moves = np.concatenate(
            [newton[:, None] * newton_factors, gradient_step[:, None] * gradient_factors], axis=1
        )
        trial = project(v[at, None] + moves)
        j_trial, g_trial = objective_and_gradient(trial * scale)  # (b, k), (b, k, N, 3)
        reference = history[at].max(axis=1)
        decrease = (g[:, None] * (v[at, None] - trial)).sum(axis=(-2, -1))
        ok = (j_trial <= reference[:, None] - s.armijo * decrease) & (decrease > 0)
        has = ok.any(axis=1)
        pick = np.argmin(np.where(ok, j_trial, np.inf), axis=1)
        r = rows[: idx.size]
        v_new, j_new, g_new = trial[r, pick], j_trial[r, pick], g_trial[r, pick] * scale
        taken = step[at] * lengths[pick]  # the step length of a gradient move
        every = has.all()
        if not every:
            # neither point acceptable: shorter steps on both arcs, values only, one pass
            bad = np.flatnonzero(~has)
            arcs = np.concatenate(
                [
                    shrink[None, :, None, None] * newton[bad, None],
                    shrink[None, :, None, None] * gradient_step[bad, None],
                ],
                axis=1,
            )
            shorter = project(v[idx[bad], None] + arcs)  # (b', 2K, N, 3)
            j_short = np.asarray(objective(shorter * scale))
            dec = (g[bad, None] * (v[idx[bad], None] - shorter)).sum(axis=(-2, -1))
            ok2 = (j_short <= reference[bad, None] - s.armijo * dec) & (dec > 0)
            found = ok2.any(axis=1)
            pick2 = np.argmin(np.where(ok2, j_short, np.inf), axis=1)
            fixed = bad[found]
            if fixed.size:
                points = shorter[found, pick2[found]]
                jf, gf = objective_and_gradient(points * scale)
                v_new[fixed], j_new[fixed], g_new[fixed] = points, jf, gf * scale
                k = pick2[found]
                taken[fixed] = np.where(
                    k >= s.n_backtracks, step[idx[fixed]] * shrink[k % s.n_backtracks], 0.0
                )
                has[fixed] = True
            failed = idx[bad[~found]]
            # no acceptable step: shrink further next time, stop once the steps are negligible
            step[failed] *= shrink[-1] * 0.5
            h_inv[failed] *= shrink[-1] * 0.5
            active[failed[step[failed] < 1e-8]] = False
            every = has.all()
        moved_idx = idx[has]
        if moved_idx.size > 0:
            moved = at if every else moved_idx  # (every active start moved: views again)
            if not every:
                sel = np.flatnonzero(has)
                v_new, j_new, g_new = v_new[sel], j_new[sel], g_new[sel]
                taken, g_free = taken[sel], g_free[sel]
            s_vec = v_new - v[moved]
            y_vec = g_new - grad[moved]
            free_new = _reduced_gradient(v_new, g_new)
            y_free = free_new - g_free  # g_free: at the old point
            sy = (s_vec * y_vec).sum(axis=(1, 2))
            ss = (s_vec * s_vec).sum(axis=(1, 2))
            # Barzilai-Borwein step for the next iteration (spectral projected gradient)
            fallback = 4.0 * np.where(taken > 0, taken, step[moved])
            bb = np.where(sy > 0, ss / np.where(sy > 0, sy, 1.0), fallback)
            step[moved] = np.minimum(np.maximum(bb, 1e-6), 1e3)
            # inverse-Hessian approximation: scaled by sᵀy/yᵀy before its first update
            sy_free = (s_vec * y_free).sum(axis=(1, 2))
            first = fresh[moved] & (sy_free > 0)
            if first.any():
                yy_free = (y_free * y_free).sum(axis=(1, 2))
                ids = moved_idx[first]
                h_inv[ids] = (sy_free[first] / yy_free[first])[:, None, None] * eye
                fresh[ids] = False
            h_inv[moved] = _bfgs_inverse_update(
                h_inv[moved], s_vec.reshape(-1, n), y_free.reshape(-1, n), sy_free, ss
            )
            history[moved] = np.concatenate([history[moved, 1:], j_new[:, None]], axis=1)
            v[moved] = v_new
            iterations[moved] += 1
            j_val[moved] = j_new
            grad[moved] = g_new
            free[moved] = free_new
            better = j_new < best_j[moved]
            if better.any():
                bm = moved_idx[better]
                best_v[bm], best_j[bm], best_g[bm] = v_new[better], j_new[better], g_new[better]
                best_it[bm] = iterations[bm]
            negligible = ss < 1e-16
            if negligible.any():
                active[moved_idx[negligible]] = False  # a negligible move: converged
        if trace is not None:
            trace.append(best_j.copy())
        # stopping rules: the best value over all starts improved by less than ftol_nats over
        # the last n_stall iterations; or over the last one, while the quasi-Newton model of
        # the leading start promises less than ftol_nats more (½ g_fᵀ H g_f, H ≻ 0)
        overall.append(float(best_j.min()))
        if len(overall) > n_stall and overall[-1 - n_stall] - overall[-1] < s.ftol_nats:
            break
        lead = int(np.argmin(np.where(active, j_val, np.inf)))
        if active[lead] and overall[-2] - overall[-1] < s.ftol_nats:
            gf = free[lead].reshape(n)
            if 0.5 * gf @ h_inv[lead] @ gf < s.ftol_nats:
                break

    return best_v, best_j, best_g, best_it


#: Default iteration limits (`OptimiserSettings.max_iterations`).
MAX_ITERATIONS = 40
MAX_ITERATIONS_N2 = 2

#: Default stopping tolerances (`OptimiserSettings.ftol_nats`), nats, for N ≤ 2 and N ≥ 3.
FTOL_SHORT = 1e-4
FTOL_LONG = 1e-3

#: Multiples of the quasi-Newton and of the Barzilai-Borwein moves tried at each iteration,
#: for N = 2 and otherwise. A pass of the kernel costs nearly the same for 2 or 18 sequences
#: (its time is per operation, not per number), so six trial points per start are as cheap as
#: two and save iterations; for N = 2 the screen and the polish decide (and the lateral
#: regression priors of ``tests/test_planner_optimise.py`` want the plain pair).
TRIAL_SCALES_N2 = ((1.0,), (1.0,))
TRIAL_SCALES = ((0.5, 1.0, 2.0), (0.3, 1.0, 3.0))

#: The screen's pass also gives the starts' gradients (sparing the descent its first pass) up
#: to this horizon and this many random sequences: there a pass costs per operation, hardly
#: per sequence (measured in ``benchmarks/planner.py``; not for N = 2's `SCREEN_N2`).
SCREEN_GRADIENT_MAX_N = 3
SCREEN_GRADIENT_MAX = 64

#: Random sequences screened for N = 2 (the lateral beliefs of the regression test need it:
#: with 512, one of them misses a 20 000-sample search by 0.044 nats).
SCREEN_N2 = 1024
#: Samples per round of the derivative-free polish (`_polish`), used by default for N = 2.
POLISH_SAMPLES = 64
#: Radii of its rounds, in units of (r_max, r_max, φ_max), and rounds per radius.
POLISH_RADII = (0.3, 0.1, 0.03, 0.01)
POLISH_ROUNDS = 2


def _polish(controls, j_best, scale, objective, rng, project, n_samples):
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
        # the rounds of one radius in one batched pass (a pass costs per operation, not per
        # sequence): all around the same point
        cand = v + radius * rng.standard_normal((POLISH_ROUNDS * n_samples,) + v.shape)
        cand = project(cand * scale)
        j = np.asarray(objective(cand))
        i = int(np.argmin(j))
        if j[i] < j_best:
            v, j_best = cand[i] / scale, float(j[i])
    return project(v * scale), j_best


def _reward_name(reward: str | Reward) -> str:
    return reward if isinstance(reward, str) else getattr(reward, "__name__", repr(reward))


def _accumulate(total: np.ndarray | None, weight: float, term: np.ndarray) -> np.ndarray:
    """``total + weight · term`` (``total`` None: the first term; a weight of one: no product)."""
    term = term if weight == 1.0 else weight * term
    return term if total is None else total + term


class _Objective:
    """The weight-averaged reward of a set of Gaussians plus the goal's cost, counted.

    The named rewards run on the float kernel with its adjoint gradient
    (`binsim_loop.planning.kernel`) unless ``fast`` is false; a callable reward, or
    ``fast=False``, runs on the dual-number reference (`binsim_loop.planning.rewards`).
    """

    def __init__(
        self, weights, means, sqrt_covs, measurement, params, reward, goal=None, fast=True
    ):
        self.parts = list(zip(weights, means, sqrt_covs, strict=True))
        self.measurement, self.params = measurement, params
        self.reward = reward_function(reward)
        self.kernel = kernel.supports(reward) if fast else None
        if self.kernel is not None:  # each Gaussian's controls-free part, computed once
            self.beliefs = [kernel.Belief(m, s, measurement, params) for _, m, s in self.parts]
        self.goal = goal if goal is not None and goal.weight > 0 else None
        self.n_values = 0
        self.n_gradients = 0

    def __call__(self, controls: np.ndarray) -> np.ndarray:
        self.n_values += math.prod(np.shape(controls)[:-2])
        total = None
        for i, (w, m, s) in enumerate(self.parts):
            if self.kernel is not None:
                j = self.beliefs[i].value(controls, self.kernel)
            else:
                j = np.asarray(self.reward(controls, m, s, self.measurement, self.params))
            total = _accumulate(total, w, j)
        if self.goal is not None:
            total = total + goal_cost(np.asarray(controls, dtype=float), self.goal)
        return np.asarray(total)

    def with_gradient(self, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.n_gradients += math.prod(np.shape(controls)[:-2])
        j_total = g_total = None
        for i, (w, m, s) in enumerate(self.parts):
            if self.kernel is not None:
                j, g = self.beliefs[i].value_and_gradient(controls, self.kernel)
            else:
                j, g = value_and_gradient(
                    controls, m, s, self.measurement, self.params, self.reward
                )
            j_total, g_total = _accumulate(j_total, w, j), _accumulate(g_total, w, g)
        if self.goal is not None:  # the same forward-mode duals as the reward's
            controls = np.asarray(controls, dtype=float)
            cost = goal_cost(dual.seed(controls, batch_ndim=controls.ndim - 2), self.goal)
            j_total = j_total + cost.value
            g_total = g_total + cost.deriv.reshape(controls.shape)
        return np.asarray(j_total), np.asarray(g_total)

    def goal_part(self, controls: np.ndarray) -> float:
        """The goal's share of the value at one sequence (0 without a goal), nats."""
        return 0.0 if self.goal is None else float(goal_cost(controls, self.goal))


def plan_controls(
    mean: np.ndarray,
    cov: np.ndarray,
    horizon: int,
    measurement: MeasurementModel | None = None,
    limits: ControlLimits = PLANE,
    params: UnscentedParams = DEFAULT_PARAMS,
    *,
    reward: str | Reward = "paper",
    settings: OptimiserSettings = OptimiserSettings(),
    seed: int | np.random.Generator | None = 0,
    initial_controls: np.ndarray | None = None,
    goal: Goal | None = None,
) -> Plan:
    """The admissible sequence minimising the expected entropy after N steps, eqs. (13)-(14).

    Receding-horizon planning from one Gaussian belief (the filter's hand-off).

    Parameters
    ----------
    mean : array_like, shape (2,), m
        Belief mean x̂_k in the head frame.
    cov : array_like, shape (2, 2), m²
        Belief covariance P_k.
    horizon : int
        N ≥ 1.
    measurement : MeasurementModel, optional
        h and R of eq. (2); default `MeasurementModel.default` (Woodworth, 30 µs).
    limits : ControlLimits
        The admissible set of eq. (14).
    params : UnscentedParams
        Sigma points of every unscented transform inside the reward.
    reward : {"paper", "filter"} or callable
        `binsim_loop.planning.rewards.paper_expected_entropy` (J_N of eqs. (8)-(9)) or
        `binsim_loop.planning.rewards.filter_expected_entropy`.
    settings : OptimiserSettings
    seed : int, Generator or None
        Randomness of the random candidates.
    initial_controls : ndarray, shape (N, 3), optional
        A warm start (e.g. the previous plan shifted by one step), m, m, rad; projected onto
        the admissible set.
    goal : Goal, optional
        A position to reach (head frame) and its weight λ: the cost minimised becomes the
        reward plus ``λ d_ε(p_N, g)`` (`binsim_loop.planning.goal`). None, or λ = 0: the
        reward alone, exactly.

    Returns
    -------
    Plan
        Never worse than the zero sequence (doing nothing).
    """
    mean = np.asarray(mean, dtype=float)
    sqrt_cov = np.linalg.cholesky(np.asarray(cov, dtype=float))
    return _plan(
        np.ones(1),
        mean[None],
        sqrt_cov[None],
        horizon,
        measurement,
        limits,
        params,
        reward,
        settings,
        seed,
        initial_controls,
        goal,
    )


def plan_controls_mixture(
    mixture: Mixture,
    horizon: int,
    measurement: MeasurementModel | None = None,
    limits: ControlLimits = PLANE,
    params: UnscentedParams = DEFAULT_PARAMS,
    *,
    reward: str | Reward = "paper",
    settings: OptimiserSettings = OptimiserSettings(),
    seed: int | np.random.Generator | None = 0,
    initial_controls: np.ndarray | None = None,
    goal: Goal | None = None,
) -> Plan:
    """Planning on a whole Gaussian mixture: minimise ``Σ_c w_c J(ū; x̂_c, P_c)``.

    Each component's reward is that of `plan_controls` (``reward``), the weights those of the
    mixture; the starts aim at the mixture's mean. Parameters as in `plan_controls`, with

    Parameters
    ----------
    mixture : Mixture
        Weights (c,), means (c, 2) (m) and lower Cholesky factors (c, 2, 2) (m), head frame.

    Returns
    -------
    Plan
    """
    weights = np.asarray(mixture.weights, dtype=float)
    return _plan(
        weights / weights.sum(),
        np.asarray(mixture.means, float),
        np.asarray(mixture.sqrt_covs, float),
        horizon,
        measurement,
        limits,
        params,
        reward,
        settings,
        seed,
        initial_controls,
        goal,
    )


def _plan(
    weights,
    means,
    sqrt_covs,
    horizon,
    measurement,
    limits,
    params,
    reward,
    settings,
    seed,
    initial_controls,
    goal=None,
) -> Plan:
    t0 = time.perf_counter()
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    measurement = MeasurementModel.default() if measurement is None else measurement
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    r_max, phi_max, scale = limits.r_max, limits.phi_max, limits.scale
    objective = _Objective(
        weights, means, sqrt_covs, measurement, params, reward, goal, settings.fast_kernel
    )

    s = settings
    n_stall = (2 if horizon == 1 else 3) if s.n_stall is None else s.n_stall
    ftol = (FTOL_SHORT if horizon <= 2 else FTOL_LONG) if s.ftol_nats is None else s.ftol_nats
    max_iterations = s.max_iterations
    if max_iterations is None:
        max_iterations = MAX_ITERATIONS_N2 if horizon == 2 else MAX_ITERATIONS
    s = dataclasses.replace(s, ftol_nats=ftol, max_iterations=max_iterations)
    n_screen = s.n_screen
    if n_screen is None:
        # N = 2 is cheap to evaluate in bulk and, on lateral beliefs, creased enough that a
        # small screen misses the best basin (by up to 0.07 nats); see `_polish`
        n_screen = SCREEN_N2 if horizon == 2 else min(64, max(32, 4096 // horizon**3))
    extra = None
    if initial_controls is not None:
        extra = limits.project(np.asarray(initial_controls, float).reshape(horizon, 3))
    aim = np.einsum("c,ci->i", weights, means)
    walls = limits.project if limits.bounded else None
    fused = horizon <= SCREEN_GRADIENT_MAX_N and n_screen <= SCREEN_GRADIENT_MAX
    starts, j_zero, at_starts = _starts(
        aim,
        horizon,
        r_max,
        phi_max,
        s.n_starts,
        n_screen,
        rng,
        objective,
        extra,
        walls,
        with_gradient=objective.with_gradient if fused else None,
    )

    v, j_val, grad, iterations = _minimise(
        starts / scale,
        scale,
        objective,
        objective.with_gradient,
        s,
        n_stall,
        project=limits.project_scaled,
        trial_scales=TRIAL_SCALES_N2 if horizon == 2 else TRIAL_SCALES,
        initial=at_starts,
    )
    best = int(np.argmin(j_val))
    controls = limits.project(v[best] * scale)
    j_best, g_best, it_best = float(j_val[best]), grad[best] / scale, int(iterations[best])
    n_polish = (POLISH_SAMPLES if horizon == 2 else 0) if s.n_polish is None else s.n_polish
    if n_polish:
        polished, j_polished = _polish(
            controls, j_best, scale, objective, rng, limits.project, n_polish
        )
        if j_polished < j_best:
            j_new, g_new = objective.with_gradient(polished)
            controls, j_best, g_best = polished, float(j_new), g_new
    if j_best > j_zero:
        # never worse than doing nothing (the zero sequence is screened but may not be a start)
        controls = np.zeros((horizon, 3))
        j0, g0 = objective.with_gradient(controls)
        j_best, g_best, it_best = float(j0), g0, 0
    prior_entropy = float(np.sum(weights * np.asarray(entropy(sqrt_covs))))
    goal_part = objective.goal_part(controls)
    return Plan(
        controls=controls,
        expected_entropy=j_best - goal_part,
        entropy=prior_entropy,
        iterations=it_best,
        ms=1e3 * (time.perf_counter() - t0),
        gradient=g_best,
        reward=_reward_name(reward),
        value_evaluations=objective.n_values,
        gradient_evaluations=objective.n_gradients,
        goal_cost=goal_part,
    )
