"""The record of several sources: every believed source's estimate per step, and who is who.

A run whose belief is a bank of sources (`binsim_loop.estimation.bank.SourceBank`) keeps, beside
its `binsim_loop.simulation.records.RunRecord`'s own columns, one group per believed source
(a track, by its label): its estimate and covariance in the world frame, its entropy and its
probability of existence at every step, blank where it did not exist. `SourcesRecord` holds
them with the true sources (names and positions), and says which believed source is which true
one: the **optimal assignment** of the believed sources to the true ones, the sum of their
distances least (`scipy.optimize.linear_sum_assignment`); a pair farther apart than
`MATCH_DISTANCE_M` is no match, its true source missed and its believed one false.

Examples
--------
>>> import numpy as np
>>> from binsim_loop.simulation.sources import SourcesRecord
>>> record = SourcesRecord(
...     names=("a", "b"),
...     positions=np.array([[1.0, 1.0], [-1.0, 2.0]]),
...     labels=(1, 2),
...     estimate_world=np.array([[[-1.02, 2.0], [1.0, 1.03]]]),
...     cov_world=np.tile(np.eye(2) * 1e-4, (1, 2, 1, 1)),
...     entropy=np.array([[-5.0, -5.0]]),
...     existence=np.array([[1.0, 1.0]]),
...     believed=np.array([[True, True]]),
...     entropy_sum=np.array([-10.0]),
... )
>>> [(m.name, m.label, round(m.error_m, 3)) for m in record.matches(0)]
[('a', 2, 0.03), ('b', 1, 0.02)]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from binsim_loop.geometry import azimuth, head_to_world, rotation, world_to_head, wrap_angle

__all__ = ["MATCH_DISTANCE_M", "Match", "SourcesLog", "SourcesRecord"]

#: A believed source farther than this from the true source it is assigned to matches none, m.
MATCH_DISTANCE_M = 0.5

#: Per-track arrays of a record: name → (trailing shape, dtype).
_ARRAYS = {
    "estimate_world": (2,),
    "cov_world": (2, 2),
    "entropy": (),
    "existence": (),
}


@dataclass(frozen=True)
class Match:
    """A true source and the believed one assigned to it at a step.

    Attributes
    ----------
    name : str
        The true source's name.
    index : int
        Its place among the true sources.
    label : int or None
        The believed source's label (None: missed).
    error_m : float, m
        Their distance (NaN when missed).
    """

    name: str
    index: int
    label: int | None
    error_m: float


@dataclass(frozen=True, eq=False)
class SourcesRecord:
    """Every believed source of a run, step by step, and the true sources.

    Attributes
    ----------
    names : tuple of str
        The true sources' names.
    positions : ndarray, shape (n_true, 2), m
        The true sources, world frame.
    labels : tuple of int
        The believed sources (tracks) that ever existed, by label.
    estimate_world : ndarray, shape (K+1, n_tracks, 2), m
        Each track's hand-off mean, world frame; NaN where it did not exist.
    cov_world : ndarray, shape (K+1, n_tracks, 2, 2), m²
    entropy : ndarray, shape (K+1, n_tracks), nats
        Of each track's hand-off Gaussian, eq. (4).
    existence : ndarray, shape (K+1, n_tracks)
        Each track's probability of existence.
    believed : ndarray of bool, shape (K+1, n_tracks)
        Whether the track counted as a source at that step.
    entropy_sum : ndarray, shape (K+1,), nats
        The believed sources' entropies summed (`SourceBank.summed_entropy`).
    count : int or None
        The number of sources, when it was known.
    """

    names: tuple
    positions: np.ndarray
    labels: tuple
    estimate_world: np.ndarray
    cov_world: np.ndarray
    entropy: np.ndarray
    existence: np.ndarray
    believed: np.ndarray
    entropy_sum: np.ndarray
    count: int | None = None

    def __post_init__(self):
        n_tracks = len(self.labels)
        positions = np.array(self.positions, dtype=float).reshape(-1, 2)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "names", tuple(str(n) for n in self.names))
        object.__setattr__(self, "labels", tuple(int(v) for v in self.labels))
        steps = len(np.atleast_1d(self.entropy_sum))
        for name, shape in _ARRAYS.items():
            array = np.array(getattr(self, name), dtype=float).reshape(steps, n_tracks, *shape)
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        believed = np.array(self.believed, dtype=bool).reshape(steps, n_tracks)
        believed.flags.writeable = False
        object.__setattr__(self, "believed", believed)
        entropy_sum = np.array(self.entropy_sum, dtype=float)
        entropy_sum.flags.writeable = False
        object.__setattr__(self, "entropy_sum", entropy_sum)

    def matches(self, k: int = -1) -> list[Match]:
        """The optimal assignment of the believed sources to the true ones at step ``k``.

        Parameters
        ----------
        k : int
            The step (default the last).

        Returns
        -------
        list of Match
            One per true source, in their order.
        """
        tracks = np.flatnonzero(self.believed[k])
        out = [Match(name, i, None, float("nan")) for i, name in enumerate(self.names)]
        if len(tracks) == 0 or len(self.names) == 0:
            return out
        d = np.linalg.norm(
            self.positions[:, None, :] - self.estimate_world[k][tracks][None, :, :], axis=-1
        )
        rows, cols = linear_sum_assignment(d)
        for i, j in zip(rows, cols, strict=True):
            if d[i, j] <= MATCH_DISTANCE_M:
                out[i] = Match(self.names[i], int(i), self.labels[tracks[j]], float(d[i, j]))
        return out

    def counts(self, k: int = -1) -> dict:
        """Believed, missed and false sources at step ``k``."""
        matched = [m for m in self.matches(k) if m.label is not None]
        believed = int(np.count_nonzero(self.believed[k]))
        return {
            "believed_sources": believed,
            "missed_sources": len(self.names) - len(matched),
            "false_sources": believed - len(matched),
        }

    # -- views ----------------------------------------------------------------------------------
    def step_columns(self) -> list[str]:
        """``steps.csv``'s columns of the sources: the count and sum, then one group per track."""
        groups = [
            [
                f"track{v}_{c}"
                for c in ("est_y", "est_z", "entropy_nats", "existence", "source", "error_m")
            ]  # fmt: skip
            for v in self.labels
        ]
        return ["believed_sources", "entropy_sum_nats"] + [c for g in groups for c in g]

    def step_rows(self) -> list[list]:
        """The values of `step_columns` per step: NaN (and "" for a name) where undefined."""
        rows = []
        for k in range(len(self.entropy_sum)):
            matched = {m.label: m for m in self.matches(k) if m.label is not None}
            row = [int(np.count_nonzero(self.believed[k])), float(self.entropy_sum[k])]
            for j, label in enumerate(self.labels):
                m = matched.get(label)
                row += [
                    float(self.estimate_world[k, j, 0]),
                    float(self.estimate_world[k, j, 1]),
                    float(self.entropy[k, j]),
                    float(self.existence[k, j]),
                    "" if m is None else m.name,
                    float("nan") if m is None else m.error_m,
                ]
            rows.append(row)
        return rows

    def summary(self, pose: np.ndarray) -> dict:
        """``summary.json``'s sources: the final assignment, per-source errors and counts.

        Parameters
        ----------
        pose : ndarray, shape (3,)
            The head's final pose in F_0 (for front/back).

        Returns
        -------
        dict
        """
        assignment = []
        for m in self.matches(-1):
            entry = {
                "name": m.name,
                "position": self.positions[m.index].tolist(),
                "track": m.label,
                "final_error_m": None if m.label is None else m.error_m,
                "front_back_correct": None,
                "final_entropy_nats": None,
            }
            if m.label is not None:
                j = self.labels.index(m.label)
                estimate = world_to_head(self.estimate_world[-1, j], pose)
                truth = world_to_head(self.positions[m.index], pose)
                gap = wrap_angle(azimuth(*estimate) - azimuth(*truth))
                entry["front_back_correct"] = bool(abs(gap) < np.pi / 2)
                entry["final_entropy_nats"] = float(self.entropy[-1, j])
            assignment.append(entry)
        errors = [a["final_error_m"] for a in assignment]
        return {
            "assignment": assignment,
            **self.counts(-1),
            "count_known": self.count,
            "final_entropy_sum_nats": float(self.entropy_sum[-1]),
            "final_error_m_max": None if None in errors else float(max(errors)),
        }

    # -- serialisation --------------------------------------------------------------------------
    def to_json(self) -> dict:
        """Plain JSON types (NaN stays NaN)."""
        out = {name: getattr(self, name).tolist() for name in _ARRAYS}
        out.update(
            names=list(self.names),
            positions=self.positions.tolist(),
            labels=list(self.labels),
            believed=self.believed.tolist(),
            entropy_sum=self.entropy_sum.tolist(),
            count=self.count,
        )
        return out

    @classmethod
    def from_json(cls, data: dict) -> SourcesRecord:
        """The inverse of `to_json`."""
        return cls(
            names=tuple(data["names"]),
            positions=data["positions"],
            labels=tuple(data["labels"]),
            **{name: data[name] for name in _ARRAYS},
            believed=data["believed"],
            entropy_sum=data["entropy_sum"],
            count=data["count"],
        )


