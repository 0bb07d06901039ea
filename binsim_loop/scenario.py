"""Scenario files (TOML): every key, its default, unit and check, in one place.

A scenario is a TOML file with top-level ``name`` and ``seed`` and the sections below. Every key
is optional; what is not given takes the default written here. `load_scenario` reads a file,
applies ``--set key=value`` overrides, checks every value and returns a frozen `Scenario`.
Relative paths are relative to the scenario file. `reference_markdown` prints this table for the
README.

A mistake (unknown or misspelt key, wrong type, out-of-range value) raises `ScenarioError` with
one line naming the key: ``paper.toml: planner.horizon: must be an integer >= 1, got 0``.
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from binsim_loop.errors import ScenarioError

__all__ = [
    "Scenario",
    "default_hrir_path",
    "shipped_scenario",
    "load_scenario",
    "parse_override",
    "reference_markdown",
    "scenario_from_dict",
]

HRIR_FILE = "mit_kemar_normal_pinna.sofa"


def _shipped(folder: str, package: str, name: str) -> Path:
    """A file shipped with binsim-loop: in the checkout's ``folder``, else in the package."""
    checkout = Path(__file__).resolve().parents[1] / folder / name
    if checkout.is_file():
        return checkout
    from importlib.resources import files

    return Path(str(files(package) / name))


def default_hrir_path() -> Path:
    """The MIT KEMAR SOFA file shipped with the package (or beside it in a checkout)."""
    return _shipped("hrir", "binsim_loop._hrir_data", HRIR_FILE)


def shipped_scenario(name: str) -> Path:
    """A scenario shipped with binsim-loop, e.g. ``shipped_scenario("paper_fig2.toml")``."""
    return _shipped("scenarios", "binsim_loop._scenarios", name)


# --------------------------------------------------------------------------- checks
# Each check takes (value, key) and returns the normalised value or raises ScenarioError
# (without the file name, which load_scenario adds).


def _fail(key: str, what: str, value: Any) -> None:
    raise ScenarioError(f"{key}: {what}, got {value!r}")


def _number(lo=-np.inf, hi=np.inf, lo_open=False, optional=False):
    parts = []
    if np.isfinite(lo):
        parts.append(f"> {lo:g}" if lo_open else f">= {lo:g}")
    if np.isfinite(hi):
        parts.append(f"<= {hi:g}")
    what = "must be a number" + (" " + " and ".join(parts) if parts else "")

    def check(value, key):
        if value is None and optional:
            return None
        if isinstance(value, bool) or not isinstance(value, int | float):
            _fail(key, "must be a number", value)
        value = float(value)
        if not np.isfinite(value) or value < lo or value > hi or (lo_open and value == lo):
            _fail(key, what, value)
        return value

    return check


def _integer(lo=-(2**62), hi=2**62):
    def check(value, key):
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(key, "must be an integer", value)
        if value < lo or value > hi:
            _fail(
                key, f"must be an integer >= {lo}" + (f" and <= {hi}" if hi < 2**62 else ""), value
            )
        return value

    return check


def _choice(*options):
    def check(value, key):
        if value not in options:
            _fail(key, "must be one of " + ", ".join(repr(o) for o in options), value)
        return value

    return check


def _boolean(value, key):
    if not isinstance(value, bool):
        _fail(key, "must be true or false", value)
    return value


def _text(value, key):
    if not isinstance(value, str):
        _fail(key, "must be a string", value)
    return value


def _vector(n, lo=-np.inf, hi=np.inf):
    def check(value, key):
        if (
            not isinstance(value, list | tuple)
            or len(value) != n
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        ):
            _fail(key, f"must be a list of {n} numbers", value)
        out = tuple(float(v) for v in value)
        if any(not np.isfinite(v) or v < lo or v > hi for v in out):
            _fail(key, f"must hold numbers between {lo:g} and {hi:g}", value)
        return out

    return check


def _optional_vector(n, lo=-np.inf, hi=np.inf):
    vector = _vector(n, lo, hi)

    def check(value, key):
        return None if value is None else vector(value, key)

    return check


def _covariance(value, key):
    ok = isinstance(value, list | tuple) and len(value) == 2
    ok = ok and all(isinstance(row, list | tuple) and len(row) == 2 for row in value)
    ok = ok and all(
        not isinstance(v, bool) and isinstance(v, int | float) for r in value for v in r
    )
    if not ok:
        _fail(key, "must be a 2x2 matrix [[pyy, pyz], [pzy, pzz]] in m^2", value)
    cov = np.array(value, dtype=float)
    if not np.allclose(cov, cov.T, rtol=1e-9, atol=0):
        _fail(key, "must be symmetric", value)
    if np.any(np.linalg.eigvalsh(cov) <= 0):
        _fail(key, "must be positive definite", value)
    return tuple(tuple(row) for row in cov.tolist())


