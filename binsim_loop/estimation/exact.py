"""Beliefs that keep all the information: the posterior on a grid, or as weighted particles.

The square-root UKF squeezes the posterior into a Gaussian (a few Gaussians in audio mode).
`GridBelief` and `ParticleBelief` keep it as it is, with the belief protocol of
`binsim_loop.estimation.beliefs` (``predict``, ``update``, ``gaussian``, ``mixture``, ``mean``,
``cov``, ``entropy``), so the loop runs them unchanged.

The source stands still in the world, so both hold the posterior in a fixed frame F_0 (the
head frame of the belief's start) and a `Frame`, the map from F_0 to the current head frame.
A prediction through the head's motion ``u`` (eq. (3)) only moves the frame; the dynamic noise
Q of eq. (1) is isotropic, so it is the same blur in every frame. An update multiplies by the
likelihood of what was heard at each point, taken to the current head frame:

- model mode (an `ItdMeasurement`): the Gaussian ITD likelihood of eq. (2);
- audio mode (a `Listening`): its azimuth pseudo-likelihood, interpolated at each point's
  azimuth, with no Gaussian fitted to it.

The hand-off to the planner (``gaussian``) and the ``mixture`` are the Gaussians moment-matched
to the front and the back halves of the head frame (``z > 0`` and ``z <= 0``, the two sides an
ITD cannot tell apart): the heavier half with ``handoff = "max_weight"``; with
``"moment_matched"`` the whole, as one Gaussian. ``entropy`` is the belief's own (the differential entropy of the gridded
density; a kernel estimate for the particles); the Gaussian with the whole covariance bounds it
from above.

Examples
--------
A grid belief and the srUKF fed the same ITDs:

>>> import numpy as np
>>> from binsim_loop.cues.itd_model import ItdModel
>>> from binsim_loop.estimation import GridBelief, ItdMeasurement
>>> model = ItdModel.woodworth(0.0875, 343.0)
>>> belief = GridBelief.from_gaussian([1.0, 1.0], [[0.2, 0.0], [0.0, 0.2]])
>>> before = belief.entropy
>>> belief = belief.predict(np.array([0.0, 0.0, 0.3]))
>>> belief = belief.update(ItdMeasurement(2e-4, model.of_position, (30e-6) ** 2))
>>> bool(belief.entropy < before)
True
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from scipy import ndimage

from binsim_loop.cues.itd_model import position_azimuth
from binsim_loop.estimation import gmukf, ukf
from binsim_loop.estimation.gmukf import Mixture
from binsim_loop.gaussian import Gaussian
from binsim_loop.geometry import rotation

__all__ = [
    "Frame",
    "GridBelief",
    "GridSettings",
    "ParticleBelief",
    "ParticleSettings",
    "belief_seed",
    "log_likelihood",
]

#: Child of ``SeedSequence(seed)`` that the particle belief draws from (children 0-3 are the
#: run's, `binsim_loop.simulation.scenes.run_generators`).
BELIEF_CHILD = 4

#: The smallest pseudo-likelihood taken (its log), so that no point is ruled out for ever.
LIKELIHOOD_FLOOR = 1e-300


def belief_seed(seed: int) -> np.random.SeedSequence:
    """The seed of a run's belief draws: child `BELIEF_CHILD` of ``SeedSequence(seed)``."""
    return np.random.SeedSequence(seed, spawn_key=(BELIEF_CHILD,))


@dataclass(frozen=True)
class Frame:
    """The map from the belief's frame F_0 to the current head frame: ``x = R x_0 + t``.

    Attributes
    ----------
    rot : ndarray, shape (2, 2)
        A rotation.
    shift : ndarray, shape (2,), m
    """

    rot: np.ndarray = field(default_factory=lambda: np.eye(2))
    shift: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def moved(self, u: np.ndarray) -> Frame:
        """The frame after the head's control ``u = (T_y, T_z, φ)``: ``x' = R(φ)ᵀ (x - T)``."""
        r = rotation(float(u[2])).T
        return Frame(r @ self.rot, r @ (self.shift - np.asarray(u[:2], dtype=float)))

    def to_head(self, points: np.ndarray) -> np.ndarray:
        """Points (..., 2) of F_0 in the head frame, m."""
        return points @ self.rot.T + self.shift

    def to_start(self, points: np.ndarray) -> np.ndarray:
        """Points (..., 2) of the head frame in F_0, m."""
        return (points - self.shift) @ self.rot


