"""The run record: what one closed-loop run produced, in one schema, serialised one way.

A `RunRecord` holds, for every control step k = 0..K, the state at k (the head's pose, the
belief's estimate and covariance in the world frame, its entropies) and the decision taken there
(the control, the planner's expected entropy ``J_N`` and its time; NaN at the last step), with the
true source, and the run's `RunIdentity`: what it was run from. It is what `run` writes
(``steps.csv`` and ``summary.json`` are views of it), what a batch saves in ``runs/*.json``,
and what the statistics and the plots read.

**Identity.** A run is a function of its resolved scenario (after ``--set`` overrides), of the
content of the files it reads (SOFA, WAV) and of the package version; a batch adds the job
(label, strategy, seed). `RunIdentity` holds all of them; a batch reuses a saved run only when
its identity equals the one the batch would compute (`RunIdentity.first_difference` names the
first key that differs).

**Saved form.** `RunRecord.to_json` gives plain JSON types; `saved_document` wraps it with the
SHA-256 of its canonical JSON, so a saved run whose content was altered (or truncated) is
recognised (`load_saved`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from binsim_loop.estimation import ukf
from binsim_loop.geometry import azimuth, head_to_world, rotation, world_to_head, wrap_angle
from binsim_loop.simulation.sources import SourcesRecord

__all__ = [
    "LISTENING_COLUMNS",
    "STEP_COLUMNS",
    "RecordError",
    "RunIdentity",
    "RunRecord",
    "StepLog",
    "canonical_json",
    "file_sha256",
    "load_saved",
    "saved_document",
]

#: Columns of ``steps.csv``: the documented ones first, then the number of mixture components,
#: the entropy of the Gaussian moment-matched to the whole mixture, and whether the step's
#: translation was shortened to keep the head off a wall.
STEP_COLUMNS = [
    "k",
    "t_s",
    "head_y",
    "head_z",
    "head_heading_deg",
    "u_ty",
    "u_tz",
    "u_phi_deg",
    "est_y",
    "est_z",
    "entropy_nats",
    "expected_entropy_nats",
    "true_azimuth_deg",
    "error_m",
    "components",
    "mixture_entropy_nats",
    "step_cut",
]
#: Columns of ``steps.csv`` after `STEP_COLUMNS` when a run's source paused or a window missed
#: it (`RunRecord.reports_listening`): of the listening window that led to the row's belief,
#: the share of its frames that heard the source, whether it updated the belief, and the share
#: during which the source's direct sound truly reached the head.
LISTENING_COLUMNS = ["heard_share", "updated", "playing_share"]

#: Version of the saved schema (``runs/*.json``); a saved run of another version is recomputed.
SCHEMA = 4

#: ``filter.kind`` of the beliefs that keep all the information: their records report the
#: belief's own entropy beside that of its Gaussians (``belief_entropy_nats``).
EXACT_BELIEFS = ("grid", "particle")


class RecordError(ValueError):
    """A saved run record that does not parse, fails its checksum or misses a field."""


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: equal content gives equal text (and digest)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=True)


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes, read in 1 MiB chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` → ``{"a.b": 1}`` (lists are leaves)."""
    if not isinstance(value, dict):
        return {prefix: value}
    out: dict[str, Any] = {}
    for key, item in value.items():
        out.update(_flatten(item, f"{prefix}.{key}" if prefix else str(key)))
    return out