def _waypoints(value, key):
    if value is None:
        return None
    if not isinstance(value, list | tuple) or len(value) < 1:
        _fail(key, "must be a list of [t_s, y, z, heading_deg]", value)
    rows = []
    for row in value:
        if (
            not isinstance(row, list | tuple)
            or len(row) != 4
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in row)
        ):
            _fail(key, "must be a list of [t_s, y, z, heading_deg] rows", row)
        rows.append(tuple(float(v) for v in row))
    times = [r[0] for r in rows]
    if times[0] < 0 or any(b <= a for a, b in zip(times, times[1:], strict=False)):
        _fail(key, "times must start at >= 0 and increase", times)
    return tuple(rows)


def _optional_path(value, key):
    if value is None:
        return None
    return _text(value, key)


def _range(value, key):
    lo, hi = _vector(2, lo=0)(value, key)
    if not 0 < lo < hi:
        _fail(key, "must be [min, max] with 0 < min < max, in metres", value)
    return (lo, hi)


def _key(doc: str, default: Any, check, unit: str = "") -> Any:
    """A scenario key: its default, documentation, unit and check."""
    return field(default=default, metadata={"doc": doc, "check": check, "unit": unit})


# --------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class AudioConfig:
    """``[audio]``: sampling, HRIRs, sensor noise."""

    fs: int = _key("sample rate of everything rendered", 44100, _integer(8000, 192000), "Hz")
    hrir: str | None = _key(
        "SOFA SimpleFreeFieldHRIR file, relative to the scenario (default: MIT KEMAR)",
        None,
        _optional_path,
    )
    snr_db: float | None = _key(
        "sensor noise, ears' mean power over noise power per ear; omit for none",
        None,
        _number(-40, 120, optional=True),
        "dB",
    )
    block: int = _key("filter-update and crossfade interval", 256, _integer(16, 1024), "samples")


@dataclass(frozen=True)
class SourceConfig:
    """``[source]``: where the source is and what it plays."""

    position: tuple = _key("(y, z) in the world frame F_0", (1.5, 1.5), _vector(2), "m")
    signal: str = _key(
        '"bandpass_noise" or "file"', "bandpass_noise", _choice("bandpass_noise", "file")
    )
    center_hz: float = _key("centre of the noise band", 1000.0, _number(1, lo_open=True), "Hz")
    bandwidth_hz: float = _key("width of the noise band", 1000.0, _number(0, lo_open=True), "Hz")
    file: str | None = _key(
        'mono WAV when signal = "file", relative to the scenario', None, _optional_path
    )
    loop: bool = _key("repeat a file shorter than the run", True, _boolean)


@dataclass(frozen=True)
class HeadConfig:
    """``[head]``: the initial pose, or a scripted motion for ``binsim-loop render``."""

    position: tuple = _key("initial (y, z) in the world frame", (0.0, 0.0), _vector(2), "m")
    heading_deg: float = _key("initial heading, positive = turned right", 0.0, _number(), "deg")
    waypoints: tuple | None = _key(
        "[[t_s, y, z, heading_deg], ...], linearly interpolated (render only)", None, _waypoints
    )
    duration_s: float | None = _key(
        "length of a render (default: the last waypoint, or run.steps x run.dt)",
        None,
        _number(0, 3600, lo_open=True, optional=True),
        "s",
    )


@dataclass(frozen=True)
class RunConfig:
    """``[run]``: the closed loop's length and fidelity."""

    steps: int = _key("control steps", 25, _integer(1, 100000))
    dt: float = _key("duration of one control step", 1.0, _number(0.05, 60), "s")
    measurement: str = _key(
        '"audio" (renderer + cues) or "model" (eq. (2))', "audio", _choice("audio", "model")
    )
    truth: str = _key(
        '"source": the source is at source.position; "prior": drawn from the prior per run',
        "source",
        _choice("source", "prior"),
    )
    listen_s: float = _key(
        "audio analysed at the end of each step, head still",
        0.5,
        _number(0.02, 60, lo_open=True),
        "s",
    )


