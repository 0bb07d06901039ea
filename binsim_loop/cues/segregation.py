"""Several sources in one window: the time-frequency cells each dominates, localized apart.

The pseudo-likelihood of a window (`binsim_loop.cues.likelihood`) sums the HRTF criterion over
every frame and bin, so with two sources playing it peaks where the one that dominates most
cells is, a little pulled towards the other, and the other vanishes. Yet sources seldom
dominate the same cells: a voice's energy sits on its harmonics and comes and goes with its
syllables, so between its harmonics and in its pauses a steady noise dominates, and on its
harmonics the voice (W-disjoint orthogonality: Yilmaz & Rickard, IEEE Trans. Signal Processing
52(7), 2004; localization from the cells each source dominates: Roman, Wang & Brown, JASA
114(4), 2003; May, van de Par & Kohlrausch, IEEE Trans. ASLP 19(1), 2011).

In a room a cell also holds the reflections of every source, and those of a loud broadband
source fill the cells a quieter voice would dominate in free field; their votes scatter, or
gather on the louder source. The cells where one source's direct sound dominates are those the
two ears hear coherently (Faller & Merimaa, JASA 116(5), 2004), so only they vote.

`segregate`:

1. each cell's interaural coherence and cross-spectral statistics are averaged over its
   neighbourhood (`neighbourhood_statistics`, `NEIGHBOURHOOD` frames × bins), and the most
   coherent ``coherent_share`` of the cells kept (`coherent_cells`);
2. each kept cell votes, softly: one vote spread over the azimuths θ in proportion to
   ``exp(κ s(θ))``, with ``s(θ)`` its neighbourhood's share of the binaural spectrum along the
   interaural transfer vector of θ and κ = `VOTE_SHARPNESS` (`cell_votes`). A hard vote, all
   of it for the best azimuth, piles up at ±90° in a room: at the low end of the band, where
   the share changes little with azimuth, a cell whose interaural phase the reflections have
   made larger than a direct sound's at its frequency has its largest share at the most
   lateral direction, and those piles become false sources. A soft vote of such a cell
   spreads over the side it favours; that of a cell whose share peaks sharply stays at its
   peak;
3. the votes' histogram on the 1° grid is split into the basins of its peaks
   (`binsim_loop.cues.mixture.mixture_summary`, a component per basin that holds
   ``min_share`` of the votes, none split further), and the components grouped into cones of
   confusion (`cone_groups`: a direction and its front/back mirror ``π - θ`` are one
   source's, whose front and back the HRTF's spectral detail still tells apart);
4. every kept cell joins the group of the component nearest its best azimuth; a group with
   fewer than ``min_share`` of them is dropped (scattered votes of noise);
5. each group's pseudo-likelihood is that of its cells alone: the HRTF score of each cell's own
   statistics summed over them (each cell weighs as in a whole window, ``share / n_bins``, so a
   source heard in few cells is heard with the uncertainty of few cells) mixed with the
   ITD-only one, as `binsim_loop.cues.likelihood.hrtf_likelihood_of_spectra` does;
6. the window's modes are every group's (its mixture summary), weighted by its share of the
   kept cells; its pseudo-likelihood is the groups' mixture.

Examples
--------
Directions 30° and 150° are mirrors (one cone); -40° is another source's:

>>> import numpy as np
>>> from binsim_loop.cues.segregation import cone_groups
>>> cone_groups(np.deg2rad([30.0, 150.0, -40.0]), np.deg2rad(10.0)).tolist()
[0, 0, 2]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter

from binsim_loop.constants import TINY
from binsim_loop.cues.itd import phat_cross_spectra
from binsim_loop.cues.likelihood import hrtf_statistics, likelihood_from_log, temper_to_resolution
from binsim_loop.cues.listener import Listener
from binsim_loop.cues.mixture import AzimuthMixture, mixture_summary
from binsim_loop.cues.model import CueModel
from binsim_loop.geometry import wrap_angle

__all__ = [
    "ALWAYS_COHERENT",
    "DEFAULT_COHERENT_SHARE",
    "DEFAULT_MIN_SHARE",
    "DEFAULT_RESOLUTION_DEG",
    "VOTE_SHARPNESS",
    "SegregatingListener",
    "Segregation",
    "cell_votes",
    "coherent_cells",
    "cone_groups",
    "neighbourhood_statistics",
    "segregate",
]

#: Groups with fewer than this share of a window's cells are dropped.
DEFAULT_MIN_SHARE = 0.03
#: Components closer than this, or this close to each other's mirror, are one cone, deg.
DEFAULT_RESOLUTION_DEG = 10.0
#: Standard deviation of the smoothing of a histogram of hard votes, deg.
VOTE_SMOOTHING_DEG = 2.0
#: κ of the soft votes (`cell_votes`): a cell's vote at θ is ∝ ``exp(κ share(θ))``.
VOTE_SHARPNESS = 20.0

#: The most coherent share of a window's cells vote and are localized (`coherent_cells`).
DEFAULT_COHERENT_SHARE = 0.4
#: Cells at least this coherent are kept, whatever their share.
ALWAYS_COHERENT = 0.95
#: The neighbourhood a cell's coherence and vote are estimated over: frames and bins.
NEIGHBOURHOOD = (3, 7)


def neighbourhood_statistics(spectra: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each cell's interaural coherence and cross-spectral statistics, over its neighbourhood.

    The auto- and cross-spectra are averaged over `NEIGHBOURHOOD` (frames × bins, the window's
    edges repeated); the coherence is ``|<L R*>| / sqrt(<|L|²> <|R|²>)``, one for a single
    plane wave whose interaural transfer varies little over the neighbourhood, and smaller
    where reflections or another source add sound that the two ears hear differently.

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex

    Returns
    -------
    coherence : ndarray, shape (n_frames, n_bins)
        In [0, 1].
    stats : ndarray, shape (n_frames, 3, n_bins), complex
        ``(<|L|²>, <|R|²>, <L R*>) / (<|L|²> + <|R|²>)``, the layout of
        `binsim_loop.cues.likelihood.hrtf_statistics`.
    """
    left, right = spectra[:, 0, :], spectra[:, 1, :]

    def average(x):
        return uniform_filter(x, size=NEIGHBOURHOOD, mode="nearest")

    power_l = average(np.abs(left) ** 2)
    power_r = average(np.abs(right) ** 2)
    product = left * np.conj(right)
    cross = average(product.real) + 1j * average(product.imag)
    coherence = np.abs(cross) / np.sqrt(np.maximum(power_l * power_r, TINY))
    scale = 1.0 / np.maximum(power_l + power_r, TINY)
    stats = np.stack([power_l * scale, power_r * scale, cross * scale], axis=1)
    return np.minimum(coherence, 1.0), stats


