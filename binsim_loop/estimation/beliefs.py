"""Beliefs on the source position, as objects: predict through a control, update, hand off.

A **belief** is an immutable object with

- ``predict(u) -> belief``: the head's motion ``u = (T_y, T_z, φ)`` (m, m, rad) of eq. (3), with
  the dynamic noise Q of eq. (1);
- ``update(measurement) -> belief``: Bayes' rule with what was heard: a `Listening` of the cues
  in audio mode (its azimuth mixture), an `ItdMeasurement` of eq. (2) in model mode;
- ``gaussian() -> Gaussian``: the Gaussian the planner plans from (the hand-off);
- ``mixture``: its Gaussian components as a `gmukf.Mixture` (None for a single Gaussian);
- ``mean``, ``cov``, ``entropy``: those of the hand-off Gaussian (head frame, eq. (4));
- ``credible_level(point)``: the mass of the smallest credible region through a head-frame
  point (the hand-off's ellipse here; the highest-density region of a grid or particles), so
  that a record can say whether the truth lies inside the 95 % region.

Two filters implement it: `SquareRootUKF` (one Gaussian, the paper's Fig. 3) and
`GaussianMixtureUKF` (front/back hypotheses kept apart, the audio mode). `ListenPrior` stands for
the belief of a head that knows nothing yet: it becomes a `GaussianMixtureUKF` with the first
window that hears the source (`gmukf.initial_mixture`). A grid or particle belief is another
class with the same methods; the loop (`binsim_loop.simulation.loop.run_loop`) calls nothing
else.

Examples
--------
Filter ITDs of a source 2 m ahead and to the left with the srUKF:

>>> import numpy as np
>>> from binsim_loop.cues.itd_model import ItdModel
>>> from binsim_loop.estimation import ItdMeasurement, SquareRootUKF
>>> model = ItdModel.woodworth(0.0875, 343.0)
>>> belief = SquareRootUKF.from_gaussian([1.0, 1.0], [[0.2, 0.0], [0.0, 0.2]])
>>> truth = np.array([1.2, 1.6])
>>> for u in ([0.0, 0.0, 0.2], [0.0, 0.0, 0.2]):
...     belief = belief.predict(np.array(u))
...     truth = np.array([[np.cos(0.2), np.sin(0.2)], [-np.sin(0.2), np.cos(0.2)]]) @ truth
...     z = float(model.of_position(truth))  # a noiseless ITD, s
...     belief = belief.update(ItdMeasurement(z, model.of_position, (30e-6) ** 2))
>>> bool(belief.entropy < SquareRootUKF.from_gaussian([1.0, 1.0], np.eye(2) * 0.2).entropy)
True
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from binsim_loop.estimation import gmukf, ukf
from binsim_loop.estimation.gmukf import Mixture, MixtureSettings
from binsim_loop.gaussian import Gaussian

__all__ = [
    "FilterSettings",
    "GaussianMixtureUKF",
    "ItdMeasurement",
    "ListenPrior",
    "SquareRootUKF",
]


@dataclass(frozen=True)
class FilterSettings:
    """The filter's model of the source's motion and its sigma points.

    Attributes
    ----------
    q_std_m : float, m
        Standard deviation per axis and step of the dynamic noise of eq. (1) (``Q = q² I``).
    params : ukf.UnscentedParams
    """

    q_std_m: float = 0.005
    params: ukf.UnscentedParams = ukf.DEFAULT_PARAMS

    @property
    def sqrt_q(self) -> np.ndarray | None:
        """Square root of Q (isotropic), m; None without dynamic noise."""
        return None if self.q_std_m == 0 else self.q_std_m * np.eye(2)


@dataclass(frozen=True)
class ItdMeasurement:
    """A measurement of eq. (2): ``z = h(x) + v``, ``v ~ N(0, R)``.

    Attributes
    ----------
    z_s : float, s
        The ITD measured.
    h : callable
        ``h(x)``: positions (..., 2) m in the head frame → ITDs (...) s.
    r : float, s²
        R.
    """

    z_s: float
    h: Callable[[Any], Any]
    r: float

    @property
    def updates(self) -> bool:
        """A model measurement always updates the belief."""
        return True


@dataclass(frozen=True, eq=False)
class SquareRootUKF:
    """One Gaussian belief ``N(mean, S Sᵀ)`` carried by the square-root UKF (`ukf`).

    Attributes
    ----------
    mean : ndarray, shape (2,), m
        Head frame.
    sqrt_cov : ndarray, shape (2, 2), m
        Lower Cholesky factor of the covariance.
    settings : FilterSettings
    """

    mean: np.ndarray
    sqrt_cov: np.ndarray
    settings: FilterSettings = FilterSettings()

    @classmethod
    def from_gaussian(cls, mean, cov, settings: FilterSettings = FilterSettings()) -> SquareRootUKF:
        """The belief ``N(mean, cov)``: mean (2,) m, cov (2, 2) m², head frame."""
        cov = np.asarray(cov, dtype=float)
        return cls(np.asarray(mean, dtype=float), np.linalg.cholesky(cov), settings)

    @property
    def cov(self) -> np.ndarray:
        """``S Sᵀ``, shape (2, 2), m²."""
        return self.sqrt_cov @ self.sqrt_cov.T

    @property
    def entropy(self) -> float:
        """Eq. (4), nats."""
        return float(ukf.gaussian_entropy(self.cov))

    @property
    def mixture(self) -> None:
        """A single Gaussian: no mixture."""
        return None

    def gaussian(self) -> Gaussian:
        """The Gaussian the planner plans from: this one."""
        return Gaussian(self.mean, self.cov)

    def credible_level(self, point) -> float:
        """The mass of the smallest credible ellipse through ``point`` (2,) m, head frame."""
        return self.gaussian().credible_level(point)

    def predict(self, u: np.ndarray) -> SquareRootUKF:
        """Through the head's motion ``u`` (eq. (3)) with Q."""
        s = self.settings
        mean, sqrt_cov = ukf.predict(self.mean, self.sqrt_cov, u, s.sqrt_q, s.params)
        return replace(self, mean=mean, sqrt_cov=sqrt_cov)

    def update(self, measurement: ItdMeasurement) -> SquareRootUKF:
        """With an ITD of eq. (2)."""
        m = measurement
        mean, sqrt_cov, _ = ukf.update(
            self.mean, self.sqrt_cov, m.z_s, m.h, m.r, self.settings.params
        )
        return replace(self, mean=mean, sqrt_cov=sqrt_cov)