@dataclass(frozen=True)
class PriorConfig:
    """``[prior]``: the initial belief, in the head frame F_0."""

    kind: str = _key(
        '"gaussian" or "listen" (a mixture from the first listen)',
        "gaussian",
        _choice("gaussian", "listen"),
    )
    mean: tuple = _key("mean (e_y, e_z)", (1.06, 1.06), _vector(2), "m")
    cov: tuple = _key(
        "covariance [[pyy, pyz], [pzy, pzz]]", ((0.126, 0.124), (0.124, 0.126)), _covariance, "m^2"
    )
    range_m: tuple = _key('ranges spanned by a "listen" prior', (0.5, 5.0), _range, "m")
    n_ranges: int = _key('components per azimuth mode of a "listen" prior', 6, _integer(1, 64))


@dataclass(frozen=True)
class PlannerConfig:
    """``[planner]``: the strategy and the N-step planner's model and limits."""

    strategy: str = _key(
        "nstep, static, random or rotate_toward",
        "nstep",
        _choice("nstep", "static", "random", "rotate_toward"),
    )
    horizon: int = _key("N of the N-step planner", 3, _integer(1, 12))
    r_max: float = _key("largest translation per step", 0.1, _number(0), "m")
    phi_max_deg: float = _key("largest rotation per step", 15.0, _number(0, 180), "deg")
    itd_noise_us: float = _key("sqrt(R) of eq. (2)", 30.0, _number(0, 10000, lo_open=True), "us")
    itd_model: str = _key(
        "h of eq. (2): woodworth, fitted_woodworth or sine",
        "woodworth",
        _choice("woodworth", "fitted_woodworth", "sine"),
    )
    head_radius_m: float = _key("Woodworth head radius", 0.0875, _number(0.01, 0.5), "m")
    sound_speed: float = _key(
        "speed of sound (renderer and model)", 343.0, _number(100, 2000), "m/s"
    )
    ut_alpha: float = _key(
        "sigma-point spread alpha (planner and filter)", 1.0, _number(0, 10, lo_open=True)
    )
    ut_beta: float = _key("sigma-point beta", 2.0, _number(0, 10))
    ut_kappa: float = _key("sigma-point kappa", 0.0, _number(-1.9, 100))
    receding: bool = _key(
        "re-plan every step (receding horizon); false: plan once, apply the N controls open loop",
        True,
        _boolean,
    )
    random_starts: int = _key(
        "starts of the optimiser: the lowest of a seeded screen of random and heuristic "
        "sequences (the receding horizon's warm start comes on top)",
        3,
        _integer(1, 100),
    )
    reward: str = _key(
        '"paper": J_N of eqs. (8)-(9); "filter": the entropy the UKF will have after N steps',
        "paper",
        _choice("paper", "filter"),
    )
    belief: str = _key(
        '"handoff": plan on the filter\'s hand-off Gaussian; "mixture": on the whole mixture '
        "(the components' rewards weight-averaged; measured better on listen priors)",
        "mixture",
        _choice("handoff", "mixture"),
    )
    goal: tuple | None = _key(
        "a position to reach on the way, (y, z) in the world frame F_0 (omit for none)",
        None,
        _optional_vector(2, -1000, 1000),
        "m",
    )
    goal_weight: float = _key(
        "lambda: weight of the distance left to the goal after the N steps, against the "
        "expected entropy (0: localize only)",
        0.0,
        _number(0, 1000),
        "nats/m",
    )
    goal_tolerance_m: float = _key(
        "within this distance the goal counts as reached", 0.1, _number(0.001, 100), "m"
    )
    walls: bool = _key(
        "in a room, plan every step to keep the head 0.1 m from the walls (false: the loop "
        "shortens a step that would come closer)",
        True,
        _boolean,
    )


@dataclass(frozen=True)
class FilterConfig:
    """``[filter]``: the (Gaussian-mixture) square-root UKF."""

    q_std_m: float = _key("dynamic noise of eq. (1), per step and axis", 0.005, _number(0), "m")
    handoff: str = _key(
        "Gaussian given to the planner", "max_weight", _choice("max_weight", "moment_matched")
    )
    max_components: int = _key("cap on mixture components", 16, _integer(1, 1000))
    prune_below: float = _key("drop components lighter than this", 1e-3, _number(0, 1))
    merge_distance: float = _key(
        "merge components closer than this Mahalanobis distance", 0.5, _number(0)
    )