@dataclass(frozen=True)
class RunIdentity:
    """What a run was computed from.

    Attributes
    ----------
    scenario : dict
        The resolved scenario after overrides (`binsim_loop.scenario.Scenario.to_dict`).
    files : dict
        ``{key: SHA-256}`` of every file the run reads (``audio.hrir``, ``source.file``, …).
    job : dict
        ``{"label", "strategy", "seed"}`` of a batch job (``{}`` for a single run).
    version : str
        The package version.
    """

    scenario: dict
    files: dict
    job: dict = field(default_factory=dict)
    version: str = ""

    def to_json(self) -> dict:
        """Plain JSON types (the fields themselves, not copies: read, do not modify)."""
        return {"scenario": self.scenario, "files": self.files, "job": self.job,
                "version": self.version}  # fmt: skip

    @classmethod
    def from_json(cls, data: dict) -> RunIdentity:
        """The inverse of `to_json`; `RecordError` if a field is missing."""
        try:
            return cls(data["scenario"], data["files"], data["job"], data["version"])
        except (KeyError, TypeError) as error:
            raise RecordError(f"identity lacks {error}") from None

    def first_difference(self, other: RunIdentity) -> str | None:
        """The first key (dotted, e.g. ``scenario.planner.itd_noise_us``) whose values differ.

        Returns
        -------
        str or None
            ``"KEY: A here, B there"`` with the two values; None when the identities are equal.
        """
        mine = _flatten(json.loads(canonical_json(self.to_json())))
        theirs = _flatten(json.loads(canonical_json(other.to_json())))
        for key in sorted(set(mine) | set(theirs)):
            a, b = mine.get(key, "(absent)"), theirs.get(key, "(absent)")
            if a != b and not (_is_nan(a) and _is_nan(b)):
                return f"{key}: {_short(a)} here, {_short(b)} there"
        return None


def _is_nan(value: Any) -> bool:
    return isinstance(value, float) and value != value


def _short(value: Any) -> str:
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


_MIXTURE_KEYS = ("weights", "means", "covs")

#: Per-step arrays of a record: name → (trailing shape, dtype).
_ARRAYS = {
    "t_s": ((), float),
    "pose": ((3,), float),
    "control": ((3,), float),
    "step_cut": ((), bool),
    "estimate_world": ((2,), float),
    "cov_world": ((2, 2), float),
    "entropy": ((), float),
    "expected_entropy": ((), float),
    "true_azimuth": ((), float),
    "error_m": ((), float),
    "planner_ms": ((), float),
    "components": ((), int),
    "mixture_entropy": ((), float),
    "belief_entropy": ((), float),
    "truth_level": ((), float),
    "heard_share": ((), float),
    "updated": ((), bool),
    "playing_share": ((), float),
}


#: The columns of ``steps.csv`` left blank where no listening window was analysed.
_LISTENING_BLANKS = ("heard_share", "playing_share")
#: What a record built without its listening columns holds there: no window analysed.
_LISTENING_DEFAULTS = {"heard_share": np.nan, "updated": False, "playing_share": np.nan}


