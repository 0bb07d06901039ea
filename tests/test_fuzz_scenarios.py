"""A seeded fuzzer of the command line: mutated shipped scenarios through ``run`` and ``render``.

Each case is one command (``run`` with ``run.steps=2``, or ``render`` with a short
``head.duration_s``) on a shipped scenario with one mutation: a number made NaN, infinite,
huge, tiny, zero or negative; a value of the wrong type; an odd string; an odd path (missing,
a folder, a symlink loop, a NUL byte, 5000 characters, a newline); an odd file (empty, garbage,
a silent or NaN WAV, garbage SOFA); deep nesting; an unknown key. A case conforms when the
command either

- exits 0 with finite outputs: ``steps.csv`` and ``summary.json`` hold finite numbers (the last
  step's control and expected entropy are ``nan`` by design: there is no next step), and
  ``binaural.wav`` is finite and not all zero; or
- exits 2 with exactly one error line on standard error (``binsim-loop CMD: error: …``); the
  other lines, if any, must be notes (``binsim-loop CMD: note: …``, as `binsim_loop.notices`
  prints them), and no ``--out`` folder is left behind;

within `CASE_TIMEOUT_S`. Anything else is counted by kind (`KINDS`).

Cases run in a forked child of the test process that calls ``binsim_loop.cli.main(argv)``
(no interpreter start-up, nothing imported twice), so a hang in compiled code can be killed
and no state leaks from one case into the next.

Run the long version alone, with counts by kind::

    python tests/test_fuzz_scenarios.py --cases 300 --jobs 2
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import dataclasses
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"

#: Seed of the mutations (the same cases on every machine).
FUZZ_SEED = 12
#: Random cases of the quick version (one command each, after the known ones).
QUICK_CASES = 60
#: Mutations of the suite's slow version, each through ``run`` and ``render``.
SUITE_MUTATIONS = 100
#: Mutations of the long version run alone (``main``), each through ``run`` and ``render``.
LONG_MUTATIONS = 300
#: Longest a case may take, s.
CASE_TIMEOUT_S = 60.0

#: Ways a case can fail to conform.
KINDS = (
    "hang",  # not done within CASE_TIMEOUT_S
    "traceback",  # an exit status other than 0 and 2, or a traceback on stderr
    "not one line",  # exit 2 with no error line, several, or other lines that are not notes
    "out left",  # exit 2 and the --out folder was created
    "non-finite output",  # exit 0 with NaN/inf in steps.csv or summary.json, or outputs missing
    "bad wav",  # exit 0 with a WAV that is missing, not finite or all zero
)

#: Scenarios of the quick version's ``run`` cases: free field (a room's cue calibration takes
#: about 10 s; the long version has the rooms too).
QUICK_RUN_SCENARIOS = ("paper_fig2.toml", "paper_fig3.toml", "source_behind.toml")
RUN_SCENARIOS = (
    "paper_fig2.toml",
    "paper_fig3.toml",
    "far_source.toml",
    "source_behind.toml",
    "speech_source.toml",
    "room_office.toml",
    "room_hall.toml",
    "goal_office.toml",
)
RENDER_SCENARIOS = (
    "render_circle.toml",
    "render_walk.toml",
    "room_office.toml",
    "room_hall.toml",
    "paper_fig2.toml",
    "speech_source.toml",
)

NUMBER_KEYS = {
    "seed": "int",
    "audio.fs": "int",
    "audio.snr_db": "float",
    "audio.block": "int",
    "source.center_hz": "float",
    "source.bandwidth_hz": "float",
    "head.heading_deg": "float",
    "head.duration_s": "float",
    "run.steps": "int",
    "run.dt": "float",
    "run.listen_s": "float",
    "prior.n_ranges": "int",
    "planner.horizon": "int",
    "planner.r_max": "float",
    "planner.phi_max_deg": "float",
    "planner.itd_noise_us": "float",
    "planner.head_radius_m": "float",
    "planner.sound_speed": "float",
    "planner.ut_alpha": "float",
    "planner.ut_beta": "float",
    "planner.ut_kappa": "float",
    "planner.random_starts": "int",
    "planner.goal_weight": "float",
    "planner.goal_tolerance_m": "float",
    "filter.q_std_m": "float",
    "filter.max_components": "int",
    "filter.prune_below": "float",
    "filter.merge_distance": "float",
    "cues.frame_s": "float",
    "cues.min_sigma_deg": "float",
    "room.heading_deg": "float",
    "room.ear_height_m": "float",
    "room.source_height_m": "float",
    "room.rt60_s": "float",
    "room.max_order": "int",
}
VECTOR_KEYS = {
    "source.position": 2,
    "head.position": 2,
    "prior.mean": 2,
    "prior.range_m": 2,
    "planner.goal": 2,
    "room.dimensions_m": 3,
    "room.origin_m": 2,
}
CHOICE_KEYS = (
    "source.signal",
    "run.measurement",
    "run.truth",
    "prior.kind",
    "planner.strategy",
    "planner.itd_model",
    "planner.reward",
    "planner.belief",
    "filter.handoff",
    "cues.extractor",
    "name",
)
BOOL_KEYS = ("source.loop", "planner.receding", "planner.walls", "room.air_absorption", "room.tail")
PATH_KEYS = ("audio.hrir", "cues.hrir", "source.file")

ODD_NUMBERS = (
    "nan",
    "inf",
    "-inf",
    "1e300",
    "-1e300",
    "1e-300",
    "-1e-300",
    "0",
    "0.0",
    "-1",
    "-1.5",
    "1e9",
    "1e-6",
    "9223372036854775807",
    "-9223372036854775808",
    "100000",
    "30",
)
WRONG_TYPES = ('"abc"', "true", "[1, 2]", "{a = 1}", "1979-05-27", "[]", '""', "[[1, 2], [3]]")
ODD_STRINGS = (
    '""',
    '"NSTEP"',
    '"nstep\\n"',
    '"\\u0000"',
    '"' + "x" * 5000 + '"',
    '"é\\u202e"',
    "nstep extra",
)
ODD_VECTOR_PARTS = ("nan", "inf", "-inf", "1e300", "-1e300", "1e6", "1e3", "0.0")


@dataclasses.dataclass(frozen=True)
class Case:
    """One command line: what it mutates and the argv after ``binsim-loop``."""

    label: str
    group: str
    argv: tuple
    out: str


# --------------------------------------------------------------------------- odd files


def _wav(path: Path, data: np.ndarray, fs: int = 44100, subtype: str = "FLOAT") -> Path:
    import soundfile

    soundfile.write(str(path), data, fs, subtype=subtype, format="WAV")
    return path


def make_odd_files(folder: Path) -> dict[str, str]:
    """Odd files and paths to point path keys at, by name."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    files = {}
    (folder / "empty.bin").write_bytes(b"")
    files["empty file"] = folder / "empty.bin"
    (folder / "garbage.bin").write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    files["garbage file"] = folder / "garbage.bin"
    (folder / "text.sofa").write_text("not a SOFA file\n")
    files["text file"] = folder / "text.sofa"
    files["zero wav"] = _wav(folder / "zero.wav", np.zeros(4410))
    nan = rng.standard_normal(4410)
    nan[100] = np.nan
    files["nan wav"] = _wav(folder / "nan.wav", nan)
    inf = rng.standard_normal(4410)
    inf[7] = np.inf
    files["inf wav"] = _wav(folder / "inf.wav", inf)
    files["one-sample wav"] = _wav(folder / "one.wav", np.array([0.5]), subtype="PCM_16")
    files["8 Hz wav"] = _wav(folder / "slow.wav", rng.standard_normal(16), fs=8, subtype="PCM_16")
    files["stereo wav"] = _wav(folder / "stereo.wav", rng.standard_normal((4410, 2)) * 0.1)
    files["empty wav"] = _wav(folder / "nothing.wav", np.zeros((0, 1)))
    (folder / "adir").mkdir(exist_ok=True)
    files["directory"] = folder / "adir"
    loop = folder / "loop"
    if not loop.is_symlink():
        loop.symlink_to(loop)
    files["symlink loop"] = loop
    dangling = folder / "dangling"
    if not dangling.is_symlink():
        dangling.symlink_to(folder / "nowhere.wav")
    files["dangling symlink"] = dangling
    files["missing"] = folder / "missing.sofa"
    files["long name"] = folder / ("x" * 5000 + ".wav")
    files["long folder name"] = folder / ("y" * 300) / "f.wav"
    files["newline"] = folder / "two\nlines.wav"
    files["nul"] = str(folder / "a") + "\0b.wav"
    files["empty string"] = ""
    return {k: str(v) for k, v in files.items()}


