"""The projected quasi-Newton optimiser alone, on quadratics with known constrained minimisers.

Each quadratic ``f(x) = ½ (x - c)ᵀ A (x - c)`` (A symmetric positive definite, coupling every
variable of the sequence) is built from the minimiser it must have: for ``x*`` on the boundary
of the unit disc × [-1, 1] with the active constraints' outward normals ``n_i`` and multipliers
``μ_i > 0``, ``c = x* + A⁻¹ Σ μ_i n_i`` makes ``∇f(x*) = -Σ μ_i n_i`` (the KKT conditions), and
a strictly convex f on a convex set has no other minimiser. No reward, no belief.
"""

import numpy as np
import pytest

from binsim_loop.planning.admissible import project_controls
from binsim_loop.planning.optimiser import (
    DescentSettings,
    bfgs_inverse_update,
    minimise,
    polish,
    reduced_gradient,
    screen,
)

#: The descent stops once a move is shorter than 1e-8 (its squared length below 1e-16) or the
#: value stops improving by 1e-14; with A's condition number at most 10 that leaves the point
#: within ~1e-7 of the minimiser. 1e-6 keeps a margin and still fails any wrong active set
#: (the multipliers below put c at least 0.1 beyond the boundary).
POINT_TOL = 1e-6
TIGHT = DescentSettings(max_iterations=300, ftol=1e-14, n_stall=5)


def spd(n, rng, condition=10.0):
    """A random symmetric positive definite matrix with eigenvalues in [1, condition]."""
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return q @ np.diag(np.linspace(1.0, condition, n)) @ q.T


def quadratic(a, c):
    """``f(x) = ½ (x - c)ᵀ A (x - c)`` on batches of sequences (..., N, 3), with its gradient."""
    shape = c.shape

    def value(x):
        d = (x - c).reshape(x.shape[:-2] + (-1,))
        return 0.5 * np.einsum("...i,ij,...j->...", d, a, d)

    def value_and_gradient(x):
        d = (x - c).reshape(x.shape[:-2] + (-1,))
        return value(x), (d @ a).reshape(x.shape[:-2] + shape)

    return value, value_and_gradient


def centre_for(x_star, normals, a):
    """The ``c`` whose quadratic has its constrained minimum at ``x_star`` (KKT, see above)."""
    push = sum(normals).reshape(-1)
    return x_star + np.linalg.solve(a, push).reshape(x_star.shape)


def unit(angle):
    return np.array([np.cos(angle), np.sin(angle)])


def run(a, c, starts, **kwargs):
    value, value_and_gradient = quadratic(a, c)
    found = minimise(value, value_and_gradient, starts, kwargs.pop("settings", TIGHT), **kwargs)
    return found, value


def starts_for(horizon, rng, n=3):
    return project_controls(rng.uniform(-1, 1, size=(n, horizon, 3)), 1.0, 1.0)


@pytest.mark.parametrize("horizon", [1, 2])
def test_a_minimum_inside_the_set_is_found(horizon):
    rng = np.random.default_rng(1)
    a = spd(3 * horizon, rng)
    x_star = np.zeros((horizon, 3))
    x_star[:, :2] = 0.5 * unit(rng.uniform(-np.pi, np.pi, horizon)).T
    x_star[:, 2] = rng.uniform(-0.5, 0.5, horizon)
    found, _ = run(a, x_star, starts_for(horizon, rng))
    best = np.argmin(found.values)
    np.testing.assert_allclose(found.points[best], x_star, atol=POINT_TOL)
    assert found.values[best] < 1e-10


@pytest.mark.parametrize("horizon", [1, 2])
def test_a_minimum_on_the_disc_boundary_is_found(horizon):
    rng = np.random.default_rng(2)
    a = spd(3 * horizon, rng)
    x_star = np.zeros((horizon, 3))
    x_star[:, :2] = unit(rng.uniform(-np.pi, np.pi, horizon)).T  # |(a, b)| = 1
    x_star[:, 2] = rng.uniform(-0.5, 0.5, horizon)
    normals = []
    for i in range(horizon):
        n = np.zeros((horizon, 3))
        n[i, :2] = x_star[i, :2] * rng.uniform(0.5, 2.0)  # the disc's outward normal, μ > 0
        normals.append(n)
    c = centre_for(x_star, normals, a)
    assert np.all(np.hypot(c[:, 0], c[:, 1]) > 1.0)  # unconstrained, c would be outside
    found, _ = run(a, c, starts_for(horizon, rng))
    best = np.argmin(found.values)
    np.testing.assert_allclose(found.points[best], x_star, atol=POINT_TOL)


@pytest.mark.parametrize("horizon", [1, 2])
def test_a_minimum_at_the_phi_bound_is_found(horizon):
    rng = np.random.default_rng(3)
    a = spd(3 * horizon, rng)
    x_star = np.zeros((horizon, 3))
    x_star[:, :2] = 0.4 * unit(rng.uniform(-np.pi, np.pi, horizon)).T
    x_star[:, 2] = rng.choice([-1.0, 1.0], horizon)  # |φ| = 1
    normals = []
    for i in range(horizon):
        n = np.zeros((horizon, 3))
        n[i, 2] = x_star[i, 2] * rng.uniform(0.5, 2.0)
        normals.append(n)
    c = centre_for(x_star, normals, a)
    found, _ = run(a, c, starts_for(horizon, rng))
    best = np.argmin(found.values)
    np.testing.assert_allclose(found.points[best], x_star, atol=POINT_TOL)


