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
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from binsim_loop.constants import REWARD_NAMES, STRATEGY_NAMES
from binsim_loop.errors import ScenarioError, one_line
from binsim_loop.shipped import HRIR_FILE, shipped_hrir_path, shipped_scenario

__all__ = [
    "HRIR_FILE",
    "ITD_MODELS",
    "MAX_HORIZON",
    "Scenario",
    "check_value",
    "default_hrir_path",
    "shipped_hrir_path",
    "shipped_scenario",
    "load_scenario",
    "named_sources",
    "parse_override",
    "reference_markdown",
    "scenario_from_dict",
]


def default_hrir_path() -> Path:
    """The MIT KEMAR SOFA file shipped with the package (`binsim_loop.shipped`)."""
    return shipped_hrir_path()


# --------------------------------------------------------------------------- bounds
#: Farthest any position (source, head, goal, prior mean, waypoint) may be from F_0's origin, m.
MAX_DISTANCE_M = 1000.0
#: Longest sound a command renders (a render, or a run in audio mode), s.
MAX_DURATION_S = 7200.0
#: Largest |heading| of a waypoint, deg (a render may turn many times).
MAX_HEADING_DEG = 1e5
#: Most rows of head.waypoints.
MAX_WAYPOINTS = 100_000
#: Most on-intervals of source.activity.
MAX_ACTIVITY_INTERVALS = 10_000
#: Most control steps of a run (each keeps its belief, likelihood and plan in the record).
MAX_STEPS = 2000
#: Most image sources of a room (their cost grows as the order cubed; see `image_source_count`).
MAX_IMAGE_SOURCES = 400
#: Variances of the Gaussian prior, m^2.
MIN_PRIOR_VARIANCE_M2, MAX_PRIOR_VARIANCE_M2 = 1e-8, 1e6
#: Longest file name (POSIX PATH_MAX) and path component (NAME_MAX), bytes.
MAX_PATH_BYTES, MAX_NAME_BYTES = 4096, 255
#: Narrowest noise band, Hz (a few frequency bins of a 20 ms frame).
MIN_BANDWIDTH_HZ = 100.0
#: Deepest nesting of lists and tables in a scenario file or a --set value.
MAX_NESTING = 8
#: Longest text value (``name``, ``room.materials``), characters: titles and logs show them.
MAX_TEXT_CHARS = 200
#: Longest horizon N of the planner (``planner.horizon``, ``binsim-loop plan --horizon``).
MAX_HORIZON = 12
#: The models h of eq. (2) (``planner.itd_model``, ``binsim-loop plan --itd-model``).
ITD_MODELS = ("woodworth", "fitted_woodworth", "sine")
#: Largest goal weight lambda, nats per metre (``planner.goal_weight``, ``sweep``).
MAX_GOAL_WEIGHT = 1000.0
#: Nearest a source, a prior's mean or a planned belief may be to the head's centre, m.
MIN_SOURCE_DISTANCE_M = 0.1
#: Most [[sources]] tables, and most sources a bank tracks.
MAX_TRACKS = 8
#: Longest name of a [[sources]] table, characters.
MAX_NAME_CHARS = 64


def image_source_count(max_order: int) -> int:
    """Image sources of a shoebox up to ``max_order`` (|i| + |j| + |k| <= N, the direct one too)."""
    n = max_order
    return (2 * n + 1) * (2 * n * n + 2 * n + 3) // 3


#: The largest room.max_order whose image sources stay within `MAX_IMAGE_SOURCES`.
MAX_ORDER = max(n for n in range(64) if image_source_count(n) <= MAX_IMAGE_SOURCES)


# --------------------------------------------------------------------------- checks
# Each check takes (value, key) and returns the normalised value or raises ScenarioError
# (without the file name, which load_scenario adds).


#: Longest value quoted in a message, characters.
SHOWN_CHARS = 80


def shown(value: Any) -> str:
    """``value`` as TOML writes it (``true``, ``"abc"``, ``[1, 2]``), cut to one short line.

    Strings are cut to `SHOWN_CHARS`, lists and tables to 8 items and 6 levels, before they
    are spelt out, so a value of a million characters costs no more than a short one.
    """
    text = _toml_text(value, 6)
    return text if len(text) <= SHOWN_CHARS else text[: SHOWN_CHARS - 3] + "..."


def shown_argument(text: str) -> str:
    """A command-line argument as typed, for a message: one line, cut to `SHOWN_CHARS`."""
    text = one_line(text)
    return text if len(text) <= SHOWN_CHARS else text[: SHOWN_CHARS - 3] + "..."


def _toml_text(value: Any, levels: int) -> str:
    """TOML's spelling of a parsed value, bounded in length and depth."""
    import datetime
    import json

    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        if value.bit_length() > 200:
            return f"an integer of about {int(value.bit_length() * math.log10(2))} digits"
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        cut = value[: SHOWN_CHARS + 1]
        return json.dumps(cut, ensure_ascii=False)[: None if cut == value else -1] + (
            "..." if cut != value else ""
        )
    if isinstance(value, datetime.date | datetime.time):
        return value.isoformat()
    if isinstance(value, list | tuple):
        if levels <= 0:
            return "[...]"
        items = [_toml_text(v, levels - 1) for v in value[:8]]
        return "[" + ", ".join(items + (["..."] if len(value) > 8 else [])) + "]"
    if isinstance(value, dict):
        if levels <= 0:
            return "{...}"
        items = [
            f"{_toml_key(k)} = {_toml_text(v, levels - 1)}" for k, v in list(value.items())[:8]
        ]
        return "{" + ", ".join(items + (["..."] if len(value) > 8 else [])) + "}"
    if value is None:
        return "nothing"
    return repr(value)[:SHOWN_CHARS]


def _toml_key(key: Any) -> str:
    key = str(key)[:SHOWN_CHARS]
    if key and all(c.isascii() and (c.isalnum() or c in "_-") for c in key):
        return key
    return _toml_text(key, 0)