def _toml_string(text: str) -> str:
    """``text`` as a TOML basic string."""
    return json.dumps(text)  # JSON escapes are TOML escapes (\n, \", \\, \u0000)


def make_odd_scenarios(folder: Path) -> dict[str, str]:
    """Odd scenario files, by name."""
    folder.mkdir(parents=True, exist_ok=True)
    base = (SCENARIOS / "paper_fig2.toml").read_text()
    texts = {
        "nested 500 deep (arrays)": base + "\nextra = " + "[" * 500 + "]" * 500 + "\n",
        "nested 500 deep (tables)": base + "\n[" + ".".join(["a"] * 500) + "]\n",
        "nested 500 deep (inline)": base + "\nx = " + "{a = " * 500 + "1" + "}" * 500 + "\n",
        "nan in the file": base.replace("r_max = 0.1", "r_max = nan"),
        "inf in the file": base.replace("dt = 1.0", "dt = inf"),
        "-nan in the file": base.replace("snr_db = 40", "snr_db = -nan"),
        "not TOML": "this is [not toml\n",
        "empty": "",
        "duplicate table": base + "\n[planner]\nhorizon = 2\n",
        "unknown section": base + "\n[bogus]\nx = 1\n",
        "unknown key": base.replace("[planner]", "[planner]\nhorizn = 3"),
        "unicode key": base + "\n[run]\nщ = 1\n" if "[run]" not in base else base + '\n"щ" = 1\n',
        "long line": base + "\nname2 = " + _toml_string("z" * 200000) + "\n",
    }
    paths = {}
    for i, (label, text) in enumerate(texts.items()):
        path = folder / f"odd{i}.toml"
        path.write_text(text, encoding="utf-8")
        paths[label] = str(path)
    (folder / "latin1.toml").write_bytes(b'name = "caf\xe9"\n')
    paths["not UTF-8"] = str(folder / "latin1.toml")
    (folder / "binary.toml").write_bytes(bytes(range(256)))
    paths["binary"] = str(folder / "binary.toml")
    return paths