def coherent_cells(coherence: np.ndarray, share: float = DEFAULT_COHERENT_SHARE) -> np.ndarray:
    """The cells that vote: the most coherent ``share`` of them, and every one above `ALWAYS_COHERENT`.

    The share, not a fixed threshold: a room lowers every cell's coherence, a free field with
    one source raises it, and the cells a source's direct sound dominates are the window's
    most coherent either way (Faller & Merimaa, JASA 116(5), 2004).

    Parameters
    ----------
    coherence : ndarray, shape (n_frames, n_bins)
    share : float
        In (0, 1].

    Returns
    -------
    ndarray, shape (n_frames, n_bins), bool
    """
    threshold = min(ALWAYS_COHERENT, float(np.quantile(coherence, 1.0 - share)))
    return coherence >= threshold


def cone_groups(means: np.ndarray, resolution: float) -> np.ndarray:
    """Group directions into cones of confusion: near each other, or near each other's mirror.

    Two directions are linked when they are closer than ``resolution`` on the circle, or one is
    that close to the other's front/back mirror ``π - θ``; groups are closed under the links
    (single linkage).

    Parameters
    ----------
    means : ndarray, shape (m,), rad
    resolution : float, rad

    Returns
    -------
    ndarray of int, shape (m,)
        Each direction's group: the smallest index in it.
    """
    mu = np.asarray(means, dtype=float).reshape(-1)
    near = np.abs(wrap_angle(mu[:, None] - mu[None, :])) < resolution
    mirror = np.abs(wrap_angle(np.pi - mu[:, None] - mu[None, :])) < resolution
    linked = near | mirror
    group = np.arange(len(mu))
    for _ in range(len(mu)):  # the smallest index spreads along the links
        group = np.min(np.where(linked, group[None, :], len(mu)), axis=1)
        group = np.minimum(group, group[group])
    return group


def cell_shares(stats: np.ndarray, model: CueModel) -> np.ndarray:
    """Each cell's share of its binaural spectrum along the transfer vector of every azimuth.

    Parameters
    ----------
    stats : ndarray, shape (n_frames, 3, n_bins), complex
        `binsim_loop.cues.likelihood.hrtf_statistics` of the frames.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_frames, n_bins, n_grid)
        In [0, 1].
    """
    share = np.einsum("fb,gb->fbg", stats[:, 0, :].real, model.hrtf_left_share)
    share += np.einsum("fb,gb->fbg", stats[:, 1, :].real, model.hrtf_right_share)
    share += 2 * np.einsum("fb,gb->fbg", stats[:, 2, :], model.hrtf_cross).real
    return share


