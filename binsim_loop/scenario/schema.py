"""The scenario's sections: one frozen dataclass per TOML table, each key with its check.

A key is a dataclass field whose metadata carries its documentation, unit and check
(`binsim_loop.scenario.validators`); `SECTIONS` and `TOP_LEVEL` are the whole schema, and
`Scenario` a checked scenario built of them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from binsim_loop.constants import (
    DEFAULT_HEAD_RADIUS_M,
    DEFAULT_SOUND_SPEED,
    REWARD_NAMES,
    STRATEGY_NAMES,
)
from binsim_loop.scenario.validators import (
    ITD_MODELS,
    MAX_DURATION_S,
    MAX_GOAL_WEIGHT,
    MAX_HORIZON,
    MAX_NAME_CHARS,
    MAX_STEPS,
    MIN_BANDWIDTH_HZ,
    activity_check,
    boolean_check,
    choice_check,
    count_check,
    covariance_check,
    fail,
    integer_check,
    max_order_check,
    number_check,
    optional_path_check,
    optional_text_check,
    optional_vector_check,
    range_check,
    text_check,
    vector_check,
    waypoints_check,
)
from binsim_loop.shipped import shipped_hrir_path


def default_hrir_path() -> Path:
    """The MIT KEMAR SOFA file shipped with the package (`binsim_loop.shipped`)."""
    return shipped_hrir_path()


def _key(doc: str, default: Any, check, unit: str = "") -> Any:
    """A scenario key: its default, documentation, unit and check."""
    return field(default=default, metadata={"doc": doc, "check": check, "unit": unit})


# --------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class AudioConfig:
    """``[audio]``: sampling, HRIRs, sensor noise."""

    fs: int = _key("sample rate of everything rendered", 44100, integer_check(8000, 192000), "Hz")
    hrir: str | None = _key(
        "SOFA SimpleFreeFieldHRIR file, relative to the scenario (default: MIT KEMAR)",
        None,
        optional_path_check,
    )
    snr_db: float | None = _key(
        "sensor noise, ears' mean power over noise power per ear; omit for none",
        None,
        number_check(-40, 120, optional=True),
        "dB",
    )
    block: int = _key(
        "filter-update and crossfade interval", 256, integer_check(16, 1024), "samples"
    )


@dataclass(frozen=True)
class SourceConfig:
    """``[source]``: where the source is and what it plays."""

    position: tuple = _key(
        "(y, z) in the world frame F_0, within 1000 m",
        (1.5, 1.5),
        vector_check(2, -1000, 1000),
        "m",
    )
    signal: str = _key(
        '"bandpass_noise" or "file"', "bandpass_noise", choice_check("bandpass_noise", "file")
    )
    center_hz: float = _key(
        "centre of the noise band (the band must fit in 0 to audio.fs / 2)",
        1000.0,
        number_check(1, 96000, lo_open=True),
        "Hz",
    )
    bandwidth_hz: float = _key(
        "width of the noise band", 1000.0, number_check(MIN_BANDWIDTH_HZ, 192000), "Hz"
    )
    file: str | None = _key(
        'mono WAV when signal = "file", relative to the scenario', None, optional_path_check
    )
    loop: bool = _key("repeat a file shorter than the run", True, boolean_check)
    activity: Any = _key(
        'when the source plays: "always"; [[t_on_s, t_off_s], ...] on the source\'s clock '
        '(silent outside, 5 ms ramps); or "signal": its own envelope (a WAV with pauses)',
        "always",
        activity_check,
        "s",
    )


def _name(value, key):
    if not isinstance(value, str) or not value.strip():
        fail(key, "every [[sources]] table needs a name (a non-empty string)", value)
    if any(ord(c) < 32 or ord(c) == 127 for c in value) or len(value) > MAX_NAME_CHARS:
        fail(key, f"must be a short name (at most {MAX_NAME_CHARS} printable characters)", value)
    return value


_name.allowed = f"a non-empty string of at most {MAX_NAME_CHARS} characters, unique"


@dataclass(frozen=True)
class SourcesEntry(SourceConfig):
    """One ``[[sources]]`` table: the ``[source]`` keys, a name and a level."""

    name: str = _key(
        "what the source is called in the outputs; required, unique ([[sources]] only)",
        None,
        _name,
    )
    level_db: float = _key(
        "level against the other sources: the signal's unit RMS times 10^(level_db/20) "
        "([[sources]] only)",
        0.0,
        number_check(-60, 60),
        "dB",
    )


@dataclass(frozen=True)
class TrackingConfig:
    """``[tracking]``: how a scene of several sources is tracked (with ``[[sources]]``).

    A bank of Gaussian-mixture srUKFs, one per believed source, the modes of each window's
    pseudo-likelihood associated with them by joint integrated probabilistic data association
    (`binsim_loop.estimation.association`, `binsim_loop.estimation.bank`).
    """

    count: int | None = _key(
        "how many sources there are, when known (it must be the number of [[sources]] tables); "
        'omit, or "estimated", to estimate it (tracks are born from unexplained modes and die '
        "unconfirmed)",
        None,
        count_check,
    )
    detection_probability: float = _key(
        "probability that a window which heard something shows a source's mode, when no "
        "other source's mode shows",
        0.9,
        number_check(0.01, 0.99),
    )
    masked_detection_probability: float = _key(
        "the same when another source's mode shows (a louder source masks a quieter one; a "
        "paused one shows nothing)",
        0.5,
        number_check(0.01, 0.99),
    )
    clutter_rate: float = _key(
        "expected detections per window that come from no source", 1.0, number_check(1e-6, 100)
    )
    clutter_weight: float = _key(
        "mean share of its window's cells a detection of no source holds (a source's is "
        "taken as uniform)",
        0.05,
        number_check(1e-3, 1),
    )
    birth_existence: float = _key(
        "count unknown: probability that a mode no belief explains is a new source, before "
        "it is heard",
        0.1,
        number_check(1e-4, 0.99),
    )
    survival_probability: float = _key(
        "probability that a source is still there one step later", 0.999, number_check(0.5, 1)
    )
    confirm_existence: float = _key(
        "a belief counts as a source at or above this existence probability",
        0.5,
        number_check(0.01, 0.99),
    )
    death_existence: float = _key(
        "a belief below this existence probability is dropped", 0.02, number_check(1e-6, 0.5)
    )
    resolution_deg: float = _key(
        "modes closer than this, or this close to each other's front/back mirror, are one "
        "source's detection",
        10.0,
        number_check(0, 90),
        "deg",
    )
    min_detection_weight: float = _key(
        "detections lighter than this share of their window are left out (scattered votes of "
        "noise)",
        0.03,
        number_check(0, 1),
    )
    separation_weight: float = _key(
        "the planner's cost of two believed sources in line (too close in azimuth to be told "
        "apart), per step (0: none)",
        1.0,
        number_check(0, 100),
        "nats",
    )
    separation_deg: float = _key(
        "the angle between two sources, seen from the head, within which they count as in line "
        "(the width of that cost)",
        20.0,
        number_check(0.1, 90),
        "deg",
    )
    plan_weights: str = _key(
        "the weights of the sources' expected entropies in the planner's sum: \"area\": each "
        "belief's existence times the area of its uncertainty (exp of its entropy), so that the "
        'sum is, to first order, that of the areas; "existence": its existence alone; '
        '"equal": one for every believed source',
        "area",
        choice_check("area", "existence", "equal"),
    )


@dataclass(frozen=True)
class HeadConfig:
    """``[head]``: the initial pose, or a scripted motion for ``binsim-loop render``."""

    position: tuple = _key(
        "initial (y, z) in the world frame, within 1000 m",
        (0.0, 0.0),
        vector_check(2, -1000, 1000),
        "m",
    )
    heading_deg: float = _key(
        "initial heading, positive = turned right", 0.0, number_check(-3600, 3600), "deg"
    )
    waypoints: tuple | None = _key(
        "[[t_s, y, z, heading_deg], ...], linearly interpolated (render only); t_s increasing "
        "in 0-7200 s, y and z within 1000 m, at most 100000 rows",
        None,
        waypoints_check,
    )
    duration_s: float | None = _key(
        "length of a render, at least one audio.block (default: the last waypoint, or "
        "run.steps x run.dt)",
        None,
        number_check(0, MAX_DURATION_S, lo_open=True, optional=True),
        "s",
    )


@dataclass(frozen=True)
class RunConfig:
    """``[run]``: the closed loop's length and fidelity."""

    steps: int = _key(
        "control steps (in audio mode run.steps x run.dt <= 7200 s)",
        25,
        integer_check(1, MAX_STEPS),
    )
    dt: float = _key("duration of one control step", 1.0, number_check(0.05, 60), "s")
    measurement: str = _key(
        '"audio" (renderer + cues) or "model" (eq. (2))', "audio", choice_check("audio", "model")
    )
    truth: str = _key(
        '"source": the source is at source.position; "prior": drawn from the prior per run',
        "source",
        choice_check("source", "prior"),
    )
    listen_s: float = _key(
        "audio analysed at the end of each step, head still (<= run.dt, >= cues.frame_s)",
        0.5,
        number_check(0.02, 60, lo_open=True),
        "s",
    )