# --------------------------------------------------------------------------- mutations


def _numbers(rng) -> str:
    return str(rng.choice(ODD_NUMBERS))


def _vector_value(rng, n: int) -> str:
    choice = rng.integers(5)
    if choice == 0:  # one odd component
        parts = ["0.5"] * n
        parts[rng.integers(n)] = str(rng.choice(ODD_VECTOR_PARTS))
        return "[" + ", ".join(parts) + "]"
    if choice == 1:  # all odd
        part = str(rng.choice(ODD_VECTOR_PARTS))
        return "[" + ", ".join([part] * n) + "]"
    if choice == 2:  # wrong length
        return "[" + ", ".join(["1.0"] * int(rng.choice([0, 1, n + 1, 50]))) + "]"
    if choice == 3:  # nested
        return "[" + ", ".join(["[1.0]"] * n) + "]"
    return str(rng.choice(WRONG_TYPES))


def _waypoints_value(rng) -> str:
    options = (
        "[[0, 0, 0, 0], [1e300, 0, 0, 0]]",
        "[[0, 0, 0, 0], [1, 1e300, 0, 0]]",
        "[[0, 0, 0, 0], [1, 0, 0, 1e300]]",
        "[[0, 0, 0, 0], [nan, 0, 0, 0]]",
        "[[0, 0, 0, 0], [1, nan, 0, 0]]",
        "[[0, 0, 0, 0], [1, 0, 0, inf]]",
        "[[0, 0, 0, 0], [1e-300, 0, 0, 0]]",
        "[[0, 0, 0, 0], [0, 0, 0, 0]]",
        "[[1, 0, 0, 0], [0, 0, 0, 0]]",
        "[[-1, 0, 0, 0], [1, 0, 0, 0]]",
        "[[0, 0, 0, 0]]",
        "[]",
        "[[0, 0, 0]]",
        "[[0, 0, 0, 0], [1, 2000, 0, 0]]",
        "[[0, 0, 0, 0], [1e9, 0, 0, 0]]",
        "[[0, 0, 0, 0], [1, 1.5, 1.5, 0]]",  # through the source
        '[[0, 0, 0, "a"]]',
        "[" + ", ".join(f"[{t}, 0, 0, 0]" for t in range(3000)) + "]",
    )
    return str(rng.choice(options))


