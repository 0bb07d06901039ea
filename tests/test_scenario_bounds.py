"""Finite, bounded scenario values, checked files and one-line errors (issues 12 and 15).

Every refusal here is exit status 2 and exactly one line on standard error that names the key
(with the scenario file's prefix) and is printed before any work: no ``--out`` folder is left.
The cases are the ones the fuzzer (`test_fuzz_scenarios`) found ending in a traceback, a hang,
NaN in the outputs or a silent WAV.
"""

from __future__ import annotations

import errno
import os
import time
from pathlib import Path

import pytest

from binsim_loop.cli import main
from binsim_loop.errors import ScenarioError
from binsim_loop.scenario import load_scenario, parse_override
from binsim_loop.scenario.validators import MAX_IMAGE_SOURCES, image_source_count

ROOT = Path(__file__).resolve().parents[1]
FIG2 = str(ROOT / "scenarios" / "paper_fig2.toml")
FIG3 = str(ROOT / "scenarios" / "paper_fig3.toml")
OFFICE = str(ROOT / "scenarios" / "room_office.toml")
CIRCLE = str(ROOT / "scenarios" / "render_circle.toml")

#: A refusal comes before any work; generous for a loaded machine (the work takes >= 20 s).
REFUSAL_S = 3.0


def refused(capsys, tmp_path, argv, key_pattern):
    """Run ``argv`` (its --out under ``tmp_path``): exit 2, one line naming the key, no folder."""
    out = tmp_path / "out" / "deeper"
    t0 = time.perf_counter()
    status = main([*argv[:2], "--out", str(out), *argv[2:]])
    seconds = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith(f"binsim-loop {argv[0]}: error: "), err
    import re

    assert re.search(key_pattern, err), err
    assert not (tmp_path / "out").exists(), "the refused command left its --out folder"
    assert seconds < REFUSAL_S, f"refused after {seconds:.1f} s"
    return err


# ------------------------------------------------------------------ numbers the fuzzer broke
FUZZ_FOUND = [
    ("planner.ut_kappa=-1.5", r"paper_fig2\.toml: planner\.ut_kappa: must be a number >= 0"),
    ("planner.ut_alpha=1e-300", r"planner\.ut_alpha: must be a number >= 0\.01"),
    ("planner.itd_noise_us=1e-300", r"planner\.itd_noise_us: must be a number >= 1 "),
    ("filter.merge_distance=1e300", r"filter\.merge_distance: must be a number >= 0 and <= 100"),
    ("planner.r_max=0", r"planner\.r_max: must be a number > 0"),
    ("planner.phi_max_deg=0", r"planner\.phi_max_deg: must be a number > 0"),
    ("source.bandwidth_hz=1e-300", r"source\.bandwidth_hz: must be a number >= 100"),
    ("head.duration_s=1e-6", r"head\.duration_s: must be at least one audio\.block"),
    ("cues.frame_s=1", r"cues\.frame_s: must be <= run\.listen_s"),
    ("head.waypoints=[[0,0,0,0],[1e300,0,0,0]]", r"head\.waypoints: times must lie between 0"),
    ("head.waypoints=[[0,0,0,0],[1,1e300,0,0]]", r"head\.waypoints: y and z must lie within"),
    ("head.waypoints=[[0,0,0,0],[1,nan,0,0]]", r"head\.waypoints: must hold finite numbers"),
    ("filter.q_std_m=1e300", r"filter\.q_std_m: must be a number >= 0 and <= 10"),
    ("source.position=[1e300,1e300]", r"source\.position: must hold numbers between -1000"),
    ("source.position=[999.0,999.0]", r"source\.position: 1413 m from the head's start, more"),
    ("planner.r_max=nan", r"planner\.r_max: must be a number > 0 and <= 10, got nan"),
    ("run.dt=inf", r"run\.dt: must be a number >= 0\.05 and <= 60, got inf"),
    ("run.steps=100000", r"run\.steps: must be an integer >= 1 and <= 2000"),
    ("run.dt=60;run.steps=200", r"run\.steps: 200 steps of run\.dt = 60 s are 12000 s"),
    ("head.duration_s=8000", r"head\.duration_s: must be a number > 0 and <= 7200"),
    ("prior.cov=[[1e300,0],[0,1e300]]", r"prior\.cov: its variances .* between 1e-08 and 1e\+06"),
    ("prior.cov=[[nan,0],[0,1]]", r"prior\.cov: must hold finite numbers"),
    (
        "prior.range_m=[0.5,1e300]",
        r"prior\.range_m: must be \[min, max\]|prior\.range_m: must hold",
    ),
    ("room.max_order=12", r"room\.max_order: .*order 12 means 2625 image sources; at most 400"),
    ("room.max_order=30", r"room\.max_order: .*order 30 means 37881 image sources"),
    ("seed=-1", r"seed: must be an integer >= 0"),
    ("cues.frame_s=0.004", r"cues\.frame_s: must be a number >= 0\.005"),
]


