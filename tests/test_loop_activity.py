"""The loop with a source that pauses: silent windows leave the belief predicted, not updated.

Independent checks: with the source never playing, the belief in the world frame is the prior
with the process noise added k times (the UKF's prediction of a rigid motion is exact); a window
is silent or playing by the activity's intervals and the geometry of the scene, not by the
detector; the sensor noise of a paused source equals that of the same source always playing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from binsim_loop.cli import main
from binsim_loop.scenario import load_scenario
from binsim_loop.simulation.scene import run_scenario

ROOT = Path(__file__).resolve().parents[1]
FIG2 = ROOT / "scenarios" / "paper_fig2.toml"
INTERMITTENT = ROOT / "scenarios" / "intermittent.toml"


def _run(path, *overrides):
    return run_scenario(load_scenario(path, list(overrides))).record


def test_a_source_that_never_plays_keeps_the_prior():
    record = _run(FIG2, "run.steps=4", "source.activity=[]", "planner.horizon=1")
    assert not record.updated.any() and record.updates == 0
    assert np.all(record.heard_share[1:] < 0.1)  # the noise's false alarms (1 % per frame)
    assert np.all(record.playing_share[1:] == 0.0)
    mean = np.array([1.06, 1.06])  # the prior of paper_fig2, F_0 = the world frame
    cov = np.array([[0.126, 0.124], [0.124, 0.126]])
    q = 0.005**2 * np.eye(2)
    for k in range(record.steps + 1):
        np.testing.assert_allclose(record.estimate_world[k], mean, atol=1e-9)
        np.testing.assert_allclose(record.cov_world[k], cov + k * q, atol=1e-9)
    assert record.summary()["heard_nothing"]


def test_never_playing_exits_0_with_a_note(tmp_path, capsys):
    args = ["run", str(FIG2), "--set", "run.steps=2", "--set", "source.activity=[]"]
    assert main([*args, "--out", str(tmp_path / "o"), "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing was heard" in err[0]
    steps = (tmp_path / "o" / "steps.csv").read_text().splitlines()
    header = steps[0].split(",")
    assert header[17:20] == ["heard_share", "updated", "playing_share"]
    assert steps[1].split(",")[17] == ""  # a Gaussian prior: no window before step 0


def test_silent_windows_are_skipped_and_playing_ones_update():
    """On for 2 s, off for 2 s: the truth of each window from the intervals and the geometry."""
    on = "[[0.0, 2.0], [4.0, 6.0]]"
    record = _run(FIG2, "run.steps=6", f"source.activity={on}", "planner.horizon=1")
    # windows: the last 0.5 s of each 1 s step, delay (r - r0)/c under 3 ms
    playing = np.array([np.nan, 1, 1, 0, 0, 1, 1])
    np.testing.assert_array_equal(record.playing_share[1:], playing[1:])
    np.testing.assert_array_equal(record.updated[1:], playing[1:] == 1)
    assert np.all(record.heard_share[[1, 2, 5, 6]] == 1.0)
    assert np.all(record.heard_share[[3, 4]] <= 0.1)
    # a silent window leaves the belief as predicted: its entropy grows by Q alone
    assert record.entropy[3] > record.entropy[2] and record.entropy[4] > record.entropy[3]
    assert record.entropy[5] < record.entropy[4]


@pytest.mark.slow
def test_the_sensor_noise_refers_to_the_source_playing():
    always = _run(FIG2, "run.steps=1")
    paused = _run(FIG2, "run.steps=1", "source.activity=[[5.0, 6.0]]")
    assert paused.extra["noise_rms"] == always.extra["noise_rms"] > 0
    assert not paused.updated[1]


def test_a_listen_prior_waits_for_the_first_window_that_hears():
    record = _run(
        FIG2,
        "run.steps=4",
        "prior.kind=listen",
        "source.activity=[[1.2, 9.0]]",
        "planner.horizon=1",
    )
    assert not record.updated[0] and record.playing_share[0] == 0.0
    assert record.mixture_entropy[0] > 3.0  # uniform in azimuth over 0.5-5 m
    assert record.updated[1:].all()
    assert record.error_m[-1] < 0.5 * record.error_m[1]


@pytest.mark.slow
def test_intermittent_localizes_like_the_source_playing_throughout():
    paused = _run(INTERMITTENT)
    always = _run(INTERMITTENT, "source.activity=always")
    silent = paused.playing_share[1:] == 0
    assert silent.sum() >= 6 and not paused.updated[1:][silent].any()
    assert paused.updated[1:][paused.playing_share[1:] == 1].all()
    assert paused.final_error_m < max(1.5 * always.final_error_m, 0.02)
    assert paused.front_back_correct