def log_likelihood(measurement, points: np.ndarray) -> np.ndarray:
    """The log-likelihood of what was heard, at head-frame points, up to a constant.

    Parameters
    ----------
    measurement : ItdMeasurement or Listening
        An ITD of eq. (2): ``-(z - h(x))² / 2R``; or a window heard (audio mode): the log of its
        azimuth pseudo-likelihood ``listening.likelihood`` on ``listening.azimuths``,
        interpolated linearly around the circle at each point's azimuth.
    points : ndarray, shape (..., 2), m
        Head frame.

    Returns
    -------
    ndarray, shape (...)
    """
    likelihood = getattr(measurement, "likelihood", None)
    if likelihood is None:
        residual = measurement.z_s - measurement.h(points)
        return -0.5 * residual**2 / measurement.r
    grid = getattr(measurement, "azimuths", None)
    if grid is None:
        raise ValueError("a listening window without its azimuth grid cannot update this belief")
    theta = position_azimuth(points)
    values = np.interp(theta, grid, likelihood, period=2 * np.pi)
    return np.log(np.maximum(values, LIKELIHOOD_FLOOR))


def _normalised_exp(log_w: np.ndarray) -> np.ndarray:
    """``exp(log_w)`` scaled to sum to one (the largest term is exp(0))."""
    w = np.exp(log_w - np.max(log_w))
    return w / w.sum()


#: Added to each half's covariance, so that a half of one particle still has a Gaussian, m².
HALF_COV_FLOOR_M2 = 1e-12


def _front_back(points: np.ndarray, weights: np.ndarray, cell_var: np.ndarray) -> Mixture:
    """The Gaussians moment-matched to the front (z > 0) and back halves of a weighted set.

    Parameters
    ----------
    points : ndarray, shape (n, 2), m
        Head frame.
    weights : ndarray, shape (n,)
        Sum to one.
    cell_var : ndarray, shape (2, 2), m²
        Covariance added to each half (a grid cell's own spread; zero for particles).

    Returns
    -------
    Mixture
        One component per half that holds weight, heaviest first.
    """
    front = points[:, 1] > 0
    parts = []
    for side in (front, ~front):
        w = weights[side]
        total = w.sum()
        if total <= 1e-12:
            continue
        mean, cov = _weighted_moments(points[side], w / total)
        parts.append((total, mean, cov + cell_var + HALF_COV_FLOOR_M2 * np.eye(2)))
    parts.sort(key=lambda p: -p[0])
    weights = np.array([p[0] for p in parts])
    return Mixture(
        weights / weights.sum(),
        np.array([p[1] for p in parts]),
        np.linalg.cholesky(np.array([p[2] for p in parts])),
    )


class _HalvesHandoff:
    """The protocol's Gaussians of a belief held in F_0 (needs ``_halves`` and ``handoff``)."""

    @property
    def mixture(self) -> Mixture:
        """The front and back halves as Gaussians (`_front_back`), head frame.

        With ``handoff = "moment_matched"``, one Gaussian: the whole posterior's (what a
        planner that plans on mixtures is then given, as from the srUKF).
        """
        if self.handoff == "moment_matched":
            return gmukf.mixture_from_gaussian(*gmukf.moment_match(self._halves))
        return self._halves

    def gaussian(self) -> Gaussian:
        """The hand-off: the heavier half (``max_weight``), or the whole (``moment_matched``)."""
        return Gaussian(*gmukf.handoff(self._halves, self.handoff))

    @property
    def mean(self) -> np.ndarray:
        """The whole posterior's mean, shape (2,), m, head frame."""
        return gmukf.moment_match(self._halves)[0]

    @property
    def cov(self) -> np.ndarray:
        """The whole posterior's covariance, shape (2, 2), m², head frame."""
        return gmukf.moment_match(self._halves)[1]

    @property
    def gaussian_entropy(self) -> float:
        """Entropy of the Gaussian with the whole covariance (eq. (4)): an upper bound, nats."""
        return float(ukf.gaussian_entropy(self.cov))


