"""A bank of beliefs, one per believed source, as one belief object.

`SourceBank` follows the belief protocol of `binsim_loop.estimation.beliefs` (``predict``,
``update``, ``gaussian``, ``mixture``, ``mean``, ``cov``, ``entropy``), so the loop runs it as
it runs one belief; each believed source is a `Track`: a `GaussianMixtureUKF` (its front/back
hypotheses kept apart) with a probability of existence.

**Update.** A window's azimuth modes are grouped into detections and associated with the
tracks by JIPDA (`binsim_loop.estimation.association`). Track t's state becomes the mixture of
its belief updated with each detection d, weighted ``β_td / r'_t``, and of its belief left as
predicted (missed), weighted by the rest (the PDA of Bar-Shalom & Tse, Automatica 11, 1975,
over Gaussian-mixture beliefs; the single-source Gaussian-sum update of
`binsim_loop.estimation.gmukf.update` is its case of one track that always takes the window).
Its existence becomes JIPDA's ``r'_t``.

**Birth.** The association holds one more, *unheard* track: uniform in azimuth (the likelihood
of any detection is ``1/2π``), with the existence of a new source: ``birth_existence`` when the
number of sources is estimated, 1 while there are fewer tracks than a known ``count``. The
detection it takes most probably starts a new track from its modes (components along each over
the prior's ranges, `gmukf.initial_mixture`), whose existence is that probability, when it
reaches ``death_existence`` and the tracks already there explain the detection with less than
`UNEXPLAINED` probability (else its share is a duplicate of theirs).

**Death and merging.** A track whose existence falls below ``death_existence`` is dropped
(with a known count its place is free again for a birth). Two tracks whose hand-off Gaussians
lie within ``merge_distance`` (Mahalanobis, under the sum of their covariances) follow one
source: the less likely one is dropped (track coalescence, Blackman & Popoli, *Design and
Analysis of Modern Tracking Systems*, Artech House 1999, ch. 9).

**The sources believed.** With a known count, every track; estimated, the tracks whose
existence reaches ``confirm_existence``.

Examples
--------
Two sources heard in turn, at 30° to the left and 40° to the right:

>>> import numpy as np
>>> from binsim_loop.cues import AzimuthMixture
>>> from binsim_loop.cues.presence import Listening
>>> from binsim_loop.estimation.bank import BankSettings, SourceBank
>>> def window(theta_deg):  # a window that heard one source, its mirror mode light
...     theta = np.deg2rad(theta_deg)
...     mirror = np.sign(theta) * np.pi - theta
...     modes = AzimuthMixture(np.array([theta, mirror]), np.full(2, 1e-4), np.array([0.95, 0.05]))
...     return Listening(np.ones(25, bool), np.arange(25) * 0.02, modes)
>>> bank = SourceBank(settings=BankSettings(count=2))
>>> for theta in (-30.0, 40.0, -30.0, 40.0):
...     bank = bank.predict(np.zeros(3)).update(window(theta))
>>> len(bank.tracks)
2
>>> [round(float(np.rad2deg(t.azimuth))) for t in bank.tracks]
[-30, 40]
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.special import logsumexp

from binsim_loop.cues import AzimuthMixture
from binsim_loop.cues.itd_model import position_azimuth
from binsim_loop.estimation import gmukf, ukf
from binsim_loop.estimation.association import DetectionModel, associate, group_detections
from binsim_loop.estimation.beliefs import GaussianMixtureUKF, ListenPrior
from binsim_loop.estimation.gmukf import Mixture
from binsim_loop.gaussian import Gaussian

__all__ = ["BankSettings", "SourceBank", "Track"]

#: Association probabilities below this leave a track's state alone (their update is not made).
NEGLIGIBLE = 1e-6
#: A detection gives birth only when the tracks there already explain it with less than this
#: probability: the unheard track's share of a detection a track explains is no new source.
UNEXPLAINED = 0.5


@dataclass(frozen=True)
class BankSettings:
    """How a bank associates, gives birth to, confirms, merges and drops its tracks.

    Attributes
    ----------
    count : int or None
        The number of sources when known; None: estimated.
    detection : DetectionModel
        Detection probabilities (plain and masked) and the clutter rate.
    birth_existence : float
        Estimated count: the existence of a source not heard yet.
    survival : float
        Probability that a source is still there one step later.
    confirm_existence : float
        Estimated count: a track counts as a source from this existence on.
    death_existence : float
        A track below this existence is dropped (and no birth less likely than this is made).
    resolution : float, rad
        Modes closer than this, or this close to each other's mirror, are one detection.
    min_detection_weight : float
        Detections lighter than this share of their window are left out (scattered votes of
        noise).
    merge_distance : float
        Tracks closer than this Mahalanobis distance follow one source.
    plan_weights : {"area", "existence", "equal"}
        The planner's weight of each track: its existence times the area of its uncertainty
        (``exp H``), its existence, or 1 for every track believed (`SourceBank.to_plan`).
    max_tracks : int
        At most this many tracks.
    """

    count: int | None = None
    detection: DetectionModel = DetectionModel()
    birth_existence: float = 0.1
    survival: float = 0.999
    confirm_existence: float = 0.5
    death_existence: float = 0.02
    resolution: float = float(np.deg2rad(10.0))
    min_detection_weight: float = 0.03
    merge_distance: float = 2.0
    plan_weights: str = "area"
    max_tracks: int = 8

    def __post_init__(self):
        if self.plan_weights not in ("existence", "area", "equal"):
            raise ValueError(
                f"plan_weights must be 'existence', 'area' or 'equal', not {self.plan_weights!r}"
            )


@dataclass(frozen=True, eq=False)
class Track:
    """One believed source.

    Attributes
    ----------
    label : int
        Its number in the order of births, from 1.
    belief : GaussianMixtureUKF
        Head frame.
    existence : float
        Probability that it follows a source (JIPDA's ``r``).
    detections : int
        Windows it took a detection in with probability at least one half.
    """

    label: int
    belief: GaussianMixtureUKF
    existence: float
    detections: int = 0

    @property
    def azimuth(self) -> float:
        """Azimuth θ of its hand-off mean, rad (head frame)."""
        return float(position_azimuth(self.belief.gaussian().mean))


@dataclass(frozen=True, eq=False)
class SourceBank:
    """Several beliefs, one per believed source, associated with what each window heard.

    Attributes
    ----------
    tracks : tuple of Track
        The believed sources so far, in the order of their births.
    unheard : ListenPrior
        What a source not heard yet is believed to be: its ranges, components per azimuth mode
        and the settings of the `GaussianMixtureUKF` a birth becomes.
    settings : BankSettings
    next_label : int
        The label of the next birth.
    """

    tracks: tuple[Track, ...] = ()
    unheard: ListenPrior = field(default_factory=ListenPrior)
    settings: BankSettings = BankSettings()
    next_label: int = 1

    listens_first = True

    # -- the belief protocol ------------------------------------------------------------------
    @property
    def primary(self) -> GaussianMixtureUKF | ListenPrior:
        """The belief of the most likely track (the earliest born of equals), else `unheard`."""
        if not self.tracks:
            return self.unheard
        best = max(self.tracks, key=lambda t: (t.existence, -t.label))
        return best.belief

    def gaussian(self) -> Gaussian:
        """The hand-off Gaussian of `primary`."""
        return self.primary.gaussian()

    @property
    def mixture(self) -> Mixture:
        """The mixture of `primary`."""
        return self.primary.mixture

    @property
    def mean(self) -> np.ndarray:
        """`primary`'s hand-off mean, shape (2,), m."""
        return self.gaussian().mean

    @property
    def cov(self) -> np.ndarray:
        """`primary`'s hand-off covariance, shape (2, 2), m²."""
        return self.gaussian().cov

    @property
    def entropy(self) -> float:
        """`primary`'s hand-off entropy, nats."""
        return float(ukf.gaussian_entropy(self.cov))

    def predict(self, u: np.ndarray) -> SourceBank:
        """Every track (and the unheard belief) through the head's motion ``u``, eq. (3)."""
        survival = self.settings.survival
        tracks = tuple(
            replace(t, belief=t.belief.predict(u), existence=t.existence * survival)
            for t in self.tracks
        )
        return replace(self, tracks=tracks, unheard=self.unheard.predict(u))

    def update(self, listening) -> SourceBank:
        """Associate the window's modes with the tracks, update them, give birth, drop, merge.

        Parameters
        ----------
        listening : binsim_loop.cues.presence.Listening
            A window that heard something (``listening.modes``).

        Returns
        -------
        SourceBank
        """
        s = self.settings
        modes = listening.modes
        detections = group_detections(modes, s.resolution)
        detections = tuple(d for d in detections if d.weight >= s.min_detection_weight)
        updates = [_mode_updates(t.belief, modes) for t in self.tracks]
        log_ell = np.array([[_log_likelihood(u, d) for d in detections] for u in updates])
        log_ell = log_ell.reshape(len(self.tracks), len(detections))
        existence = [t.existence for t in self.tracks]
        room = s.max_tracks if s.count is None else s.count
        unheard_existence = 1.0 if s.count is not None else s.birth_existence
        born_possible = len(self.tracks) < min(room, s.max_tracks)
        if born_possible:  # the unheard track: any azimuth alike
            log_ell = np.vstack([log_ell, np.full(len(detections), -np.log(2 * np.pi))])
            existence.append(unheard_existence)
        existence = np.array(existence)
        weights = np.array([d.weight for d in detections])
        association = associate(
            np.exp(np.clip(log_ell, -700, 700)), existence, weights, s.detection
        )
        posterior = association.existence(existence, s.detection)
        tracks = []
        for i, track in enumerate(self.tracks):
            beta = association.assigned[i]
            r = float(posterior[i])
            if r < s.death_existence:
                continue
            mixture = _associated(track.belief, updates[i], detections, beta, r, modes)
            belief = replace(track.belief, mixture=mixture)
            hits = track.detections + int(beta.sum() >= 0.5)
            tracks.append(replace(track, belief=belief, existence=r, detections=hits))
        label = self.next_label
        if born_possible:
            beta = association.assigned[-1]
            d = int(np.argmax(beta))
            explained = float(association.assigned[:-1, d].sum())
            if beta[d] >= s.death_existence and explained < UNEXPLAINED:
                tracks.append(self._born(detections[d].modes, label, float(beta[d])))
                label += 1
        return replace(self, tracks=_merged(tracks, s.merge_distance), next_label=label)

    def _born(self, modes: AzimuthMixture, label: int, existence: float) -> Track:
        """A new track from a detection's modes (components along each over the ranges)."""
        u = self.unheard
        mixture = gmukf.initial_mixture(modes, u.range_m, u.n_ranges, u.settings)
        belief = GaussianMixtureUKF(mixture, u.settings, u.q_std_m, u.handoff)
        return Track(label, belief, existence, 1)

    # -- what the bank believes -----------------------------------------------------------------
    def believed(self) -> tuple[Track, ...]:
        """The tracks counted as sources: all with a known count, else the confirmed ones."""
        if self.settings.count is not None:
            return self.tracks
        return tuple(t for t in self.tracks if t.existence >= self.settings.confirm_existence)

    @property
    def unheard_entropy(self) -> float:
        """Entropy of the Gaussian moment-matched to the unheard belief, nats."""
        return float(ukf.gaussian_entropy(gmukf.moment_match(self.unheard.mixture)[1]))

    def summed_entropy(self) -> float:
        """The believed sources' hand-off entropies summed, nats.

        With a known count, a source not heard yet counts with `unheard_entropy`.
        """
        total = sum(t.belief.entropy for t in self.believed())
        if self.settings.count is not None:
            total += (self.settings.count - len(self.tracks)) * self.unheard_entropy
        return float(total)

    def to_plan(self) -> tuple[tuple[object, float], ...]:
        """What the planner sums: ``(belief, weight)`` per track (`BankSettings.plan_weights`).

        ``"area"``: every track, weighted by its existence times the area of its uncertainty
        (``√det P ∝ exp H``): since ``d√det P = √det P dH``, the weighted sum of the expected
        entropies is, to first order, the sum of the areas, so a source known to a millimetre
        is not refined further at the expense of one known to a decimetre (the plain sum of
        entropies, scale-free per source, rewards both alike). ``"existence"``: weighted by
        the existence alone. Both are divided by the largest weight (so a bank of one track
        plans as its belief alone). ``"equal"``: the believed tracks, each of weight one.
        Before any track is, the unheard belief alone.
        """
        if self.settings.plan_weights in ("existence", "area") and self.tracks:
            weights = np.array([t.existence for t in self.tracks])
            if self.settings.plan_weights == "area":  # d√det P = √det P dH: areas, not nats
                weights = weights * np.exp([t.belief.entropy for t in self.tracks])
            weights = weights / weights.max()
            return tuple((t.belief, float(w)) for t, w in zip(self.tracks, weights, strict=True))
        out = tuple((t.belief, 1.0) for t in self.believed())
        return out if out else ((self.unheard, 1.0),)


def _mode_updates(belief: GaussianMixtureUKF, modes: AzimuthMixture):
    """Every component updated with every mode: means (c, m, 2), factors, log N (c, m)."""
    mixture = belief.mixture
    new_means, new_sqrt, stats = gmukf.pairwise_update(mixture, modes, belief.settings.params)
    log_w = np.log(np.maximum(mixture.weights, 1e-300))[:, None] + stats.log_likelihood
    return new_means, new_sqrt, log_w


def _detection_log_weights(update, detection, modes: AzimuthMixture) -> np.ndarray:
    """``log w_i + log(π_j / Π_d) + log N_ij`` over the detection's modes j, shape (c, m_d)."""
    _, _, log_w = update
    index = list(detection.indices)
    return log_w[:, index] + np.log(np.maximum(detection.modes.weights, 1e-300))[None, :]


def _log_likelihood(update, detection) -> float:
    """``log ℓ_td``: the detection's likelihood under the track's mixture, log 1/rad."""
    _, _, log_w = update
    index = list(detection.indices)
    log_pi = np.log(np.maximum(detection.modes.weights, 1e-300))[None, :]
    return float(logsumexp(log_w[:, index] + log_pi))


def _associated(belief, update, detections, beta, existence, modes) -> Mixture:
    """The PDA mixture: missed (as predicted) and updated with each detection, then reduced."""
    mixture = belief.mixture
    new_means, new_sqrt, _ = update
    missed = max(existence - float(beta.sum()), 0.0) / existence
    weights, means, sqrt_covs = [missed * mixture.weights], [mixture.means], [mixture.sqrt_covs]
    for d, detection in enumerate(detections):
        if beta[d] < NEGLIGIBLE:
            continue
        log_w = _detection_log_weights(update, detection, modes)
        w = np.exp(log_w - logsumexp(log_w))
        index = list(detection.indices)
        weights.append(beta[d] / existence * w.reshape(-1))
        means.append(new_means[:, index].reshape(-1, 2))
        sqrt_covs.append(new_sqrt[:, index].reshape(-1, 2, 2))
    w = np.concatenate(weights)
    combined = Mixture(w / w.sum(), np.concatenate(means), np.concatenate(sqrt_covs))
    return gmukf.reduce(combined, belief.settings)


def _merged(tracks: list[Track], distance: float) -> tuple[Track, ...]:
    """The tracks without those that follow the source of a likelier one."""
    kept: list[Track] = []
    for track in sorted(tracks, key=lambda t: (-t.existence, t.label)):
        g = track.belief.gaussian()
        if not any(_mahalanobis(g, k.belief.gaussian()) < distance for k in kept):
            kept.append(track)
    return tuple(sorted(kept, key=lambda t: t.label))


def _mahalanobis(a: Gaussian, b: Gaussian) -> float:
    """``‖μ_a - μ_b‖`` under ``P_a + P_b``."""
    d = np.asarray(a.mean) - np.asarray(b.mean)
    return float(np.sqrt(d @ np.linalg.solve(np.asarray(a.cov) + np.asarray(b.cov), d)))
