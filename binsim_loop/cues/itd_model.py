"""ITD models: the measurement function h̄(θ) of eq. (2), ``z = h̄(θ) + v``.

Two front/back-symmetric models of the interaural time difference (seconds), both written with
generic operations only (through `binsim_loop.dual.array_namespace`), so the planner can push
dual numbers through them:

- Woodworth-Schlosberg, ``ITD(θ) = (a/c)(θ_l + sin θ_l)``, ``θ_l = asin(sin θ)`` the lateral
  angle, a the head radius, c the speed of sound;
- an odd-harmonic sine series ``Σ_m b_m sin(mθ)``, m = 1, 3, 5, smooth everywhere, fitted to an
  HRIR set.

Sign convention (DESIGN.md): ITD = t_left - t_right, **positive when the right ear leads**, i.e.
it has the sign of the azimuth θ (rad, positive to the right, 0 in front).

`ItdModel` bundles a model and its parameters so the filter and the planner receive it
injected; `ItdModel.of_position` is h(x) = h̄(θ(x)) on head-frame positions.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from binsim_loop.constants import DEFAULT_HEAD_RADIUS_M, DEFAULT_SOUND_SPEED
from binsim_loop.dual import array_namespace
from binsim_loop.geometry import azimuth

__all__ = [
    "DEFAULT_HEAD_RADIUS_M",
    "DEFAULT_SOUND_SPEED",
    "ItdModel",
    "fit_sine_series",
    "fit_woodworth_radius",
    "lateral_angle",
    "position_azimuth",
    "sine_series_itd",
    "woodworth_itd",
]

DEFAULT_ORDERS = (1, 3, 5)


def lateral_angle(theta: Any) -> Any:
    """Lateral angle ``θ_l = asin(sin θ)`` without asin: ``atan2(sin θ, |cos θ|)``.

    ``asin`` has an infinite derivative at ±1, so ``asin(sin θ)`` pushed through dual numbers
    gives ``0 · ∞ = NaN`` at θ = ±90°. ``atan2(sin θ, |cos θ|)`` has the same values in
    [-π/2, π/2] and finite derivatives everywhere.

    Derivative: +1 in front (``cos θ > 0``), -1 behind (``cos θ < 0``). At exactly
    ``cos θ = 0`` the derivative of ``|·|`` is taken as 0 (`binsim_loop.dual.abs`), which
    makes ``dθ_l/dθ = 0``: the mean of the two one-sided derivatives. In floating point,
    ``cos(±π/2) = 6.1e-17 > 0``, so θ = ±π/2 given as a float takes the front derivative +1.

    Parameters
    ----------
    theta : float, ndarray or Dual, rad

    Returns
    -------
    same type as ``theta``, rad, in [-π/2, π/2]
    """
    xp = array_namespace(theta)
    return xp.arctan2(xp.sin(theta), xp.abs(xp.cos(theta)))


def woodworth_itd(
    theta: Any,
    head_radius_m: float = DEFAULT_HEAD_RADIUS_M,
    sound_speed: float = DEFAULT_SOUND_SPEED,
) -> Any:
    """Woodworth-Schlosberg ITD, ``(a/c)(θ_l + sin θ_l)`` with θ_l the lateral angle.

    Front/back symmetric: ``ITD(θ) = ITD(π - θ)``. It has a kink at θ = ±90° where the slope
    jumps from ``+a/c`` (front side) to ``-a/c`` (back side); see `lateral_angle` for the
    derivative returned there (never NaN).

    Parameters
    ----------
    theta : float, ndarray or Dual, rad
        Azimuth, positive to the right.
    head_radius_m : float, m
    sound_speed : float, m/s

    Returns
    -------
    same type as ``theta``, s
        Positive when the right ear leads (sign of θ).
    """
    xp = array_namespace(theta)
    theta_l = lateral_angle(theta)
    # sin θ_l = sin θ (θ_l = asin(sin θ)), one evaluation saved and the same derivative
    return (head_radius_m / sound_speed) * (theta_l + xp.sin(theta))


def sine_series_itd(
    theta: Any, coefficients: Sequence[float] | np.ndarray, orders: Sequence[int] = DEFAULT_ORDERS
) -> Any:
    """Odd-harmonic sine-series ITD, ``Σ_m b_m sin(m θ)``.

    With odd orders only the model is front/back symmetric (``sin(m(π - θ)) = sin(mθ)`` for odd
    m) and smooth everywhere; its slope at ±90° is ``Σ_m m b_m cos(m π/2) = 0``.

    Parameters
    ----------
    theta : float, ndarray or Dual, rad
    coefficients : array_like, shape (n_orders,), s
        ``b_m`` for each order of ``orders`` (default ``b_1, b_3, b_5``).
    orders : sequence of int
        Harmonic orders m, default (1, 3, 5).

    Returns
    -------
    same type as ``theta``, s
    """
    if len(coefficients) != len(orders):
        raise ValueError(f"{len(coefficients)} coefficients for {len(orders)} orders")
    xp = array_namespace(theta)
    total = None
    for b, m in zip(coefficients, orders, strict=True):
        term = float(b) * xp.sin(float(m) * theta)
        total = term if total is None else total + term
    return total


def fit_sine_series(
    theta: np.ndarray, itd_s: np.ndarray, orders: Sequence[int] = DEFAULT_ORDERS
) -> np.ndarray:
    """Least-squares fit of the sine-series coefficients to measured ITDs.

    Parameters
    ----------
    theta : ndarray, shape (n,), rad
    itd_s : ndarray, shape (n,), s
    orders : sequence of int
        Harmonic orders, default (1, 3, 5).

    Returns
    -------
    ndarray, shape (len(orders),), s
        Coefficients ``b_m`` minimising ``Σ (itd - Σ_m b_m sin(mθ))²``.
    """
    theta = np.asarray(theta, dtype=float).ravel()
    itd_s = np.asarray(itd_s, dtype=float).ravel()
    design = np.sin(np.outer(theta, np.asarray(orders, dtype=float)))
    coefficients, *_ = np.linalg.lstsq(design, itd_s, rcond=None)
    return coefficients


def fit_woodworth_radius(
    theta: np.ndarray, itd_s: np.ndarray, sound_speed: float = DEFAULT_SOUND_SPEED
) -> tuple[float, float]:
    """Least-squares head radius of the Woodworth-Schlosberg model.

    The model is linear in the radius, ``ITD = a g(θ)/c`` with ``g = θ_l + sin θ_l``, so the
    least-squares radius is ``a = c Σ g·itd / Σ g²``.

    Parameters
    ----------
    theta : ndarray, shape (n,), rad
    itd_s : ndarray, shape (n,), s
    sound_speed : float, m/s

    Returns
    -------
    radius_m : float, m
    rms_error_s : float, s
        Root-mean-square residual of the fit.
    """
    theta = np.asarray(theta, dtype=float).ravel()
    itd_s = np.asarray(itd_s, dtype=float).ravel()
    g = woodworth_itd(theta, 1.0, 1.0)
    radius = float(sound_speed * np.dot(g, itd_s) / np.dot(g, g))
    rms = float(np.sqrt(np.mean((itd_s - radius * g / sound_speed) ** 2)))
    return radius, rms


def position_azimuth(x: Any) -> Any:
    """Azimuth θ = -atan2(e_y, e_z) of head-frame positions, generic over duals.

    Parameters
    ----------
    x : ndarray or Dual, shape (..., 2), m

    Returns
    -------
    ndarray or Dual, shape (...), rad, positive to the right
    """
    return azimuth(x[..., 0], x[..., 1])


@dataclass(frozen=True)
class ItdModel:
    """An ITD model h̄(θ) with its parameters, to inject into the filter and the planner.

    Parameters
    ----------
    name : str
        ``"woodworth"`` or ``"sine"`` (or any label for a custom model).
    function : callable
        ``function(theta, **parameters)`` taking generic arrays (float or `Dual`), rad → s.
    parameters : mapping
        Keyword arguments of ``function``.
    """

    name: str
    function: Callable[..., Any]
    parameters: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def woodworth(
        cls, radius: float = DEFAULT_HEAD_RADIUS_M, c: float = DEFAULT_SOUND_SPEED
    ) -> ItdModel:
        """Woodworth-Schlosberg model of radius ``radius`` (m), speed of sound ``c`` (m/s)."""
        return cls(
            "woodworth", woodworth_itd, {"head_radius_m": float(radius), "sound_speed": float(c)}
        )

    @classmethod
    def sine(
        cls, coeffs: Sequence[float] | np.ndarray, orders: Sequence[int] = DEFAULT_ORDERS
    ) -> ItdModel:
        """Sine-series model with coefficients ``coeffs`` (s) for ``orders`` (default 1, 3, 5)."""
        return cls(
            "sine",
            sine_series_itd,
            {
                "coefficients": tuple(float(b) for b in coeffs),
                "orders": tuple(int(m) for m in orders),
            },
        )

    def __call__(self, theta: Any) -> Any:
        """h̄(θ): ITD in seconds of azimuth ``theta`` (rad), float or dual."""
        return self.function(theta, **self.parameters)

    def of_position(self, x: Any) -> Any:
        """h(x) = h̄(θ(x)) of eq. (2) for head-frame positions.

        Parameters
        ----------
        x : ndarray or Dual, shape (..., 2), m

        Returns
        -------
        ndarray or Dual, shape (...), s
        """
        return self(position_azimuth(x))