@dataclass(frozen=True)
class CuesConfig:
    """``[cues]``: the azimuth pseudo-likelihood."""

    extractor: str = _key('"hrtf" (Portello et al.) or "gcc"', "hrtf", _choice("hrtf", "gcc"))
    frame_s: float = _key("analysis frame", 0.02, _number(0.002, 1, lo_open=True), "s")
    hrir: str | None = _key(
        "the listener's model of its own head: SOFA file the cue extractor is calibrated on and "
        "the ITD model fitted to, relative to the scenario (default: audio.hrir, the head that "
        "hears)",
        None,
        _optional_path,
    )
    min_sigma_deg: float | None = _key(
        "narrowest azimuth mode of the pseudo-likelihood, how far the listener trusts its model; "
        "default 1 when cues.hrir is the head that hears, else 2",
        None,
        _number(1, 45, optional=True),
        "deg",
    )


@dataclass(frozen=True)
class RoomConfig:
    """``[room]``: a shoebox room (pyroomacoustics image sources).

    No section, or ``--set room=false``, is free field.
    """

    dimensions_m: tuple = _key(
        "length (x), width (y), height of the room",
        (5.0, 4.0, 3.0),
        _vector(3, lo=0.5, hi=200),
        "m",
    )
    origin_m: tuple = _key(
        "where the head starts (F_0's origin) on the room's floor plan (x, y)",
        (2.0, 1.5),
        _vector(2, lo=0),
        "m",
    )
    heading_deg: float = _key(
        "direction F_0 faces, from the room's x axis towards its y axis",
        0.0,
        _number(-360, 360),
        "deg",
    )
    ear_height_m: float = _key(
        "height of the ears above the floor", 1.2, _number(0, lo_open=True), "m"
    )
    source_height_m: float = _key(
        "height of the source above the floor", 1.2, _number(0, lo_open=True), "m"
    )
    rt60_s: float | None = _key(
        "target reverberation time (inverse Sabine); omit to use materials",
        None,
        _number(0.05, 20, optional=True),
        "s",
    )
    materials: str | None = _key(
        "pyroomacoustics material of every wall, when rt60_s is omitted", None, _optional_path
    )
    max_order: int = _key("image-source order", 3, _integer(0, 30))
    air_absorption: bool = _key("air absorption of the paths", True, _boolean)
    tail: bool = _key("add the late reverberant tail", True, _boolean)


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
    "name": ("scenario name, for logs (default: the file name)", None, _text, ""),
    "seed": ("seed of every random draw", 1, _integer(0, 2**63 - 1), ""),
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

    @property
    def hrir_path(self) -> Path:
        """The SOFA file to use, resolved."""
        return Path(self.audio.hrir) if self.audio.hrir else default_hrir_path()

    @property
    def cue_hrir_path(self) -> Path:
        """The SOFA file the cues are calibrated on (``cues.hrir``, default `hrir_path`)."""
        return Path(self.cues.hrir) if self.cues.hrir else self.hrir_path

    def to_dict(self) -> dict:
        """Every key with its resolved value, for ``summary.json`` and ``render.json``."""
        out = {"name": self.name, "seed": self.seed}
        for section in SECTIONS:
            value = getattr(self, section)
            out[section] = None if value is None else _plain(dataclasses.asdict(value))
        out["audio"]["hrir"] = str(self.hrir_path)
        out["cues"]["hrir"] = str(self.cue_hrir_path)
        return out

    def replace(self, **changes) -> Scenario:
        """A copy with sections or top-level values replaced (dataclasses.replace)."""
        return dataclasses.replace(self, **changes)


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


def _unknown(key: str, known: list[str]) -> ScenarioError:
    close = difflib.get_close_matches(key, known, n=1)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return ScenarioError(f"unknown key {key}{hint}")