# -- the grid ------------------------------------------------------------------------------------

#: Cells this far below the heaviest hold, for a Gaussian, all but 1e-9 of the mass: the set a
#: layout covers is found without sorting when they hold ``1 - tail``.
KEPT_RELATIVE = 1e-11
#: How far the kept cells reach, in standard deviations of a Gaussian (``KEPT_RELATIVE``).
SPREAD_SIGMAS = 7.2
#: A new grid reaches this share of its half-sides beyond what it must hold, so that the next
#: few updates fit in it.
LAY_MARGIN = 0.15
#: Cells below this log-mass count as empty when a grid is laid again.
LOG_FLOOR = -700.0
#: The smallest half-side of a grid, m.
MIN_HALF_M = 1e-6


@dataclass(frozen=True)
class GridSettings:
    """How the grid is laid and follows the posterior.

    Attributes
    ----------
    points : int
        Grid points per axis (``points²`` in all).
    tail : float
        The grid is laid over the smallest set of cells holding ``1 - tail`` of the mass.
    shrink : float
        It is laid again when that set's box (on the posterior's principal axes) covers less
        than this share of the grid's area, or when the set touches the grid's edge.
    passes : int
        At most this many layouts per update: when an update calls for a new layout, the prior
        is taken to it and the likelihood evaluated again there, so that a sharp likelihood is
        sampled at the new grid's resolution.
    """

    points: int = 101
    tail: float = 1e-7
    shrink: float = 0.3
    passes: int = 4

    def __post_init__(self):
        if self.points < 8:
            raise ValueError(f"a grid needs at least 8 points per axis, not {self.points}")


