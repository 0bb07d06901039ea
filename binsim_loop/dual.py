"""Forward-mode automatic differentiation with dual numbers, vectorised with numpy.

The planner of Bustamante & Danès differentiates the reward J_N of eq. (9) with respect to all
3N controls by forward accumulation, eqs. (10)-(12): every quantity carries its value and its
derivatives along all n seeded directions at once. Here a `Dual` holds

- ``value``: an ndarray of shape ``S`` (any batch of numbers: sigma points, trajectories,
  control sequences), and
- ``deriv``: an ndarray of shape ``S + (n,)``: the derivative of every entry along each of the n
  directions (the trailing axis).

so one numpy operation processes the whole batch and all directions.

**Array namespace.** Numerical code is written once against a namespace ``xp`` with numpy's names
(``xp.sin``, ``xp.arctan2``, ``xp.sum``, ``xp.stack``, ``xp.einsum``, ...), obtained by
`array_namespace`: it returns :mod:`numpy` itself when every argument is a plain array (so float
code runs at numpy speed) and this module otherwise. The functions of this module accept any
mixture of `Dual` and array-like arguments. `Dual` sets ``__array_ufunc__ = None`` so that
``ndarray * Dual`` defers to `Dual` rather than building object arrays, and ``np.sin(Dual)``
fails loudly instead of silently dropping derivatives.

**Linear algebra.** `cholesky`, `tria` (the lower-triangular factor of ``M Mᵀ`` from ``M``,
a QR in disguise) and `cholupdate` (rank-one update or downdate of a Cholesky factor) are
written with these primitives, so the square-root UKF runs unchanged on floats and on duals.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "Dual",
    "abs",
    "arctan2",
    "array_namespace",
    "assemble",
    "cholesky",
    "chained",
    "cholupdate",
    "concatenate",
    "cos",
    "derivative",
    "einsum",
    "exp",
    "expand_dims",
    "log",
    "maximum",
    "seed",
    "sign",
    "sin",
    "sqrt",
    "stack",
    "sum",
    "swapaxes",
    "tria",
    "value",
    "where",
]

_builtin_abs = abs
_builtin_sum = sum


class Dual:
    """A batch of dual numbers ``value + ε · deriv`` with n derivative directions.

    Parameters
    ----------
    value : ndarray, shape S
        The values.
    deriv : ndarray, shape S + (n,)
        Derivative of each value along each of the n directions. Broadcast views are allowed.

    Notes
    -----
    No validation is done in the constructor (it is on the hot path); use `seed` to create the
    independent variables and the module functions to combine them.
    """

    __slots__ = ("value", "deriv")
    # numpy must defer to Dual's reflected operators and must not treat it as an object array.
    __array_ufunc__ = None

    def __init__(self, value: np.ndarray, deriv: np.ndarray) -> None:
        self.value = value
        self.deriv = deriv

    # -- shape -------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        """Shape S of the values."""
        return np.shape(self.value)

    @property
    def ndim(self) -> int:
        """Number of value axes."""
        return np.ndim(self.value)

    @property
    def n_directions(self) -> int:
        """Number n of derivative directions."""
        return self.deriv.shape[-1]

    def __len__(self) -> int:
        return len(self.value)

    def __repr__(self) -> str:
        return f"Dual(value={self.value!r}, deriv shape={self.deriv.shape})"

    # -- arithmetic --------------------------------------------------------------------------
    def __add__(self, other: Any) -> Dual:
        if type(other) is Dual:
            return Dual(self.value + other.value, self.deriv + other.deriv)
        v = self.value + other
        return Dual(v, _broadcast_deriv(self.deriv, v))

    __radd__ = __add__

    def __sub__(self, other: Any) -> Dual:
        if type(other) is Dual:
            return Dual(self.value - other.value, self.deriv - other.deriv)
        v = self.value - other
        return Dual(v, _broadcast_deriv(self.deriv, v))

    def __rsub__(self, other: Any) -> Dual:
        v = other - self.value
        return Dual(v, _broadcast_deriv(-self.deriv, v))

    def __neg__(self) -> Dual:
        return Dual(-self.value, -self.deriv)

    def __pos__(self) -> Dual:
        return self

    def __mul__(self, other: Any) -> Dual:
        if type(other) is Dual:
            return Dual(
                self.value * other.value,
                self.deriv * other.value[..., None] + self.value[..., None] * other.deriv,
            )
        if type(other) is float or type(other) is int or np.ndim(other) == 0:
            return Dual(self.value * other, self.deriv * other)
        other = np.asarray(other)
        return Dual(self.value * other, self.deriv * other[..., None])

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> Dual:
        if type(other) is Dual:
            v = self.value / other.value
            return Dual(v, (self.deriv - v[..., None] * other.deriv) / other.value[..., None])
        if type(other) is float or type(other) is int or np.ndim(other) == 0:
            return Dual(self.value / other, self.deriv / other)
        other = np.asarray(other)
        return Dual(self.value / other, self.deriv / other[..., None])

    def __rtruediv__(self, other: Any) -> Dual:
        v = other / self.value
        return Dual(v, (-v / self.value)[..., None] * self.deriv)

    def __pow__(self, exponent: float) -> Dual:
        if type(exponent) is Dual or np.ndim(exponent) != 0:
            raise TypeError("Dual ** supports scalar float exponents only")
        if exponent == 2:
            return Dual(self.value * self.value, (2.0 * self.value)[..., None] * self.deriv)
        return Dual(
            self.value**exponent,
            (exponent * self.value ** (exponent - 1))[..., None] * self.deriv,
        )

    def __matmul__(self, other: Any) -> Dual:
        return matmul(self, other)

    def __rmatmul__(self, other: Any) -> Dual:
        return matmul(other, self)

    # -- comparisons act on the values (for branches and masks) -------------------------------
    def __lt__(self, other: Any) -> np.ndarray:
        return self.value < value(other)

    def __le__(self, other: Any) -> np.ndarray:
        return self.value <= value(other)

    def __gt__(self, other: Any) -> np.ndarray:
        return self.value > value(other)

    def __ge__(self, other: Any) -> np.ndarray:
        return self.value >= value(other)

    # -- indexing and reshaping ---------------------------------------------------------------
    def __getitem__(self, index: Any) -> Dual:
        if type(index) is not tuple:
            index = (index,)
        if index[0] is Ellipsis or any(i is Ellipsis for i in index):
            # the entries after the Ellipsis address the trailing value axes: keep n last.
            dindex = (*index, slice(None))
        else:
            dindex = index
        return Dual(self.value[index], self.deriv[dindex])

    def reshape(self, *shape: Any) -> Dual:
        """Reshape the values (the derivative axis stays last)."""
        if len(shape) == 1 and isinstance(shape[0], tuple | list):
            shape = tuple(shape[0])
        v = self.value.reshape(shape)
        return Dual(v, self.deriv.reshape(v.shape + (self.n_directions,)))

    @property
    def T(self) -> Dual:  # noqa: N802 - numpy's name
        """Swap the last two value axes."""
        return swapaxes(self, -1, -2)


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------
def _broadcast_deriv(deriv: np.ndarray, v: Any) -> np.ndarray:
    shape = np.shape(v)
    if deriv.shape[:-1] == shape:
        return deriv
    return np.broadcast_to(deriv, shape + deriv.shape[-1:])


def _axis(axis: int, ndim: int) -> int:
    return axis + ndim if axis < 0 else axis


def _n_directions(args: Sequence[Any]) -> int:
    for a in args:
        if type(a) is Dual:
            return a.n_directions
    raise TypeError("no Dual among the arguments")


def _lift(x: Any, n: int) -> Dual:
    if type(x) is Dual:
        return x
    x = np.asarray(x, dtype=float)
    return Dual(x, np.zeros(x.shape + (n,)))


@functools.lru_cache(maxsize=64)
def _eye(n: int) -> np.ndarray:
    """A read-only identity matrix (shared: it is only ever read)."""
    eye = np.eye(n)
    eye.flags.writeable = False
    return eye


def value(x: Any) -> np.ndarray:
    """Value part of a dual, or the array itself.

    Parameters
    ----------
    x : Dual or array_like

    Returns
    -------
    ndarray
    """
    return x.value if type(x) is Dual else np.asarray(x)


def derivative(x: Any, n: int | None = None) -> np.ndarray:
    """Derivative part of a dual (zeros of shape ``S + (n,)`` for a plain array).

    Parameters
    ----------
    x : Dual or array_like, shape S
    n : int, optional
        Number of directions when ``x`` is not a `Dual`.

    Returns
    -------
    ndarray, shape S + (n,)
    """
    if type(x) is Dual:
        return x.deriv
    if n is None:
        raise ValueError("n is required for a non-dual argument")
    return np.zeros(np.shape(x) + (n,))


def seed(x: Any, batch_ndim: int = 0) -> Dual:
    """Independent variables: a dual whose derivative is the identity.

    Parameters
    ----------
    x : array_like, shape B + V
        Values; the first ``batch_ndim`` axes are a batch of independent problems.
    batch_ndim : int
        Number of leading batch axes. Each batch element is differentiated with respect to its
        own ``prod(V)`` entries, so there are ``n = prod(V)`` directions.

    Returns
    -------
    Dual, value shape B + V, derivative shape B + V + (prod(V),)
    """
    x = np.array(x, dtype=float)
    vshape = x.shape[batch_ndim:]
    n = int(np.prod(vshape)) if vshape else 1
    eye = _eye(n).reshape(vshape + (n,))
    return Dual(x, np.broadcast_to(eye, x.shape + (n,)).copy())


def array_namespace(*args: Any):
    """The namespace to compute with: :mod:`numpy` for plain arrays, this module for duals.

    Parameters
    ----------
    *args : Dual or array_like

    Returns
    -------
    module
        ``numpy`` when no argument is a `Dual` (or a sequence holding one), else
        ``binsim_loop.dual``.
    """
    for a in args:
        if type(a) is Dual:
            return _this
        if isinstance(a, list | tuple) and any(type(b) is Dual for b in a):
            return _this
    return np


# ------------------------------------------------------------------------------------------------
# elementwise functions
# ------------------------------------------------------------------------------------------------
def sin(x: Any) -> Any:
    """Sine (rad)."""
    if type(x) is Dual:
        return Dual(np.sin(x.value), np.cos(x.value)[..., None] * x.deriv)
    return np.sin(x)


def cos(x: Any) -> Any:
    """Cosine (rad)."""
    if type(x) is Dual:
        return Dual(np.cos(x.value), (-np.sin(x.value))[..., None] * x.deriv)
    return np.cos(x)


def exp(x: Any) -> Any:
    """Exponential."""
    if type(x) is Dual:
        v = np.exp(x.value)
        return Dual(v, v[..., None] * x.deriv)
    return np.exp(x)


def log(x: Any) -> Any:
    """Natural logarithm."""
    if type(x) is Dual:
        return Dual(np.log(x.value), x.deriv / x.value[..., None])
    return np.log(x)


def sqrt(x: Any) -> Any:
    """Square root (infinite derivative at 0)."""
    if type(x) is Dual:
        v = np.sqrt(x.value)
        return Dual(v, x.deriv / (2.0 * v)[..., None])
    return np.sqrt(x)


def sign(x: Any) -> np.ndarray:
    """Sign of the values (-1, 0, 1); piecewise constant, so a plain array."""
    return np.sign(value(x))


def abs(x: Any) -> Any:  # noqa: A001 - numpy's name, used through the namespace
    """Absolute value; derivative ``sign(x) · dx``, i.e. 0 at exactly x = 0.

    At 0 the derivative is the mean of the two one-sided derivatives (a subgradient).
    """
    if type(x) is Dual:
        return Dual(np.abs(x.value), np.sign(x.value)[..., None] * x.deriv)
    return np.abs(x)


def arctan2(y: Any, x: Any) -> Any:
    """Four-quadrant arctangent ``atan2(y, x)`` (rad).

    The derivative is ``(x dy - y dx) / (x² + y²)``: smooth everywhere except at the origin.
    """
    if type(y) is not Dual and type(x) is not Dual:
        return np.arctan2(y, x)
    yv, xv = value(y), value(x)
    v = np.arctan2(yv, xv)
    r2 = xv * xv + yv * yv
    if type(y) is Dual and type(x) is Dual:
        d = (xv / r2)[..., None] * y.deriv - (yv / r2)[..., None] * x.deriv
    elif type(y) is Dual:
        d = (xv / r2)[..., None] * y.deriv
    else:
        d = (-yv / r2)[..., None] * x.deriv
    return Dual(v, _broadcast_deriv(d, v))


def where(condition: Any, a: Any, b: Any) -> Any:
    """Elementwise choice ``a if condition else b``; derivative of the chosen branch."""
    if type(a) is not Dual and type(b) is not Dual:
        return np.where(condition, a, b)
    condition = value(condition)
    n = _n_directions((a, b))
    v = np.where(condition, value(a), value(b))
    d = np.where(condition[..., None], derivative(a, n), derivative(b, n))
    return Dual(v, _broadcast_deriv(d, v))


def maximum(a: Any, b: Any) -> Any:
    """Elementwise maximum; derivative of the larger argument (of ``a`` on ties)."""
    if type(a) is not Dual and type(b) is not Dual:
        return np.maximum(a, b)
    return where(value(a) >= value(b), a, b)


# ------------------------------------------------------------------------------------------------
# reductions, shapes, contractions
# ------------------------------------------------------------------------------------------------
def sum(  # noqa: A001 - numpy's name
    x: Any, axis: int | tuple[int, ...] | None = None, keepdims: bool = False
) -> Any:
    """Sum over value axes."""
    if type(x) is not Dual:
        return np.sum(x, axis=axis, keepdims=keepdims)
    nd = x.ndim
    if axis is None:
        axes = tuple(range(nd))
    elif isinstance(axis, tuple):
        axes = tuple(_axis(a, nd) for a in axis)
    else:
        axes = (_axis(axis, nd),)
    return Dual(
        x.value.sum(axis=axes, keepdims=keepdims), x.deriv.sum(axis=axes, keepdims=keepdims)
    )


def stack(arrays: Sequence[Any], axis: int = 0) -> Any:
    """Stack along a new value axis."""
    if not any(type(a) is Dual for a in arrays):
        return np.stack(arrays, axis=axis)
    n = _n_directions(arrays)
    shapes = [np.shape(value(a)) for a in arrays]
    shape = shapes[0] if all(t == shapes[0] for t in shapes) else np.broadcast_shapes(*shapes)
    ax = _axis(axis, len(shape) + 1)
    dshape = shape + (n,)
    vals, ders = [], []
    for a, t in zip(arrays, shapes, strict=True):
        if type(a) is Dual:
            vals.append(a.value if t == shape else np.broadcast_to(a.value, shape))
            ders.append(a.deriv if a.deriv.shape == dshape else np.broadcast_to(a.deriv, dshape))
        else:
            vals.append(np.broadcast_to(np.asarray(a, dtype=float), shape))
            ders.append(np.zeros(dshape))
    return Dual(np.stack(vals, axis=ax), np.stack(ders, axis=ax))


def concatenate(arrays: Sequence[Any], axis: int = 0) -> Any:
    """Join along an existing value axis."""
    if not any(type(a) is Dual for a in arrays):
        return np.concatenate(arrays, axis=axis)
    n = _n_directions(arrays)
    duals = [_lift(a, n) for a in arrays]
    ax = _axis(axis, duals[0].ndim)
    return Dual(
        np.concatenate([d.value for d in duals], axis=ax),
        np.concatenate([d.deriv for d in duals], axis=ax),
    )


def swapaxes(x: Any, axis1: int, axis2: int) -> Any:
    """Interchange two value axes."""
    if type(x) is not Dual:
        return np.swapaxes(x, axis1, axis2)
    nd = x.ndim
    a, b = _axis(axis1, nd), _axis(axis2, nd)
    return Dual(np.swapaxes(x.value, a, b), np.swapaxes(x.deriv, a, b))


def expand_dims(x: Any, axis: int) -> Any:
    """Insert a value axis of length one."""
    if type(x) is not Dual:
        return np.expand_dims(x, axis)
    ax = _axis(axis, x.ndim + 1)
    return Dual(np.expand_dims(x.value, ax), np.expand_dims(x.deriv, ax))


def broadcast_to(x: Any, shape: tuple[int, ...]) -> Any:
    """Broadcast the values to ``shape`` (read-only views)."""
    if type(x) is not Dual:
        return np.broadcast_to(x, shape)
    return Dual(
        np.broadcast_to(x.value, shape), np.broadcast_to(x.deriv, tuple(shape) + (x.n_directions,))
    )


_DERIV_LETTER = "Z"


def einsum(subscripts: str, *operands: Any) -> Any:
    """Einstein summation, multilinear in the operands (product rule over the dual ones).

    Parameters
    ----------
    subscripts : str
        Explicit numpy subscripts with ``->`` (an ellipsis is allowed). The letter ``Z`` is
        reserved for the derivative axis.
    *operands : Dual or array_like

    Returns
    -------
    Dual or ndarray
    """
    duals = [i for i, a in enumerate(operands) if type(a) is Dual]
    if not duals:
        return np.einsum(subscripts, *operands)
    vals = [value(a) for a in operands]
    v = np.einsum(subscripts, *vals)
    d = None
    for i, deriv_subscripts in zip(duals, _deriv_subscripts(subscripts, tuple(duals)), strict=True):
        ops = list(vals)
        ops[i] = operands[i].deriv
        term = np.einsum(deriv_subscripts, *ops)
        d = term if d is None else d + term
    return Dual(v, d)


@functools.lru_cache(maxsize=512)
def _deriv_subscripts(subscripts: str, duals: tuple[int, ...]) -> tuple[str, ...]:
    """The einsum subscripts of the derivative term of each dual operand (cached)."""
    inputs, output = subscripts.replace(" ", "").split("->")
    terms = inputs.split(",")
    out = []
    for i in duals:
        t = list(terms)
        t[i] = t[i] + _DERIV_LETTER
        out.append(",".join(t) + "->" + output + _DERIV_LETTER)
    return tuple(out)


def matmul(a: Any, b: Any) -> Any:
    """Matrix product of stacks of matrices (both operands at least 2-D)."""
    if type(a) is not Dual and type(b) is not Dual:
        return np.matmul(a, b)
    if np.ndim(value(a)) < 2 or np.ndim(value(b)) < 2:
        raise ValueError("dual matmul needs operands with at least 2 axes")
    return einsum("...ik,...kj->...ij", a, b)


# ------------------------------------------------------------------------------------------------
# small dense linear algebra, generic over the namespace
# ------------------------------------------------------------------------------------------------
def cholesky(a: Any) -> Any:
    """Lower Cholesky factor of a stack of symmetric positive-definite matrices.

    For duals the value comes from LAPACK and the derivative from the differential of the
    factorisation, ``dL = L Φ(L⁻¹ dA L⁻ᵀ)`` with Φ taking the lower triangle and halving the
    diagonal (Murray 2016, "Differentiation of the Cholesky decomposition").

    Parameters
    ----------
    a : Dual or ndarray, shape (..., d, d)

    Returns
    -------
    Dual or ndarray, shape (..., d, d)
        ``L`` with ``L Lᵀ = a``, positive diagonal.
    """
    if type(a) is not Dual:
        return np.linalg.cholesky(a)
    lv = np.linalg.cholesky(a.value)
    d = lv.shape[-1]
    linv = np.linalg.inv(lv)
    # move the direction axis in front of the matrix axes: (..., n, d, d)
    da = np.moveaxis(a.deriv, -1, -3)
    x = linv[..., None, :, :] @ da @ np.swapaxes(linv, -1, -2)[..., None, :, :]
    phi = np.tril(x)
    idx = np.arange(d)
    phi[..., idx, idx] *= 0.5
    dl = lv[..., None, :, :] @ phi
    return Dual(lv, np.moveaxis(dl, -3, -1))


def tria(m: Any) -> Any:
    """Lower-triangular square root of ``M Mᵀ`` computed from ``M`` (a QR of ``Mᵀ``).

    Row-wise modified Gram-Schmidt: the triangular factor it produces is backward stable
    (Björck 1967), it never forms ``M Mᵀ``, and its diagonal is a norm, hence never the square
    root of a number that rounding made negative. Works on floats and duals alike.

    Parameters
    ----------
    m : Dual or ndarray, shape (..., n, p), p ≥ n, full row rank

    Returns
    -------
    Dual or ndarray, shape (..., n, n)
        ``L`` lower triangular with positive diagonal and ``L Lᵀ = M Mᵀ``.
    """
    xp = array_namespace(m)
    n = m.shape[-2]
    rows = [m[..., i, :] for i in range(n)]
    entries: list[list[Any]] = [[0.0] * n for _ in range(n)]
    for k in range(n):
        rk = rows[k]
        norm = xp.sqrt(xp.sum(rk * rk, axis=-1))
        entries[k][k] = norm
        if k + 1 < n:
            q = rk / norm[..., None]
            for j in range(k + 1, n):
                ljk = xp.sum(rows[j] * q, axis=-1)
                entries[j][k] = ljk
                rows[j] = rows[j] - ljk[..., None] * q
    return assemble(entries)


def assemble(entries: Sequence[Sequence[Any]]) -> Any:
    """Build a stack of small matrices from a nested list of (batches of) entries.

    Parameters
    ----------
    entries : list of list
        ``entries[i][j]``: float, ndarray or Dual of broadcast-compatible shapes ``S``.

    Returns
    -------
    ndarray or Dual, shape S + (rows, cols)
        One stacking operation for values and one for derivatives (this is on the hot path of
        the square-root factors).
    """
    flat = [e for row in entries for e in row]
    rows, cols = len(entries), len(entries[0])
    shapes = [np.shape(value(e)) for e in flat]
    shape = shapes[0] if all(t == shapes[0] for t in shapes) else np.broadcast_shapes(*shapes)

    def _b(a: np.ndarray, target: tuple[int, ...]) -> np.ndarray:
        return a if np.shape(a) == target else np.broadcast_to(a, target)

    duals = [e for e in flat if type(e) is Dual]
    vals = np.stack([_b(value(e), shape) for e in flat], axis=-1).reshape(shape + (rows, cols))
    if not duals:
        return vals
    n = duals[0].n_directions
    dshape = shape + (n,)
    zero = None
    ders = []
    for e in flat:
        if type(e) is Dual:
            ders.append(_b(e.deriv, dshape))
        else:
            if zero is None:
                zero = np.zeros(dshape)
            ders.append(zero)
    d = np.stack(ders, axis=-2).reshape(shape + (rows, cols, n))
    return Dual(vals, d)


def cholupdate(lower: Any, x: Any, sign: float = 1.0, floor: float = 0.0) -> Any:
    """Rank-one update (``sign = +1``) or downdate (``-1``) of a lower Cholesky factor.

    Returns ``L'`` with ``L' L'ᵀ = L Lᵀ + sign · x xᵀ`` by the classical sequence of plane
    (update) or hyperbolic (downdate) rotations, column by column (Golub & Van Loan, §6.5.4).

    Parameters
    ----------
    lower : Dual or ndarray, shape (..., n, n)
        Lower-triangular factor with positive diagonal.
    x : Dual or ndarray, shape (..., n)
    sign : {+1.0, -1.0}
    floor : float
        For downdates: each new squared diagonal ``L_kk² - x_k²`` is kept at least
        ``floor · L_kk²``. A downdate that is mathematically positive definite can, when it
        removes almost all of the variance along a direction, produce a slightly negative
        number by rounding; ``floor`` of the order of the machine epsilon keeps the factor
        positive definite at the resolution of the arithmetic. 0 disables the guard.

    Returns
    -------
    Dual or ndarray, shape (..., n, n)
    """
    xp = array_namespace(lower, x)
    n = lower.shape[-1]
    ent = [[lower[..., j, k] if k <= j else 0.0 for k in range(n)] for j in range(n)]
    xs = [x[..., j] for j in range(n)]
    for k in range(n):
        lkk, xk = ent[k][k], xs[k]
        lkk2 = lkk * lkk
        r2 = lkk2 + sign * (xk * xk)
        if sign < 0 and floor > 0.0:
            r2 = xp.maximum(r2, floor * lkk2)
        r = xp.sqrt(r2)
        c = r / lkk
        s = xk / lkk
        ent[k][k] = r
        for j in range(k + 1, n):
            ljk = (ent[j][k] + sign * s * xs[j]) / c
            ent[j][k] = ljk
            xs[j] = c * xs[j] - s * ljk
    return assemble(ent)


def chained(fn: Any, *args: Any) -> Any:
    """``fn(*args)`` with its derivatives by the chain rule through its local Jacobian.

    Forward mode pushes all n directions through every operation of ``fn``. When ``fn`` maps
    k ≪ n local inputs per batch element to a few outputs, it is cheaper to differentiate
    ``fn`` with respect to its own k inputs (a dual seeded with k directions, through the same
    code) and then apply the chain rule once: ``d out = (∂out/∂in) · d in``, a batched
    (o × k) · (k × n) product. The result is the same dual number, up to rounding.

    Parameters
    ----------
    fn : callable
        ``fn(*args) -> y`` with each ``args[i]`` of shape ``B_i + (k_i,)`` and ``y`` of shape
        ``B + (o,)``, B the broadcast of the ``B_i``: the last axis holds the local inputs and
        outputs of each batch element, which are computed independently of one another.
    *args : Dual or array_like

    Returns
    -------
    Dual or ndarray, shape B + (o,)
        A plain array when no argument is a `Dual`.
    """
    if not any(type(a) is Dual for a in args):
        return fn(*args)
    n = _n_directions(args)
    values = [np.asarray(value(a), dtype=float) for a in args]
    batch = np.broadcast_shapes(*(v.shape[:-1] for v in values))
    sizes = [v.shape[-1] for v in values]
    k = int(_builtin_sum(sizes))
    eye = _eye(k)
    local, global_d, start = [], [], 0
    for a, v, size in zip(args, values, sizes, strict=True):
        v = np.broadcast_to(v, batch + (size,))
        local.append(Dual(v, np.broadcast_to(eye[start : start + size], batch + (size, k))))
        d = derivative(a, n) if type(a) is Dual else np.zeros(v.shape + (n,))
        global_d.append(np.broadcast_to(d, batch + (size, n)))
        start += size
    y = fn(*local)
    d_in = global_d[0] if len(global_d) == 1 else np.concatenate(global_d, axis=-2)
    return Dual(y.value, y.deriv @ d_in)


_this = sys.modules[__name__]