@dataclass(frozen=True)
class PriorConfig:
    """``[prior]``: the initial belief, in the head frame F_0."""

    kind: str = _key(
        '"gaussian" or "listen" (a mixture from the first listen)',
        "gaussian",
        choice_check("gaussian", "listen"),
    )
    mean: tuple = _key(
        "mean (e_y, e_z), within 1000 m", (1.06, 1.06), vector_check(2, -1000, 1000), "m"
    )
    cov: tuple = _key(
        "covariance [[pyy, pyz], [pzy, pzz]], eigenvalues 1e-8 to 1e6",
        ((0.126, 0.124), (0.124, 0.126)),
        covariance_check,
        "m^2",
    )
    range_m: tuple = _key('ranges spanned by a "listen" prior', (0.5, 5.0), range_check, "m")
    n_ranges: int = _key('components per azimuth mode of a "listen" prior', 6, integer_check(1, 64))


@dataclass(frozen=True)
class PlannerConfig:
    """``[planner]``: the strategy and the N-step planner's model and limits."""

    strategy: str = _key(
        "nstep, static, random or rotate_toward",
        "nstep",
        choice_check(*STRATEGY_NAMES),
    )
    horizon: int = _key("N of the N-step planner", 3, integer_check(1, MAX_HORIZON))
    r_max: float = _key("largest translation per step", 0.1, number_check(0, 10, lo_open=True), "m")
    phi_max_deg: float = _key(
        "largest rotation per step", 15.0, number_check(0, 180, lo_open=True), "deg"
    )
    itd_noise_us: float = _key("sqrt(R) of eq. (2)", 30.0, number_check(1, 10000), "us")
    itd_model: str = _key(
        "h of eq. (2): woodworth, fitted_woodworth or sine",
        "woodworth",
        choice_check(*ITD_MODELS),
    )
    head_radius_m: float = _key(
        "Woodworth head radius", DEFAULT_HEAD_RADIUS_M, number_check(0.01, 0.5), "m"
    )
    sound_speed: float = _key(
        "speed of sound (renderer and model)", DEFAULT_SOUND_SPEED, number_check(100, 2000), "m/s"
    )
    ut_alpha: float = _key(
        "sigma-point spread alpha (planner and filter)", 1.0, number_check(0.01, 10)
    )
    ut_beta: float = _key("sigma-point beta", 2.0, number_check(0, 10))
    ut_kappa: float = _key("sigma-point kappa", 0.0, number_check(0, 100))
    receding: bool = _key(
        "re-plan every step (receding horizon); false: plan once, apply the N controls open loop",
        True,
        boolean_check,
    )
    random_starts: int = _key(
        "starts of the optimiser: the lowest of a seeded screen of random and heuristic "
        "sequences (the receding horizon's warm start comes on top)",
        3,
        integer_check(1, 100),
    )
    reward: str = _key(
        '"paper": J_N of eqs. (8)-(9); "filter": the entropy the UKF will have after N steps; '
        '"bayes": the entropy the exact posterior will have (a grid)',
        "paper",
        choice_check(*REWARD_NAMES),
    )
    belief: str = _key(
        '"handoff": plan on the filter\'s hand-off Gaussian; "mixture": on the whole mixture '
        "(the components' rewards weight-averaged)",
        "mixture",
        choice_check("handoff", "mixture"),
    )
    goal: tuple | None = _key(
        "a position to reach on the way, (y, z) in the world frame F_0, within 1000 m (omit "
        "for none)",
        None,
        optional_vector_check(2, -1000, 1000),
        "m",
    )
    goal_weight: float = _key(
        "lambda: weight of the distance left to the goal after the N steps, against the "
        "expected entropy (0: localize only)",
        0.0,
        number_check(0, MAX_GOAL_WEIGHT),
        "nats/m",
    )
    goal_tolerance_m: float = _key(
        "within this distance the goal counts as reached", 0.1, number_check(0.001, 100), "m"
    )
    walls: bool = _key(
        "in a room, plan every step to keep the head 0.1 m from the walls (false: the loop "
        "shortens a step that would come closer)",
        True,
        boolean_check,
    )
    min_source_distance_m: float = _key(
        "plan every step to keep the head this far from where it believes the source is (0: "
        "the head may drive onto it)",
        0.3,
        number_check(0, 100),
        "m",
    )