@dataclass(frozen=True, eq=False)
class _Layout:
    """A grid in F_0: ``center + axes @ (a_i, b_j)``, ``a_i, b_j`` spaced over ``±half``."""

    center: np.ndarray  # (2,), m
    axes: np.ndarray  # (2, 2): columns are the grid's directions
    half: np.ndarray  # (2,), m
    n: int

    @property
    def spacing(self) -> np.ndarray:
        """Cell sides, shape (2,), m."""
        return 2 * self.half / (self.n - 1)

    @property
    def cell_area(self) -> float:
        """m²."""
        return float(np.prod(self.spacing))

    @cached_property
    def ticks(self) -> tuple[np.ndarray, np.ndarray]:
        """``a_i`` and ``b_j``, each shape (n,), m."""
        return tuple(np.linspace(-h, h, self.n) for h in self.half)

    def points(self) -> np.ndarray:
        """The cell centres, shape (n, n, 2), m, F_0 (``[i, j]``: a_i, b_j)."""
        a, b = self.ticks
        return self.center + a[:, None, None] * self.axes[:, 0] + b[None, :, None] * self.axes[:, 1]

    @cached_property
    def flat_points(self) -> np.ndarray:
        """`points` as shape (n², 2)."""
        return self.points().reshape(-1, 2)

    def moments(self, mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean (2,) m and covariance (2, 2) m² in F_0 of cell masses (n, n) on this grid.

        The density is constant over each cell, so each cell adds its own spread (side²/12).
        """
        a, b = self.ticks
        pa, pb = mass.sum(axis=1), mass.sum(axis=0)
        ma, mb = pa @ a, pb @ b
        cab = a @ mass @ b - ma * mb
        local = np.array([[pa @ a**2 - ma**2, cab], [cab, pb @ b**2 - mb**2]])
        local += np.diag(self.spacing**2 / 12)
        return self.center + self.axes @ np.array([ma, mb]), self.axes @ local @ self.axes.T

    def indices(self, points: np.ndarray) -> np.ndarray:
        """Fractional grid indices (2, ...) of points (..., 2) of F_0."""
        local = (points - self.center) @ self.axes
        return np.moveaxis((local + self.half) / self.spacing, -1, 0)


def _blur(mass: np.ndarray, sigma_cells: np.ndarray) -> np.ndarray:
    """Mass convolved with a Gaussian of ``sigma_cells`` (per axis), mass off the edges lost.

    Below one cell a three-tap kernel ``[s²/2, 1 - s², s²/2]`` adds exactly the variance s²
    (a sampled Gaussian that narrow adds less); from one cell up, a sampled Gaussian.
    """
    for axis, s in enumerate(sigma_cells):
        if s <= 0:
            continue
        if s < 1:
            kernel = np.array([s * s / 2, 1 - s * s, s * s / 2])
            mass = ndimage.convolve1d(mass, kernel, axis=axis, mode="constant")
        else:
            mass = ndimage.gaussian_filter1d(mass, s, axis=axis, mode="constant", truncate=5.0)
    return mass


@dataclass(frozen=True, eq=False)
class GridBelief(_HalvesHandoff):
    """The posterior on a grid over the plane, in F_0, laid again as it shrinks.

    Attributes
    ----------
    layout : _Layout
        Where the grid lies in F_0.
    mass : ndarray, shape (n, n)
        Probability of each cell (sums to one); the density is ``mass / cell_area``.
    frame : Frame
        F_0 → the current head frame.
    q_std_m : float, m
        Dynamic noise of eq. (1) per axis and step.
    handoff : {"max_weight", "moment_matched"}
    settings : GridSettings
    listens_first : bool
        A listen prior: the loop lets it listen before the first step.
    """

    layout: _Layout
    mass: np.ndarray
    frame: Frame = field(default_factory=Frame)
    q_std_m: float = 0.005
    handoff: str = "max_weight"
    settings: GridSettings = GridSettings()
    listens_first: bool = False

    kind = "grid"

    # -- construction ----------------------------------------------------------------------------
    @classmethod
    def from_gaussian(cls, mean, cov, **options) -> GridBelief:
        """The prior ``N(mean, cov)`` (head frame = F_0), gridded over ±8σ of its axes."""
        mean = np.asarray(mean, dtype=float)
        cov = np.asarray(cov, dtype=float)
        settings = options.get("settings", GridSettings())
        var, axes = np.linalg.eigh(cov)
        layout = _Layout(mean, axes, 8.0 * np.sqrt(var), settings.points)
        local = (layout.points() - mean) @ axes
        log_density = -0.5 * np.sum(local**2 / var, axis=-1)
        return cls(layout, _normalised_exp(log_density), **options)

    @classmethod
    def listen_prior(cls, range_m=(0.5, 5.0), **options) -> GridBelief:
        """A head that knows nothing yet: uniform in azimuth and in range over ``range_m``.

        The density is ``1 / r`` between the two ranges (uniform in ``(θ, r)``), as the
        Gaussian mixture's stand-in (`gmukf.unheard_mixture`); it listens first.
        """
        settings = options.get("settings", GridSettings())
        r0, r1 = (float(r) for r in range_m)
        layout = _Layout(np.zeros(2), np.eye(2), np.full(2, r1), settings.points)
        r = np.hypot(*np.moveaxis(layout.points(), -1, 0))
        inside = (r >= r0) & (r <= r1)
        mass = np.where(inside, 1.0 / np.maximum(r, 1e-12), 0.0)
        return cls(layout, mass / mass.sum(), listens_first=True, **options)

    # -- what it holds ---------------------------------------------------------------------------
    @cached_property
    def _halves(self) -> Mixture:
        rot = self.frame.rot @ self.layout.axes
        cell_var = rot @ np.diag(self.layout.spacing**2 / 12) @ rot.T  # each cell's own spread
        return _front_back(self.frame.to_head(self.layout.flat_points), self.mass.ravel(), cell_var)

    @cached_property
    def _log_mass(self) -> np.ndarray:
        """``log mass``, shape (n, n), floored at `LOG_FLOOR` (empty cells)."""
        with np.errstate(divide="ignore"):
            return np.maximum(np.log(self.mass), LOG_FLOOR)

    @cached_property
    def entropy(self) -> float:
        """Differential entropy of the piecewise-constant density, nats."""
        m = self.mass[self.mass > 0]
        return float(-np.sum(m * np.log(m)) + np.log(self.layout.cell_area))

    def credible_level(self, point) -> float:
        """The mass of the highest-density region whose edge passes through ``point`` (2,) m.

        The cells denser than the density there (its log interpolated between cell centres,
        as `_laid`). A cell that the region's edge crosses counts in part: ``½ + (l - l*) / w``
        clipped to [0, 1], with ``w`` its log-density's range over the cell (the sum of the
        slopes to its neighbours along both axes). 1 off the grid.
        """
        start = self.frame.to_start(np.asarray(point, dtype=float))
        log_mass = self._log_mass
        coords = self.layout.indices(start)[:, None]
        log_at = ndimage.map_coordinates(log_mass, coords, order=1, mode="constant", cval=-np.inf)
        if not log_at[0] > LOG_FLOOR:
            return 1.0
        slope_a, slope_b = np.gradient(log_mass)
        across = np.abs(slope_a) + np.abs(slope_b) + 1e-300  # its range over one cell
        share = np.clip(0.5 + (log_mass - log_at[0]) / across, 0.0, 1.0)
        return min(float(np.sum(self.mass * share)), 1.0)

    # -- the protocol ----------------------------------------------------------------------------
    def predict(self, u: np.ndarray) -> GridBelief:
        """Through the head's motion ``u`` (eq. (3)), then the blur of Q.

        The grid is first laid again if the blurred density would spill over its edge: the
        kept cells, widened by `SPREAD_SIGMAS` times what the blur adds to the narrowest
        standard deviation.
        """
        moved = replace(self, frame=self.frame.moved(np.asarray(u, dtype=float)))
        if self.q_std_m == 0:
            return moved
        sigma = np.sqrt(np.linalg.eigvalsh(self.layout.moments(self.mass)[1])[0])
        grows = np.sqrt(sigma**2 + self.q_std_m**2) - sigma  # the narrowest axis grows most
        layout = moved._layout_for(SPREAD_SIGMAS * grows)
        if layout is not None:
            moved = moved._laid(layout)
        mass = _blur(moved.mass, self.q_std_m / moved.layout.spacing)
        return replace(moved, mass=mass / mass.sum())

    def update(self, measurement) -> GridBelief:
        """Bayes' rule with what was heard, at every cell (`log_likelihood`)."""
        prior = replace(self, listens_first=False)
        posterior = prior._posterior(measurement)
        for _ in range(self.settings.passes - 1):
            layout = posterior._layout_for()
            if layout is None:
                return posterior
            prior = prior._laid(layout)
            posterior = prior._posterior(measurement)
        layout = posterior._layout_for()
        return posterior if layout is None else posterior._laid(layout)

    # -- numerics --------------------------------------------------------------------------------
    def _posterior(self, measurement) -> GridBelief:
        log_l = log_likelihood(measurement, self.frame.to_head(self.layout.flat_points))
        with np.errstate(divide="ignore"):
            log_post = np.log(self.mass.ravel()) + log_l
        return replace(self, mass=_normalised_exp(log_post).reshape(self.mass.shape))

    def _layout_for(self, spread: float = 0.0) -> _Layout | None:
        """The grid this density calls for (see `GridSettings`), or None: it stays.

        Parameters
        ----------
        spread : float, m
            How far beyond the kept cells the density will reach (a prediction's blur).
        """
        s, lay = self.settings, self.layout
        flat = self.mass.ravel()
        kept = np.flatnonzero(flat >= flat.max() * KEPT_RELATIVE)
        if 1 - flat[kept].sum() > s.tail:  # a heavy tail: the smallest set holding 1 - tail
            candidates = np.flatnonzero(flat > 0)
            order = candidates[np.argsort(flat[candidates])[::-1]]
            kept = order[: int(np.searchsorted(np.cumsum(flat[order]), 1 - s.tail)) + 1]
        mean, cov = lay.moments(self.mass)
        axes = np.linalg.eigh(cov)[1]
        local = (lay.flat_points[kept] - mean) @ axes
        pad = np.max(lay.spacing) + spread  # the kept cells' own half-widths, and more
        lo, hi = local.min(axis=0) - pad, local.max(axis=0) + pad
        half = np.maximum((hi - lo) / 2, MIN_HALF_M)
        center = mean + axes @ ((lo + hi) / 2)
        corners = center + (np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]]) * half) @ axes.T
        inside = np.all(np.abs((corners - lay.center) @ lay.axes) <= lay.half)
        if inside and np.prod(half) >= s.shrink * np.prod(lay.half):
            return None
        return _Layout(center, axes, (1 + LAY_MARGIN) * half, lay.n)

    def _laid(self, layout: _Layout) -> GridBelief:
        """The density taken to another grid, renormalised.

        Its log is interpolated linearly (exact for a Gaussian's quadratic along each axis up to
        the cell's curvature, where interpolating the density itself would widen it); off the
        old grid the density is zero.
        """
        coords = self.layout.indices(layout.points())
        log_mass = self._log_mass
        log_at = ndimage.map_coordinates(log_mass, coords, order=1, mode="constant", cval=-np.inf)
        mass = np.where(log_at > LOG_FLOOR, np.exp(log_at - np.max(log_at)), 0.0)
        total = mass.sum()
        if not total > 0:  # nothing landed on the new grid: keep the old one
            return self
        return replace(self, layout=layout, mass=mass / total)


