"""A Gaussian belief on the source position: its mean and covariance, in the head frame.

The ground floor's one shape for a belief handed between layers: the filters give one (their
hand-off), the planner plans from one (`binsim_loop.planning.Planner`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Gaussian"]


@dataclass(frozen=True, eq=False)
class Gaussian:
    """``N(mean, cov)``: a Gaussian belief on the source position ``x = (e_y, e_z)``.

    Parameters
    ----------
    mean : array_like, shape (2,), m
        ``(e_y, e_z)`` in the head frame.
    cov : array_like, shape (2, 2), m²
        Symmetric positive definite.

    Examples
    --------
    >>> from binsim_loop.gaussian import Gaussian
    >>> belief = Gaussian([1.06, 1.06], [[0.126, 0.124], [0.124, 0.126]])
    >>> belief.mean
    array([1.06, 1.06])
    """

    mean: np.ndarray
    cov: np.ndarray

    def __post_init__(self) -> None:
        mean = np.array(self.mean, dtype=float)  # a copy, read-only: the belief is frozen
        cov = np.array(self.cov, dtype=float)
        if mean.shape != (2,):
            raise ValueError(f"mean must have shape (2,), got {mean.shape}")
        if cov.shape != (2, 2):
            raise ValueError(f"cov must have shape (2, 2), got {cov.shape}")
        for name, value in (("mean", mean), ("cov", cov)):
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    def credible_level(self, point) -> float:
        """The mass of the smallest credible ellipse through ``point`` (2,) m.

        The ellipse ``{x: (x - mean)ᵀ cov⁻¹ (x - mean) ≤ d²}`` holds ``1 - exp(-d² / 2)`` (the
        χ² law with 2 degrees of freedom); the point lies inside the 95 % ellipse when this is
        at most 0.95.
        """
        d = np.asarray(point, dtype=float) - self.mean
        return float(-np.expm1(-0.5 * d @ np.linalg.solve(self.cov, d)))
