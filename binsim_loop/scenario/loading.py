"""Reading scenarios: TOML files and ``--set`` overrides checked into a `Scenario`.

`load_scenario` reads a file, applies the overrides and checks every key, then the checks that
involve several keys (`_check_together`, the room's geometry). `blame` and `reblame` say whether
a mistake is the file's or an override's.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from binsim_loop.errors import ScenarioError
from binsim_loop.scenario.schema import (
    OPTIONAL_SECTIONS,
    SECTIONS,
    TOP_LEVEL,
    Scenario,
    SourceConfig,
    SourcesEntry,
    TrackingConfig,
)
from binsim_loop.scenario.validators import (
    MAX_DISTANCE_M,
    MAX_DURATION_S,
    MAX_NESTING,
    MAX_TRACKS,
    MIN_SOURCE_DISTANCE_M,
    check_file,
    file_problem,
    path_text,
    shown,
    shown_argument,
)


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
    if s.sources is not None and s.filter.kind != "gmukf":
        raise ScenarioError(
            f'filter.kind: "{s.filter.kind}" holds one source; [[sources]] are tracked by a bank '
            'of Gaussian mixtures (filter.kind = "gmukf")'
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