def via_set(overrides: list[str], pattern: str) -> str:
    """``pattern`` (``KEY: what``) as the message says it of a value given by ``--set``.

    The message starts with the ``--set KEY=VALUE`` argument the user typed, not the file.
    """
    import re

    pattern = re.sub(r"^\w+\\\.toml: ", "", pattern)
    for override in overrides:
        key = override.split("=", 1)[0]
        pattern = pattern.replace(re.escape(key) + ": ", re.escape(f"--set {override}: {key}: "))
    return pattern


@pytest.mark.parametrize(("override", "message"), FUZZ_FOUND)
@pytest.mark.parametrize("command", ["run", "render"])
def test_out_of_range_numbers_are_refused_naming_the_key(
    capsys, tmp_path, command, override, message
):
    overrides = override.split(";")
    sets = [arg for o in overrides for arg in ("--set", o)]
    refused(
        capsys,
        tmp_path,
        [command, FIG2, *sets, *(["--quiet"] if command == "run" else [])],
        via_set(overrides, message),
    )


def test_a_band_too_narrow_for_the_cue_frames_is_refused_before_the_calibration(capsys, tmp_path):
    """100 Hz at 1 kHz holds 2 FFT bins of a 20 ms frame: the calibration raised ValueError."""
    refused(
        capsys,
        tmp_path,
        ["run", FIG2, "--set", "source.bandwidth_hz=100", "--quiet"],
        via_set(
            ["source.bandwidth_hz=100"],
            r"source\.bandwidth_hz: the band 950-1050 Hz holds fewer than 3 bins",
        ),
    )


def test_a_far_source_is_refused_when_a_render_would_not_hear_it(capsys, tmp_path):
    """700 m: 2 s of flight, longer than half a 1 s render (the WAV was silent, exit 0)."""
    refused(
        capsys,
        tmp_path,
        ["render", FIG2, "--set", "source.position=[0.0,700.0]", "--set", "head.duration_s=1"],
        via_set(["source.position=[0.0,700.0]"], r"source\.position: its sound takes 2\.04 s"),
    )


def test_a_far_source_is_refused_when_the_first_listen_would_not_hear_it(capsys, tmp_path):
    refused(
        capsys,
        tmp_path,
        ["run", FIG2, "--set", "source.position=[0.0,700.0]", "--quiet"],
        r"source\.position: its sound takes 2\.04 s .* first listening window \(0\.5-1 s\)",
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[planner]\nr_max = nan\n", r"planner\.r_max: must be a number > 0 and <= 10, got nan"),
        ("[run]\ndt = inf\n", r"run\.dt: .*got inf"),
        ("[audio]\nsnr_db = -nan\n", r"audio\.snr_db: .*got nan"),
        ("[source]\nposition = [inf, 1.0]\n", r"source\.position: must hold numbers between"),
        ("x = " + "[" * 500 + "]" * 500 + "\n", r"s\.toml: .*nested (more than 8|too deeply)"),
        ("[" + ".".join(["a"] * 500) + "]\n", r"s\.toml: lists or tables nested more than 8"),
    ],
)
def test_toml_nan_inf_and_deep_nesting_in_the_file(capsys, tmp_path, text, message):
    path = tmp_path / "s.toml"
    path.write_text(text)
    refused(capsys, tmp_path, ["run", str(path), "--quiet"], message)