def _fail(key: str, what: str, value: Any) -> None:
    raise ScenarioError(f"{key}: {what}, got {shown(value)}")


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

    check.allowed = (", ".join(parts) if parts else "finite") + (" or omitted" if optional else "")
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

    check.allowed = f"integer >= {lo}" + (f", <= {hi}" if hi < 2**62 else "")
    return check


def _count(value, key):
    """``tracking.count``: an integer, or ``"estimated"`` (None) as when left out."""
    if value is None or value == "estimated":
        return None
    return _integer(1, MAX_TRACKS)(value, key)


_count.allowed = f'integer >= 1, <= {MAX_TRACKS}, or "estimated" (or omitted)'


def _choice(*options):
    def check(value, key):
        if not isinstance(value, str) or value not in options:
            _fail(key, "must be one of " + ", ".join(_toml_text(o, 0) for o in options), value)
        return value

    check.allowed = ", ".join(f"`{_toml_text(o, 0)}`" for o in options)
    return check


def _boolean(value, key):
    if not isinstance(value, bool):
        _fail(key, "must be true or false", value)
    return value


def _text(value, key):
    if not isinstance(value, str):
        _fail(key, "must be a string", value)
    if len(value) > MAX_TEXT_CHARS:
        raise ScenarioError(f"{key}: must be at most {MAX_TEXT_CHARS} characters, got {len(value)}")
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        _fail(key, "must not hold control characters (newline, tab, ...)", value)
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

    check.allowed = f"{n} finite numbers" + (
        f" in [{lo:g}, {hi:g}]"
        if np.isfinite(lo) and np.isfinite(hi)
        else f", >= {lo:g}"
        if np.isfinite(lo)
        else ""
    )
    return check


def _optional_vector(n, lo=-np.inf, hi=np.inf):
    vector = _vector(n, lo, hi)

    def check(value, key):
        return None if value is None else vector(value, key)

    check.allowed = vector.allowed + " or omitted"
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
    if not np.all(np.isfinite(cov)):
        _fail(key, "must hold finite numbers", value)
    if not np.allclose(cov, cov.T, rtol=1e-9, atol=0):
        _fail(key, "must be symmetric", value)
    eigenvalues = np.linalg.eigvalsh(cov)
    if np.any(eigenvalues <= 0):
        _fail(key, "must be positive definite", value)
    if eigenvalues.min() < MIN_PRIOR_VARIANCE_M2 or eigenvalues.max() > MAX_PRIOR_VARIANCE_M2:
        _fail(
            key,
            f"its variances (eigenvalues) must lie between {MIN_PRIOR_VARIANCE_M2:g} and "
            f"{MAX_PRIOR_VARIANCE_M2:g} m^2",
            value,
        )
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
        row = tuple(float(v) for v in row)
        if not all(np.isfinite(row)):
            _fail(key, "must hold finite numbers", list(row))
        if not 0 <= row[0] <= MAX_DURATION_S:
            _fail(key, f"times must lie between 0 and {MAX_DURATION_S:g} s", row[0])
        if max(abs(row[1]), abs(row[2])) > MAX_DISTANCE_M:
            _fail(key, f"y and z must lie within {MAX_DISTANCE_M:g} m of F_0's origin", list(row))
        if abs(row[3]) > MAX_HEADING_DEG:
            _fail(key, f"headings must lie within +-{MAX_HEADING_DEG:g} deg", row[3])
        rows.append(row)
        if len(rows) > MAX_WAYPOINTS:
            _fail(key, f"must hold at most {MAX_WAYPOINTS} rows", len(value))
    times = [r[0] for r in rows]
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        _fail(key, "times must increase", times)
    return tuple(rows)


def _optional_text(value, key):
    return None if value is None else _text(value, key)


def _optional_path(value, key):
    """A file name as written (resolved and checked against the disk in `check_file`)."""
    if value is None:
        return None
    if not isinstance(value, str):
        _fail(key, "must be a string", value)
    if not value:
        _fail(key, "must name a file", value)
    if "\0" in value:
        _fail(key, "must not hold a NUL character", value)
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        _fail(key, "must not hold control characters (newline, tab, ...)", value)
    if len(os.fsencode(value)) > MAX_PATH_BYTES or any(
        len(os.fsencode(part)) > MAX_NAME_BYTES for part in Path(value).parts
    ):
        _fail(
            key,
            f"is too long (at most {MAX_PATH_BYTES} bytes, {MAX_NAME_BYTES} per name)",
            value,
        )
    return value


def check_file(path: str | Path, key: str) -> Path:
    """``path`` resolved, when it is a readable regular file; else `ScenarioError` naming ``key``.

    Symbolic links are followed; a loop of them, a folder, a missing or unreadable file is
    refused in one line: ``audio.hrir: /data/kemar.sofa: a folder, not a SOFA file``.
    """
    kind = _FILE_KINDS.get(key, "audio " if key.endswith("].file") else "")
    resolved, problem = file_problem(path, kind)
    if problem:
        raise ScenarioError(f"{key}: {path_text(path)}: {problem}")
    return resolved


_FILE_KINDS = {"audio.hrir": "SOFA ", "cues.hrir": "SOFA ", "source.file": "audio "}


def path_text(path: str | Path) -> str:
    """A file name for a one-line message: control characters escaped, long names cut."""
    text = one_line(path)
    return text if len(text) <= 200 else text[:100] + "..." + text[-60:]


