"""Output folders: one command at a time, results replaced as a set, clear refusals.

A folder remembers the command that wrote it (``.binsim-loop.json``); another kind of command
refuses it, and so does a second command while the first is writing, in one line and touching
nothing. New outputs are written aside and moved in when complete, so Ctrl-C at any moment of
a rerun leaves the earlier results whole and unchanged, or the new ones whole.
"""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from binsim_loop.cli import main
from binsim_loop.errors import Interrupted
from binsim_loop.outputs import LOCK, MARKER, OUTPUTS, results_folder, write_text_atomic

ROOT = Path(__file__).resolve().parents[1]
FIG2 = str(ROOT / "scenarios" / "paper_fig2.toml")
FIG3 = str(ROOT / "scenarios" / "paper_fig3.toml")
CIRCLE = str(ROOT / "scenarios" / "render_circle.toml")
FAST = ["--set=planner.strategy=random", "--set=run.steps=2"]

#: Trials of the Ctrl-C and concurrent-start tests (the issue's acceptance uses 10 of each;
#: ``python tests/test_cli_folders.py --trials 10`` runs that many).
TRIALS = 4


def snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (hidden ones too) → its SHA-256."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_a_second_command_into_a_busy_folder_refuses_and_touches_nothing(tmp_path, capsys):
    out = tmp_path / "mc"
    args = ["montecarlo", FIG3, "--runs", "2", "--out", str(out), "--quiet", *FAST]
    with results_folder(out, "montecarlo"):  # as if another montecarlo were writing there
        before = snapshot(out)
        assert main(args) == 2
        assert snapshot(out) == before
    err = capsys.readouterr().err
    assert "another binsim-loop command" in err and f"pid {os.getpid()}" in err
    assert err.count("\n") == 1
    assert not (out / "runs").exists() or not list((out / "runs").iterdir())
    assert main(args) == 0  # the lock went with its holder


def test_the_lock_file_is_gone_when_the_command_ends(tmp_path):
    out = tmp_path / "o"
    assert main(["run", FIG3, "--out", str(out), "--quiet", *FAST]) == 0
    assert not (out / LOCK).exists()
    assert main(["run", FIG3, "--out", str(out), "--quiet", "--set=planner.horizon=0"]) == 2
    assert not (out / LOCK).exists()
    mc = tmp_path / "mc"
    assert main(["montecarlo", FIG3, "--runs", "2", "--out", str(mc), "--quiet", *FAST]) == 0
    assert not (mc / LOCK).exists()


def test_a_folder_remembers_its_command_and_another_command_refuses_it(tmp_path, capsys):
    run_dir, mc_dir = tmp_path / "run", tmp_path / "mc"
    assert main(["run", FIG3, "--out", str(run_dir), "--quiet", *FAST]) == 0
    assert main(["montecarlo", FIG3, "--runs", "2", "--out", str(mc_dir), "--quiet", *FAST]) == 0
    capsys.readouterr()
    assert json.loads((run_dir / MARKER).read_text())["command"] == "run"
    assert json.loads((mc_dir / MARKER).read_text())["command"] == "montecarlo"
    for command, folder, other in (
        (["run", FIG3, "--quiet", *FAST], mc_dir, "montecarlo"),
        (["montecarlo", FIG3, "--runs", "2", "--quiet", *FAST], run_dir, "run"),
        (["render", CIRCLE, "--set=head.duration_s=0.5"], run_dir, "run"),
    ):
        before = snapshot(folder)
        assert main([*command, "--out", str(folder)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"'binsim-loop {other}'" in err, err
        assert snapshot(folder) == before  # a refused command touches nothing


def test_a_folder_of_an_earlier_version_with_another_commands_files_is_refused(tmp_path, capsys):
    out = tmp_path / "old"
    out.mkdir()
    (out / "steps.csv").write_text("k\n0\n")  # a run's, with no marker (binsim-loop 0.2)
    (out / "notes.txt").write_text("mine\n")
    assert main(["montecarlo", FIG3, "--runs", "2", "--out", str(out), "--quiet", *FAST]) == 2
    err = capsys.readouterr().err
    assert "steps.csv, an output of another binsim-loop command" in err and err.count("\n") == 1
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "steps.csv"]


def test_a_rerun_replaces_the_set_and_leaves_other_files_alone(tmp_path):
    out = tmp_path / "run"
    args = ["run", FIG2, "--out", str(out), "--quiet", "--set=run.steps=1"]
    assert main([*args, "--set=planner.strategy=static"]) == 0
    assert (out / "binaural.wav").is_file() and (out / "render.json").is_file()
    (out / "notes.txt").write_text("mine\n")
    assert main(["run", FIG3, "--out", str(out), "--quiet", *FAST]) == 0
    # a model run writes no audio: the audio run's WAV and render.json go with its set
    assert not (out / "binaural.wav").exists() and not (out / "render.json").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"]["run"]["measurement"] == "model"
    assert (out / "notes.txt").read_text() == "mine\n"
    marker = json.loads((out / MARKER).read_text())
    assert sorted(marker["outputs"]) == sorted(
        p.name for p in out.iterdir() if p.name not in ("notes.txt", MARKER)
    )


def test_a_refused_run_leaves_the_earlier_outputs_whole(tmp_path):
    out = tmp_path / "o"
    assert main(["run", FIG3, "--out", str(out), "--quiet", *FAST]) == 0
    before = snapshot(out)
    assert main(["run", FIG3, "--out", str(out), "--quiet", "--set=planner.horizon=0"]) == 2
    assert snapshot(out) == before


def test_a_command_that_fails_while_writing_leaves_the_earlier_set_unchanged(tmp_path):
    out = tmp_path / "o"
    with results_folder(out, "run") as folder:
        write_text_atomic(folder / "steps.csv", "old\n")
        write_text_atomic(folder / "summary.json", "{}\n")
    before = snapshot(out)
    with pytest.raises(RuntimeError), results_folder(out, "run") as folder:
        write_text_atomic(folder / "steps.csv", "new\n")
        raise RuntimeError("the renderer broke")
    assert snapshot(out) == before
    with pytest.raises(Interrupted, match="are the earlier ones of 'binsim-loop run', unchanged"):
        with results_folder(out, "run") as folder:
            write_text_atomic(folder / "steps.csv", "new\n")
            raise KeyboardInterrupt
    assert snapshot(out) == before
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "steps.csv", "summary.json"]
    with pytest.raises(ValueError, match="not an output of binsim-loop run"):
        with results_folder(out, "run") as folder:
            folder / "cues.csv"


