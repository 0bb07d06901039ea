"""The checks of scenario values, and the bounds they hold values to.

Each check is ``check(value, key) -> value``: it returns the value in its Python form or raises
`ScenarioError` with one line naming the key, and carries ``allowed`` (the "allowed" column of
the key reference). The ``*_check(...)`` factories return a check for their bounds. The file
checks (`file_problem`, `check_file`) say what is wrong with a named file in the same one line.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from binsim_loop.errors import ScenarioError, one_line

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
    text = toml_text(value, 6)
    return text if len(text) <= SHOWN_CHARS else text[: SHOWN_CHARS - 3] + "..."


def shown_argument(text: str) -> str:
    """A command-line argument as typed, for a message: one line, cut to `SHOWN_CHARS`."""
    text = one_line(text)
    return text if len(text) <= SHOWN_CHARS else text[: SHOWN_CHARS - 3] + "..."


def toml_text(value: Any, levels: int) -> str:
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
        items = [toml_text(v, levels - 1) for v in value[:8]]
        return "[" + ", ".join(items + (["..."] if len(value) > 8 else [])) + "]"
    if isinstance(value, dict):
        if levels <= 0:
            return "{...}"
        items = [f"{_toml_key(k)} = {toml_text(v, levels - 1)}" for k, v in list(value.items())[:8]]
        return "{" + ", ".join(items + (["..."] if len(value) > 8 else [])) + "}"
    if value is None:
        return "nothing"
    return repr(value)[:SHOWN_CHARS]


def _toml_key(key: Any) -> str:
    key = str(key)[:SHOWN_CHARS]
    if key and all(c.isascii() and (c.isalnum() or c in "_-") for c in key):
        return key
    return toml_text(key, 0)


def fail(key: str, what: str, value: Any) -> None:
    """Raise the one-line `ScenarioError` of ``key``: what it must be, and what it got."""
    raise ScenarioError(f"{key}: {what}, got {shown(value)}")


def number_check(lo=-np.inf, hi=np.inf, lo_open=False, optional=False):
    """A check of a finite number in [lo, hi] (lo excluded if ``lo_open``); None passes if ``optional``."""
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
            fail(key, "must be a number", value)
        value = float(value)
        if not np.isfinite(value) or value < lo or value > hi or (lo_open and value == lo):
            fail(key, what, value)
        return value

    check.allowed = (", ".join(parts) if parts else "finite") + (" or omitted" if optional else "")
    return check


def integer_check(lo=-(2**62), hi=2**62):
    """A check of an integer in [lo, hi] (booleans refused)."""

    def check(value, key):
        if isinstance(value, bool) or not isinstance(value, int):
            fail(key, "must be an integer", value)
        if value < lo or value > hi:
            fail(
                key, f"must be an integer >= {lo}" + (f" and <= {hi}" if hi < 2**62 else ""), value
            )
        return value

    check.allowed = f"integer >= {lo}" + (f", <= {hi}" if hi < 2**62 else "")
    return check


def count_check(value, key):
    """``tracking.count``: an integer, or ``"estimated"`` (None) as when left out."""
    if value is None or value == "estimated":
        return None
    return integer_check(1, MAX_TRACKS)(value, key)


count_check.allowed = f'integer >= 1, <= {MAX_TRACKS}, or "estimated" (or omitted)'


def choice_check(*options):
    """A check of a string that is one of ``options``."""

    def check(value, key):
        if not isinstance(value, str) or value not in options:
            fail(key, "must be one of " + ", ".join(toml_text(o, 0) for o in options), value)
        return value

    check.allowed = ", ".join(f"`{toml_text(o, 0)}`" for o in options)
    return check


def boolean_check(value, key):
    """A TOML boolean."""
    if not isinstance(value, bool):
        fail(key, "must be true or false", value)
    return value


def text_check(value, key):
    """A string of at most `MAX_TEXT_CHARS` characters, no control characters."""
    if not isinstance(value, str):
        fail(key, "must be a string", value)
    if len(value) > MAX_TEXT_CHARS:
        raise ScenarioError(f"{key}: must be at most {MAX_TEXT_CHARS} characters, got {len(value)}")
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        fail(key, "must not hold control characters (newline, tab, ...)", value)
    return value


def vector_check(n, lo=-np.inf, hi=np.inf):
    """A check of a list of ``n`` finite numbers in [lo, hi], returned as a tuple."""

    def check(value, key):
        if (
            not isinstance(value, list | tuple)
            or len(value) != n
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        ):
            fail(key, f"must be a list of {n} numbers", value)
        out = tuple(float(v) for v in value)
        if any(not np.isfinite(v) or v < lo or v > hi for v in out):
            fail(key, f"must hold numbers between {lo:g} and {hi:g}", value)
        return out

    check.allowed = f"{n} finite numbers" + (
        f" in [{lo:g}, {hi:g}]"
        if np.isfinite(lo) and np.isfinite(hi)
        else f", >= {lo:g}"
        if np.isfinite(lo)
        else ""
    )
    return check


def optional_vector_check(n, lo=-np.inf, hi=np.inf):
    """As `vector_check`, or None."""
    vector = vector_check(n, lo, hi)

    def check(value, key):
        return None if value is None else vector(value, key)

    check.allowed = vector.allowed + " or omitted"
    return check


def covariance_check(value, key):
    """A symmetric positive definite 2 x 2 matrix (m²) within the prior's variance bounds."""
    ok = isinstance(value, list | tuple) and len(value) == 2
    ok = ok and all(isinstance(row, list | tuple) and len(row) == 2 for row in value)
    ok = ok and all(
        not isinstance(v, bool) and isinstance(v, int | float) for r in value for v in r
    )
    if not ok:
        fail(key, "must be a 2x2 matrix [[pyy, pyz], [pzy, pzz]] in m^2", value)
    cov = np.array(value, dtype=float)
    if not np.all(np.isfinite(cov)):
        fail(key, "must hold finite numbers", value)
    if not np.allclose(cov, cov.T, rtol=1e-9, atol=0):
        fail(key, "must be symmetric", value)
    eigenvalues = np.linalg.eigvalsh(cov)
    if np.any(eigenvalues <= 0):
        fail(key, "must be positive definite", value)
    if eigenvalues.min() < MIN_PRIOR_VARIANCE_M2 or eigenvalues.max() > MAX_PRIOR_VARIANCE_M2:
        fail(
            key,
            f"its variances (eigenvalues) must lie between {MIN_PRIOR_VARIANCE_M2:g} and "
            f"{MAX_PRIOR_VARIANCE_M2:g} m^2",
            value,
        )
    return tuple(tuple(row) for row in cov.tolist())