def _cov_value(rng) -> str:
    options = (
        "[[nan, 0], [0, 1]]",
        "[[1e300, 0], [0, 1e300]]",
        "[[1e-300, 0], [0, 1e-300]]",
        "[[1, 2], [2, 1]]",
        "[[0, 0], [0, 0]]",
        "[[inf, 0], [0, 1]]",
        "[[1e6, 0], [0, 1e6]]",
        "[[1, 0], [0]]",
        "1",
    )
    return str(rng.choice(options))


def _deep_override(rng) -> list[str]:
    depth = int(rng.choice([100, 500, 2000]))
    options = (
        [".".join(["a"] * depth) + "=1"],
        ["planner." + ".".join(["b"] * depth) + "=1"],
        ["planner.r_max=" + "[" * depth + "]" * depth],
        ["planner.r_max=" + "{a=" * depth + "1" + "}" * depth],
        ["source.position=" + "[" * depth + "1" + "]" * depth],
    )
    return options[rng.integers(len(options))]


#: Keys whose legal values ask for more work (250 steps take minutes): not scaled up.
MORE_WORK = {"run.steps", "planner.random_starts", "filter.max_components", "prior.n_ranges"}


def _scaled_mutation(rng) -> tuple[str, str, list[str]]:
    """A numeric key's default times 0.1, 0.5, 2 or 10 (often within range: the numerics run)."""
    from binsim_loop.scenario.schema import SECTIONS

    keys = [
        (f"{name}.{f.name}", f.default)
        for name, cls in SECTIONS.items()
        for f in dataclasses.fields(cls)
        if isinstance(f.default, int | float)
        and not isinstance(f.default, bool)
        and f.default
        and f"{name}.{f.name}" not in MORE_WORK
    ]
    key, default = keys[rng.integers(len(keys))]
    factor = float(rng.choice([0.1, 0.5, 2.0, 10.0]))
    value = default * factor
    value = int(round(value)) if isinstance(default, int) else value
    return f"{key}={value!r}", "scaled", [f"{key}={value!r}"]


def _override_mutation(rng, files: dict[str, str]) -> tuple[str, str, list[str]]:
    """(label, group, [--set ...]) of one mutation."""
    if rng.random() < 0.25:  # a legal-looking value: a default scaled
        return _scaled_mutation(rng)
    group = str(
        rng.choice(
            [
                "number",
                "number",
                "number",
                "vector",
                "type",
                "string",
                "path",
                "path",
                "deep",
                "unknown",
                "waypoints",
                "cov",
                "room",
            ]
        )
    )
    if group == "number":
        key = str(rng.choice(list(NUMBER_KEYS)))
        value = _numbers(rng)
        if NUMBER_KEYS[key] == "int" and rng.random() < 0.5:
            value = str(rng.choice(["0", "-1", "1", "2", "9223372036854775807", "100000", "1.5"]))
        return f"{key}={value}", group, [f"{key}={value}"]
    if group == "vector":
        key = str(rng.choice(list(VECTOR_KEYS)))
        value = _vector_value(rng, VECTOR_KEYS[key])
        return f"{key}={value}", group, [f"{key}={value}"]
    if group == "type":
        key = str(rng.choice(list(NUMBER_KEYS) + list(VECTOR_KEYS) + list(BOOL_KEYS)))
        value = str(rng.choice(WRONG_TYPES))
        return f"{key}={value}", group, [f"{key}={value}"]
    if group == "string":
        key = str(rng.choice(CHOICE_KEYS))
        value = str(rng.choice(ODD_STRINGS))
        return f"{key}={value[:40]}", group, [f"{key}={value}"]
    if group == "path":
        key = str(rng.choice(PATH_KEYS + ("room.materials",)))
        name = str(rng.choice(list(files)))
        sets = [f"{key}={_toml_string(files[name])}"]
        if key == "source.file":
            sets.append('source.signal="file"')
        if key == "room.materials":
            sets.append("room.rt60_s=0.4")  # harmless without a room
        return f"{key}={name}", group, sets
    if group == "deep":
        sets = _deep_override(rng)
        return f"deep {sets[0][:40]}...", group, sets
    if group == "unknown":
        options = (
            ["planner.horizn=3"],
            ["bogus=1"],
            ["room.bogus=1"],
            ["audio=5"],
            ["room=true"],
            ["planner=[1]"],
            ["head.position.y=1"],
            ["=1"],
            ["planner.r_max"],
            ["planner..r_max=1"],
        )
        sets = options[rng.integers(len(options))]
        return f"unknown {sets[0]}", group, sets
    if group == "waypoints":
        value = _waypoints_value(rng)
        return f"head.waypoints={value[:50]}", group, [f"head.waypoints={value}"]
    if group == "cov":
        value = _cov_value(rng)
        return f"prior.cov={value}", group, [f"prior.cov={value}"]
    options = (  # room geometry
        ["source.position=[0.0, 10.0]"],
        ["head.position=[0.0, 10.0]"],
        ["head.position=[0.0, 1e300]"],
        ["source.position=[1e300, 1e300]"],
        ["source.position=[999.0, 0.0]"],
        ["source.position=[2000.0, 0.0]"],
        ["room.dimensions_m=[200.0, 200.0, 200.0]", "room.max_order=3"],
        ["room.max_order=12"],
        ["room.max_order=30"],
        ["room.max_order=8"],
        ["room.origin_m=[100.0, 100.0]"],
        ["room.dimensions_m=[0.5, 0.5, 0.5]"],
        ["room.ear_height_m=5.0"],
        ["room.rt60_s=20"],
        ["planner.goal=[0.0, 50.0]"],
    )
    sets = options[rng.integers(len(options))]
    return f"room {' '.join(sets)}", group, sets