def test_a_new_folder_of_a_failed_command_is_removed(tmp_path):
    out = tmp_path / "a" / "b"
    with pytest.raises(RuntimeError), results_folder(out, "montecarlo"):
        raise RuntimeError
    assert not (tmp_path / "a").exists()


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


def test_out_naming_a_file_says_so(tmp_path, capsys):
    path = tmp_path / "README.md"
    path.write_text("hello\n")
    assert main(["run", FIG3, "--out", str(path), "--quiet", *FAST]) == 2
    err = capsys.readouterr().err
    assert f"--out {path}: a file, not a folder" in err and err.count("\n") == 1
    assert path.read_text() == "hello\n"


def test_a_folder_where_a_saved_run_goes_is_named_not_a_full_disk(tmp_path, capsys):
    out = tmp_path / "mc"
    (out / "runs" / "run_seed000002.json").mkdir(parents=True)
    assert main(["montecarlo", FIG3, "--runs", "2", "--out", str(out), "--quiet", *FAST]) == 2
    err = capsys.readouterr().err
    assert "runs/run_seed000002.json: a folder" in err and "space" not in err, err
    assert err.count("\n") == 1


def test_a_folder_where_an_output_file_goes_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", FIG3, "--out", str(out), "--quiet", *FAST]) == 0
    (out / "entropy.png").unlink()
    (out / "entropy.png").mkdir()
    before = snapshot(out)
    assert main(["run", FIG3, "--out", str(out), "--quiet", *FAST]) == 2
    err = capsys.readouterr().err
    assert "entropy.png is a folder where binsim-loop run writes a file" in err, err
    assert snapshot(out) == before and (out / "entropy.png").is_dir()