def file_problem(path: str | Path, kind: str = "") -> tuple[Path | None, str | None]:
    """``(resolved, None)`` for a readable regular file, else ``(None, what is wrong)``.

    ``kind`` names the file in the message: ``"SOFA "``, ``"audio "``, ``"scenario "`` or ``""``.
    """
    import errno
    import stat

    article = "an" if kind[:1].lower() in ("a", "e", "i", "o", "u") else "a"

    try:
        resolved = Path(path).resolve(strict=True)
        st = resolved.stat()
    except RuntimeError:  # Python < 3.13: a symlink loop in resolve()
        return None, "a loop of symbolic links"
    except FileNotFoundError:
        return None, f"no such {kind}file"
    except (OSError, ValueError) as error:
        if getattr(error, "errno", None) == errno.ELOOP:
            return None, "a loop of symbolic links"
        return None, f"cannot be read ({getattr(error, 'strerror', None) or error})"
    if stat.S_ISDIR(st.st_mode):
        return None, f"a folder, not {article} {kind}file"
    if not stat.S_ISREG(st.st_mode):
        return None, f"not a regular {kind}file"
    if not os.access(resolved, os.R_OK):
        return None, "cannot be read (permission denied)"
    return resolved, None


def _range(value, key):
    lo, hi = _vector(2, lo=0)(value, key)
    if not 0 < lo < hi <= MAX_DISTANCE_M:
        _fail(key, f"must be [min, max] with 0 < min < max <= {MAX_DISTANCE_M:g}, in metres", value)
    return (lo, hi)


def _max_order(value, key):
    value = _integer(0)(value, key)
    if value > MAX_ORDER:
        _fail(
            key,
            f"order {value} means {image_source_count(value)} image sources; at most "
            f"{MAX_IMAGE_SOURCES} (order {MAX_ORDER}) are computed in reasonable time",
            value,
        )
    return value


def _activity(value, key):
    """``"always"``, ``"signal"`` or a list of ``[t_on_s, t_off_s]``, increasing and disjoint."""
    if value in ("always", "signal"):
        return value
    if not isinstance(value, list | tuple):
        _fail(key, 'must be "always", "signal" or a list of [t_on_s, t_off_s]', value)
    if len(value) > MAX_ACTIVITY_INTERVALS:
        _fail(key, f"must hold at most {MAX_ACTIVITY_INTERVALS} intervals", len(value))
    rows = []
    for row in value:
        if (
            not isinstance(row, list | tuple)
            or len(row) != 2
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in row)
        ):
            _fail(key, "must be a list of [t_on_s, t_off_s] rows", row)
        on, off = (float(v) for v in row)
        if not (np.isfinite(on) and np.isfinite(off) and 0 <= on < off <= MAX_DURATION_S):
            _fail(key, f"each interval must have 0 <= t_on_s < t_off_s <= {MAX_DURATION_S:g}", row)
        if rows and on < rows[-1][1]:
            _fail(key, "intervals must be in increasing order and must not overlap", row)
        rows.append((on, off))
    return tuple(rows)


_boolean.allowed = "true or false"
_text.allowed = f"a string of at most {MAX_TEXT_CHARS} characters, no control characters"
_optional_text.allowed = _text.allowed + " or omitted"
_optional_path.allowed = (
    f"an existing readable file (no NUL or control characters; at most {MAX_PATH_BYTES} bytes, "
    f"{MAX_NAME_BYTES} per name) or omitted"
)
_covariance.allowed = "symmetric, eigenvalues in [1e-08, 1e+06]"
_waypoints.allowed = (
    "rows of 4 finite numbers: t_s in [0, 7200] increasing, y and z in [-1000, 1000], "
    "heading within +-1e+05; <= 100000 rows"
)
_range.allowed = "0 < min < max <= 1000"
_activity.allowed = (
    "`always`, `signal`, or [[t_on_s, t_off_s], ...] increasing, disjoint, in [0, 7200] s; "
    "<= 10000 intervals"
)
_max_order.allowed = "integer >= 0, <= 6 (<= 400 image sources)"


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

    position: tuple = _key(
        "(y, z) in the world frame F_0, within 1000 m", (1.5, 1.5), _vector(2, -1000, 1000), "m"
    )
    signal: str = _key(
        '"bandpass_noise" or "file"', "bandpass_noise", _choice("bandpass_noise", "file")
    )
    center_hz: float = _key(
        "centre of the noise band (the band must fit in 0 to audio.fs / 2)",
        1000.0,
        _number(1, 96000, lo_open=True),
        "Hz",
    )
    bandwidth_hz: float = _key(
        "width of the noise band", 1000.0, _number(MIN_BANDWIDTH_HZ, 192000), "Hz"
    )
    file: str | None = _key(
        'mono WAV when signal = "file", relative to the scenario', None, _optional_path
    )
    loop: bool = _key("repeat a file shorter than the run", True, _boolean)
    activity: Any = _key(
        'when the source plays: "always"; [[t_on_s, t_off_s], ...] on the source\'s clock '
        '(silent outside, 5 ms ramps); or "signal": its own envelope (a WAV with pauses)',
        "always",
        _activity,
        "s",
    )