#: The inputs issue 12 reports (a traceback, a hang, NaN or a silent WAV), on paper_fig2.
KNOWN_CASES = (
    ["planner.ut_kappa=-1.5"],
    ["planner.ut_alpha=1e-300"],
    ["planner.itd_noise_us=1e-300"],
    ["filter.merge_distance=1e300"],
    ["planner.r_max=0"],
    ["planner.phi_max_deg=0"],
    ["planner.r_max=0", 'run.measurement="model"'],
    ["source.bandwidth_hz=1e-300"],
    ["head.duration_s=1e-6"],
    ["cues.frame_s=1"],
    ["head.waypoints=[[0,0,0,0],[1e300,0,0,0]]"],
    ["filter.q_std_m=1e300"],
    ["filter.q_std_m=1e300", 'run.measurement="model"'],
    ["source.position=[1e300,1e300]"],
    ["room.max_order=12"],
    ["run.steps=100000"],
    ["head.duration_s=100000"],
    [".".join(["a"] * 500) + "=1"],
)


def make_cases(n: int, seed: int, work: Path, quick: bool) -> list[Case]:
    """``n`` random cases (``quick``: one command each; else each mutation through both
    commands), after the `KNOWN_CASES` (through both commands)."""
    rng = np.random.default_rng(seed)
    files = make_odd_files(work / "files")
    odd_scenarios = make_odd_scenarios(work / "scenarios")
    cases = []
    for i, sets in enumerate(KNOWN_CASES):
        for command in ("run", "render"):
            out = str(work / "out" / f"known{i:02d}-{command}")
            argv = [command, str(SCENARIOS / "paper_fig2.toml"), "--out", out]
            mutated = " ".join(sets)
            if command == "run":
                argv += ["--quiet"] + (
                    ["--set", "run.steps=2"] if "run.steps" not in mutated else []
                )
            elif "head.duration_s" not in mutated:
                argv += ["--set", "head.duration_s=0.3"]
            for s in sets:
                argv += ["--set", s]
            cases.append(Case(f"known: {mutated[:60]}", "known", tuple(argv), out))
    n += len(cases)
    count = 0
    while len(cases) < n:
        count += 1
        commands = [str(rng.choice(["run", "render"]))] if quick else ["run", "render"]
        roll = rng.random()
        if roll < 0.08:  # an odd scenario file (or path) instead of a mutation of a good one
            name = str(
                rng.choice(
                    list(odd_scenarios)
                    + ["symlink loop", "directory", "nul", "missing", "long name", "newline"]
                )
            )
            scenario = odd_scenarios.get(name) or files[name]
            label, group, sets = f"scenario file: {name}", "scenario file", []
        elif roll < 0.11:  # an odd --out
            name = str(
                rng.choice(
                    [
                        "garbage file",
                        "nul",
                        "long name",
                        "newline",
                        "symlink loop",
                        "long folder name",
                    ]
                )
            )
            scenario = str(SCENARIOS / "paper_fig3.toml")
            label, group, sets = f"--out {name}", "out", []
        else:
            label, group, sets = _override_mutation(rng, files)
            scenario = None
        for command in commands:
            if scenario is None:
                pool = (
                    RENDER_SCENARIOS
                    if command == "render"
                    else (QUICK_RUN_SCENARIOS if quick else RUN_SCENARIOS)
                )
                base = str(SCENARIOS / str(rng.choice(pool)))
            else:
                base = scenario
            out = str(work / "out" / f"case{count:04d}-{command}")
            if group == "out":
                out = {"nul": out + "\0x", "newline": out + "\nx"}.get(name) or files[name]
            extra = []
            mutated = " ".join(sets)
            if command == "run" and "run.steps" not in mutated:
                extra.append("run.steps=2")
            if command == "run" and rng.random() < 0.3 and "run.measurement" not in mutated:
                extra.append('run.measurement="model"')
            if command == "run" and base.endswith("room_hall.toml") and "room." not in mutated:
                extra.append("room.tail=false")  # the hall's tail: 34 s for two steps
            if command == "render" and "head.duration_s" not in mutated:
                extra.append("head.duration_s=0.3")
            argv = [command, base, "--out", out]
            if command == "run":
                argv.append("--quiet")
            for s in extra + sets:
                argv += ["--set", s]
            cases.append(Case(label, group, tuple(argv), out))
    return cases[:n]  # (a quick case list may end with a mutation's first command only)