@dataclass(frozen=True)
class FilterConfig:
    """``[filter]``: the belief on the source: the (Gaussian-mixture) srUKF, a grid, particles."""

    kind: str = _key(
        '"gmukf": the square-root UKF (a Gaussian mixture of them in audio mode); "grid": the '
        'posterior on a grid that follows it; "particle": SIR particles',
        "gmukf",
        choice_check("gmukf", "grid", "particle"),
    )
    grid_points: int = _key(
        "grid points per axis (filter.kind = grid)", 101, integer_check(16, 1001)
    )
    particles: int = _key(
        "particle count (filter.kind = particle)", 4000, integer_check(100, 10**6)
    )
    resample_below: float = _key(
        "resample the particles when their effective size falls below this share of them",
        0.5,
        number_check(0, 1, lo_open=True),
    )
    q_std_m: float = _key(
        "dynamic noise of eq. (1), per step and axis", 0.005, number_check(0, 10), "m"
    )
    handoff: str = _key(
        "Gaussian given to the planner", "max_weight", choice_check("max_weight", "moment_matched")
    )
    max_components: int = _key("cap on mixture components", 16, integer_check(1, 1000))
    prune_below: float = _key("drop components lighter than this", 1e-3, number_check(0, 0.5))
    merge_distance: float = _key(
        "merge components closer than this Mahalanobis distance", 0.5, number_check(0, 100)
    )