@dataclass(frozen=True, eq=False)
class RunRecord:
    """One closed-loop run, step by step (K control steps, K + 1 states).

    Row k holds the state at step k and the decision taken there; the last row has no decision
    (NaN control, expected entropy and planner time).

    Attributes
    ----------
    t_s : ndarray, shape (K+1,), s
    pose : ndarray, shape (K+1, 3)
        Head pose ``(y, z, heading)`` in the world frame F_0, m, m, rad (heading > 0: right).
    control : ndarray, shape (K+1, 3)
        Control applied at k, ``(T_y, T_z, φ)`` in the head frame, m, m, rad.
    step_cut : ndarray of bool, shape (K+1,)
        Whether the translation of that control was shortened to keep the head off a wall.
    estimate_world : ndarray, shape (K+1, 2), m
        Mean of the planner's Gaussian (the hand-off), world frame.
    cov_world : ndarray, shape (K+1, 2, 2), m²
    entropy : ndarray, shape (K+1,), nats
        Of the hand-off Gaussian, eq. (4).
    expected_entropy : ndarray, shape (K+1,), nats
        The planner's ``J_N`` at k (NaN for the other strategies).
    true_azimuth : ndarray, shape (K+1,), rad
        Of the source, seen from the head at k.
    error_m : ndarray, shape (K+1,), m
        Distance from the estimate to the source.
    planner_ms : ndarray, shape (K+1,), ms
        Time taken to decide at k.
    components : ndarray of int, shape (K+1,)
        Gaussian components of the belief.
    mixture_entropy : ndarray, shape (K+1,), nats
        Of the Gaussian moment-matched to the whole belief.
    heard_share : ndarray, shape (K+1,), optional
        Share of the frames of the listening window that led to the belief at k (the window at
        the end of step k - 1; row 0: a ``listen`` prior's first window) that heard the source
        (`binsim_loop.cues.presence`); NaN where no window was analysed (row 0 of a Gaussian
        prior, model mode).
    updated : ndarray of bool, shape (K+1,), optional
        Whether that window (or model mode's measurement) updated the belief.
    playing_share : ndarray, shape (K+1,), optional
        Share of that window during which the source's direct sound reached the head (the
        truth, from ``source.activity``); NaN where no window was analysed. The three default
        to "no window analysed" when left out.
    source_world : ndarray, shape (2,), m
        The true source.
    belief_entropy : ndarray, shape (K+1,), nats, optional
        The belief's own entropy (a grid's or particles', `EXACT_BELIEFS`); left out, that of
        ``entropy`` (a Gaussian's).
    truth_level : ndarray, shape (K+1,), optional
        The mass of the belief's smallest credible region holding the true source (its
        ``credible_level``: the hand-off's ellipse for the UKFs, the highest-density region of
        a grid or particles); the truth is inside the 95 % region where it is at most 0.95.
        NaN where the belief cannot say (a bank of sources).
    belief : str
        ``filter.kind`` of the belief that ran.
    wall_s : float, s
        Time the run took.
    identity : RunIdentity or None
    extra : dict
        Facts of the run worth keeping (cue calibration, sensor noise, WAV gain), JSON types.
    mixtures : tuple of dict, optional
        Audio mode: the whole belief at each step, ``{"weights": (m,), "means": (m, 2),
        "covs": (m, 2, 2)}`` in the world frame (m, m²).
    likelihood : ndarray, shape (K+1, n_grid), optional
        Audio mode: the azimuth pseudo-likelihood the belief at k was last updated with (row 0:
        the first listen of a ``listen`` prior, else NaN); sums to 1 per row.
    likelihood_grid : ndarray, shape (n_grid,), rad, optional
        Its azimuths θ (head frame at the time of listening).
    goal_world : ndarray, shape (2,), m, optional
        The position the head was asked to reach (``planner.goal``), world frame.
    goal_tolerance_m : float, m
        Within this distance of the goal counts as reached.
    sources : SourcesRecord, optional
        A bank of believed sources (`binsim_loop.estimation.bank.SourceBank`): every track
        step by step and the true sources; the columns above are then those of its likeliest
        track, against the first true source.
    """

    t_s: np.ndarray
    pose: np.ndarray
    control: np.ndarray
    step_cut: np.ndarray
    estimate_world: np.ndarray
    cov_world: np.ndarray
    entropy: np.ndarray
    expected_entropy: np.ndarray
    true_azimuth: np.ndarray
    error_m: np.ndarray
    planner_ms: np.ndarray
    components: np.ndarray
    mixture_entropy: np.ndarray
    source_world: np.ndarray
    belief_entropy: np.ndarray | None = None
    truth_level: np.ndarray | None = None
    belief: str = "gmukf"
    heard_share: np.ndarray | None = None
    updated: np.ndarray | None = None
    playing_share: np.ndarray | None = None
    wall_s: float = 0.0
    identity: RunIdentity | None = None
    extra: dict = field(default_factory=dict)
    mixtures: tuple | None = None
    likelihood: np.ndarray | None = None
    likelihood_grid: np.ndarray | None = None
    goal_world: np.ndarray | None = None
    goal_tolerance_m: float = 0.1
    sources: SourcesRecord | None = None

    def __post_init__(self):
        n = len(np.atleast_1d(self.t_s))
        for name, fill in _LISTENING_DEFAULTS.items():  # a record built without them
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(n, fill))
        if self.belief_entropy is None:  # a Gaussian belief: its entropy is its Gaussian's
            object.__setattr__(self, "belief_entropy", np.array(self.entropy, dtype=float))
        if self.truth_level is None:
            object.__setattr__(self, "truth_level", np.full(n, np.nan))
        n = None
        for name, (shape, dtype) in _ARRAYS.items():
            array = np.array(getattr(self, name), dtype=dtype)
            if n is None:
                n = len(array)
            if array.shape != (n, *shape):
                raise RecordError(f"{name} has shape {array.shape}, expected {(n, *shape)}")
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        source = np.array(self.source_world, dtype=float)
        if source.shape != (2,):
            raise RecordError(f"source_world has shape {source.shape}, expected (2,)")
        source.flags.writeable = False
        object.__setattr__(self, "source_world", source)
        if self.mixtures is not None:
            mixtures = tuple(
                {key: _read_only(np.array(m[key], dtype=float)) for key in _MIXTURE_KEYS}
                for m in self.mixtures
            )
            if len(mixtures) != n:
                raise RecordError(f"mixtures has {len(mixtures)} steps, expected {n}")
            object.__setattr__(self, "mixtures", mixtures)
        for name in ("likelihood", "likelihood_grid", "goal_world"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _read_only(np.array(getattr(self, name), float)))
        if self.likelihood is not None and len(self.likelihood) != n:
            raise RecordError(f"likelihood has {len(self.likelihood)} steps, expected {n}")

    # -- derived ------------------------------------------------------------------------------
    @property
    def steps(self) -> int:
        """K, the number of control steps."""
        return len(self.t_s) - 1

    @property
    def final_error_m(self) -> float:
        """Distance from the final estimate to the source, m."""
        return float(self.error_m[-1])

    @property
    def final_entropy(self) -> float:
        """Entropy of the final hand-off Gaussian, nats."""
        return float(self.entropy[-1])

    @property
    def front_back_correct(self) -> bool:
        """The final estimate's azimuth is within 90° of the true azimuth."""
        rel = world_to_head(self.estimate_world[-1], self.pose[-1])
        return bool(abs(wrap_angle(azimuth(rel[0], rel[1]) - self.true_azimuth[-1])) < np.pi / 2)

    @property
    def planner_ms_median(self) -> float | None:
        """Median time per decision, ms (None when no step decided)."""
        ms = self.planner_ms[np.isfinite(self.planner_ms)]
        return float(np.median(ms)) if len(ms) else None

    @property
    def label(self) -> str:
        """The batch job's label ("" for a single run)."""
        return "" if self.identity is None else str(self.identity.job.get("label", ""))

    @property
    def seed(self) -> int | None:
        """The scenario's seed (None without an identity)."""
        return None if self.identity is None else self.identity.scenario.get("seed")

    @property
    def updates(self) -> int:
        """How many listening windows (or model measurements) updated the belief."""
        return int(np.count_nonzero(self.updated))

    @property
    def windows(self) -> int:
        """How many listening windows were analysed (or model measurements drawn)."""
        return int(np.count_nonzero(self.updated | np.isfinite(self.heard_share)))

    @property
    def steps_cut(self) -> int:
        """How many steps were shortened to keep the head off a wall."""
        return int(np.count_nonzero(self.step_cut))

    @property
    def goal_distance_m(self) -> np.ndarray | None:
        """Distance from the head to the goal at each step, m (None without a goal)."""
        if self.goal_world is None:
            return None
        return np.hypot(*(self.pose[:, :2] - self.goal_world).T)

    @property
    def goal_reached_step(self) -> int | None:
        """The first step at which the head was within ``goal_tolerance_m`` of the goal."""
        distance = self.goal_distance_m
        if distance is None or not np.any(distance <= self.goal_tolerance_m):
            return None
        return int(np.argmax(distance <= self.goal_tolerance_m))

    def replace(self, **changes) -> RunRecord:
        """A copy with fields replaced (e.g. ``identity``, ``wall_s``)."""
        return dataclasses.replace(self, **changes)

    # -- views ----------------------------------------------------------------------------------
    @property
    def reports_listening(self) -> bool:
        """Whether a listening window missed the source.

        Its source paused, or a frame or a window did not hear it: then ``steps.csv`` has the
        `LISTENING_COLUMNS`.
        """
        analysed = np.isfinite(self.heard_share)
        playing = self.playing_share[np.isfinite(self.playing_share)]
        return bool(
            np.any(self.heard_share[analysed] < 1)
            or np.any(~self.updated[analysed])
            or np.any(playing < 1)
        )

    @property
    def step_columns(self) -> list[str]:
        """The columns of `step_rows`.

        `STEP_COLUMNS`, the `LISTENING_COLUMNS` when the run reports on its listening
        (`reports_listening`), the goal's distance with a goal, and with a bank of believed
        sources their columns (`SourcesRecord.step_columns`).
        """
        listening = LISTENING_COLUMNS if self.reports_listening else []
        exact = ["belief_entropy_nats"] if self.belief in EXACT_BELIEFS else []
        goal = ["goal_distance_m"] if self.goal_world is not None else []
        sources = [] if self.sources is None else self.sources.step_columns()
        return STEP_COLUMNS + listening + exact + goal + sources

    def step_rows(self) -> list[list]:
        """The rows of ``steps.csv`` (`step_columns`), degrees at the edge (NaN: not defined)."""
        goal = self.goal_distance_m
        listening = self.reports_listening
        exact = self.belief in EXACT_BELIEFS
        rows = []
        for k in range(len(self.t_s)):
            row = [
                k,
                float(self.t_s[k]),
                float(self.pose[k, 0]),
                float(self.pose[k, 1]),
                float(np.rad2deg(self.pose[k, 2])),
                float(self.control[k, 0]),
                float(self.control[k, 1]),
                float(np.rad2deg(self.control[k, 2])),
                float(self.estimate_world[k, 0]),
                float(self.estimate_world[k, 1]),
                float(self.entropy[k]),
                float(self.expected_entropy[k]),
                float(np.rad2deg(self.true_azimuth[k])),
                float(self.error_m[k]),
                int(self.components[k]),
                float(self.mixture_entropy[k]),
                int(self.step_cut[k]),
            ]
            if listening:
                row += [
                    float(self.heard_share[k]),
                    int(self.updated[k]),
                    float(self.playing_share[k]),
                ]
            if exact:
                row.append(float(self.belief_entropy[k]))
            rows.append(row + ([] if goal is None else [float(goal[k])]))
        if self.sources is not None:
            for row, extra in zip(rows, self.sources.step_rows(), strict=True):
                row += extra
        return rows

    def csv_rows(self) -> list[list]:
        """`step_rows` as ``steps.csv`` writes them.

        The listening columns are blank where no window was analysed; NaN stays only where a
        step has no next step.
        """
        columns = self.step_columns
        blank = [columns.index(c) for c in _LISTENING_BLANKS if c in columns]
        if self.sources is not None:  # a track's group where it did not exist
            first = len(columns) - len(self.sources.step_columns())
            blank += range(first, len(columns))
        rows = self.step_rows()
        for row in rows:
            for i in blank:
                if row[i] != row[i]:  # NaN
                    row[i] = ""
        return rows

    def summary(self) -> dict:
        """``summary.json``'s outcome: final error and entropies, front/back, timing."""
        exact = {}
        if self.belief in EXACT_BELIEFS:
            exact = {
                "final_belief_entropy_nats": float(self.belief_entropy[-1]),
                "initial_belief_entropy_nats": float(self.belief_entropy[0]),
            }
        return {
            "belief": self.belief,
            "final_error_m": self.final_error_m,
            "final_entropy_nats": self.final_entropy,
            "initial_entropy_nats": float(self.entropy[0]),
            "final_mixture_entropy_nats": float(self.mixture_entropy[-1]),
            "initial_mixture_entropy_nats": float(self.mixture_entropy[0]),
            **exact,
            "front_back_correct": self.front_back_correct,
            "truth_credible_level_final": float(self.truth_level[-1]),
            "final_estimate_world": self.estimate_world[-1].tolist(),
            "planner_ms_median": self.planner_ms_median,
            "steps_cut": self.steps_cut,
            "updates": self.updates,
            "updates_skipped": self.windows - self.updates,
            "heard_nothing": self.updates == 0,
            "wall_s": self.wall_s,
            **self._goal_summary(),
            **({} if self.sources is None else self.sources.summary(self.pose[-1])),
        }

    def _goal_summary(self) -> dict:
        if self.goal_world is None:
            return {}
        step = self.goal_reached_step
        return {
            "goal_world": self.goal_world.tolist(),
            "goal_distance_final_m": float(self.goal_distance_m[-1]),
            "goal_reached_step": step,
            "goal_reached_t_s": None if step is None else float(self.t_s[step]),
        }

    # -- serialisation --------------------------------------------------------------------------
    def to_json(self) -> dict:
        """Plain JSON types (lists of floats; NaN stays NaN)."""
        out = {name: getattr(self, name).tolist() for name in _ARRAYS}
        out["source_world"] = self.source_world.tolist()
        out["belief"] = self.belief
        out["wall_s"] = float(self.wall_s)
        out["identity"] = None if self.identity is None else self.identity.to_json()
        out["extra"] = self.extra
        out["mixtures"] = (
            None
            if self.mixtures is None
            else [{key: m[key].tolist() for key in _MIXTURE_KEYS} for m in self.mixtures]
        )
        for name in ("likelihood", "likelihood_grid", "goal_world"):
            value = getattr(self, name)
            out[name] = None if value is None else value.tolist()
        out["goal_tolerance_m"] = float(self.goal_tolerance_m)
        out["sources"] = None if self.sources is None else self.sources.to_json()
        out["schema"] = SCHEMA
        return out

    @classmethod
    def from_json(cls, data: dict) -> RunRecord:
        """The inverse of `to_json`.

        Raises
        ------
        RecordError
            A field missing or of the wrong shape, or another schema version.
        """
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            raise RecordError("not a run record of this version")
        try:
            identity = data["identity"]
            return cls(
                **{name: data[name] for name in _ARRAYS},
                source_world=data["source_world"],
                belief=str(data["belief"]),
                wall_s=float(data["wall_s"]),
                identity=None if identity is None else RunIdentity.from_json(identity),
                extra=dict(data["extra"]),
                mixtures=data["mixtures"],
                likelihood=data["likelihood"],
                likelihood_grid=data["likelihood_grid"],
                goal_world=data["goal_world"],
                goal_tolerance_m=float(data["goal_tolerance_m"]),
                sources=None
                if data.get("sources") is None
                else SourcesRecord.from_json(data["sources"]),
            )
        except (KeyError, TypeError, ValueError) as error:
            if isinstance(error, RecordError):
                raise
            raise RecordError(f"a field is missing or malformed ({error})") from None