# --------------------------------------------------------------------------- one case


def _child(case: Case, err_path: str, out_path: str) -> int:
    """In the forked child: run the command with stdout and stderr in files; the exit status."""
    err = open(err_path, "w", encoding="utf-8", errors="backslashreplace")  # noqa: SIM115
    out = open(out_path, "w", encoding="utf-8", errors="backslashreplace")  # noqa: SIM115
    os.dup2(err.fileno(), 2)
    os.dup2(out.fileno(), 1)
    sys.stderr, sys.stdout = err, out
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        from binsim_loop.cli import main

        try:
            code = main(list(case.argv))
        except SystemExit as stop:
            code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 2)
        code = 0 if code is None else int(code)
    except BaseException:  # noqa: BLE001 - a traceback out of main is what we count
        traceback.print_exc()
        code = 99
    err.flush()
    out.flush()
    return code


def _finite_csv(path: Path) -> str | None:
    """None when ``steps.csv`` is finite (but the last step's next-step columns), else why."""
    lines = path.read_text().strip().splitlines()
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    if not rows:
        return "steps.csv has no rows"
    next_step = {"u_ty", "u_tz", "u_phi_deg", "expected_entropy_nats"}
    for i, row in enumerate(rows):
        for name, cell in zip(header, row, strict=False):
            if i == len(rows) - 1 and name in next_step:
                continue
            try:
                value = float(cell)
            except ValueError:
                continue
            if not math.isfinite(value):
                return f"steps.csv row {i} {name} = {cell}"
    return None


def _finite_json(value, where="summary.json") -> str | None:
    if isinstance(value, float) and not math.isfinite(value):
        return f"{where} = {value}"
    if isinstance(value, dict):
        for k, v in value.items():
            if k in ("scenario",):
                continue
            bad = _finite_json(v, f"{where}.{k}")
            if bad:
                return bad
    if isinstance(value, list):
        for i, v in enumerate(value):
            bad = _finite_json(v, f"{where}[{i}]")
            if bad:
                return bad
    return None


def _check_wav(path: Path) -> str | None:
    import soundfile

    if not path.is_file():
        return f"{path.name} missing"
    data, _ = soundfile.read(str(path), dtype="float64", always_2d=True)
    if data.size == 0:
        return f"{path.name} empty"
    if not np.all(np.isfinite(data)):
        return f"{path.name} not finite"
    silent = [i for i in range(data.shape[1]) if not np.any(data[:, i])]
    if silent:
        return f"{path.name} channel(s) {silent} all zero"
    return None