@dataclass(frozen=True)
class CuesConfig:
    """``[cues]``: the azimuth pseudo-likelihood."""

    extractor: str = _key('"hrtf" (Portello et al.) or "gcc"', "hrtf", choice_check("hrtf", "gcc"))
    frame_s: float = _key(
        "analysis frame (4 x the 1 ms lag, rounded up to samples, at least; <= run.listen_s)",
        0.02,
        number_check(0.005, 1),
        "s",
    )
    hrir: str | None = _key(
        "the listener's model of its own head: SOFA file the cue extractor is calibrated on and "
        "the ITD model fitted to, relative to the scenario (default: audio.hrir, the head that "
        "hears)",
        None,
        optional_path_check,
    )
    min_heard_share: float = _key(
        "share of a listening window's frames that must hear the source (tested against the "
        "sensor noise at a 1 % false-alarm rate) for the window to update the belief",
        0.5,
        number_check(0, 1),
    )
    tail_gate_db: float = _key(
        "a frame hears the source only within this of the step's loudest frame so far: keeps "
        "out a room's tail once the source has stopped (it falls 60 dB per reverberation time)",
        20.0,
        number_check(0, 200, lo_open=True),
        "dB",
    )
    min_sigma_deg: float | None = _key(
        "narrowest azimuth mode of the pseudo-likelihood, how far the listener trusts its model; "
        "default 1 when cues.hrir is the head that hears, else 2",
        None,
        number_check(1, 45, optional=True),
        "deg",
    )
    center_hz: float | None = _key(
        "centre of the band the cues are analysed in (default: source.center_hz; with "
        "[[sources]], the band spanning all of theirs)",
        None,
        number_check(1, 96000, lo_open=True, optional=True),
        "Hz",
    )
    bandwidth_hz: float | None = _key(
        "width of that band (default: source.bandwidth_hz, or spanning the [[sources]])",
        None,
        number_check(MIN_BANDWIDTH_HZ, 192000, optional=True),
        "Hz",
    )


