"""The scripts of ``examples/`` run, at a small size, and say what they should."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(name: str, *args: str, cwd: Path) -> str:
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_render_walk_writes_a_wav_louder_on_the_left(tmp_path):
    import soundfile

    out = _run("render_walk.py", "--seconds", "2", "--out", "w.wav", cwd=tmp_path)
    data, fs = soundfile.read(tmp_path / "w.wav")
    assert data.shape == (2 * fs, 2) and fs == 44100
    louder = float(re.search(r"left ear ([+-][\d.]+) dB", out).group(1))
    assert louder > 3.0  # the source is on the left of the path


def test_filter_itds_closes_in(tmp_path):
    out = _run("filter_itds.py", cwd=tmp_path)
    errors = [float(e) for e in re.findall(r"error\s+([\d.]+) cm", out)]
    assert len(errors) == 30 and errors[-1] < 10.0 and errors[-1] < errors[0] / 4


def test_plan_from_gaussian_is_admissible(tmp_path):
    out = _run("plan_from_gaussian.py", "--horizon", "2", cwd=tmp_path)
    now, after = (float(v) for v in re.findall(r"([+-]?\d+\.\d+) nats", out)[:2])
    assert after < now
    turns = [abs(float(t)) for t in re.findall(r"turn\s+([+-][\d.]+) deg", out)]
    assert len(turns) == 2 and max(turns) <= 15.0 + 1e-6


@pytest.mark.slow
def test_two_talkers_finds_both_where_they_are(tmp_path):
    """Each true source has its own believed one, within 5 cm of where the scene put it."""
    out = _run("two_talkers.py", "--steps", "20", cwd=tmp_path)
    found = re.findall(r"^(\w+)\s*: believed source (\d+), ([\d.]+) cm off", out, re.M)
    assert [name for name, _, _ in found] == ["broadband", "band"]
    assert len({label for _, label, _ in found}) == 2
    assert all(float(cm) < 5.0 for _, _, cm in found)


@pytest.mark.slow
@pytest.mark.parametrize("where", [[], ["--dask"]])
def test_own_strategy_against_nstep_in_a_batch(tmp_path, where):
    out = _run("own_strategy.py", "--seeds", "3", "--steps", "6", *where, cwd=tmp_path)
    medians = [float(v) for v in re.findall(r"median final error\s+([\d.]+) cm", out)]
    assert len(medians) == 2 and medians[1] < medians[0]  # planning beats sweeping


@pytest.mark.slow
def test_the_readmes_library_example_runs_as_written(tmp_path):
    """The README's snippet, as a script: NStep localizes, the user's strategy runs 20 seeds."""
    readme = (EXAMPLES.parent / "README.md").read_text(encoding="utf-8")
    code = re.search(r"## The library.*?```python\n(.*?)```", readme, re.S).group(1)
    script = tmp_path / "snippet.py"
    script.write_text(
        code + "\nprint(f'{record.final_error_m:.4f} {len(mine)} {mine[0].steps}')\n",
        encoding="utf-8",
    )
    done = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    error_m, runs, steps = done.stdout.split()
    assert float(error_m) < 0.05 and int(runs) == 20 and int(steps) == 10
