"""The measurement model of eq. (2) as the planner sees it: ``z = h(x) + v``, ``v ~ N(0, R)``.

One object carries both halves, so no function takes a standard deviation in one place and a
variance in another: ``h`` is an `binsim_loop.cues.itd_model.ItdModel` (h(x) = h̄(θ(x)) on
head-frame positions, generic over dual numbers) and ``R`` its noise variance in s².
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from binsim_loop.cues.itd_model import ItdModel

__all__ = ["MeasurementModel"]


@dataclass(frozen=True)
class MeasurementModel:
    """``h`` and ``R`` of eq. (2), injected into the planner.

    Parameters
    ----------
    itd_model : ItdModel
        h̄ of eq. (2); ``h(x) = itd_model.of_position(x)``.
    noise_variance_s2 : float, s²
        R, the variance of the measurement noise v (e.g. ``(30e-6)**2`` for 30 µs).
    """

    itd_model: ItdModel
    noise_variance_s2: float

    def __post_init__(self) -> None:
        r = float(self.noise_variance_s2)
        if not np.isfinite(r) or r <= 0:
            raise ValueError(f"noise_variance_s2 must be a positive number of s², got {r!r}")
        object.__setattr__(self, "noise_variance_s2", r)

    @classmethod
    def from_noise_std(cls, itd_model: ItdModel, noise_std_s: float) -> MeasurementModel:
        """The model with ``R = noise_std_s²`` (``noise_std_s`` in s, e.g. 30e-6)."""
        return cls(itd_model, float(noise_std_s) ** 2)

    @classmethod
    def default(cls) -> MeasurementModel:
        """Woodworth-Schlosberg (a and c of `binsim_loop.constants`) with 30 µs of noise (DESIGN.md)."""
        return cls.from_noise_std(ItdModel.woodworth(), 30e-6)

    @property
    def noise_std_s(self) -> float:
        """sqrt(R), s."""
        return float(np.sqrt(self.noise_variance_s2))

    def h(self, x: Any) -> Any:
        """h(x) of eq. (2): ITDs (s) of head-frame positions ``x`` (..., 2) (m), float or dual."""
        return self.itd_model.of_position(x)