@dataclass(frozen=True)
class RoomConfig:
    """``[room]``: a shoebox room (pyroomacoustics image sources).

    No section, or ``--set room=false``, is free field.
    """

    dimensions_m: tuple = _key(
        "length (x), width (y), height of the room",
        (5.0, 4.0, 3.0),
        vector_check(3, lo=0.5, hi=200),
        "m",
    )
    origin_m: tuple = _key(
        "F_0's origin on the room's floor plan (x, y); the head starts at head.position from it",
        (2.0, 1.5),
        vector_check(2, lo=0, hi=200),
        "m",
    )
    heading_deg: float = _key(
        "direction F_0 faces, from the room's x axis towards its y axis",
        0.0,
        number_check(-360, 360),
        "deg",
    )
    ear_height_m: float = _key(
        "height of the ears above the floor", 1.2, number_check(0, 200, lo_open=True), "m"
    )
    source_height_m: float = _key(
        "height of the source above the floor", 1.2, number_check(0, 200, lo_open=True), "m"
    )
    rt60_s: float | None = _key(
        "target reverberation time (inverse Sabine), at most 3 s (the tail's cost grows with "
        "it); omit to use materials",
        None,
        number_check(0.05, 3, optional=True),
        "s",
    )
    materials: str | None = _key(
        "pyroomacoustics material of every wall, when rt60_s is omitted", None, optional_text_check
    )
    max_order: int = _key(
        "image-source order (at most 6: 377 image sources)",
        3,
        max_order_check,
    )
    air_absorption: bool = _key("air absorption of the paths", True, boolean_check)
    tail: bool = _key("add the late reverberant tail", True, boolean_check)

    def shoebox(self, sound_speed: float | None = DEFAULT_SOUND_SPEED):
        """The room as the room numerics take it: plain SI units, nothing of the scenario.

        Parameters
        ----------
        sound_speed : float or None, m/s
            For turning a target ``rt60_s`` into the walls' absorption (inverse Sabine); None:
            the geometry alone, the absorption left unresolved.

        Returns
        -------
        binsim_loop.audio.room.Shoebox
        """
        import pyroomacoustics as pra

        from binsim_loop.audio.room import Shoebox

        absorption = None
        if self.rt60_s is not None and sound_speed is not None:
            absorption, _ = pra.inverse_sabine(self.rt60_s, self.dimensions_m, c=sound_speed)
        return Shoebox(
            dimensions_m=tuple(float(d) for d in self.dimensions_m),
            origin_m=tuple(float(d) for d in self.origin_m),
            heading_rad=float(np.deg2rad(self.heading_deg)),
            ear_height_m=float(self.ear_height_m),
            source_height_m=float(self.source_height_m),
            absorption=None if absorption is None else float(absorption),
            material=self.materials,
            max_order=int(self.max_order),
            air_absorption=bool(self.air_absorption),
            tail=bool(self.tail),
        )