def _name(value, key):
    if not isinstance(value, str) or not value.strip():
        _fail(key, "every [[sources]] table needs a name (a non-empty string)", value)
    if any(ord(c) < 32 or ord(c) == 127 for c in value) or len(value) > MAX_NAME_CHARS:
        _fail(key, f"must be a short name (at most {MAX_NAME_CHARS} printable characters)", value)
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
        _number(-60, 60),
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
        _count,
    )
    detection_probability: float = _key(
        "probability that a window which heard something shows a source's mode, when no "
        "other source's mode shows",
        0.9,
        _number(0.01, 0.99),
    )
    masked_detection_probability: float = _key(
        "the same when another source's mode shows (a louder source masks a quieter one; a "
        "paused one shows nothing)",
        0.5,
        _number(0.01, 0.99),
    )
    clutter_rate: float = _key(
        "expected detections per window that come from no source", 1.0, _number(1e-6, 100)
    )
    clutter_weight: float = _key(
        "mean share of its window's cells a detection of no source holds (a source's is "
        "taken as uniform)",
        0.05,
        _number(1e-3, 1),
    )
    birth_existence: float = _key(
        "count unknown: probability that a mode no belief explains is a new source, before "
        "it is heard",
        0.1,
        _number(1e-4, 0.99),
    )
    survival_probability: float = _key(
        "probability that a source is still there one step later", 0.999, _number(0.5, 1)
    )
    confirm_existence: float = _key(
        "a belief counts as a source at or above this existence probability",
        0.5,
        _number(0.01, 0.99),
    )
    death_existence: float = _key(
        "a belief below this existence probability is dropped", 0.02, _number(1e-6, 0.5)
    )
    resolution_deg: float = _key(
        "modes closer than this, or this close to each other's front/back mirror, are one "
        "source's detection",
        10.0,
        _number(0, 90),
        "deg",
    )
    min_detection_weight: float = _key(
        "detections lighter than this share of their window are left out (scattered votes of "
        "noise)",
        0.03,
        _number(0, 1),
    )
    separation_weight: float = _key(
        "the planner's cost of two believed sources in line (too close in azimuth to be told "
        "apart), per step (0: none)",
        1.0,
        _number(0, 100),
        "nats",
    )
    separation_deg: float = _key(
        "the angle between two sources, seen from the head, within which they count as in line "
        "(the width of that cost)",
        20.0,
        _number(0.1, 90),
        "deg",
    )
    plan_weights: str = _key(
        "the weights of the sources' expected entropies in the planner's sum: \"area\": each "
        "belief's existence times the area of its uncertainty (exp of its entropy), so that the "
        'sum is, to first order, that of the areas; "existence": its existence alone; '
        '"equal": one for every believed source',
        "area",
        _choice("area", "existence", "equal"),
    )


@dataclass(frozen=True)
class HeadConfig:
    """``[head]``: the initial pose, or a scripted motion for ``binsim-loop render``."""

    position: tuple = _key(
        "initial (y, z) in the world frame, within 1000 m", (0.0, 0.0), _vector(2, -1000, 1000), "m"
    )
    heading_deg: float = _key(
        "initial heading, positive = turned right", 0.0, _number(-3600, 3600), "deg"
    )
    waypoints: tuple | None = _key(
        "[[t_s, y, z, heading_deg], ...], linearly interpolated (render only); t_s increasing "
        "in 0-7200 s, y and z within 1000 m, at most 100000 rows",
        None,
        _waypoints,
    )
    duration_s: float | None = _key(
        "length of a render, at least one audio.block (default: the last waypoint, or "
        "run.steps x run.dt)",
        None,
        _number(0, MAX_DURATION_S, lo_open=True, optional=True),
        "s",
    )


@dataclass(frozen=True)
class RunConfig:
    """``[run]``: the closed loop's length and fidelity."""

    steps: int = _key(
        "control steps (in audio mode run.steps x run.dt <= 7200 s)", 25, _integer(1, MAX_STEPS)
    )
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
        "audio analysed at the end of each step, head still (<= run.dt, >= cues.frame_s)",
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
    mean: tuple = _key("mean (e_y, e_z), within 1000 m", (1.06, 1.06), _vector(2, -1000, 1000), "m")
    cov: tuple = _key(
        "covariance [[pyy, pyz], [pzy, pzz]], eigenvalues 1e-8 to 1e6",
        ((0.126, 0.124), (0.124, 0.126)),
        _covariance,
        "m^2",
    )
    range_m: tuple = _key('ranges spanned by a "listen" prior', (0.5, 5.0), _range, "m")
    n_ranges: int = _key('components per azimuth mode of a "listen" prior', 6, _integer(1, 64))