def cell_votes(
    share: np.ndarray,
    grid: np.ndarray,
    voting: np.ndarray | None = None,
    sharpness: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Each cell's vote (its best azimuth) and the histogram of the voting cells' votes.

    Parameters
    ----------
    share : ndarray, shape (n_frames, n_bins, n_grid)
        `cell_shares`.
    grid : ndarray, shape (n_grid,), rad
    voting : ndarray, shape (n_frames, n_bins), bool, optional
        The cells whose votes are counted (default all).
    sharpness : float, optional
        κ of soft votes: each voting cell spreads one vote over the grid in proportion to
        ``exp(κ share(θ))``. None: each gives its one vote to its best azimuth, and the
        histogram is smoothed by `VOTE_SMOOTHING_DEG`.

    Returns
    -------
    votes : ndarray of int, shape (n_frames, n_bins)
        Grid index of each cell's largest share.
    histogram : ndarray, shape (n_grid,)
        The votes per azimuth, summing to one.
    """
    votes = np.argmax(share, axis=-1)
    if sharpness is not None:
        counted = share.reshape(-1, len(grid)) if voting is None else share[voting]
        relative = counted - counted.max(axis=-1, keepdims=True)
        histogram = likelihood_from_log(sharpness * relative).sum(axis=0)
        return votes, histogram / histogram.sum()
    counted = votes.reshape(-1) if voting is None else votes[voting]
    counts = np.bincount(counted, minlength=len(grid)).astype(float)
    step = 2 * np.pi / len(grid)
    offsets = wrap_angle(grid - grid[0])
    kernel = np.exp(-0.5 * (offsets / np.deg2rad(VOTE_SMOOTHING_DEG)) ** 2)
    smoothed = np.real(np.fft.ifft(np.fft.fft(counts) * np.fft.fft(kernel)))
    smoothed = np.maximum(smoothed, 0.0) + 1e-12 * step
    return votes, smoothed / smoothed.sum()


@dataclass(frozen=True)
class Segregation:
    """A window's cells, grouped by the source that dominates them.

    Attributes
    ----------
    modes : AzimuthMixture
        Every group's modes, weighted by the group's share of the kept cells.
    likelihood : ndarray, shape (n_grid,)
        The groups' pseudo-likelihoods mixed with those weights (sums to one).
    weights : ndarray, shape (n_groups,)
        Each group's share of the kept cells.
    likelihoods : ndarray, shape (n_groups, n_grid)
        Each group's own pseudo-likelihood (each sums to one).
    """

    modes: AzimuthMixture
    likelihood: np.ndarray
    weights: np.ndarray
    likelihoods: np.ndarray


def _group_likelihood(share, phat, cells, model, n_bins):
    """The pseudo-likelihood of a set of cells: HRTF score over them, mixed with ITD-only.

    ``share`` (n_frames, n_bins, n_grid) from `cell_shares`, ``phat`` (n_frames, n_bins) the
    PHAT cross-spectra, ``cells`` (n_frames, n_bins) bool; returns (n_grid,), summing to one.
    """
    step = 2 * np.pi / len(model.grid)
    score = np.einsum("fbg,fb->g", share, cells) / n_bins
    gcc = (np.where(cells, phat, 0).sum(axis=0) @ model.gcc_kernel).real
    p_share = likelihood_from_log(
        temper_to_resolution(model.hrtf_sharpness * score, step, model.min_sigma_rad)
    )
    p_gcc = likelihood_from_log(
        temper_to_resolution(model.gcc_sharpness * gcc, step, model.min_sigma_rad)
    )
    eps = model.itd_only_weight
    return (1 - eps) * p_share + eps * p_gcc


def segregate(
    spectra: np.ndarray,
    model: CueModel,
    min_share: float = DEFAULT_MIN_SHARE,
    resolution: float = float(np.deg2rad(DEFAULT_RESOLUTION_DEG)),
    coherent_share: float = DEFAULT_COHERENT_SHARE,
    vote_sharpness: float | None = VOTE_SHARPNESS,
) -> Segregation:
    """The pseudo-likelihood of each group of cells a source dominates (module docstring).

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
        The heard frames' band spectra (`binsim_loop.cues.itd.frame_spectra`), at least one.
    model : CueModel
    min_share : float
        Least share of the cells a group keeps.
    resolution : float, rad
        Of `cone_groups`.
    coherent_share : float
        Of `coherent_cells`: the share of the cells that vote and are localized.
    vote_sharpness : float or None
        Of `cell_votes`: κ of the soft votes; None: hard votes.

    Returns
    -------
    Segregation
    """
    if len(spectra) == 0:
        raise ValueError("the window is shorter than one frame")
    grid = model.grid
    n_bins = spectra.shape[-1]
    share = cell_shares(hrtf_statistics(spectra), model)
    # the coherent cells vote, each softly over the directions its neighbourhood's statistics favour
    coherence, neighbourhood = neighbourhood_statistics(spectra)
    selected = coherent_cells(coherence, coherent_share)
    votes, histogram = cell_votes(cell_shares(neighbourhood, model), grid, selected, vote_sharpness)
    # one component per basin of the votes holding min_share of them, none split: the spread
    # of one source's votes is no other source
    components = mixture_summary(grid, histogram, min_weight=min_share, tolerance=1.0)
    groups = cone_groups(components.means, resolution)
    # each cell joins the group of the component nearest its vote
    gap = np.abs(wrap_angle(grid[votes][..., None] - components.means))
    cell_group = groups[np.argmin(gap, axis=-1)]
    labels, counts = np.unique(cell_group[selected], return_counts=True)
    kept = labels[counts >= min_share * counts.sum()]
    if len(kept) == 0:
        kept = labels[np.argmax(counts)][None]
    phat = phat_cross_spectra(spectra)
    weights, likelihoods = [], []
    for label in kept:
        cells = (cell_group == label) & selected
        likelihoods.append(_group_likelihood(share, phat, cells, model, n_bins))
        weights.append(np.count_nonzero(cells))
    weights = np.asarray(weights, dtype=float) / np.sum(weights)
    likelihoods = np.asarray(likelihoods)
    parts = [mixture_summary(grid, p) for p in likelihoods]
    means = np.concatenate([m.means for m in parts])
    variances = np.concatenate([m.variances for m in parts])
    mode_weights = np.concatenate([w * m.weights for w, m in zip(weights, parts, strict=True)])
    order = np.argsort(mode_weights, kind="stable")[::-1]
    modes = AzimuthMixture(means[order], variances[order], mode_weights[order])
    return Segregation(modes, weights @ likelihoods, weights, likelihoods)


@dataclass(frozen=True, eq=False)
class SegregatingListener(Listener):
    """A `Listener` for several sources: each window's cells localized by source (`segregate`).

    Parameters
    ----------
    cues, extractor, min_heard_share, tail_gate_db
        As `Listener`; the segregation is the HRTF criterion's (``extractor = "hrtf"``).
    min_share : float
        Least share of a window's cells a source's group keeps.
    resolution : float, rad
        Directions this close, or this close to each other's mirror, are one source's.
    coherent_share : float
        The share of a window's cells, the most coherent, that vote and are localized.
    vote_sharpness : float or None
        κ of each cell's soft vote (`cell_votes`); None: each cell votes for its best azimuth.

    Examples
    --------
    >>> import numpy as np
    >>> from binsim_loop.audio.sofa_io import load_hrir_set
    >>> from binsim_loop.cues import calibrate
    >>> from binsim_loop.cues.segregation import SegregatingListener
    >>> from binsim_loop.scenario import shipped_hrir_path
    >>> listener = SegregatingListener(calibrate(load_hrir_set(shipped_hrir_path()), sharpness_snr_db=None))
    >>> silence = np.random.default_rng(0).standard_normal((2, 22050)) * 1e-3
    >>> listener(silence, 22050, noise_rms=1e-3).updates  # sensor noise alone
    False
    """

    min_share: float = DEFAULT_MIN_SHARE
    resolution: float = float(np.deg2rad(DEFAULT_RESOLUTION_DEG))
    coherent_share: float = DEFAULT_COHERENT_SHARE
    vote_sharpness: float | None = VOTE_SHARPNESS

    def __post_init__(self):
        super().__post_init__()
        if self.extractor != "hrtf":
            raise ValueError("a segregating listener reads the HRTF criterion: extractor 'hrtf'")
        if not 0.0 < self.coherent_share <= 1.0:
            raise ValueError(f"coherent_share must be in (0, 1], got {self.coherent_share}")
        if self.vote_sharpness is not None and not self.vote_sharpness > 0.0:
            raise ValueError(f"vote_sharpness must be positive or None, got {self.vote_sharpness}")

    def summary(self, spectra: np.ndarray) -> tuple[AzimuthMixture, np.ndarray]:
        """The heard frames' modes, source by source, and their pseudo-likelihood."""
        found = segregate(
            spectra, self.cues, self.min_share, self.resolution, self.coherent_share,
            self.vote_sharpness,
        )  # fmt: skip
        return found.modes, found.likelihood