def classify(case: Case, code: int | None, stderr: str, seconds: float, out_existed: bool):
    """``(kind, detail)``: kind ``"ok"``, ``"refused"`` or one of `KINDS`."""
    command = case.argv[0]
    lines = [line for line in stderr.splitlines() if line.strip()]
    if code is None:
        return "hang", f"> {seconds:.0f} s"
    if code not in (0, 2) or "Traceback (most recent call last)" in stderr:
        last = lines[-1] if lines else ""
        return "traceback", f"exit {code}: {last[:200]}"
    if code == 2:
        notes = [line for line in lines if line.startswith(f"binsim-loop {command}: note: ")]
        rest = [line for line in lines if line not in notes]
        if len(rest) != 1 or not rest[0].startswith(f"binsim-loop {command}: error: "):
            return "not one line", " | ".join(lines)[:300]
        errors = rest
        if not out_existed and _exists(case.out):
            return "out left", errors[0][:200]
        return "refused", errors[0][:300]
    out = Path(case.out)
    if command == "run":
        if not (out / "summary.json").is_file() or not (out / "steps.csv").is_file():
            return "non-finite output", "summary.json or steps.csv missing"
        bad = _finite_csv(out / "steps.csv") or _finite_json(
            json.loads((out / "summary.json").read_text())
        )
        if bad:
            return "non-finite output", bad
        audio = 'run.measurement="model"' not in " ".join(case.argv)
        if audio and (out / "binaural.wav").exists():
            bad = _check_wav(out / "binaural.wav")
            if bad:
                return "bad wav", bad
        return "ok", ""
    bad = _check_wav(out / "binaural.wav")
    if bad:
        return "bad wav", bad
    return "ok", ""


def _exists(path: str) -> bool:
    try:
        return os.path.lexists(path)
    except (ValueError, OSError):
        return False


def _warm_up() -> None:
    """Import what every case imports, once, before the children are forked."""
    import matplotlib

    matplotlib.use("Agg")
    import pyroomacoustics  # noqa: F401
    import scipy.signal  # noqa: F401
    import soundfile  # noqa: F401

    from binsim_loop.cli import build_parser
    from binsim_loop.simulation import scene  # noqa: F401

    build_parser()
    import binsim_loop.plotting.run  # noqa: F401


def run_cases(cases: list[Case], jobs: int = 1, timeout_s: float = CASE_TIMEOUT_S, log=None):
    """Run ``cases`` in forked children, ``jobs`` at a time; a list of result dicts."""
    _warm_up()
    scratch = Path(tempfile.mkdtemp(prefix="fuzz-io-"))
    pending = list(enumerate(cases))
    running = {}
    results = [None] * len(cases)
    try:
        while pending or running:
            while pending and len(running) < jobs:
                i, case = pending.pop(0)
                err_path, out_path = str(scratch / f"{i}.err"), str(scratch / f"{i}.out")
                existed = _exists(case.out)
                sys.stdout.flush()
                sys.stderr.flush()
                pid = os.fork()
                if pid == 0:  # the child
                    code = 99
                    try:
                        code = _child(case, err_path, out_path)
                    finally:
                        os._exit(code)
                running[pid] = (i, case, time.monotonic(), err_path, existed)
            time.sleep(0.01)
            for pid, (i, case, t0, err_path, existed) in list(running.items()):
                done, status = os.waitpid(pid, os.WNOHANG)
                seconds = time.monotonic() - t0
                if done == 0 and seconds < timeout_s:
                    continue
                if done == 0:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                    code = None
                else:
                    code = os.waitstatus_to_exitcode(status)
                del running[pid]
                stderr = Path(err_path).read_text(encoding="utf-8", errors="replace")
                kind, detail = classify(case, code, stderr, seconds, existed)
                results[i] = {
                    "label": case.label,
                    "group": case.group,
                    "command": case.argv[0],
                    "kind": kind,
                    "detail": detail,
                    "seconds": round(seconds, 2),
                    "argv": list(case.argv),
                }
                if log is not None:
                    log(results[i])
                if kind in ("ok",) and case.out and os.path.isdir(case.out):
                    shutil.rmtree(case.out, ignore_errors=True)
    finally:
        for pid in running:
            os.kill(pid, signal.SIGKILL)
        shutil.rmtree(scratch, ignore_errors=True)
    return results


def _report(results) -> str:
    counts = collections.Counter(r["kind"] for r in results)
    lines = [f"{k}: {counts[k]}" for k in ("ok", "refused", *KINDS)]
    bad = [r for r in results if r["kind"] not in ("ok", "refused")]
    lines += [f"  {r['kind']}: {r['command']} {r['label'][:80]}: {r['detail'][:160]}" for r in bad]
    return "\n".join(lines)