def scenario_from_dict(
    data: dict, base: Path | None = None, default_name: str = "scenario"
) -> Scenario:
    """Check a scenario given as nested dicts (as TOML parses it).

    Parameters
    ----------
    data : dict
        ``{"name": ..., "seed": ..., "audio": {...}, ...}``; anything left out takes its default.
    base : Path, optional
        Folder that relative paths are relative to.
    default_name : str

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Naming the first key that is wrong.
    """
    all_keys = list(TOP_LEVEL) + list(SECTIONS)
    all_keys += [f"{s}.{f.name}" for s, c in SECTIONS.items() for f in dataclasses.fields(c)]
    values: dict[str, Any] = {}
    data = {k: v for k, v in data.items() if not (k in OPTIONAL_SECTIONS and v is False)}
    for key, value in data.items():
        if key in TOP_LEVEL:
            values[key] = TOP_LEVEL[key][2](value, key)
        elif key in SECTIONS:
            if not isinstance(value, dict):
                raise ScenarioError(f"{key}: must be a section [{key}], got {value!r}")
        else:
            raise _unknown(key, all_keys)
    sections = {}
    for name, cls in SECTIONS.items():
        if name in OPTIONAL_SECTIONS and name not in data:
            sections[name] = None
            continue
        given = dict(data.get(name, {}))
        kwargs = {}
        for f in dataclasses.fields(cls):
            if f.name in given:
                kwargs[f.name] = f.metadata["check"](given.pop(f.name), f"{name}.{f.name}")
        if given:
            raise _unknown(f"{name}.{next(iter(given))}", all_keys)
        sections[name] = cls(**kwargs)

    def resolve(p):
        return None if p is None else str(((base or Path()) / p).resolve())

    sections["audio"] = dataclasses.replace(sections["audio"], hrir=resolve(sections["audio"].hrir))
    sections["source"] = dataclasses.replace(
        sections["source"], file=resolve(sections["source"].file)
    )
    sections["cues"] = dataclasses.replace(sections["cues"], hrir=resolve(sections["cues"].hrir))
    scenario = Scenario(
        name=values.get("name", default_name),
        seed=values.get("seed", TOP_LEVEL["seed"][1]),
        **sections,
    )
    _check_together(scenario)
    return scenario


def _check_together(s: Scenario) -> None:
    """Checks that involve more than one key."""
    if s.source.signal == "file" and s.source.file is None:
        raise ScenarioError('source.file: must name a WAV file when source.signal = "file"')
    low = s.source.center_hz - s.source.bandwidth_hz / 2
    high = s.source.center_hz + s.source.bandwidth_hz / 2
    if low < 0 or high > s.audio.fs / 2:
        raise ScenarioError(
            f"source.bandwidth_hz: the band {low:g}-{high:g} Hz must lie within 0-{s.audio.fs / 2:g} Hz"
        )
    start = np.array(s.head.position)
    if s.head.waypoints:
        start = np.array(s.head.waypoints[0][1:3])
    if np.hypot(*(np.array(s.source.position) - start)) < 0.1:
        raise ScenarioError("source.position: the source is inside the head (closer than 0.1 m)")
    if s.run.listen_s > s.run.dt:
        raise ScenarioError(
            f"run.listen_s: must be <= run.dt = {s.run.dt:g} s, got {s.run.listen_s!r}"
        )


def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse one ``--set key=value``: the value in TOML syntax; a bare word is a string.

    Parameters
    ----------
    text : str
        e.g. ``planner.horizon=5``, ``source.position=[2.0,-1.0]``, ``prior.kind=listen``.

    Returns
    -------
    path : list of str
        The dotted key, split.
    value
        The parsed value.
    """
    if "=" not in text:
        raise ScenarioError(f"--set {text}: expected key=value")
    key, raw = (part.strip() for part in text.split("=", 1))
    if not key or any(not part for part in key.split(".")):
        raise ScenarioError(f"--set {text}: expected key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key.split("."), value


def load_scenario(path: str | Path, overrides: list[str] = ()) -> Scenario:
    """Read, override and check a scenario file.

    Parameters
    ----------
    path : str or Path
        A TOML file.
    overrides : list of str
        ``key=value`` strings (``--set``), applied in order after the file.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        One line: the file, the key and what is wrong.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{path}: not valid TOML ({error})") from None
    for text in overrides:
        keys, value = parse_override(text)
        node = data
        for part in keys[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ScenarioError(f"--set {text}: {part} is not a section")
        node[keys[-1]] = value
    try:
        return scenario_from_dict(data, base=path.parent, default_name=path.stem).replace(path=path)
    except ScenarioError as error:
        raise ScenarioError(f"{path}: {error}") from None


def reference_markdown() -> str:
    """Every scenario key with its default, unit and meaning, as a Markdown table."""
    lines = ["| key | default | unit | meaning |", "|---|---|---|---|"]
    for key, (doc, default, _check, unit) in TOP_LEVEL.items():
        lines.append(f"| `{key}` | `{default}` | {unit} | {doc} |")
    for name, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            default = _plain(f.default)
            shown = "—" if default is None else f"`{default}`"
            lines.append(
                f"| `{name}.{f.name}` | {shown} | {f.metadata['unit']} | {f.metadata['doc']} |"
            )
    return "\n".join(lines)
