"""Every dual-number operation against central finite differences of the float code path."""

import numpy as np
import pytest

from binsim_loop import dual

# Central differences with step H have truncation error ~H² f'''/6 ≈ 1e-12 and rounding error
# ~eps |f| / H ≈ 1e-10 for O(1) functions; 1e-7 relative leaves two orders of margin while
# still catching any wrong derivative formula (those are off by O(1)).
H = 1e-6
RTOL = 1e-7
ATOL = 1e-9


def fd_jacobian(f, x):
    x = np.asarray(x, dtype=float)
    out = np.asarray(f(x))
    jac = np.zeros(out.shape + x.shape)
    for idx in np.ndindex(x.shape):
        xp, xm = x.copy(), x.copy()
        xp[idx] += H
        xm[idx] -= H
        jac[(Ellipsis, *idx)] = (np.asarray(f(xp)) - np.asarray(f(xm))) / (2 * H)
    return jac.reshape(out.shape + (x.size,))


def check(f, x):
    x = np.asarray(x, dtype=float)
    d = f(dual.seed(x))
    np.testing.assert_allclose(d.value, f(x), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(d.deriv, fd_jacobian(f, x), rtol=RTOL, atol=ATOL)


RNG = np.random.default_rng(20170924)
X = RNG.uniform(0.5, 1.5, size=(2, 3))


@pytest.mark.parametrize(
    "name, f",
    [
        ("add", lambda x: x + x[::-1] + 2.0 + np.arange(3.0)),
        ("radd", lambda x: np.arange(3.0) + x),
        ("sub", lambda x: x - x[::-1] - 1.5),
        ("rsub", lambda x: np.arange(3.0) - x),
        ("neg", lambda x: -x),
        ("mul", lambda x: x * x[::-1] * 3.0 * np.arange(1.0, 4.0)),
        ("rmul", lambda x: np.arange(1.0, 4.0) * x),
        ("div", lambda x: x / x[::-1] / 2.0 / np.arange(1.0, 4.0)),
        ("rdiv", lambda x: np.arange(1.0, 4.0) / x),
        ("pow2", lambda x: x**2),
        ("pow", lambda x: x**1.7 + x**-0.5),
        ("sin", lambda x: dual.sin(x)),
        ("cos", lambda x: dual.cos(x)),
        ("exp", lambda x: dual.exp(x)),
        ("log", lambda x: dual.log(x)),
        ("sqrt", lambda x: dual.sqrt(x)),
        ("abs", lambda x: dual.abs(x - 1.0)),
        ("arctan2", lambda x: dual.arctan2(x - 1.0, x[::-1] - 1.0)),
        ("arctan2_y", lambda x: dual.arctan2(x - 1.0, np.linspace(-1, 1, 3))),
        ("arctan2_x", lambda x: dual.arctan2(np.linspace(-1, 1, 3), x - 1.0)),
        ("maximum", lambda x: dual.maximum(x, x[::-1] * 0.9)),
        ("where", lambda x: dual.where(np.array([[True, False, True]]), x, x * x)),
        ("sum", lambda x: dual.sum(x * x, axis=-1)),
        ("sum_all", lambda x: dual.sum(dual.sin(x))),
        ("index_ellipsis", lambda x: x[..., 1] * x[..., 2]),
        ("index_fancy", lambda x: x[:, [2, 0, 0]]),
        ("stack", lambda x: dual.stack([x[0], 2.0 * x[1], np.ones(3)], axis=-1)),
        ("concatenate", lambda x: dual.concatenate([x, x * x, np.ones((1, 3))], axis=0)),
        ("swapaxes", lambda x: dual.swapaxes(x, 0, -1) * np.arange(3.0)[:, None]),
        ("expand_dims", lambda x: dual.expand_dims(x, -1) * x[:, None, :]),
        ("einsum", lambda x: dual.einsum("ij,kj->ik", x, x * x)),
        ("einsum_ellipsis", lambda x: dual.einsum("...j,j->...", x, np.arange(3.0))),
        ("matmul", lambda x: dual.matmul(x, dual.swapaxes(x, -1, -2))),
        ("reshape", lambda x: x.reshape(3, 2) * np.arange(2.0)),
    ],
)
def test_dual_op_matches_finite_differences(name, f):
    check(f, X)


def test_seed_is_identity_per_batch_element():
    x = dual.seed(np.zeros((4, 2, 3)), batch_ndim=1)
    assert x.deriv.shape == (4, 2, 3, 6)
    np.testing.assert_array_equal(x.deriv[2].reshape(6, 6), np.eye(6))


def test_namespace_dispatch():
    assert dual.array_namespace(np.ones(2), 1.0) is np
    assert dual.array_namespace(np.ones(2), dual.seed(np.ones(2))) is dual


def test_abs_derivative_at_zero_is_zero():
    # documented subgradient choice used at the Woodworth kink
    d = dual.abs(dual.seed(np.array([0.0])))
    assert d.deriv[0, 0] == 0.0


def spd(x):
    a = x.reshape(3, 3)
    return (
        a @ a.T + 3.0 * np.eye(3)
        if not isinstance(a, dual.Dual)
        else (dual.matmul(a, dual.swapaxes(a, -1, -2)) + 3.0 * np.eye(3))
    )


def test_cholesky_of_dual_matrix_matches_finite_differences():
    x = RNG.normal(size=9)
    check(lambda v: dual.cholesky(spd(v)), x)
    np.testing.assert_allclose(dual.cholesky(spd(x)), np.linalg.cholesky(spd(x)))


def test_tria_matches_finite_differences_and_cholesky():
    m = RNG.normal(size=(2, 5))
    lower = dual.tria(m)
    np.testing.assert_allclose(lower, np.linalg.cholesky(m @ m.T), rtol=1e-12)
    check(lambda v: dual.tria(v), m)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_cholupdate_matches_finite_differences_and_refactorisation(sign):
    a = RNG.normal(size=(3, 3))
    lower0 = np.linalg.cholesky(a @ a.T + 3 * np.eye(3))
    x0 = 0.5 * RNG.normal(size=3)
    expected = np.linalg.cholesky(lower0 @ lower0.T + sign * np.outer(x0, x0))
    np.testing.assert_allclose(dual.cholupdate(lower0, x0, sign), expected, rtol=1e-12)
    params = np.concatenate([lower0[np.tril_indices(3)], x0])

    def f(p):
        xp = dual.array_namespace(p)
        idx = list(zip(*np.tril_indices(3), strict=True))
        ent = [[0.0] * 3 for _ in range(3)]
        for k, (i, j) in enumerate(idx):
            ent[i][j] = p[k]
        lower = dual.assemble(ent)
        out = dual.cholupdate(lower, p[6:], sign)
        return xp.stack([out[..., i, j] for i, j in idx], axis=-1)

    check(f, params)
