"""Which source made which mode: joint integrated probabilistic data association (JIPDA).

A listening window that heard something gives an azimuth pseudo-likelihood summarised as a
Gaussian mixture (`binsim_loop.cues.AzimuthMixture`). With several sources, its modes may come
from different sources, from none (a mode of noise), or be the front/back mirror of another
mode of the same source (the cone of confusion: the HRTF likelihood keeps a light mirror mode on
purpose). This module turns the modes into **detections** and gives the probability of every
way to assign them to the believed sources.

**Detections** (`group_detections`). Modes closer to each other than a resolution, or that
close to each other's front/back mirror ``π - θ``, are one source's look: one detection, whose
modes keep their relative weights (the single-source update weighs front against back exactly
so, `binsim_loop.estimation.gmukf.update`) and whose weight ``Π_d`` is their share of the
window.

**Association** (`associate`). The joint events of JPDA (Fortmann, Bar-Shalom & Scheffe, IEEE
J. Oceanic Eng. 8(3), 1983; Bar-Shalom & Fortmann, *Tracking and Data Association*, Academic
Press 1988, ch. 9): each track takes at most one detection, each detection goes to at most one
track, the rest is clutter. With each track's probability of existence ``r_t`` as in JIPDA
(Mušicki & Evans, "Joint integrated probabilistic data association: JIPDA", IEEE Trans.
Aerospace and Electronic Systems 40(3), 2004), an event ``e`` has the weight

    W(e) = Π_{t → d} r_t P_D ℓ_td g(Π_d) / c  ×  Π_{t missed} (1 - r_t P_D(e)),

with ``ℓ_td`` the likelihood of detection d under track t's belief (1/rad), ``c = λ / 2π`` the
clutter density of λ spurious detections per window spread over the circle, and ``g(Π_d)`` the
likelihood ratio of the detection's weight under a source and under clutter, as a target's
amplitude enters PDA (Lerro & Bar-Shalom, "Automated tracking with target amplitude
information", IEEE Trans. Aerospace and Electronic Systems 29(4), 1993): a source's share of
its window's cells is taken as uniform on (0, 1], clutter's as exponential with a small mean
μ (scattered votes), so ``g(Π) = μ exp(Π / μ)``: a heavy detection is a source's, a light one
is most likely clutter unless a track predicts it. A window of the
HRTF criterion is mostly one source's: a louder source masks a quieter one, and a paused source
shows nothing while the other plays. So the detection probability of a missed track depends on
the event, as for unresolved measurements (Chang & Bar-Shalom, IEEE Trans. Automatic Control
29(7), 1984): ``P_D(e) = P_masked`` when another track took a detection in ``e``, the plain
``P_D`` when none did. A missed track then loses little of its existence while another source
is heard, and much when a window heard something that no track explains.

The marginals are computed exactly by a sum over the subsets of detections taken, track after
track (a dynamic programme over bit masks, ``O(T² D² 2^D)``), not by listing the events; the
tests list them.

Examples
--------
One track heard at 30° to the left, a window with a mode there and its light mirror:

>>> import numpy as np
>>> from binsim_loop.cues import AzimuthMixture
>>> from binsim_loop.estimation.association import DetectionModel, associate, group_detections
>>> modes = AzimuthMixture(np.deg2rad([-30.0, -150.0]), np.full(2, 1e-4), np.array([0.95, 0.05]))
>>> detections = group_detections(modes, np.deg2rad(10.0))
>>> len(detections), detections[0].weight
(1, 1.0)
>>> result = associate(np.array([[10.0]]), np.array([1.0]), np.array([0.5]), DetectionModel())
>>> bool(result.assigned[0, 0] > 0.99)
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binsim_loop.cues import AzimuthMixture
from binsim_loop.cues.segregation import cone_groups

__all__ = ["Association", "Detection", "DetectionModel", "associate", "group_detections"]


@dataclass(frozen=True)
class Detection:
    """One source's look in a window: a group of modes of its azimuth mixture.

    Attributes
    ----------
    modes : AzimuthMixture
        The group's modes, their weights renormalised to sum to one.
    weight : float
        ``Π_d``: the group's share of the window's mixture, in (0, 1].
    indices : tuple of int
        Which modes of the window's mixture they are.
    """

    modes: AzimuthMixture
    weight: float
    indices: tuple[int, ...] = ()


def group_detections(modes: AzimuthMixture, resolution: float) -> tuple[Detection, ...]:
    """The window's modes grouped into detections (see the module docstring).

    Two modes are of one group when their means are closer than ``resolution`` on the circle,
    or one is that close to the other's front/back mirror ``π - θ``; groups are closed under
    this relation (single linkage: `binsim_loop.cues.segregation.cone_groups`).

    Parameters
    ----------
    modes : AzimuthMixture
        m modes.
    resolution : float, rad

    Returns
    -------
    tuple of Detection
        By decreasing weight.
    """
    mu = np.asarray(modes.means, dtype=float)
    group = cone_groups(mu, resolution)
    out = []
    for g in np.unique(group):
        members = np.flatnonzero(group == g)
        w = np.asarray(modes.weights, dtype=float)[members]
        out.append(
            Detection(
                AzimuthMixture(mu[members], np.asarray(modes.variances)[members], w / w.sum()),
                float(w.sum()),
                tuple(int(i) for i in members),
            )
        )
    out.sort(key=lambda d: -d.weight)
    return tuple(out)


@dataclass(frozen=True)
class DetectionModel:
    """How windows show sources: detection probabilities and clutter.

    Attributes
    ----------
    p_detect : float
        ``P_D``: a source shows in a window that heard something, when no other does.
    p_masked : float
        ``P_masked``: the same when another source shows in that window.
    clutter_rate : float
        λ: detections per window that come from no source, uniform over the circle.
    clutter_weight : float
        μ: the mean share of its window a clutter detection holds.
    """

    p_detect: float = 0.9
    p_masked: float = 0.5
    clutter_rate: float = 1.0
    clutter_weight: float = 0.05

    @property
    def clutter_density(self) -> float:
        """``c = λ / 2π``, 1/rad."""
        return self.clutter_rate / (2 * np.pi)

    def weight_ratio(self, weights: np.ndarray) -> np.ndarray:
        """``g(Π) = μ exp(Π / μ)``: a detection's weight, source against clutter.

        Parameters
        ----------
        weights : ndarray, shape (D,)
            ``Π_d`` in (0, 1].

        Returns
        -------
        ndarray, shape (D,)
        """
        mu = self.clutter_weight
        return mu * np.exp(np.minimum(np.asarray(weights, dtype=float) / mu, 700.0))


@dataclass(frozen=True)
class Association:
    """The marginal probabilities of the joint events.

    Attributes
    ----------
    assigned : ndarray, shape (T, D)
        ``β_td``: track t took detection d.
    missed_masked : ndarray, shape (T,)
        Track t took nothing while another track took a detection.
    missed_unmasked : float
        No track took anything (every detection is clutter).
    """

    assigned: np.ndarray
    missed_masked: np.ndarray
    missed_unmasked: float

    def existence(self, existence: np.ndarray, model: DetectionModel) -> np.ndarray:
        """JIPDA's posterior probabilities of existence.

        ``r'_t = Σ_d β_td + Σ_{missed} P(e) r_t (1 - P_D(e)) / (1 - r_t P_D(e))``.

        Parameters
        ----------
        existence : ndarray, shape (T,)
            The prior ``r_t``.
        model : DetectionModel

        Returns
        -------
        ndarray, shape (T,)
        """
        r = np.asarray(existence, dtype=float)
        masked = r * (1 - model.p_masked) / (1 - r * model.p_masked)
        unmasked = r * (1 - model.p_detect) / (1 - r * model.p_detect)
        return (
            self.assigned.sum(axis=1)
            + self.missed_masked * masked
            + (self.missed_unmasked * unmasked)
        )


def _assignment_total(a: np.ndarray, m: np.ndarray) -> float:
    """``Σ_e Π_{t → d} a_td Π_{t missed} m_t`` over every injective partial assignment.

    Row after row, the sums are kept per set of columns taken (a bit mask): ``f[mask]``.
    """
    n_rows, n_cols = a.shape
    masks = np.arange(1 << n_cols)
    f = np.zeros(1 << n_cols)
    f[0] = 1.0
    for t in range(n_rows):
        g = f * m[t]
        for d in range(n_cols):
            bit = 1 << d
            free = masks[(masks & bit) == 0]
            g[free | bit] += f[free] * a[t, d]
        f = g
    return float(f.sum())


def associate(
    likelihood: np.ndarray,
    existence: np.ndarray,
    weights: np.ndarray,
    model: DetectionModel,
) -> Association:
    """The association probabilities of T tracks and D detections (module docstring).

    Parameters
    ----------
    likelihood : ndarray, shape (T, D), 1/rad
        ``ℓ_td``: detection d's likelihood under track t's belief (its predicted azimuth).
    existence : ndarray, shape (T,)
        ``r_t`` in (0, 1].
    weights : ndarray, shape (D,)
        ``Π_d``, each detection's share of its window (`DetectionModel.weight_ratio`).
    model : DetectionModel

    Returns
    -------
    Association
    """
    ell = np.asarray(likelihood, dtype=float)
    r = np.asarray(existence, dtype=float)
    n_tracks, n_det = ell.shape
    a = r[:, None] * model.p_detect * ell * model.weight_ratio(weights)[None, :]
    a = a / model.clutter_density
    masked = 1 - r * model.p_masked
    unmasked = float(np.prod(1 - r * model.p_detect))
    # events with at least one detection taken, and the event with none
    total = _assignment_total(a, masked) - float(np.prod(masked)) + unmasked
    assigned = np.zeros((n_tracks, n_det))
    for t in range(n_tracks):
        others = np.delete(np.arange(n_tracks), t)
        for d in range(n_det):
            if a[t, d] == 0:
                continue
            rest = np.delete(a[others], d, axis=1)
            assigned[t, d] = a[t, d] * _assignment_total(rest, masked[others]) / total
    none = unmasked / total
    missed = np.clip(1.0 - assigned.sum(axis=1) - none, 0.0, 1.0)
    return Association(assigned, missed, none)
