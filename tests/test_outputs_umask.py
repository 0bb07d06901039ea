"""Output files follow the umask: 0644 under umask 022 and 0600 under 077, every writer alike.

(They were all 0600: written to a ``mkstemp`` name, which is created 0600, and renamed.)
"""

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from binsim_loop.cli import main
from binsim_loop.outputs import file_mode, replacing, write_text_atomic

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
FAST = ["--set=planner.strategy=random", "--set=run.steps=2"]


@pytest.fixture
def umask():
    """Set the process's umask for the test (``umask(0o022)``), restoring it afterwards."""
    old = os.umask(0o022)
    os.umask(old)
    yield lambda mask: os.umask(mask)
    os.umask(old)


def modes(folder: Path) -> dict[str, int]:
    """Every file under ``folder`` → its permission bits."""
    return {
        str(p.relative_to(folder)): stat.S_IMODE(p.stat().st_mode)
        for p in folder.rglob("*")
        if p.is_file()
    }


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_replacing_gives_the_umask_mode(tmp_path, umask, mask, expected):
    umask(mask)
    assert file_mode() == expected
    write_text_atomic(tmp_path / "a.txt", "x\n")
    with replacing(tmp_path / "b.bin") as tmp:  # a writer that recreates its file
        tmp.unlink()
        tmp.write_bytes(b"x")
    assert modes(tmp_path) == {"a.txt": expected, "b.bin": expected}


def test_a_run_and_a_render_write_0644_under_umask_022(tmp_path, umask):
    umask(0o022)
    fig3 = str(SCENARIOS / "paper_fig3.toml")
    assert main(["run", fig3, "--out", str(tmp_path / "run"), "--quiet", *FAST]) == 0
    circle = str(SCENARIOS / "render_circle.toml")
    assert main(["render", circle, "--out", str(tmp_path / "r"), "--set=head.duration_s=1"]) == 0
    found = modes(tmp_path)
    names = {Path(name).name for name in found}
    assert {"binaural.wav", "steps.csv", "trajectory.png", "render.json", "summary.json"} <= names
    assert set(found.values()) == {0o644}, found
    umask(0o077)
    assert main(["run", fig3, "--out", str(tmp_path / "private"), "--quiet", *FAST]) == 0
    assert set(modes(tmp_path / "private").values()) == {0o600}


@pytest.mark.slow
def test_every_command_writes_0644_under_umask_022(tmp_path, umask):
    """run (with its video), render, cues, montecarlo, compare, sweep and figures."""
    pytest.importorskip("av")
    umask(0o022)
    fig2, fig3 = str(SCENARIOS / "paper_fig2.toml"), str(SCENARIOS / "paper_fig3.toml")
    commands = {
        "run": ["run", fig2, "--quiet", "--video", *FAST],
        "montecarlo": ["montecarlo", fig3, "--runs", "2", "--quiet", *FAST],
        "compare": ["compare", fig3, "--runs", "1", "--strategies", "static,random", "--quiet"],
        "sweep": [
            "sweep",
            str(SCENARIOS / "goal_office.toml"),
            "--runs",
            "1",
            "--goal-weights",
            "0,1",
            "--quiet",
            "--set=run.measurement=model",
            "--set=run.steps=2",
        ],
        "figures": ["figures", "--runs", "1", "--rewards", "paper", "--quiet"],
    }
    for name, argv in commands.items():
        assert main([*argv, "--out", str(tmp_path / name)]) == 0, name
    assert main(["cues", str(tmp_path / "run" / "binaural.wav"), "--out", str(tmp_path / "c")]) == 0
    found = modes(tmp_path)
    kinds = {Path(name).suffix for name in found}
    assert {".wav", ".png", ".csv", ".json", ".mp4", ".md"} <= kinds
    assert {mode for mode in found.values()} == {0o644}, {
        k: oct(v) for k, v in found.items() if v != 0o644
    }
    folders = [p for p in tmp_path.rglob("*") if p.is_dir()]
    assert {stat.S_IMODE(p.stat().st_mode) for p in folders} == {0o755}
    assert np.all([not p.name.startswith(".binsim-loop-new") for p in folders])