class _MixtureHandoff:
    """What a belief held as a Gaussian mixture gives: its hand-off, and its prediction.

    Needs the attributes ``mixture``, ``settings`` (`MixtureSettings`), ``q_std_m`` and
    ``handoff``.
    """

    @property
    def mean(self) -> np.ndarray:
        """The hand-off Gaussian's mean, shape (2,), m."""
        return self.gaussian().mean

    @property
    def cov(self) -> np.ndarray:
        """The hand-off Gaussian's covariance, shape (2, 2), m²."""
        return self.gaussian().cov

    @property
    def entropy(self) -> float:
        """Of the hand-off Gaussian, eq. (4), nats."""
        return float(ukf.gaussian_entropy(self.cov))

    def gaussian(self) -> Gaussian:
        """The hand-off (`gmukf.handoff`: the heaviest component, or the moment-matched whole)."""
        return Gaussian(*gmukf.handoff(self.mixture, self.handoff))

    def credible_level(self, point) -> float:
        """The mass of the hand-off's smallest credible ellipse through ``point`` (2,) m."""
        return self.gaussian().credible_level(point)

    def predict(self, u: np.ndarray):
        """Every component through the head's motion ``u`` (eq. (3)) with Q."""
        sqrt_q = None if self.q_std_m == 0 else self.q_std_m * np.eye(2)
        return replace(self, mixture=gmukf.predict(self.mixture, u, sqrt_q, self.settings.params))


@dataclass(frozen=True, eq=False)
class GaussianMixtureUKF(_MixtureHandoff):
    """A Gaussian mixture of srUKFs (`gmukf`): front/back hypotheses kept apart.

    Attributes
    ----------
    mixture : gmukf.Mixture
        Head frame.
    settings : MixtureSettings
        Pruning, merging, the cap on components, the sigma points.
    q_std_m : float, m
        Dynamic noise of eq. (1) per axis and step.
    handoff : {"max_weight", "moment_matched"}
        The Gaussian given to the planner (`gmukf.handoff`).
    """

    mixture: Mixture
    settings: MixtureSettings = MixtureSettings()
    q_std_m: float = 0.005
    handoff: str = "max_weight"

    @classmethod
    def from_gaussian(cls, mean, cov, **settings) -> GaussianMixtureUKF:
        """A one-component mixture ``N(mean, cov)`` (head frame), with the given settings."""
        return cls(gmukf.mixture_from_gaussian(mean, cov), **settings)

    def update(self, listening) -> GaussianMixtureUKF:
        """With the azimuth mixture of a window that heard the source (``listening.modes``)."""
        return replace(self, mixture=gmukf.update(self.mixture, listening.modes, self.settings))


@dataclass(frozen=True, eq=False)
class ListenPrior(_MixtureHandoff):
    """A head that knows nothing yet: the belief built from the first window that hears.

    Until then it is uniform in azimuth over ``range_m`` (`gmukf.unheard_mixture`); the first
    window that hears the source makes it a `GaussianMixtureUKF` from that window's azimuth
    modes, components along each mode over ``range_m`` (`gmukf.initial_mixture`). The loop lets
    it listen once before the first step (``listens_first``).

    Attributes
    ----------
    range_m : (float, float), m
    n_ranges : int
        Components per azimuth mode.
    settings, q_std_m, handoff
        As `GaussianMixtureUKF`, for the belief it becomes.
    mixture : gmukf.Mixture, optional
        The uniform stand-in (made from ``range_m`` when left out).
    """

    range_m: tuple[float, float] = (0.5, 5.0)
    n_ranges: int = 6
    settings: MixtureSettings = MixtureSettings()
    q_std_m: float = 0.005
    handoff: str = "max_weight"
    mixture: Mixture | None = field(default=None)

    listens_first = True

    def __post_init__(self):
        if self.mixture is None:
            unheard = gmukf.unheard_mixture(self.range_m, self.settings)
            object.__setattr__(self, "mixture", unheard)

    def update(self, listening) -> GaussianMixtureUKF:
        """The listen prior of the window's azimuth modes."""
        mixture = gmukf.initial_mixture(listening.modes, self.range_m, self.n_ranges, self.settings)
        return GaussianMixtureUKF(mixture, self.settings, self.q_std_m, self.handoff)