def saved_document(record: RunRecord) -> str:
    """The text of a saved run: the record and the SHA-256 of its canonical JSON."""
    body = record.to_json()
    digest = hashlib.sha256(canonical_json(body).encode()).hexdigest()
    return json.dumps({"record": body, "sha256": digest}, allow_nan=True) + "\n"


def load_saved(path: str | Path) -> RunRecord:
    """Read a saved run (`saved_document`), checking its checksum.

    Raises
    ------
    RecordError
        If it does not parse, fails its checksum or is not a whole record.
    """
    try:
        document = json.loads(Path(path).read_bytes().decode("utf-8"))
        body, digest = document["record"], document["sha256"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as error:
        raise RecordError(f"does not parse ({type(error).__name__})") from None
    if hashlib.sha256(canonical_json(body).encode()).hexdigest() != digest:
        raise RecordError("fails its checksum (altered or truncated)")
    return RunRecord.from_json(body)


class StepLog:
    """Collects a run's steps as the loop goes, then builds its `RunRecord`.

    Parameters
    ----------
    source_world : ndarray, shape (2,), m
        The true source.
    """

    def __init__(self, source_world: np.ndarray):
        self.source_world = np.asarray(source_world, dtype=float)
        self.rows: dict[str, list] = {name: [] for name in _ARRAYS}
        self.mixtures: list[dict] = []
        self.likelihoods: list[np.ndarray | None] = []
        self.has_mixture = False

    def add(
        self,
        t_s: float,
        pose: np.ndarray,
        mean: np.ndarray,
        cov: np.ndarray,
        control: np.ndarray | None = None,
        expected: float = float("nan"),
        ms: float = float("nan"),
        cut: bool = False,
        mixture=None,
        likelihood: np.ndarray | None = None,
        heard_share: float = float("nan"),
        updated: bool = False,
        playing: float = float("nan"),
        belief_entropy: float | None = None,
        truth_level: float = float("nan"),
    ) -> None:
        """Log the state at a step (the belief in the head frame of ``pose``) and its decision.

        Parameters
        ----------
        t_s : float, s
        pose : ndarray, shape (3,)
            ``(y, z, heading)`` in F_0.
        mean : ndarray, shape (2,), m
            The hand-off Gaussian's mean, head frame.
        cov : ndarray, shape (2, 2), m²
        control : ndarray, shape (3,), optional
            The control applied (None at the last step).
        expected : float, nats
        ms : float, ms
        cut : bool
            The control's translation was shortened (a wall).
        mixture : binsim_loop.estimation.gmukf.Mixture, optional
            The whole belief (audio mode): its components, count and moment-matched entropy.
        likelihood : ndarray, shape (n_grid,), optional
            The pseudo-likelihood the belief was last updated with (audio mode).
        heard_share : float
            Share of the frames of the window that led to this belief that heard the source
            (NaN: no window).
        updated : bool
            Whether that window (or model measurement) updated the belief.
        playing : float
            Share of that window during which the source's direct sound reached the head.
        belief_entropy : float, nats, optional
            The belief's own entropy (a grid's or particles'); None: that of ``cov``.
        truth_level : float
            The mass of the belief's smallest credible region holding the true source.
        """
        from binsim_loop.estimation import gmukf

        components, mixture_cov = 1, cov
        if mixture is not None and len(mixture) > 1:
            components, mixture_cov = len(mixture), gmukf.moment_match(mixture)[1]
        estimate = head_to_world(mean, pose)
        rot = rotation(pose[2])
        true_rel = world_to_head(self.source_world, pose)
        values = {
            "t_s": t_s,
            "pose": np.array(pose, dtype=float),
            "control": np.full(3, np.nan) if control is None else np.array(control, float),
            "step_cut": bool(cut),
            "estimate_world": estimate,
            "cov_world": rot @ cov @ rot.T,
            "entropy": float(ukf.gaussian_entropy(cov)),
            "expected_entropy": float(expected),
            "true_azimuth": float(azimuth(true_rel[0], true_rel[1])),
            "error_m": float(np.hypot(*(estimate - self.source_world))),
            "planner_ms": float(ms),
            "components": components,
            "mixture_entropy": float(ukf.gaussian_entropy(mixture_cov)),
            "belief_entropy": float(
                ukf.gaussian_entropy(cov) if belief_entropy is None else belief_entropy
            ),
            "truth_level": float(truth_level),
            "heard_share": float(heard_share),
            "updated": bool(updated),
            "playing_share": float(playing),
        }
        for name, value in values.items():
            self.rows[name].append(value)
        self.has_mixture |= mixture is not None
        if mixture is None:
            weights, means, covs = np.ones(1), np.asarray(mean)[None], np.asarray(cov)[None]
        else:
            weights, means, covs = mixture.weights, mixture.means, mixture.covs
        self.mixtures.append(
            {
                "weights": np.asarray(weights, dtype=float),
                "means": head_to_world(means, pose),
                "covs": rot @ covs @ rot.T,
            }
        )
        self.likelihoods.append(likelihood)

    def build(
        self,
        wall_s: float,
        extra: dict | None = None,
        *,
        identity: RunIdentity | None = None,
        likelihood_grid: np.ndarray | None = None,
        goal_world: np.ndarray | None = None,
        goal_tolerance_m: float = 0.1,
        sources: SourcesRecord | None = None,
        belief: str = "gmukf",
    ) -> RunRecord:
        """The `RunRecord` of the steps logged, with the run's facts (see `RunRecord`)."""
        likelihood = None
        if self.has_mixture:
            n_grid = max((len(p) for p in self.likelihoods if p is not None), default=0)
            likelihood = np.array(
                [np.full(n_grid, np.nan) if p is None else p for p in self.likelihoods]
            )
        return RunRecord(
            **{name: np.array(values) for name, values in self.rows.items()},
            source_world=self.source_world,
            wall_s=wall_s,
            identity=identity,
            extra=dict(extra or {}),
            mixtures=tuple(self.mixtures) if self.has_mixture else None,
            likelihood=likelihood,
            likelihood_grid=likelihood_grid,
            goal_world=None if goal_world is None else np.array(goal_world, dtype=float),
            goal_tolerance_m=float(goal_tolerance_m),
            sources=sources,
            belief=belief,
        )