@pytest.mark.parametrize(
    "override",
    [
        "planner.r_max=" + "[" * 500 + "]" * 500,
        "planner.r_max=" + "{a=" * 500 + "1" + "}" * 500,
        ".".join(["a"] * 500) + "=1",
    ],
)
def test_deep_nesting_in_a_set_is_one_line(capsys, tmp_path, override):
    err = refused(capsys, tmp_path, ["run", FIG2, "--set", override, "--quiet"], r"--set .*nested")
    assert len(err) < 300


# ------------------------------------------------------------------ files
@pytest.fixture
def odd_paths(tmp_path_factory):
    """Paths that are not readable files: missing, a folder, a symlink loop, NUL, long, newline."""
    d = tmp_path_factory.mktemp("odd")
    (d / "adir").mkdir()
    (d / "loop").symlink_to(d / "loop")
    return {
        "missing": (str(d / "missing.sofa"), r"missing\.sofa: no such (SOFA|audio) file"),
        "folder": (str(d / "adir"), r"adir: a folder, not an? (SOFA|audio) file"),
        "symlink loop": (str(d / "loop"), r"loop: a loop of symbolic links"),
        "NUL": (str(d / "a") + "\0b", r"must not hold a NUL character"),
        "long": (str(d / ("x" * 5000)), r"is too long \(at most 4096 bytes, 255 per name\)"),
        "newline": (str(d / "two\nlines.sofa"), r"must not hold control characters"),
        "empty": ("", r"must name a file"),
    }


@pytest.mark.parametrize(
    "which", ["missing", "folder", "symlink loop", "NUL", "long", "newline", "empty"]
)
@pytest.mark.parametrize("key", ["audio.hrir", "cues.hrir", "source.file"])
def test_odd_paths_are_refused_naming_the_key(capsys, tmp_path, odd_paths, key, which):
    import json

    path, message = odd_paths[which]
    argv = ["render", FIG2, "--set", f"{key}={json.dumps(path)}", "--set", "head.duration_s=0.3"]
    if key == "source.file":
        argv += ["--set", 'source.signal="file"']
    key_pattern = key.replace(".", r"\.")
    refused(capsys, tmp_path, argv, rf"--set {key_pattern}=.*: {key_pattern}: .*{message}")


@pytest.mark.parametrize("which", ["missing", "folder", "symlink loop", "NUL", "long", "newline"])
def test_an_odd_scenario_path_is_one_line(capsys, tmp_path, odd_paths, which):
    path, _ = odd_paths[which]
    err = refused(
        capsys,
        tmp_path,
        ["run", path, "--quiet"],
        r"scenario file|too long|NUL|cannot|loop of symbolic links",
    )
    assert "\0" not in err


def test_a_missing_scenario_says_so(capsys, tmp_path):
    refused(
        capsys, tmp_path, ["run", str(tmp_path / "none.toml")], r"none\.toml: no such scenario file"
    )


# ------------------------------------------------------------------ the room (issue 15)
@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "source.position=[0.0,10.0]",
            r"room_office\.toml: source\.position: the source \[0\.0, 10\.0\]",
        ),
        (
            "head.position=[0.0,10.0]",
            r"room_office\.toml: head\.position: the head's start \[0\.0, 10\.0\]",
        ),
        ("planner.goal=[0.0,50.0]", r"room_office\.toml: planner\.goal: the goal"),
        (
            "room.ear_height_m=5.0",
            r"room_office\.toml: room\.ear_height_m: must be between 0\.1 and 2\.9",
        ),
    ],
)
@pytest.mark.parametrize("command", ["run", "render"])
def test_outside_the_room_is_refused_at_once_naming_the_key(
    capsys, tmp_path, command, override, message
):
    """It took 20 s, left an empty --out, dropped the file prefix and blamed source.position."""
    argv = [command, OFFICE, "--set", override] + (["--quiet"] if command == "run" else [])
    refused(capsys, tmp_path, argv, via_set([override], message))


