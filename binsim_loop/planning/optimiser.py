"""A projected quasi-Newton descent on sequences of disc × interval points, several starts at once.

The variables are batches of sequences, shape ``(B, N, 3)``: each row ``(a, b, c)`` of a
sequence lies in the unit disc × [-1, 1] (``a² + b² ≤ 1``, ``|c| ≤ 1``), possibly cut further by
a projection the caller gives (walls, a keep-out disc). The objective is anything that maps such
arrays, batched over their leading axes, to values (and gradients): this module knows nothing
of rewards, beliefs or units. `binsim_loop.planning.planner` runs it on the controls of
eq. (14) in the units of their limits, ``(T_y/r_max, T_z/r_max, φ/φ_max)``.

- `screen`: the lowest of a pool of candidate sequences, in one batched pass;
- `minimise`: projected quasi-Newton descent from several starts in lockstep (BFGS on the free
  variables, Barzilai-Borwein spectral projected gradient, non-monotone Armijo rule along the
  projection arc);
- `polish`: a derivative-free random search in shrinking neighbourhoods of a point;
- `reduced_gradient`, `bfgs_inverse_update`: their pieces.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from binsim_loop.planning.admissible import project_controls

__all__ = [
    "DescentResult",
    "DescentSettings",
    "ScreenResult",
    "bfgs_inverse_update",
    "minimise",
    "polish",
    "reduced_gradient",
    "screen",
]

#: ``value(x)``: values of the points ``x`` of shape (..., N, 3), shape (...).
Value = Callable[[np.ndarray], np.ndarray]
#: ``value_and_gradient(x)``: values, shape (...), and gradients, shape (..., N, 3).
ValueAndGradient = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
#: ``project(x)``: the nearest admissible points, shape of ``x``.
Projection = Callable[[np.ndarray], np.ndarray]

#: Radii of the polish's rounds, in units of ``scale``, and rounds per radius.
POLISH_RADII = (0.3, 0.1, 0.03, 0.01)
POLISH_ROUNDS = 2


@dataclass(frozen=True)
class DescentSettings:
    """How `minimise` searches and when it stops.

    Attributes
    ----------
    max_iterations : int
        Iterations at most.
    ftol : float
        Stopping rule, in the objective's unit: stop when the best value over all starts
        improved by less than ``ftol`` over the last ``n_stall`` iterations, or over the last
        one while the quasi-Newton model of the leading start, ``½ g_fᵀ H g_f``, promises less
        than ``ftol`` more.
    n_stall : int
        Window of the stopping rule, iterations.
    n_backtracks : int
        Shorter steps (halving) tried on each arc when no trial move is acceptable.
    armijo : float
        Sufficient-decrease constant σ of the Armijo rule.
    n_memory : int
        Length of the non-monotone Armijo reference (max of the last values); 1 makes the line
        search monotone.
    keep_after : int
        After this many iterations only the best start goes on (the cost of an iteration grows
        with the number of starts).
    newton_scales : tuple of float
        Multiples of the quasi-Newton move tried at each iteration.
    gradient_scales : tuple of float
        Multiples of the Barzilai-Borwein move tried at each iteration (all trial moves in one
        batched pass).
    first_move : float
        Length of the first gradient move, in the variables' units (the disc's radius is 1).
    """

    max_iterations: int = 40
    ftol: float = 1e-3
    n_stall: int = 3
    n_backtracks: int = 6
    armijo: float = 1e-4
    n_memory: int = 5
    keep_after: int = 3
    newton_scales: tuple[float, ...] = (1.0,)
    gradient_scales: tuple[float, ...] = (1.0,)
    first_move: float = 0.5


@dataclass(frozen=True)
class DescentResult:
    """The best point each start of `minimise` reached.

    Attributes
    ----------
    points : ndarray, shape (B, N, 3)
    values : ndarray, shape (B,)
    gradients : ndarray, shape (B, N, 3)
        The objective's gradient at ``points``.
    iterations : ndarray of int, shape (B,)
        The iteration at which each start reached its point.
    """

    points: np.ndarray
    values: np.ndarray
    gradients: np.ndarray
    iterations: np.ndarray


@dataclass(frozen=True)
class ScreenResult:
    """The starts `screen` chose.

    Attributes
    ----------
    starts : ndarray, shape (S, N, 3)
        ``extra`` first (if given), then the lowest of the pool, lowest first.
    pool_values : ndarray, shape (P,)
        The value of every sequence of the pool, in the pool's order.
    at_starts : (ndarray (S,), ndarray (S, N, 3)) or None
        With ``value_and_gradient``: the values and gradients at ``starts``.
    """

    starts: np.ndarray
    pool_values: np.ndarray
    at_starts: tuple[np.ndarray, np.ndarray] | None


def _unit_projection(x: np.ndarray) -> np.ndarray:
    return project_controls(x, 1.0, 1.0)


def screen(
    pool: np.ndarray,
    n_best: int,
    value: Value,
    value_and_gradient: ValueAndGradient | None = None,
    extra: np.ndarray | None = None,
) -> ScreenResult:
    """The ``n_best`` lowest sequences of a pool (at least one), after ``extra`` if given.

    The pool is evaluated in one batched pass; with ``value_and_gradient`` that pass, ``extra``
    included, also gives the gradients at the starts (a pass costs per operation, hardly per
    sequence, so the descent's first pass is spared).

    Parameters
    ----------
    pool : ndarray, shape (P, N, 3)
        Candidate sequences.
    n_best : int
        How many of them to start from (``max(1, n_best)``).
    value : callable
        ``value(x)``: values of sequences ``x`` (..., N, 3), shape (...).
    value_and_gradient : callable, optional
        ``(values, gradients)`` of sequences; given, it is used instead of ``value``.
    extra : ndarray, shape (N, 3), optional
        A sequence always started from, first (e.g. a warm start), whatever its value.

    Returns
    -------
    ScreenResult
    """
    n_pool = len(pool)
    if extra is not None:
        extra = extra.reshape((1,) + pool.shape[1:])
    at_starts = None
    if value_and_gradient is None:
        j_pool = np.asarray(value(pool))
    else:  # the extra sequence in the same pass
        j_all, g_all = value_and_gradient(pool if extra is None else np.concatenate([pool, extra]))
        j_pool = j_all[:n_pool]
    order = np.argsort(j_pool, kind="stable")[: max(1, n_best)]
    starts = pool[order]
    if extra is not None:
        starts = np.concatenate([extra, starts])
    if value_and_gradient is not None:
        rows = order if extra is None else np.concatenate([[n_pool], order])
        at_starts = (j_all[rows], g_all[rows])
    return ScreenResult(starts, j_pool, at_starts)


def bfgs_inverse_update(
    h_inv: np.ndarray, s: np.ndarray, y: np.ndarray, sy: np.ndarray, ss: np.ndarray
) -> np.ndarray:
    """BFGS update of inverse-Hessian approximations, batched; pairs with ``sᵀy ≤ 0`` skipped.

    Parameters
    ----------
    h_inv : ndarray, shape (b, n, n)
        Symmetric positive definite approximations of the inverse Hessian.
    s, y : ndarray, shape (b, n)
        Steps and gradient changes.
    sy, ss : ndarray, shape (b,)
        ``sᵀy`` and ``sᵀs`` (the caller has them).

    Returns
    -------
    ndarray, shape (b, n, n)
        ``H' = (I - ρ s yᵀ) H (I - ρ y sᵀ) + ρ s sᵀ``, ``ρ = 1 / sᵀy``, where ``sᵀy`` is
        clearly positive; ``H`` unchanged elsewhere.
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


def reduced_gradient(v: np.ndarray, g: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """The gradient without its components that the projection onto disc × interval cancels.

    Where a row's ``(a, b)`` lies on the unit circle and ``-g`` points out of the disc, the
    radial component of ``g`` is dropped (only the tangential one can move the point); where
    ``|c| = 1`` and ``-g`` points out of the interval, the ``c`` component is dropped. This is
    the gradient on the free variables that `minimise`'s quasi-Newton step uses.

    Parameters
    ----------
    v : ndarray, shape (..., N, 3)
        Points, each row in the unit disc × [-1, 1].
    g : ndarray, shape (..., N, 3)
        Gradient with respect to ``v``.
    tol : float
        How close to the boundary counts as on it.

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


class _Descent:
    """The state of `minimise`'s starts, updated in place from one iteration to the next."""

    def __init__(self, v, j_val, grad, settings: DescentSettings) -> None:
        s = settings
        n_starts, horizon = v.shape[:2]
        self.n = 3 * horizon
        self.v, self.j_val, self.grad = v, j_val, grad
        self.active = np.ones(n_starts, dtype=bool)
        self.iterations = np.zeros(n_starts, dtype=int)
        self.best_v, self.best_j = v.copy(), j_val.copy()
        self.best_g, self.best_it = grad.copy(), self.iterations.copy()
        self.history = np.tile(j_val[:, None], (1, s.n_memory))  # last values (non-monotone)
        self.overall = [float(self.best_j.min())]  # best over all starts, after each iteration
        # the first gradient move has length first_move
        norm = np.sqrt(np.sum(grad * grad, axis=(1, 2)))
        self.step = s.first_move / np.maximum(norm, 1e-12)
        self.h_inv = self.step[:, None, None] * np.eye(self.n)
        self.fresh = np.ones(n_starts, dtype=bool)  # H not yet updated: scaled at the first pair
        self.free = reduced_gradient(v, grad)  # at the current points, kept with them
        self.shrink = 0.5 ** np.arange(1, s.n_backtracks + 1)
        # each trial move's length in units of the Barzilai-Borwein step (0: quasi-Newton)
        self.lengths = np.array([0.0] * len(s.newton_scales) + list(s.gradient_scales))
        self.newton_factors = np.array(s.newton_scales)[:, None, None]
        self.gradient_factors = np.array(s.gradient_scales)[:, None, None]
        self.rows = np.arange(n_starts)

    def keep_best(self) -> None:
        """Only the most promising start goes on (the cost of a pass grows with the batch)."""
        if np.count_nonzero(self.active) > 1:
            keep = np.argmin(np.where(self.active, self.best_j, np.inf))
            self.active[:] = False
            self.active[keep] = True


@dataclass
class _Proposal:
    """One iteration's accepted points for the active starts ``idx`` (``at`` indexes them)."""

    idx: np.ndarray
    at: np.ndarray | slice
    g: np.ndarray  # gradient at the current points
    g_free: np.ndarray  # its free part (`reduced_gradient`)
    newton: np.ndarray  # quasi-Newton move
    gradient_step: np.ndarray  # Barzilai-Borwein move
    reference: np.ndarray  # the non-monotone Armijo reference
    v_new: np.ndarray
    j_new: np.ndarray
    g_new: np.ndarray
    taken: np.ndarray  # the length of the gradient move taken (0: a quasi-Newton move)
    has: np.ndarray  # whether an acceptable point was found


def _armijo_pick(values, reference, decrease, armijo):
    """Which rows have an acceptable point (Armijo along the arc), and the lowest of them."""
    ok = (values <= reference[:, None] - armijo * decrease) & (decrease > 0)
    return ok.any(axis=1), np.argmin(np.where(ok, values, np.inf), axis=1)


def _propose(
    d: _Descent, idx: np.ndarray, value_and_gradient, project, s: DescentSettings
) -> _Proposal:
    """The trial moves of every active start, in one batched value-and-gradient pass.

    The quasi-Newton point ``P(v - H g_f)`` and the spectral projected-gradient point
    ``P(v - β g)``, each at its multiples; the lowest acceptable one is taken.
    """
    at = idx if idx.size < len(d.v) else slice(None)  # every start active: views
    g = d.grad[at]
    g_free = d.free[at]
    newton = -np.einsum("bij,bj->bi", d.h_inv[at], g_free.reshape(-1, d.n)).reshape(g.shape)
    gradient_step = -d.step[at, None, None] * g
    moves = np.concatenate(
        [newton[:, None] * d.newton_factors, gradient_step[:, None] * d.gradient_factors], axis=1
    )
    trial = project(d.v[at, None] + moves)
    j_trial, g_trial = value_and_gradient(trial)  # (b, k), (b, k, N, 3)
    reference = d.history[at].max(axis=1)
    decrease = (g[:, None] * (d.v[at, None] - trial)).sum(axis=(-2, -1))
    has, pick = _armijo_pick(j_trial, reference, decrease, s.armijo)
    r = d.rows[: idx.size]
    taken = d.step[at] * d.lengths[pick]
    return _Proposal(
        idx, at, g, g_free, newton, gradient_step, reference,
        trial[r, pick], j_trial[r, pick], g_trial[r, pick], taken, has,
    )  # fmt: skip


def _backtrack(d: _Descent, p: _Proposal, value, value_and_gradient, project, s) -> None:
    """Shorter steps on both arcs for the starts with no acceptable trial, values only.

    One batched pass over ``t = ½, ¼, …`` of both moves, then the gradient at the points
    accepted. A start with none shrinks its steps, and stops once they are negligible.
    """
    bad = np.flatnonzero(~p.has)
    rows = p.idx[bad]
    arcs = np.concatenate(
        [
            d.shrink[None, :, None, None] * p.newton[bad, None],
            d.shrink[None, :, None, None] * p.gradient_step[bad, None],
        ],
        axis=1,
    )
    shorter = project(d.v[rows, None] + arcs)  # (b', 2K, N, 3)
    j_short = np.asarray(value(shorter))
    dec = (p.g[bad, None] * (d.v[rows, None] - shorter)).sum(axis=(-2, -1))
    found, pick = _armijo_pick(j_short, p.reference[bad], dec, s.armijo)
    fixed = bad[found]
    if fixed.size:
        points = shorter[found, pick[found]]
        jf, gf = value_and_gradient(points)
        p.v_new[fixed], p.j_new[fixed], p.g_new[fixed] = points, jf, gf
        k = pick[found]
        p.taken[fixed] = np.where(
            k >= s.n_backtracks, d.step[p.idx[fixed]] * d.shrink[k % s.n_backtracks], 0.0
        )
        p.has[fixed] = True
    failed = p.idx[bad[~found]]
    d.step[failed] *= d.shrink[-1] * 0.5
    d.h_inv[failed] *= d.shrink[-1] * 0.5
    d.active[failed[d.step[failed] < 1e-8]] = False


def _update_model(d: _Descent, moved, moved_idx, s_vec, y_vec, y_free, taken, ss) -> None:
    """The Barzilai-Borwein step and the BFGS inverse Hessian after the moves ``s_vec``."""
    sy = (s_vec * y_vec).sum(axis=(1, 2))
    fallback = 4.0 * np.where(taken > 0, taken, d.step[moved])
    bb = np.where(sy > 0, ss / np.where(sy > 0, sy, 1.0), fallback)
    d.step[moved] = np.minimum(np.maximum(bb, 1e-6), 1e3)
    # inverse-Hessian approximation: scaled by sᵀy/yᵀy before its first update
    sy_free = (s_vec * y_free).sum(axis=(1, 2))
    first = d.fresh[moved] & (sy_free > 0)
    if first.any():
        yy_free = (y_free * y_free).sum(axis=(1, 2))
        ids = moved_idx[first]
        d.h_inv[ids] = (sy_free[first] / yy_free[first])[:, None, None] * np.eye(d.n)
        d.fresh[ids] = False
    d.h_inv[moved] = bfgs_inverse_update(
        d.h_inv[moved], s_vec.reshape(-1, d.n), y_free.reshape(-1, d.n), sy_free, ss
    )


def _accept(d: _Descent, p: _Proposal) -> None:
    """Move the starts that found an acceptable point, and update their models and bests."""
    moved_idx = p.idx[p.has]
    if moved_idx.size == 0:
        return
    every = p.has.all()
    moved = p.at if every else moved_idx  # (every active start moved: views again)
    v_new, j_new, g_new, taken, g_free = p.v_new, p.j_new, p.g_new, p.taken, p.g_free
    if not every:
        sel = np.flatnonzero(p.has)
        v_new, j_new, g_new = v_new[sel], j_new[sel], g_new[sel]
        taken, g_free = taken[sel], g_free[sel]
    s_vec = v_new - d.v[moved]
    y_vec = g_new - d.grad[moved]
    free_new = reduced_gradient(v_new, g_new)
    y_free = free_new - g_free  # g_free: at the old point
    ss = (s_vec * s_vec).sum(axis=(1, 2))
    _update_model(d, moved, moved_idx, s_vec, y_vec, y_free, taken, ss)
    d.history[moved] = np.concatenate([d.history[moved, 1:], j_new[:, None]], axis=1)
    d.v[moved] = v_new
    d.iterations[moved] += 1
    d.j_val[moved] = j_new
    d.grad[moved] = g_new
    d.free[moved] = free_new
    better = j_new < d.best_j[moved]
    if better.any():
        bm = moved_idx[better]
        d.best_v[bm], d.best_j[bm], d.best_g[bm] = v_new[better], j_new[better], g_new[better]
        d.best_it[bm] = d.iterations[bm]
    negligible = ss < 1e-16
    if negligible.any():
        d.active[moved_idx[negligible]] = False  # a negligible move: converged


def _converged(d: _Descent, s: DescentSettings) -> bool:
    """The stopping rules, after an iteration.

    The best value over all starts improved by less than ``ftol`` over the last ``n_stall``
    iterations; or over the last one, while the quasi-Newton model of the leading start
    promises less than ``ftol`` more (``½ g_fᵀ H g_f``, ``H ≻ 0``).
    """
    d.overall.append(float(d.best_j.min()))
    if len(d.overall) > s.n_stall and d.overall[-1 - s.n_stall] - d.overall[-1] < s.ftol:
        return True
    lead = int(np.argmin(np.where(d.active, d.j_val, np.inf)))
    if d.active[lead] and d.overall[-2] - d.overall[-1] < s.ftol:
        gf = d.free[lead].reshape(d.n)
        if 0.5 * gf @ d.h_inv[lead] @ gf < s.ftol:
            return True
    return False


def minimise(
    value: Value,
    value_and_gradient: ValueAndGradient,
    starts: np.ndarray,
    settings: DescentSettings = DescentSettings(),
    *,
    project: Projection | None = None,
    initial: tuple[np.ndarray, np.ndarray] | None = None,
    trace: list | None = None,
) -> DescentResult:
    """Projected quasi-Newton descent, several starts in lockstep.

    Every iteration of every active start evaluates, **with their gradients in one batched
    pass**, projected points from the current point ``v`` with gradient ``g``:

    - the quasi-Newton point ``P(v - H g_f)``, ``H`` a BFGS approximation of the inverse
      Hessian built from the accepted steps on the free variables (``g_f``: the gradient
      without the components the projection cancels, `reduced_gradient`);
    - the spectral projected-gradient point ``P(v - β g)``, ``β`` the Barzilai-Borwein step
      (Birgin, Martínez & Raydan 2000);

    each at the multiples ``settings.newton_scales`` and ``settings.gradient_scales`` of its
    move. The lowest of those satisfying the (non-monotone, Grippo et al.) Armijo condition
    along the projection arc (Bertsekas 1976), ``J(trial) ≤ J_ref - σ gᵀ(v - trial)`` with
    ``gᵀ(v - trial) > 0``, is taken. Only when none is acceptable are shorter steps
    ``t = ½, ¼, …`` of both arcs tried, in one batched value pass, followed by the gradient at
    the accepted point. The gradient arc alone is a convergent projected-gradient method; the
    quasi-Newton point only ever replaces it by a lower acceptable point. Near a minimum the
    quasi-Newton point is accepted at once, so an iteration costs one batched value-and-gradient
    pass. After ``settings.keep_after`` iterations only the best start goes on.

    Parameters
    ----------
    value : callable
        ``value(x)``: the objective at points ``x`` of shape (..., N, 3), shape (...).
    value_and_gradient : callable
        ``(value, gradient)`` at points of shape (..., N, 3): shapes (...) and (..., N, 3).
    starts : ndarray, shape (B, N, 3)
        Starting points (projected first).
    settings : DescentSettings
    project : callable, optional
        The projection onto the admissible set, a subset of (unit disc × [-1, 1])^N; default
        the projection onto (unit disc × [-1, 1])^N itself.
    initial : (ndarray (B,), ndarray (B, N, 3)), optional
        The value and gradient at ``starts`` if known (the starts admissible: their projection
        moves them by rounding at most).
    trace : list, optional
        If given, the best value of every start is appended after each iteration.

    Returns
    -------
    DescentResult
        The best point of each start, its value and gradient.

    Examples
    --------
    The minimum of ``|x - c|²`` over the unit disc × [-1, 1] for a ``c`` outside it is the
    projection of ``c``:

    >>> import numpy as np
    >>> from binsim_loop.planning.optimiser import minimise
    >>> c = np.array([[2.0, 0.0, 0.5]])
    >>> def value(x):
    ...     return np.sum((x - c) ** 2, axis=(-2, -1))
    >>> def value_and_gradient(x):
    ...     return value(x), 2.0 * (x - c)
    >>> found = minimise(value, value_and_gradient, np.zeros((1, 1, 3)))
    >>> np.round(found.points[0], 6)
    array([[1. , 0. , 0.5]])
    """
    s = settings
    if project is None:
        project = _unit_projection
    v = project(starts)
    j_val, grad = value_and_gradient(v) if initial is None else initial
    # the state is updated in place: never in the caller's arrays
    d = _Descent(np.array(v, dtype=float), np.array(j_val, dtype=float), np.array(grad), s)
    for iteration in range(s.max_iterations):
        if iteration == s.keep_after:
            d.keep_best()
        idx = np.flatnonzero(d.active)
        if idx.size == 0:
            break
        p = _propose(d, idx, value_and_gradient, project, s)
        if not p.has.all():
            _backtrack(d, p, value, value_and_gradient, project, s)
        _accept(d, p)
        if trace is not None:
            trace.append(d.best_j.copy())
        if _converged(d, s):
            break
    return DescentResult(d.best_v, d.best_j, d.best_g, d.best_it)


def polish(
    x: np.ndarray,
    value_x: float,
    value: Value,
    project: Projection,
    rng: np.random.Generator,
    n_samples: int,
    scale: np.ndarray,
    radii: tuple[float, ...] = POLISH_RADII,
    rounds: int = POLISH_ROUNDS,
) -> tuple[np.ndarray, float]:
    """Batched random search around a point, in shrinking neighbourhoods.

    Where the objective is a landscape of creases whose minimum sits on a crease, projected
    gradient zig-zags short of it; a few batched evaluations around the point find the
    crease's bottom. Every candidate is projected, so the result stays admissible and is never
    worse than ``x``.

    Parameters
    ----------
    x : ndarray, shape (N, 3)
        The point to polish (admissible).
    value_x : float
        The objective at ``x``.
    value : callable
        ``value(x)``: values of points (..., N, 3), shape (...).
    project : callable
        The projection onto the admissible set, in the units of ``x``.
    rng : numpy.random.Generator
        The candidates' randomness.
    n_samples : int
        Candidates per round.
    scale : ndarray, shape (3,)
        The unit of each variable's neighbourhood (the candidates are ``x + radius · scale · ε``,
        ``ε`` standard normal).
    radii : tuple of float
        The neighbourhoods' radii, in units of ``scale``, largest first.
    rounds : int
        Rounds per radius, all in one batched pass around the same point.

    Returns
    -------
    x : ndarray, shape (N, 3)
    value : float
    """
    v = x / scale
    for radius in radii:
        cand = v + radius * rng.standard_normal((rounds * n_samples,) + v.shape)
        cand = project(cand * scale)
        j = np.asarray(value(cand))
        i = int(np.argmin(j))
        if j[i] < value_x:
            v, value_x = cand[i] / scale, float(j[i])
    return project(v * scale), value_x