# -- the particles -------------------------------------------------------------------------------


@dataclass(frozen=True)
class ParticleSettings:
    """SIR's particle count, its resampling threshold and the entropy estimate's grid.

    Attributes
    ----------
    particles : int
    resample_below : float
        Resample (systematic) when the effective sample size falls below this share of the
        particles; then each particle is jittered by the regularising kernel.
    entropy_bins : int
        Bins per axis of the binned kernel estimate the entropy is computed from.
    """

    particles: int = 4000
    resample_below: float = 0.5
    entropy_bins: int = 128

    def __post_init__(self):
        if self.particles < 10:
            raise ValueError(f"a particle belief needs at least 10 particles, not {self.particles}")
        if not 0 < self.resample_below <= 1:
            raise ValueError(f"resample_below must be in (0, 1], not {self.resample_below}")


#: The kernel of a particle belief's credible levels, in units of its entropy's bandwidth.
LEVEL_WIDEN = 2.0
#: Truncation of the entropy estimate's binned kernel, in standard deviations.
KDE_TRUNCATE = 5.0


def _kernel_taps(sigma: float) -> tuple[float, float]:
    """Taps 0 and 1 of `scipy.ndimage.gaussian_filter1d`'s normalised kernel at ``sigma``."""
    radius = int(KDE_TRUNCATE * sigma + 0.5)
    k = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    k /= k.sum()
    return float(k[radius]), float(k[radius + 1]) if radius >= 1 else 0.0


