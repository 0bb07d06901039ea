"""dual.chained (the chain rule through a local Jacobian) equals plain forward mode."""

import numpy as np

from binsim_loop import dual

# Both sides compute the same derivatives in double precision through different association
# orders (one n-wide pass against a k-wide pass and one matrix product): rounding only.
RTOL = 1e-12
ATOL = 1e-14


def local_map(x, y):
    """A nonlinear map of 3 + 1 local inputs to 2 outputs per batch element."""
    xp = dual.array_namespace(x, y)
    a = xp.sin(x[..., 0]) * xp.exp(x[..., 1]) + y[..., 0] ** 2
    b = xp.arctan2(x[..., 2], 1.0 + x[..., 0] * x[..., 0]) / (2.0 + xp.cos(y[..., 0]))
    return xp.stack([a, b], axis=-1)


def test_chained_equals_forward_mode_with_broadcast_inputs():
    rng = np.random.default_rng(0)
    seeds = dual.seed(rng.normal(size=7))  # 7 global directions
    mix = rng.normal(size=(4, 3, 7))
    x = dual.einsum("bij,j->bi", mix, seeds)  # (4, 3): depends on all 7 directions
    y = dual.einsum("j,j->", rng.normal(size=7), seeds)[None, None] * np.ones((1, 1))  # (1, 1)
    direct = local_map(x, y)
    chained = dual.chained(local_map, x, y)
    np.testing.assert_allclose(chained.value, direct.value, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(chained.deriv, direct.deriv, rtol=RTOL, atol=ATOL)


def test_chained_on_floats_is_the_function():
    x, y = np.ones((2, 3)), np.zeros((2, 1))
    np.testing.assert_array_equal(dual.chained(local_map, x, y), local_map(x, y))