@pytest.mark.parametrize(
    ("sets", "message"),
    [
        (["room.ear_height_m=0.6"], r"paper_fig2\.toml: room\.rt60_s: give room\.rt60_s"),
        (["room.rt60_s=0.05"], r"room\.rt60_s: 0\.05 s is too short for a 5 x 4 x 3 m room"),
        (["room.rt60_s=0.4", "room.materials=x"], r"room\.materials: give room\.rt60_s or"),
        (['room.materials="brick"'], r"paper_fig2\.toml: room\.materials: 'brick' is not a"),
    ],
)
@pytest.mark.parametrize("command", ["run", "render"])
def test_a_room_made_by_set_is_checked_before_any_work(capsys, tmp_path, command, sets, message):
    """``--set room.ear_height_m=0.6`` on a free-field scenario makes a room without walls."""
    argv = [command, FIG2, *(a for s in sets for a in ("--set", s))]
    argv += ["--quiet"] if command == "run" else ["--set", "head.duration_s=0.3"]
    refused(capsys, tmp_path, argv, via_set(sets, message))


def test_a_render_leaving_the_room_is_refused_naming_head_waypoints(capsys, tmp_path):
    """A run does not follow the waypoints (they are not checked for it); a render does."""
    waypoints = "head.waypoints=[[0,0,0,0],[1,0,9,0]]"
    argv = ["render", OFFICE, "--set", waypoints]
    refused(capsys, tmp_path, argv, via_set([waypoints], r"head\.waypoints: the head at t = 1 s"))


def test_the_image_source_count_is_the_lattice_octahedron():
    """|i| + |j| + |k| <= N, counted directly."""
    for n in range(9):
        r = range(-n, n + 1)
        direct = sum(1 for i in r for j in r for k in r if abs(i) + abs(j) + abs(k) <= n)
        assert image_source_count(n) == direct
    assert image_source_count(6) <= MAX_IMAGE_SOURCES < image_source_count(7)


def test_messages_quote_values_short(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, ['name=["' + "x" * 10000 + '"]'])
    assert len(str(info.value)) < 300 and "\n" not in str(info.value)
    assert parse_override("a.b=1") == (["a", "b"], 1)


# ------------------------------------------------------------------ the one funnel
def _failing(monkeypatch, error):
    import binsim_loop.cli.run as run_module

    def fail(args):
        raise error

    monkeypatch.setattr(run_module, "run", fail)


@pytest.mark.parametrize(
    ("error", "message"),
    [
        (
            OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "/x/binaural.wav"),
            r"the disk is full \(writing /x/binaural\.wav\)",
        ),
        (
            PermissionError(errno.EACCES, "Permission denied", "/x/a\nb"),
            r"/x/a\\nb: Permission denied$",
        ),
        (MemoryError(), r"out of memory"),
    ],
)
def test_expected_failures_are_one_line_and_exit_2(capsys, monkeypatch, tmp_path, error, message):
    _failing(monkeypatch, error)
    err_line = refused(capsys, tmp_path, ["run", FIG3, "--quiet"], message)
    assert "Traceback" not in err_line


def test_a_bug_prints_its_traceback_and_asks_for_a_report(capsys, monkeypatch, tmp_path):
    _failing(monkeypatch, ZeroDivisionError("oops"))
    assert main(["run", FIG3, "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "ZeroDivisionError: oops" in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("binsim-loop run: internal error (ZeroDivisionError): this is a bug")
    assert "please report it" in last
    from binsim_loop._version import __version__

    assert __version__ in last
    assert not (tmp_path / "o").exists()


def test_ctrl_c_is_one_line(capsys, monkeypatch, tmp_path):
    _failing(monkeypatch, KeyboardInterrupt())
    assert main(["run", FIG3, "--out", str(tmp_path / "o")]) == 130
    assert capsys.readouterr().err == "binsim-loop run: interrupted\n"


def test_a_usage_error_is_one_line(capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "--bogus"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("binsim-loop run: error: "), err
    assert "--help" in err


def test_a_folder_that_already_existed_is_kept(capsys, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    assert main(["run", FIG3, "--out", str(out), "--set", "planner.r_max=0"]) == 2
    assert out.is_dir()


@pytest.mark.parametrize(
    "option", ["--frame-s", "--window-s", "--center-hz", "--bandwidth-hz", "--extractor"]
)
def test_cues_help_shows_the_defaults(capsys, option):
    with pytest.raises(SystemExit):
        main(["cues", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    after = text.rsplit(option + " ", 1)[1].split(" --", 1)[0]
    assert "(default " in after, after


def test_compare_help_shows_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["compare", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for option in ("--strategies", "--conditions"):
        assert "(default " in text.split(option + " ", 2)[2].split(" --", 1)[0]
