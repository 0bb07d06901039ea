"""Output folders: one command at a time, no stale outputs beside new ones, clear refusals."""

import json
import os
from pathlib import Path

import pytest

from binsim_loop.cli import main
from binsim_loop.outputs import folder_lock

ROOT = Path(__file__).resolve().parents[1]
FIG2 = str(ROOT / "scenarios" / "paper_fig2.toml")
FIG3 = str(ROOT / "scenarios" / "paper_fig3.toml")
FAST = ["--set=planner.strategy=random", "--set=run.steps=2"]


def test_a_second_command_into_a_busy_folder_refuses(tmp_path, capsys):
    out = tmp_path / "mc"
    out.mkdir()
    with folder_lock(out):  # as if another montecarlo were writing there
        args = ["montecarlo", FIG3, "--runs", "2", "--out", str(out), "--quiet", *FAST]
        assert main(args) == 2
    err = capsys.readouterr().err
    assert "another binsim-loop command" in err and f"pid {os.getpid()}" in err
    assert err.count("\n") == 1
    assert not (out / "runs").exists()
    assert main(args) == 0  # the lock went with its holder


def test_a_model_run_leaves_no_audio_of_an_earlier_run(tmp_path):
    out = tmp_path / "run"
    args = ["run", FIG2, "--out", str(out), "--quiet", "--set=run.steps=1"]
    assert main([*args, "--set=planner.strategy=static"]) == 0
    assert (out / "binaural.wav").is_file() and (out / "render.json").is_file()
    assert main(["run", FIG3, "--out", str(out), "--quiet", *FAST]) == 0
    assert not (out / "binaural.wav").exists() and not (out / "render.json").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"]["run"]["measurement"] == "model"


def test_a_render_into_a_run_folder_leaves_no_run_outputs(tmp_path):
    out = tmp_path / "o"
    assert main(["run", FIG3, "--out", str(out), "--quiet", *FAST]) == 0
    circle = str(ROOT / "scenarios" / "render_circle.toml")
    assert main(["render", circle, "--out", str(out), "--set=head.duration_s=0.5"]) == 0
    left = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert left == ["binaural.wav", "render.json"]


def test_a_failed_run_leaves_no_summary(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", FIG3, "--out", str(out), "--quiet", *FAST]) == 0
    assert main(["run", FIG3, "--out", str(out), "--quiet", "--set=planner.horizon=0"]) == 2
    # refused before any work: the earlier run's outputs are left whole
    assert (out / "summary.json").is_file()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        assert main(["run", FIG3, "--out", str(out), "--quiet", *FAST]) == 2
        err = capsys.readouterr().err
        assert "cannot write into the folder" in err and err.count("\n") == 1
    finally:
        out.chmod(0o755)


def test_ctrl_c_stops_at_once_and_says_how_to_resume(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "mc"
    command = [sys.executable, "-m", "binsim_loop", "montecarlo", FIG3, "--runs", "500"]
    command += ["--out", str(out), "--jobs", "2", "--quiet"]
    # a terminal's Ctrl-C: SIGINT to the whole foreground process group
    proc = subprocess.Popen(
        command,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while not list((out / "runs").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.1)
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    err = proc.communicate(timeout=30)[1]
    assert time.monotonic() - t0 < 2.0
    assert proc.returncode == 130
    saved = len(list((out / "runs").glob("*.json")))
    assert f"interrupted: {saved} of 500 runs are saved" in err
    assert "the same command to resume" in err and "Traceback" not in err


def test_a_resumed_batch_says_so_and_times_only_new_work():
    import io

    from binsim_loop.progress import ProgressBar

    stream = io.StringIO()
    bar = ProgressBar("mc", stream=stream)
    bar(0, 10, reused=8)
    bar.start -= 2.0  # two seconds of work so far ...
    bar(9, 10)  # ... for one new run: one run left, two more seconds (not 2/9 s)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "mc: resuming: 8 of 10 runs saved"
    assert lines[1].endswith(" 2.0 s left")