def _nonconforming(results):
    return [r for r in results if r["kind"] not in ("ok", "refused")]


# --------------------------------------------------------------------------- the tests


def test_fuzz_quick(tmp_path):
    """The known cases and sixty seeded ones, one command each: every one exits 0 with finite
    outputs or 2 with one line."""
    cases = make_cases(QUICK_CASES, FUZZ_SEED, tmp_path, quick=True)
    results = run_cases(cases, jobs=2)
    assert not _nonconforming(results), _report(results)


@pytest.mark.slow
def test_fuzz_long(tmp_path):
    """The known cases and a hundred seeded mutations, each through ``run`` and ``render``
    (the long version, `LONG_MUTATIONS` of them, runs alone: ``main``)."""
    cases = make_cases(2 * SUITE_MUTATIONS, FUZZ_SEED + 1, tmp_path, quick=False)
    results = run_cases(cases, jobs=2)
    assert not _nonconforming(results), _report(results)


def test_the_fuzzer_notices_a_traceback_and_two_lines(tmp_path):
    """The classifier itself: a traceback, two error lines, a left --out and NaN are caught."""
    case = Case("x", "number", ("run", "s.toml", "--out", str(tmp_path / "o")), str(tmp_path / "o"))
    assert classify(case, 1, "Traceback (most recent call last):\n  x\nValueError", 1, False)[
        0
    ] == ("traceback")
    two = "binsim-loop run: error: a\nb\n"
    assert classify(case, 2, two, 1, False)[0] == "not one line"
    note = "binsim-loop run: note: resampled\nbinsim-loop run: error: planner.r_max: bad\n"
    assert classify(case, 2, note, 1, False)[0] == "refused"
    (tmp_path / "o").mkdir()
    assert classify(case, 2, "binsim-loop run: error: x\n", 1, False)[0] == "out left"
    (tmp_path / "o" / "steps.csv").write_text("k,est_y,u_ty\n0,nan,0.1\n1,0.2,nan\n")
    (tmp_path / "o" / "summary.json").write_text("{}")
    assert classify(case, 0, "", 1, True)[0] == "non-finite output"
    # the last step has no control: its NaN is no fault
    (tmp_path / "o" / "steps.csv").write_text("k,est_y,u_ty\n0,0.1,0.1\n1,0.2,nan\n")
    assert classify(case, 0, "", 1, True)[0] == "ok"
    import soundfile

    ears = np.zeros((100, 2))
    soundfile.write(str(tmp_path / "o" / "binaural.wav"), ears, 44100)
    assert classify(case, 0, "", 1, True) == ("bad wav", "binaural.wav channel(s) [0, 1] all zero")
    ears[:, 0] = 0.1
    soundfile.write(str(tmp_path / "o" / "binaural.wav"), ears, 44100)
    assert classify(case, 0, "", 1, True) == ("bad wav", "binaural.wav channel(s) [1] all zero")
    ears[:, 1] = -0.1
    soundfile.write(str(tmp_path / "o" / "binaural.wav"), ears, 44100)
    assert classify(case, 0, "", 1, True)[0] == "ok"
    assert classify(case, None, "", 61, False)[0] == "hang"


def main(argv=None) -> int:
    """``python tests/test_fuzz_scenarios.py --cases N``: counts by kind, and the cases."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=LONG_MUTATIONS, help="mutations")
    parser.add_argument("--quick", action="store_true", help="one command per mutation")
    parser.add_argument("--seed", type=int, default=FUZZ_SEED + 1)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", help="write every result here")
    args = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="fuzz-"))
    n = args.cases if args.quick else 2 * args.cases
    cases = make_cases(n, args.seed, work, quick=args.quick)
    t0 = time.monotonic()

    def log(r):
        if r["kind"] not in ("ok", "refused"):
            print(
                f"[{r['kind']}] {r['command']} {r['label'][:80]}: {r['detail'][:200]}", flush=True
            )

    results = run_cases(cases, jobs=args.jobs, log=log)
    print(_report(results).split("\n  ")[0])
    print(f"{len(results)} cases in {time.monotonic() - t0:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    with contextlib.suppress(KeyboardInterrupt):
        sys.exit(main())