@dataclass(frozen=True)
class PlannerConfig:
    """``[planner]``: the strategy and the N-step planner's model and limits."""

    strategy: str = _key(
        "nstep, static, random or rotate_toward",
        "nstep",
        _choice(*STRATEGY_NAMES),
    )
    horizon: int = _key("N of the N-step planner", 3, _integer(1, MAX_HORIZON))
    r_max: float = _key("largest translation per step", 0.1, _number(0, 10, lo_open=True), "m")
    phi_max_deg: float = _key(
        "largest rotation per step", 15.0, _number(0, 180, lo_open=True), "deg"
    )
    itd_noise_us: float = _key("sqrt(R) of eq. (2)", 30.0, _number(1, 10000), "us")
    itd_model: str = _key(
        "h of eq. (2): woodworth, fitted_woodworth or sine",
        "woodworth",
        _choice(*ITD_MODELS),
    )
    head_radius_m: float = _key("Woodworth head radius", 0.0875, _number(0.01, 0.5), "m")
    sound_speed: float = _key(
        "speed of sound (renderer and model)", 343.0, _number(100, 2000), "m/s"
    )
    ut_alpha: float = _key("sigma-point spread alpha (planner and filter)", 1.0, _number(0.01, 10))
    ut_beta: float = _key("sigma-point beta", 2.0, _number(0, 10))
    ut_kappa: float = _key("sigma-point kappa", 0.0, _number(0, 100))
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
        _choice(*REWARD_NAMES),
    )
    belief: str = _key(
        '"handoff": plan on the filter\'s hand-off Gaussian; "mixture": on the whole mixture '
        "(the components' rewards weight-averaged)",
        "mixture",
        _choice("handoff", "mixture"),
    )
    goal: tuple | None = _key(
        "a position to reach on the way, (y, z) in the world frame F_0, within 1000 m (omit "
        "for none)",
        None,
        _optional_vector(2, -1000, 1000),
        "m",
    )
    goal_weight: float = _key(
        "lambda: weight of the distance left to the goal after the N steps, against the "
        "expected entropy (0: localize only)",
        0.0,
        _number(0, MAX_GOAL_WEIGHT),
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
    min_source_distance_m: float = _key(
        "plan every step to keep the head this far from where it believes the source is (0: "
        "the head may drive onto it)",
        0.3,
        _number(0, 100),
        "m",
    )


@dataclass(frozen=True)
class FilterConfig:
    """``[filter]``: the (Gaussian-mixture) square-root UKF."""

    q_std_m: float = _key("dynamic noise of eq. (1), per step and axis", 0.005, _number(0, 10), "m")
    handoff: str = _key(
        "Gaussian given to the planner", "max_weight", _choice("max_weight", "moment_matched")
    )
    max_components: int = _key("cap on mixture components", 16, _integer(1, 1000))
    prune_below: float = _key("drop components lighter than this", 1e-3, _number(0, 0.5))
    merge_distance: float = _key(
        "merge components closer than this Mahalanobis distance", 0.5, _number(0, 100)
    )


@dataclass(frozen=True)
class CuesConfig:
    """``[cues]``: the azimuth pseudo-likelihood."""

    extractor: str = _key('"hrtf" (Portello et al.) or "gcc"', "hrtf", _choice("hrtf", "gcc"))
    frame_s: float = _key(
        "analysis frame (4 x the 1 ms lag, rounded up to samples, at least; <= run.listen_s)",
        0.02,
        _number(0.005, 1),
        "s",
    )
    hrir: str | None = _key(
        "the listener's model of its own head: SOFA file the cue extractor is calibrated on and "
        "the ITD model fitted to, relative to the scenario (default: audio.hrir, the head that "
        "hears)",
        None,
        _optional_path,
    )
    min_heard_share: float = _key(
        "share of a listening window's frames that must hear the source (tested against the "
        "sensor noise at a 1 % false-alarm rate) for the window to update the belief",
        0.5,
        _number(0, 1),
    )
    tail_gate_db: float = _key(
        "a frame hears the source only within this of the step's loudest frame so far: keeps "
        "out a room's tail once the source has stopped (it falls 60 dB per reverberation time)",
        20.0,
        _number(0, 200, lo_open=True),
        "dB",
    )
    min_sigma_deg: float | None = _key(
        "narrowest azimuth mode of the pseudo-likelihood, how far the listener trusts its model; "
        "default 1 when cues.hrir is the head that hears, else 2",
        None,
        _number(1, 45, optional=True),
        "deg",
    )
    center_hz: float | None = _key(
        "centre of the band the cues are analysed in (default: source.center_hz; with "
        "[[sources]], the band spanning all of theirs)",
        None,
        _number(1, 96000, lo_open=True, optional=True),
        "Hz",
    )
    bandwidth_hz: float | None = _key(
        "width of that band (default: source.bandwidth_hz, or spanning the [[sources]])",
        None,
        _number(MIN_BANDWIDTH_HZ, 192000, optional=True),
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
        _vector(3, lo=0.5, hi=200),
        "m",
    )
    origin_m: tuple = _key(
        "F_0's origin on the room's floor plan (x, y); the head starts at head.position from it",
        (2.0, 1.5),
        _vector(2, lo=0, hi=200),
        "m",
    )
    heading_deg: float = _key(
        "direction F_0 faces, from the room's x axis towards its y axis",
        0.0,
        _number(-360, 360),
        "deg",
    )
    ear_height_m: float = _key(
        "height of the ears above the floor", 1.2, _number(0, 200, lo_open=True), "m"
    )
    source_height_m: float = _key(
        "height of the source above the floor", 1.2, _number(0, 200, lo_open=True), "m"
    )
    rt60_s: float | None = _key(
        "target reverberation time (inverse Sabine), at most 3 s (the tail's cost grows with "
        "it); omit to use materials",
        None,
        _number(0.05, 3, optional=True),
        "s",
    )
    materials: str | None = _key(
        "pyroomacoustics material of every wall, when rt60_s is omitted", None, _optional_text
    )
    max_order: int = _key(
        "image-source order (at most 6: 377 image sources)",
        3,
        _max_order,
    )
    air_absorption: bool = _key("air absorption of the paths", True, _boolean)
    tail: bool = _key("add the late reverberant tail", True, _boolean)

    def shoebox(self, sound_speed: float | None = 343.0):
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
            out[section] = None if value is None else _plain(dataclasses.asdict(value))
        out["audio"]["hrir"] = str(self.hrir_path)
        out["cues"]["hrir"] = str(self.cue_hrir_path)
        if self.sources is not None:
            out["sources"] = [_plain(dataclasses.asdict(src)) for src in self.sources]
            out["tracking"] = _plain(dataclasses.asdict(self.tracking))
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
    all_keys = list(TOP_LEVEL) + list(SECTIONS) + ["sources", "tracking"]
    all_keys += [f"{s}.{f.name}" for s, c in SECTIONS.items() for f in dataclasses.fields(c)]
    all_keys += [f"tracking.{f.name}" for f in dataclasses.fields(TrackingConfig)]
    values: dict[str, Any] = {}
    data = {k: v for k, v in data.items() if not (k in OPTIONAL_SECTIONS and v is False)}
    for key, value in data.items():
        if key in TOP_LEVEL:
            values[key] = TOP_LEVEL[key][2](value, key)
        elif key in SECTIONS or key == "tracking":
            if not isinstance(value, dict):
                raise ScenarioError(f"{key}: must be a section [{key}], got {value!r}")
        elif key != "sources":
            raise _unknown(key, all_keys)
    sections = {}
    for name, cls in SECTIONS.items():
        if name in OPTIONAL_SECTIONS and name not in data:
            sections[name] = None
            continue
        sections[name] = _checked(cls, dict(data.get(name, {})), name, all_keys)

    def resolve(p, key):
        return None if p is None else str(check_file((base or Path()) / p, key))

    sections["audio"] = dataclasses.replace(
        sections["audio"], hrir=resolve(sections["audio"].hrir, "audio.hrir")
    )
    sections["source"] = dataclasses.replace(
        sections["source"], file=resolve(sections["source"].file, "source.file")
    )
    sections["cues"] = dataclasses.replace(
        sections["cues"], hrir=resolve(sections["cues"].hrir, "cues.hrir")
    )
    several = {}
    if "sources" in data:
        entries = _sources_entries(data, resolve)
        sections["source"] = entries[0]  # what reads one source reads the first
        tracking = _checked(TrackingConfig, dict(data.get("tracking", {})), "tracking", all_keys)
        several = {"sources": entries, "tracking": tracking}
    elif "tracking" in data:
        raise ScenarioError(
            "tracking: [tracking] needs [[sources]] tables (one [source] is tracked by one belief)"
        )
    scenario = Scenario(
        name=values.get("name", default_name),
        seed=values.get("seed", TOP_LEVEL["seed"][1]),
        **sections,
        **several,
    )
    _check_together(scenario)
    return scenario


def _checked(cls, given: dict, prefix: str, known: list[str]):
    """``cls`` of the keys ``given`` (each checked, named ``prefix.key``); unknown keys refused."""
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in given:
            kwargs[f.name] = f.metadata["check"](given.pop(f.name), f"{prefix}.{f.name}")
    if given:
        raise _unknown(f"{prefix}.{next(iter(given))}", known)
    return cls(**kwargs)


def _sources_entries(data: dict, resolve) -> tuple[SourcesEntry, ...]:
    """The ``[[sources]]`` tables, checked: names given and unique, files resolved."""
    raw = data["sources"]
    if "source" in data:
        raise ScenarioError("sources: give one [source] or [[sources]] tables, not both")
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        raise ScenarioError(
            f"sources: must be [[sources]] tables (an array of tables), got {shown(raw)}; "
            "the number of sources, when known, is tracking.count"
        )
    if not raw:
        raise ScenarioError("sources: needs at least one [[sources]] table")
    if len(raw) > MAX_TRACKS:
        raise ScenarioError(f"sources: at most {MAX_TRACKS} [[sources]] tables, got {len(raw)}")
    entries, names = [], {}
    for i, table in enumerate(raw, start=1):
        prefix = f"sources[{i}]"
        if "name" not in table:
            raise ScenarioError(f"{prefix}.name: every [[sources]] table needs a name")
        known = [f"{prefix}.{f.name}" for f in dataclasses.fields(SourcesEntry)]
        entry = _checked(SourcesEntry, dict(table), prefix, known)
        if entry.name in names:
            raise ScenarioError(
                f"{prefix}.name: {entry.name!r} already names sources[{names[entry.name]}]; "
                "names must be unique"
            )
        names[entry.name] = i
        entries.append(dataclasses.replace(entry, file=resolve(entry.file, f"{prefix}.file")))
    return tuple(entries)


def named_sources(s: Scenario) -> list[tuple[str, SourceConfig]]:
    """``(key prefix, source)`` of every source: ``source``, or ``sources[1]`` and on."""
    if s.sources is None:
        return [("source", s.source)]
    return [(f"sources[{i}]", src) for i, src in enumerate(s.sources, start=1)]


def _check_source(s: Scenario, src: SourceConfig, prefix: str) -> None:
    """One source's checks: its file, its band, not inside the head nor too far."""
    if src.signal == "file" and src.file is None:
        raise ScenarioError(f'{prefix}.file: must name a WAV file when {prefix}.signal = "file"')
    low = src.center_hz - src.bandwidth_hz / 2
    high = src.center_hz + src.bandwidth_hz / 2
    if low <= 0 or high >= s.audio.fs / 2:
        raise ScenarioError(
            f"{prefix}.bandwidth_hz: the band {low:g}-{high:g} Hz ({prefix}.center_hz +- half "
            f"the width) must lie inside 0-{s.audio.fs / 2:g} Hz (audio.fs / 2), ends excluded"
        )
    start = np.array(s.head.position)
    if s.head.waypoints:
        start = np.array(s.head.waypoints[0][1:3])
    distance = math.hypot(*(np.array(src.position) - start))
    if distance < MIN_SOURCE_DISTANCE_M:
        raise ScenarioError(
            f"{prefix}.position: the source is inside the head (closer than "
            f"{MIN_SOURCE_DISTANCE_M:g} m)"
        )
    if s.prior.kind == "gaussian" and math.hypot(*s.prior.mean) < MIN_SOURCE_DISTANCE_M:
        raise ScenarioError(
            f"prior.mean: the belief's mean is inside the head (closer than "
            f"{MIN_SOURCE_DISTANCE_M:g} m to its centre, the origin of F_0), got "
            f"{shown(list(s.prior.mean))}"
        )
    if src.file is not None and src.signal != "file":
        from binsim_loop.notices import note

        note(
            f'{prefix}.file is not played: {prefix}.signal = "{src.signal}" (set '
            f'{prefix}.signal = "file" to play it)'
        )
    if distance > MAX_DISTANCE_M:
        raise ScenarioError(
            f"{prefix}.position: {distance:.4g} m from the head's start, more than "
            f"{MAX_DISTANCE_M:g} m"
        )


def _check_together(s: Scenario) -> None:
    """Checks that involve more than one key."""
    for prefix, src in named_sources(s):
        _check_source(s, src, prefix)
    if s.tracking is not None and s.tracking.count not in (None, len(s.sources)):
        raise ScenarioError(
            f"tracking.count: {s.tracking.count} sources known, but the scene has "
            f"{len(s.sources)} [[sources]] tables"
        )
    if s.cues.center_hz is not None or s.cues.bandwidth_hz is not None:
        center, width = s.cue_band
        if center - width / 2 <= 0 or center + width / 2 >= s.audio.fs / 2:
            key = "cues.bandwidth_hz" if s.cues.bandwidth_hz is not None else "cues.center_hz"
            raise ScenarioError(
                f"{key}: the cues' band {center - width / 2:g}-{center + width / 2:g} Hz must "
                f"lie inside 0-{s.audio.fs / 2:g} Hz (audio.fs / 2), ends excluded"
            )
    if s.run.listen_s > s.run.dt:
        raise ScenarioError(
            f"run.listen_s: must be <= run.dt = {s.run.dt:g} s, got {s.run.listen_s!r}"
        )
    if s.cues.frame_s > s.run.listen_s:
        raise ScenarioError(
            f"cues.frame_s: must be <= run.listen_s = {s.run.listen_s:g} s (a listening window "
            f"holds at least one frame), got {s.cues.frame_s!r}"
        )
    if s.run.measurement == "audio" and s.run.steps * s.run.dt > MAX_DURATION_S:
        raise ScenarioError(
            f"run.steps: {s.run.steps} steps of run.dt = {s.run.dt:g} s are "
            f"{s.run.steps * s.run.dt:g} s of audio, more than {MAX_DURATION_S:g} s"
        )
    if s.head.duration_s is not None and s.head.duration_s * s.audio.fs < s.audio.block:
        raise ScenarioError(
            f"head.duration_s: must be at least one audio.block ({s.audio.block} samples = "
            f"{s.audio.block / s.audio.fs:.3g} s), got {s.head.duration_s!r}"
        )
    if s.room is not None:
        _check_room_geometry(s)


def _check_room_geometry(s: Scenario) -> None:
    """Head's start, source and goal inside the room's floor plan, 0.1 m in; the heights."""
    from binsim_loop.audio.room import WALL_CLEARANCE_M

    room = s.room
    check = _room_point_check(room)
    check("head.position", s.head.position, "the head's start")  # where a run starts
    for prefix, src in named_sources(s):
        check(f"{prefix}.position", src.position, "the source")
    if s.planner.goal is not None:
        check("planner.goal", s.planner.goal, "the goal")
    length, width, height = room.dimensions_m
    clearance = WALL_CLEARANCE_M
    for key in ("ear_height_m", "source_height_m"):
        value = getattr(room, key)
        if not clearance <= value <= height - clearance:
            raise ScenarioError(
                f"room.{key}: must be between {clearance:g} and {height - clearance:g} m in a "
                f"room {height:g} m high, got {value:g}"
            )
    if room.rt60_s is not None and room.materials is not None:
        raise ScenarioError("room.materials: give room.rt60_s or room.materials, not both")
    if room.rt60_s is None and room.materials is None:
        raise ScenarioError("room.rt60_s: give room.rt60_s (a target RT60) or room.materials")
    if room.materials is not None:
        import pyroomacoustics as pra

        names = [name for group in pra.materials_data["absorption"].values() for name in group]
        if room.materials not in names:
            close = difflib.get_close_matches(room.materials, names, n=3)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise ScenarioError(
                f"room.materials: {room.materials!r} is not a pyroomacoustics material{hint}"
            )
    if room.rt60_s is not None:  # inverse Sabine, as pyroomacoustics computes it
        volume = length * width * height
        surface = 2 * (length * width + length * height + width * height)
        shortest = 24 * math.log(10) * volume / (s.planner.sound_speed * surface)
        if room.rt60_s < shortest:
            raise ScenarioError(
                f"room.rt60_s: {room.rt60_s:g} s is too short for a {length:g} x {width:g} x "
                f"{height:g} m room (at least {shortest:.3g} s: walls cannot absorb more than "
                "everything)"
            )


def check_waypoints_in_room(s: Scenario) -> None:
    """Every waypoint of a render 0.1 m inside the room's walls (a run does not use them).

    Raises
    ------
    ScenarioError
        Naming ``head.waypoints``, with the scenario file's prefix.
    """
    if s.room is None or not s.head.waypoints:
        return
    check = _room_point_check(s.room)
    try:
        for row in s.head.waypoints:
            check("head.waypoints", row[1:3], f"the head at t = {row[0]:g} s,")
    except ScenarioError as error:
        raise ScenarioError(f"{s.path}: {error}" if s.path else str(error)) from None


def _room_point_check(room):
    """``check(key, yz, what)``: `ScenarioError` unless world point ``yz`` is in the room."""
    from binsim_loop.audio.room import WALL_CLEARANCE_M, on_floor, world_to_room

    geometry = room.shoebox(sound_speed=None)
    length, width, _ = room.dimensions_m
    box = f"the {length:g} x {width:g} m floor plan ({WALL_CLEARANCE_M:g} m from the walls)"

    def check(key: str, yz, what: str) -> None:
        if not on_floor(geometry, yz):
            x, y = world_to_room(yz, geometry)
            raise ScenarioError(
                f"{key}: {what} {[float(v) for v in yz]} is at room (x, y) = ({x:.2f}, {y:.2f}), "
                f"not inside {box}"
            )

    return check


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
        raise ScenarioError(f"--set {shown_argument(text)}: expected key=value")
    key, raw = (part.strip() for part in text.split("=", 1))
    if not key or any(not part for part in key.split(".")):
        raise ScenarioError(f"--set {shown_argument(text)}: expected key=value")
    parts = key.split(".")
    if len(parts) > MAX_NESTING:
        raise ScenarioError(
            f"--set {shown_argument(text)}: the key is nested more than {MAX_NESTING} deep"
        )
    if _nesting(raw) > MAX_NESTING:
        raise ScenarioError(
            f"--set {shown_argument(text)}: the value is nested more than {MAX_NESTING} deep"
        )
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return parts, value


def _nesting(text: str) -> int:
    """Deepest nesting of brackets and braces in TOML text.

    Strings and comments are not skipped: an over-estimate, which only matters past
    `MAX_NESTING`.
    """
    depth = deepest = 0
    for c in text:
        if c in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif c in "]}":
            depth = max(depth - 1, 0)
    return deepest


def _depth(value) -> int:
    """Nesting of parsed TOML: 0 for a scalar, 1 for a flat list or table."""
    deepest, todo = 0, [(value, 0)]
    while todo:  # iterative: a file nested thousands deep must not exhaust the stack
        node, depth = todo.pop()
        if isinstance(node, dict | list):
            deepest = max(deepest, depth + 1)
            todo.extend((v, depth + 1) for v in (node.values() if isinstance(node, dict) else node))
    return deepest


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
    _, problem = file_problem(path, "scenario ")
    if problem:
        raise ScenarioError(f"{path_text(path)}: {problem}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError(f"{path}: not valid TOML (not UTF-8: {error.reason})") from None
    except OSError as error:
        raise ScenarioError(f"{path}: cannot be read ({error.strerror or error})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{path}: not valid TOML ({error})") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not valid TOML (lists or tables nested too deeply)") from None
    if _depth(data) > MAX_NESTING + 1:
        raise ScenarioError(
            f"{path}: lists or tables nested more than {MAX_NESTING} deep; no key needs that"
        )
    for text in overrides:
        keys, value = parse_override(text)
        node = data
        for part in keys[:-1]:
            if isinstance(node, list):  # [[sources]] tables, picked by their name
                node = _table_named(node, part, text)
                continue
            node = node.setdefault(part, {})
            if not isinstance(node, dict) and not (part == "sources" and isinstance(node, list)):
                raise ScenarioError(f"--set {shown_argument(text)}: {part} is not a section")
        if isinstance(node, list):
            raise ScenarioError(
                f"--set {shown_argument(text)}: name a [[sources]] table and its key "
                "(sources.NAME.KEY=VALUE)"
            )
        node[keys[-1]] = value
    try:
        return scenario_from_dict(data, base=path.parent, default_name=path.stem).replace(path=path)
    except ScenarioError as error:
        raise blame(str(error), path, overrides) from None


def blame(message: str, path: str | Path | None, overrides: list[str] = ()) -> ScenarioError:
    """A `ScenarioError` that names where the faulty value came from.

    A message about a key that a ``--set`` gave (``planner.horizon: must be ...``, ``unknown
    key planer``) starts with that ``--set`` argument, which the user typed (``--set
    planner.horizon=0: planner.horizon: must be ...``); any other with the scenario file.

    Parameters
    ----------
    message : str
        ``KEY: what is wrong`` or ``unknown key KEY ...``, without a file prefix.
    path : str or Path or None
        The scenario file.
    overrides : list of str
        The ``--set`` arguments, in the order given (the last one of a key wins).

    Returns
    -------
    ScenarioError
    """
    unknown = message.split()[2] if message.startswith("unknown key ") else None
    for text in reversed(list(overrides)):
        key = text.split("=", 1)[0].strip()
        if unknown is not None and (key == unknown or key.startswith(unknown + ".")):
            return ScenarioError(f"--set {shown_argument(text)}: {message}")
        if message.startswith(key + ": ") or ("." not in key and message.startswith(key + ".")):
            return ScenarioError(f"--set {shown_argument(text)}: {message}")
    return ScenarioError(f"{path_text(path)}: {message}" if path else message)


def check_value(key: str, value: Any, name: str | None = None) -> Any:
    """``value`` checked as scenario key ``key`` is (its type and range), e.g. for an option.

    Parameters
    ----------
    key : str
        A dotted key of the reference table, e.g. ``planner.r_max``.
    value
    name : str, optional
        What the message names (default ``key``), e.g. ``--r-max``.

    Returns
    -------
    The normalised value.

    Raises
    ------
    ScenarioError
        ``NAME: must be ..., got VALUE``.
    """
    section, _, field_name = key.partition(".")
    fields = {f.name: f for f in dataclasses.fields(SECTIONS[section])}
    return fields[field_name].metadata["check"](value, name or key)


def reblame(error: ScenarioError, path: str | Path | None, overrides: list[str]) -> ScenarioError:
    """`blame` for an error a later check raised with the file's prefix (``PATH: KEY: ...``)."""
    message, prefix = str(error), f"{path}: "
    if path is None or not message.startswith(prefix):
        return error
    return blame(message[len(prefix) :], path, overrides)


def _table_named(tables: list, name: str, text: str) -> dict:
    """The ``[[sources]]`` table called ``name`` (for ``--set sources.NAME.KEY=VALUE``)."""
    for table in tables:
        if isinstance(table, dict) and table.get("name") == name:
            return table
    raise ScenarioError(f"--set {shown_argument(text)}: no [[sources]] table is named {name!r}")


def reference_markdown() -> str:
    """Every scenario key with its default, unit and meaning, as a Markdown table."""
    lines = ["| key | default | unit | allowed | meaning |", "|---|---|---|---|---|"]
    for key, (doc, default, check, unit) in TOP_LEVEL.items():
        text = "—" if default is None else f"`{_toml_text(default, 6)}`"
        lines.append(f"| `{key}` | {text} | {unit} | {check.allowed} | {doc} |")
    for name, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            default = _plain(f.default)
            text = "—" if default is None else f"`{_toml_text(default, 6)}`"
            unit, allowed = f.metadata["unit"], f.metadata["check"].allowed
            lines.append(
                f"| `{name}.{f.name}` | {text} | {unit} | {allowed} | {f.metadata['doc']} |"
            )
    own = {f.name for f in dataclasses.fields(SourceConfig)}
    extra = [("sources[]", f) for f in dataclasses.fields(SourcesEntry) if f.name not in own]
    extra += [("tracking", f) for f in dataclasses.fields(TrackingConfig)]
    for name, f in extra:
        default = _plain(f.default)
        text = "—" if default is None else f"`{default}`"
        unit, allowed = f.metadata["unit"], f.metadata["check"].allowed
        lines.append(f"| `{name}.{f.name}` | {text} | {unit} | {allowed} | {f.metadata['doc']} |")
    return "\n".join(lines)