# --------------------------------------------------------------------------- processes
def _start(argv: list[str]) -> subprocess.Popen:
    """``binsim-loop ARGV`` in its own process group, as a terminal starts it."""
    return subprocess.Popen(
        [sys.executable, "-m", "binsim_loop", *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def test_ctrl_c_stops_at_once_and_says_how_to_resume(tmp_path):
    out = tmp_path / "mc"
    proc = _start(
        ["montecarlo", FIG3, "--runs", "500", "--out", str(out), "--jobs", "2", "--quiet"]
    )
    deadline = time.monotonic() + 60
    while not list((out / "runs").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.1)
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole process group
    err = proc.communicate(timeout=30)[1]
    assert time.monotonic() - t0 < 2.0
    assert proc.returncode == 130
    saved = len(list((out / "runs").glob("*.json")))
    assert f"interrupted: {saved} of 500 runs are saved" in err
    assert "the same command to resume" in err and "Traceback" not in err
    assert "nothing else was written" in err and err.count("\n") == 1


def whole_run(folder: Path, steps: int) -> bool:
    """``folder`` holds one run of ``steps`` steps, every output of its set present and whole."""
    marker = json.loads((folder / MARKER).read_text())
    names = {p.name for p in folder.iterdir()} - {MARKER}
    if marker["command"] != "run" or names != set(marker["outputs"]):
        return False
    summary = json.loads((folder / "summary.json").read_text())
    lines = (folder / "steps.csv").read_text().splitlines()
    import soundfile

    seconds = soundfile.info(str(folder / "binaural.wav")).duration
    return (
        summary["scenario"]["run"]["steps"] == steps
        and len(lines) == steps + 2
        and (abs(seconds - steps * summary["scenario"]["run"]["dt"]) < 0.1)
    )


def ctrl_c_trials(tmp_path: Path, trials: int, seed: int = 0) -> list[str]:
    """Ctrl-C at random moments of a rerun into a folder of earlier results.

    Returns
    -------
    list of str
        Per trial, what the folder held afterwards: ``"earlier"`` (whole and unchanged) or
        ``"new"`` (the rerun's, whole); anything else fails the assertion inside.
    """
    out = tmp_path / "rerun"
    earlier = ["run", FIG2, "--out", str(out), "--quiet", "--set=run.steps=2"]
    assert main(earlier) == 0
    before = snapshot(out)
    rerun = ["run", FIG2, "--out", str(out), "--quiet", "--set=run.steps=3", "--set=seed=2"]
    t0 = time.monotonic()
    proc = _start(rerun)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 0, err
    whole_s = time.monotonic() - t0  # the moments: anywhere from the start to the end
    assert whole_run(out, 3)
    outcomes = []
    rng = np.random.default_rng(seed)
    for _ in range(trials):
        assert main(earlier) == 0 and whole_run(out, 2)
        before = snapshot(out)
        with _start(rerun) as proc:  # its pipe closed even if an assertion fails
            time.sleep(rng.uniform(0.0, 1.05 * whole_s))
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
            err = proc.communicate(timeout=120)[1]
        # 130: binsim-loop said "interrupted"; -SIGINT: Python ended by the signal (before its
        # handler was set, or after a KeyboardInterrupt inside a module's import); 1 with a
        # traceback of the interpreter's start-up, before any of binsim-loop ran
        assert proc.returncode in (0, 130, -signal.SIGINT, 1), err
        if proc.returncode == 1 or "Traceback" in err:
            assert "/binsim_loop/" not in err, err
        else:
            assert err.count("\n") <= 1, err
        if snapshot(out) == before:
            outcomes.append("earlier")
            if proc.returncode == 130:  # what the folder holds, or stopped before opening it
                assert "unchanged" in err or err.rstrip().endswith(": interrupted"), err
        else:
            assert whole_run(out, 3), (err, sorted(snapshot(out)))
            outcomes.append("new")
        assert not [p for p in out.iterdir() if p.name.startswith(".binsim-loop-new")]
    return outcomes


@pytest.mark.slow
def test_ctrl_c_at_any_moment_of_a_rerun_leaves_one_whole_set(tmp_path):
    outcomes = ctrl_c_trials(tmp_path, TRIALS)
    assert len(outcomes) == TRIALS


def concurrent_trials(tmp_path: Path, trials: int) -> list[tuple[int, int]]:
    """Two ``montecarlo`` commands started together into one new folder, ``trials`` times.

    Returns
    -------
    list of (int, int)
        The two exit statuses of each trial (sorted); the assertions check that one batch
        completed whole and the other refused in one line.
    """
    statuses = []
    for trial in range(trials):
        out = tmp_path / f"together{trial}"
        argv = ["montecarlo", FIG3, "--runs", "6", "--jobs", "1", "--out", str(out), "--quiet"]
        procs = [_start([*argv, *FAST]) for _ in range(2)]
        try:
            errs = [p.communicate(timeout=120)[1] for p in procs]
        finally:
            for p in procs:
                if p.poll() is None:
                    p.kill()
                p.communicate()
        codes = [p.returncode for p in procs]
        statuses.append(tuple(sorted(codes)))
        assert sorted(codes) == [0, 2], errs
        refused = errs[codes.index(2)]
        assert refused.count("\n") == 1 and "another binsim-loop command" in refused, refused
        assert len(list((out / "runs").glob("*.json"))) == 6
        assert json.loads((out / "summary.json").read_text())["runs"] == 6
        names = {p.name for p in out.iterdir()}
        assert names == set(OUTPUTS["montecarlo"]) | {MARKER}, names
    return statuses


@pytest.mark.slow
def test_two_batches_started_together_into_a_new_folder_one_completes(tmp_path):
    assert len(concurrent_trials(tmp_path, TRIALS)) == TRIALS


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


if __name__ == "__main__":  # the acceptance counts: python tests/test_cli_folders.py --trials 10
    import argparse
    import tempfile

    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=10)
    trials = parser.parse_args().trials
    with tempfile.TemporaryDirectory() as folder:
        outcomes = ctrl_c_trials(Path(folder), trials)
        print(
            f"Ctrl-C at a random moment of a rerun, {trials} trials: every time one whole set "
            f"({outcomes.count('earlier')} the earlier results unchanged, "
            f"{outcomes.count('new')} the new ones)"
        )
        statuses = concurrent_trials(Path(folder), trials)
        print(
            f"two montecarlo commands started together into one new folder, {trials} trials: "
            f"one batch complete and the other refused every time ({statuses.count((0, 2))})"
        )