def waypoints_check(value, key):
    """Rows ``[t_s, y, z, heading_deg]`` in increasing time, within the bounds; or None."""
    if value is None:
        return None
    if not isinstance(value, list | tuple) or len(value) < 1:
        fail(key, "must be a list of [t_s, y, z, heading_deg]", value)
    rows = []
    for row in value:
        if (
            not isinstance(row, list | tuple)
            or len(row) != 4
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in row)
        ):
            fail(key, "must be a list of [t_s, y, z, heading_deg] rows", row)
        row = tuple(float(v) for v in row)
        if not all(np.isfinite(row)):
            fail(key, "must hold finite numbers", list(row))
        if not 0 <= row[0] <= MAX_DURATION_S:
            fail(key, f"times must lie between 0 and {MAX_DURATION_S:g} s", row[0])
        if max(abs(row[1]), abs(row[2])) > MAX_DISTANCE_M:
            fail(key, f"y and z must lie within {MAX_DISTANCE_M:g} m of F_0's origin", list(row))
        if abs(row[3]) > MAX_HEADING_DEG:
            fail(key, f"headings must lie within +-{MAX_HEADING_DEG:g} deg", row[3])
        rows.append(row)
        if len(rows) > MAX_WAYPOINTS:
            fail(key, f"must hold at most {MAX_WAYPOINTS} rows", len(value))
    times = [r[0] for r in rows]
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        fail(key, "times must increase", times)
    return tuple(rows)