def test_a_minimum_on_both_bounds_at_once_is_found():
    rng = np.random.default_rng(4)
    a = spd(6, rng)
    x_star = np.array([[*unit(0.7), 1.0], [*(0.3 * unit(-2.0)), -1.0]])
    disc = np.zeros((2, 3))
    disc[0, :2] = x_star[0, :2]
    phi = np.zeros((2, 3))
    phi[:, 2] = x_star[:, 2] * [0.8, 1.5]
    found, _ = run(a, centre_for(x_star, [disc, phi], a), starts_for(2, rng))
    np.testing.assert_allclose(found.points[np.argmin(found.values)], x_star, atol=POINT_TOL)


def test_every_start_descends_and_the_best_values_never_rise():
    rng = np.random.default_rng(5)
    a = spd(6, rng)
    c = np.array([[1.5, 0.2, 0.3], [-0.2, 0.1, 2.0]])
    value, _ = quadratic(a, c)
    starts = starts_for(2, rng, n=4)
    trace = []
    found, _ = run(a, c, starts, trace=trace)
    assert np.all(found.values <= value(starts))
    history = np.array(trace)
    assert np.all(np.diff(history, axis=0) <= 0.0)
    assert np.all(np.hypot(found.points[..., 0], found.points[..., 1]) <= 1.0 + 1e-12)
    assert np.all(np.abs(found.points[..., 2]) <= 1.0)
    np.testing.assert_allclose(found.values, value(found.points), rtol=1e-12)


def test_known_values_at_the_starts_give_the_same_descent():
    rng = np.random.default_rng(6)
    a = spd(3, rng)
    c = np.array([[0.9, 0.9, -1.4]])
    value, value_and_gradient = quadratic(a, c)
    starts = starts_for(1, rng)
    initial = value_and_gradient(starts)
    kept = (initial[0].copy(), initial[1].copy())
    plain = minimise(value, value_and_gradient, starts, TIGHT)
    told = minimise(value, value_and_gradient, starts, TIGHT, initial=initial)
    for field in ("points", "values", "gradients", "iterations"):
        assert np.array_equal(getattr(plain, field), getattr(told, field))
    assert np.array_equal(initial[0], kept[0]) and np.array_equal(initial[1], kept[1])


def test_a_projection_of_the_callers_own_is_respected():
    # the disc of radius 0.5 × [-1, 1]: the minimiser of |x - c|² is c's projection onto it
    c = np.array([[2.0, -1.0, 0.3]])
    value, value_and_gradient = quadratic(np.eye(3), c)

    def project(x):
        return project_controls(x, 0.5, 1.0)

    found = minimise(value, value_and_gradient, np.zeros((2, 1, 3)), TIGHT, project=project)
    expected = np.array([[*(0.5 * c[0, :2] / np.hypot(*c[0, :2])), 0.3]])
    np.testing.assert_allclose(found.points[np.argmin(found.values)], expected, atol=POINT_TOL)


def test_the_screen_keeps_the_lowest_in_order_after_the_extra_one():
    pool = np.arange(6, dtype=float)[:, None, None] * np.ones((6, 2, 3)) / 10.0
    values = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0])

    def value(x):
        return values[np.rint(x[..., 0, 0] * 10).astype(int)]

    chosen = screen(pool, 3, value)
    assert np.array_equal(chosen.starts, pool[[1, 3, 0]])  # ties in the pool's order
    assert np.array_equal(chosen.pool_values, values) and chosen.at_starts is None
    extra = np.full((2, 3), 0.5)
    assert np.array_equal(screen(pool, 0, value, extra=extra).starts, np.stack([extra, pool[1]]))


def test_reduced_gradient_drops_only_what_the_projection_cancels():
    v = np.array([[[1.0, 0.0, 1.0], [0.0, 0.5, -1.0], [0.0, 1.0, 0.2]]])
    g = np.array([[[-2.0, 3.0, -1.0], [1.0, 1.0, 1.0], [0.5, 2.0, 0.4]]])
    out = reduced_gradient(v, g)
    # row 0: on the circle at (1, 0) with -g pushing out radially, and at φ = 1 pushed up
    np.testing.assert_array_equal(out[0, 0], [0.0, 3.0, 0.0])
    # row 1: inside the disc, at φ = -1 with -g pushing down: only φ's component goes
    np.testing.assert_array_equal(out[0, 1], [1.0, 1.0, 0.0])
    # row 2: on the circle but -g points inwards: nothing is cancelled
    np.testing.assert_array_equal(out[0, 2], g[0, 2])


def test_bfgs_update_meets_the_secant_equation_and_skips_bad_pairs():
    rng = np.random.default_rng(7)
    h = np.stack([spd(4, rng), spd(4, rng)])
    s = rng.normal(size=(2, 4))
    y = np.stack([s[0] @ spd(4, rng), -s[1]])  # sᵀy > 0, then sᵀy < 0
    sy, ss = (s * y).sum(axis=1), (s * s).sum(axis=1)
    out = bfgs_inverse_update(h, s, y, sy, ss)
    np.testing.assert_allclose(out[0] @ y[0], s[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[0], out[0].T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(out[0]) > 0)
    np.testing.assert_array_equal(out[1], h[1])


def test_polish_is_never_worse_and_stays_admissible():
    # |x - c|₁ has a crease through c in every variable: the polish closes in on it
    c = np.array([[0.3, -0.2, 0.9]])

    def value(x):
        return np.abs(x - c).sum(axis=(-2, -1))

    def project(x):
        return project_controls(x, 1.0, 1.0)

    x = np.array([[0.5, 0.1, 0.5]])
    polished, j = polish(
        x, float(value(x)), value, project, np.random.default_rng(8), 64, np.ones(3)
    )
    assert j <= float(value(x)) and j == pytest.approx(float(value(polished)), rel=1e-12)
    assert j < 0.2 * float(value(x))
    assert np.hypot(*polished[0, :2]) <= 1.0 and abs(polished[0, 2]) <= 1.0