SECTIONS = {
    "audio": AudioConfig,
    "source": SourceConfig,
    "head": HeadConfig,
    "run": RunConfig,
    "prior": PriorConfig,
    "planner": PlannerConfig,
    "filter": FilterConfig,
    "cues": CuesConfig,
    "room": RoomConfig,
}
#: Sections that are None unless the file has them.
OPTIONAL_SECTIONS = {"room"}
TOP_LEVEL = {
    "name": ("scenario name, for logs (default: the file name)", None, text_check, ""),
    "seed": ("seed of every random draw", 1, integer_check(0, 2**63 - 1), ""),
}


@dataclass(frozen=True)
class Scenario:
    """A checked scenario: sections of frozen dataclasses, paths resolved."""

    name: str
    seed: int
    audio: AudioConfig
    source: SourceConfig
    head: HeadConfig
    run: RunConfig
    prior: PriorConfig
    planner: PlannerConfig
    filter: FilterConfig
    cues: CuesConfig
    room: RoomConfig | None = None
    path: Path | None = None
    sources: tuple[SourcesEntry, ...] | None = None
    tracking: TrackingConfig | None = None

    @property
    def hrir_path(self) -> Path:
        """The SOFA file to use, resolved."""
        return Path(self.audio.hrir) if self.audio.hrir else default_hrir_path()

    @property
    def cue_hrir_path(self) -> Path:
        """The SOFA file the cues are calibrated on (``cues.hrir``, default `hrir_path`)."""
        return Path(self.cues.hrir) if self.cues.hrir else self.hrir_path

    @property
    def all_sources(self) -> tuple[SourceConfig, ...]:
        """Every source of the scene: the ``[[sources]]`` tables, or the one ``[source]``."""
        return (self.source,) if self.sources is None else self.sources

    @property
    def cue_band(self) -> tuple[float, float]:
        """The band the cues are analysed in, ``(center_hz, bandwidth_hz)``, Hz.

        ``cues.center_hz`` and ``cues.bandwidth_hz`` where given; else the source's band, or
        the band spanning every ``[[sources]]`` table's.
        """
        low = min(src.center_hz - src.bandwidth_hz / 2 for src in self.all_sources)
        high = max(src.center_hz + src.bandwidth_hz / 2 for src in self.all_sources)
        center = (low + high) / 2 if self.sources is not None else self.source.center_hz
        width = high - low if self.sources is not None else self.source.bandwidth_hz
        if self.cues.center_hz is not None:
            center = self.cues.center_hz
        if self.cues.bandwidth_hz is not None:
            width = self.cues.bandwidth_hz
        return center, width

    def to_dict(self) -> dict:
        """Every key with its resolved value, for ``summary.json`` and ``render.json``.

        A scene of ``[[sources]]`` lists them under ``sources`` (and ``source`` is the first of
        them), with its ``tracking``; a scene of one ``[source]`` has neither key.
        """
        out = {"name": self.name, "seed": self.seed}
        for section in SECTIONS:
            value = getattr(self, section)
            out[section] = None if value is None else plain_value(dataclasses.asdict(value))
        out["audio"]["hrir"] = str(self.hrir_path)
        out["cues"]["hrir"] = str(self.cue_hrir_path)
        if self.sources is not None:
            out["sources"] = [plain_value(dataclasses.asdict(src)) for src in self.sources]
            out["tracking"] = plain_value(dataclasses.asdict(self.tracking))
        return out

    def replace(self, **changes) -> Scenario:
        """A copy with sections or top-level values replaced (dataclasses.replace)."""
        return dataclasses.replace(self, **changes)


def plain_value(value):
    """``value`` with its tuples as lists, recursively (as TOML and JSON write them)."""
    if isinstance(value, dict):
        return {k: plain_value(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [plain_value(v) for v in value]
    return value