def optional_text_check(value, key):
    """As `text_check`, or None."""
    return None if value is None else text_check(value, key)


def optional_path_check(value, key):
    """A file name as written (resolved and checked against the disk in `check_file`)."""
    if value is None:
        return None
    if not isinstance(value, str):
        fail(key, "must be a string", value)
    if not value:
        fail(key, "must name a file", value)
    if "\0" in value:
        fail(key, "must not hold a NUL character", value)
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        fail(key, "must not hold control characters (newline, tab, ...)", value)
    if len(os.fsencode(value)) > MAX_PATH_BYTES or any(
        len(os.fsencode(part)) > MAX_NAME_BYTES for part in Path(value).parts
    ):
        fail(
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


def range_check(value, key):
    """``[min, max]`` of the ranges a source may be at, m: 0 < min < max <= 1000."""
    lo, hi = vector_check(2, lo=0)(value, key)
    if not 0 < lo < hi <= MAX_DISTANCE_M:
        fail(key, f"must be [min, max] with 0 < min < max <= {MAX_DISTANCE_M:g}, in metres", value)
    return (lo, hi)


def max_order_check(value, key):
    """An image-source order small enough for `MAX_IMAGE_SOURCES`."""
    value = integer_check(0)(value, key)
    if value > MAX_ORDER:
        fail(
            key,
            f"order {value} means {image_source_count(value)} image sources; at most "
            f"{MAX_IMAGE_SOURCES} (order {MAX_ORDER}) are computed in reasonable time",
            value,
        )
    return value


def activity_check(value, key):
    """``"always"``, ``"signal"`` or a list of ``[t_on_s, t_off_s]``, increasing and disjoint."""
    if value in ("always", "signal"):
        return value
    if not isinstance(value, list | tuple):
        fail(key, 'must be "always", "signal" or a list of [t_on_s, t_off_s]', value)
    if len(value) > MAX_ACTIVITY_INTERVALS:
        fail(key, f"must hold at most {MAX_ACTIVITY_INTERVALS} intervals", len(value))
    rows = []
    for row in value:
        if (
            not isinstance(row, list | tuple)
            or len(row) != 2
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in row)
        ):
            fail(key, "must be a list of [t_on_s, t_off_s] rows", row)
        on, off = (float(v) for v in row)
        if not (np.isfinite(on) and np.isfinite(off) and 0 <= on < off <= MAX_DURATION_S):
            fail(key, f"each interval must have 0 <= t_on_s < t_off_s <= {MAX_DURATION_S:g}", row)
        if rows and on < rows[-1][1]:
            fail(key, "intervals must be in increasing order and must not overlap", row)
        rows.append((on, off))
    return tuple(rows)


boolean_check.allowed = "true or false"
text_check.allowed = f"a string of at most {MAX_TEXT_CHARS} characters, no control characters"
optional_text_check.allowed = text_check.allowed + " or omitted"
optional_path_check.allowed = (
    f"an existing readable file (no NUL or control characters; at most {MAX_PATH_BYTES} bytes, "
    f"{MAX_NAME_BYTES} per name) or omitted"
)
covariance_check.allowed = "symmetric, eigenvalues in [1e-08, 1e+06]"
waypoints_check.allowed = (
    "rows of 4 finite numbers: t_s in [0, 7200] increasing, y and z in [-1000, 1000], "
    "heading within +-1e+05; <= 100000 rows"
)
range_check.allowed = "0 < min < max <= 1000"
activity_check.allowed = (
    "`always`, `signal`, or [[t_on_s, t_off_s], ...] increasing, disjoint, in [0, 7200] s; "
    "<= 10000 intervals"
)
max_order_check.allowed = "integer >= 0, <= 6 (<= 400 image sources)"