class SourcesLog:
    """Collects a bank's tracks as the loop goes, then builds the `SourcesRecord`.

    Parameters
    ----------
    names : sequence of str
        The true sources' names.
    positions : ndarray, shape (n_true, 2), m
        The true sources, world frame.
    count : int, optional
        The number of sources, when known.
    """

    def __init__(self, names, positions, count: int | None = None):
        self.names, self.positions, self.count = tuple(names), np.asarray(positions), count
        self.steps: list[dict] = []
        self.sums: list[float] = []

    def add(self, pose: np.ndarray, bank) -> None:
        """Log the bank's tracks at a step (their beliefs in the head frame of ``pose``)."""
        rot = rotation(pose[2])
        believed = {t.label for t in bank.believed()}
        step = {}
        for track in bank.tracks:
            g = track.belief.gaussian()
            step[track.label] = (
                head_to_world(np.asarray(g.mean), pose),
                rot @ np.asarray(g.cov) @ rot.T,
                float(track.belief.entropy),
                float(track.existence),
                track.label in believed,
            )
        self.steps.append(step)
        self.sums.append(float(bank.summed_entropy()))

    def build(self) -> SourcesRecord:
        """The record of the steps logged."""
        labels = sorted({label for step in self.steps for label in step})
        n, m = len(self.steps), len(labels)
        estimate = np.full((n, m, 2), np.nan)
        cov = np.full((n, m, 2, 2), np.nan)
        entropy = np.full((n, m), np.nan)
        existence = np.full((n, m), np.nan)
        believed = np.zeros((n, m), dtype=bool)
        for k, step in enumerate(self.steps):
            for j, label in enumerate(labels):
                if label in step:
                    estimate[k, j], cov[k, j], entropy[k, j], existence[k, j], believed[k, j] = (
                        step[label]
                    )
        return SourcesRecord(
            self.names, self.positions, tuple(labels), estimate, cov, entropy, existence,
            believed, np.array(self.sums), self.count,
        )  # fmt: skip