def _weighted_moments(points: np.ndarray, weights: np.ndarray):
    mean = weights @ points
    dev = points - mean
    return mean, (dev * weights[:, None]).T @ dev


def _bandwidth(n_eff: float) -> float:
    """Silverman's factor for a 2-D Gaussian kernel: ``(4 / ((d + 2) n))^(1 / (d + 4))``."""
    return float((4.0 / (4.0 * max(n_eff, 1.0))) ** (1.0 / 6.0))


@dataclass(frozen=True, eq=False)
class ParticleBelief(_HalvesHandoff):
    """Weighted particles in F_0, carried by SIR with systematic resampling.

    After resampling each particle is jittered by a kernel shrunk toward the mean
    (Liu & West): ``x ← a x + (1 - a) x̄ + h L ε`` with ``a = √(1 - h²)``, ``L Lᵀ`` the
    particles' covariance and ``h`` Silverman's factor, which keeps their mean and covariance.

    Attributes
    ----------
    points : ndarray, shape (n, 2), m, F_0
    weights : ndarray, shape (n,)
        Sum to one.
    seed : numpy.random.SeedSequence
        Of every draw (`belief_seed`); draw ``k`` uses its child ``k``.
    draws : int
        Draws made so far.
    frame, q_std_m, handoff, listens_first
        As `GridBelief`.
    settings : ParticleSettings
    """

    points: np.ndarray
    weights: np.ndarray
    seed: np.random.SeedSequence
    draws: int = 0
    frame: Frame = field(default_factory=Frame)
    q_std_m: float = 0.005
    handoff: str = "max_weight"
    settings: ParticleSettings = ParticleSettings()
    listens_first: bool = False

    kind = "particle"

    # -- construction ----------------------------------------------------------------------------
    @classmethod
    def from_gaussian(cls, mean, cov, seed, **options) -> ParticleBelief:
        """Particles drawn from ``N(mean, cov)`` (head frame = F_0), equally weighted."""
        settings = options.get("settings", ParticleSettings())
        seed = _as_seed(seed)
        rng = np.random.default_rng(_child(seed, 0))
        n = settings.particles
        points = rng.multivariate_normal(np.asarray(mean, float), np.asarray(cov, float), n)
        return cls(points, np.full(n, 1.0 / n), seed, 1, **options)

    @classmethod
    def listen_prior(cls, seed, range_m=(0.5, 5.0), **options) -> ParticleBelief:
        """Uniform in azimuth and in range over ``range_m`` (as `GridBelief.listen_prior`)."""
        settings = options.get("settings", ParticleSettings())
        seed = _as_seed(seed)
        rng = np.random.default_rng(_child(seed, 0))
        n = settings.particles
        theta = rng.uniform(-np.pi, np.pi, n)
        r = rng.uniform(*range_m, n)
        points = np.column_stack([-r * np.sin(theta), r * np.cos(theta)])  # θ = -atan2(y, z)
        return cls(points, np.full(n, 1.0 / n), seed, 1, listens_first=True, **options)

    # -- what it holds ---------------------------------------------------------------------------
    @cached_property
    def _halves(self) -> Mixture:
        return _front_back(self.frame.to_head(self.points), self.weights, np.zeros((2, 2)))

    @property
    def effective_size(self) -> float:
        """``1 / Σ w²``."""
        return float(1.0 / np.sum(self.weights**2))

    @cached_property
    def entropy(self) -> float:
        """Leave-one-out cross-entropy of the particles' kernel density estimate, nats.

        ``-Σ w_i log p̂_{-i}(x_i)``, with ``p̂`` the weighted Gaussian kernel estimate at
        Silverman's bandwidth on the particles' covariance, binned (linear binning on
        ``entropy_bins²`` cells) and without particle i's own kernel (`_kernel_density`).
        """
        density, _ = self._kernel_density(1.0)
        return float(-self.weights @ np.log(density))

    def credible_level(self, point) -> float:
        """The weight of the particles denser than ``point`` (2,) m, head frame.

        Densities of the kernel estimate (`_kernel_density`) at `LEVEL_WIDEN` times the
        entropy's bandwidth: the density at one point is noisier than the entropy, an average
        over all particles, and for a Gaussian the wider kernel keeps the order of the
        densities. The highest-density region whose edge passes through the point.
        """
        density, at = self._kernel_density(LEVEL_WIDEN)
        denser = density > at(self.frame.to_start(np.asarray(point, dtype=float)))
        return min(float(self.weights[denser].sum()), 1.0)

    @cached_property
    def _densities(self) -> dict:
        """`_kernel_density` by ``widen``, kept as long as the belief (not beyond)."""
        return {}

    def _kernel_density(self, widen: float):
        """The leave-one-out kernel density at each particle (n,) m⁻², and ``at(x)`` at a point.

        The kernel is Silverman's times ``widen``.

        Particles whitened by their covariance (factor L), their weights spread bilinearly on a
        grid, smoothed by the kernel; read back bilinearly, less each particle's own share.
        """
        if widen not in self._densities:
            self._densities[widen] = self._estimate_density(widen)
        return self._densities[widen]

    def _estimate_density(self, widen: float):
        """`_kernel_density`, computed."""
        mean, cov = _weighted_moments(self.points, self.weights)
        chol = np.linalg.cholesky(cov + 1e-18 * np.eye(2))
        z = np.linalg.solve(chol, (self.points - mean).T).T  # whitened
        h = widen * _bandwidth(self.effective_size)
        bins = self.settings.entropy_bins
        lo = z.min(axis=0) - 4 * h
        step = (z.max(axis=0) + 4 * h - lo) / (bins - 1)
        grid = np.zeros((bins, bins))
        f = (z - lo) / step
        i0 = np.clip(np.floor(f).astype(int), 0, bins - 2)
        t = f - i0
        for di in (0, 1):
            for dj in (0, 1):
                share = (t[:, 0] if di else 1 - t[:, 0]) * (t[:, 1] if dj else 1 - t[:, 1])
                np.add.at(grid, (i0[:, 0] + di, i0[:, 1] + dj), self.weights * share)
        sigma = h / step  # cells, per axis
        density = ndimage.gaussian_filter(grid, sigma, mode="constant", truncate=KDE_TRUNCATE)
        at = ndimage.map_coordinates(density, f.T, order=1, mode="nearest")
        # particle i's own share of `at`: its bilinear shares, smoothed, read back bilinearly
        own = self.weights.copy()
        for axis in (0, 1):
            g0, g1 = _kernel_taps(sigma[axis])
            ta = t[:, axis]
            own *= ((1 - ta) ** 2 + ta**2) * g0 + 2 * ta * (1 - ta) * g1
        scale = np.prod(step) * np.linalg.det(chol)  # per whitened cell → per m²
        loo = np.maximum(at - own, 1e-300) / np.maximum(1 - self.weights, 1e-12) / scale

        def at_point(x: np.ndarray) -> float:
            g = ((np.linalg.solve(chol, x - mean) - lo) / step)[:, None]
            return float(ndimage.map_coordinates(density, g, order=1, cval=0.0)[0]) / scale

        return loo, at_point

    # -- the protocol ----------------------------------------------------------------------------
    def predict(self, u: np.ndarray) -> ParticleBelief:
        """Through the head's motion ``u`` (eq. (3)); each particle then drawn with Q."""
        moved = replace(self, frame=self.frame.moved(np.asarray(u, dtype=float)))
        if self.q_std_m == 0:
            return moved
        rng = np.random.default_rng(_child(self.seed, self.draws))
        noise = self.q_std_m * rng.standard_normal(self.points.shape)
        return replace(moved, points=self.points + noise, draws=self.draws + 1)

    def update(self, measurement) -> ParticleBelief:
        """Reweight by what was heard (`log_likelihood`); resample when the weights degenerate."""
        log_l = log_likelihood(measurement, self.frame.to_head(self.points))
        weights = _normalised_exp(np.log(np.maximum(self.weights, 1e-300)) + log_l)
        updated = replace(self, weights=weights, listens_first=False)
        n = len(weights)
        if updated.effective_size >= self.settings.resample_below * n:
            return updated
        rng = np.random.default_rng(_child(self.seed, self.draws))
        mean, cov = _weighted_moments(self.points, weights)
        positions = (rng.random() + np.arange(n)) / n
        chosen = np.minimum(np.searchsorted(np.cumsum(weights), positions), n - 1)
        h = _bandwidth(n)
        a = np.sqrt(1 - h * h)
        chol = np.linalg.cholesky(cov + 1e-18 * np.eye(2))
        jitter = h * rng.standard_normal((n, 2)) @ chol.T
        points = a * self.points[chosen] + (1 - a) * mean + jitter
        return replace(updated, points=points, weights=np.full(n, 1.0 / n), draws=self.draws + 1)


def _as_seed(seed) -> np.random.SeedSequence:
    return seed if isinstance(seed, np.random.SeedSequence) else belief_seed(int(seed))


def _child(seed: np.random.SeedSequence, k: int) -> np.random.SeedSequence:
    """Child ``k`` of ``seed``, made without spawning (so the belief stays immutable)."""
    return np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, k))
