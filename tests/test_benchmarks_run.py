"""Every benchmark runs, at a tiny size, so that none rots (two had crashed unnoticed).

Speed is measured by the benchmarks themselves, not asserted here: each must exit 0 and print
its table (the lines named below).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: benchmark → (its tiny arguments, text its output must hold)
TINY = {
    "render.py": (["--seconds", "0.5", "--repeats", "1", "--long", "1"], "office room, order 3"),
    "cues.py": (["--seconds", "1", "--repeats", "1"], "one closed-loop step"),
    "filters.py": (["--repeat", "20", "--runs", "1"], "4000 particles step"),
    "planner.py": (["--quick", "--reward", "paper", "--horizons", "1"], "load average at end"),
}


def test_every_benchmark_is_listed():
    assert sorted(p.name for p in (ROOT / "benchmarks").glob("*.py")) == sorted(TINY)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(TINY))
def test_a_benchmark_runs_at_a_tiny_size(name):
    args, expected = TINY[name]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "error"}
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / name), *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert expected in done.stdout, done.stdout[-3000:]
