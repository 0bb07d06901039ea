"""``binsim-loop render``: the WAV and its description, and exit status 2 for bad input."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile

from binsim_loop.audio.wav import HEADROOM_DB, PEAK_LEVEL
from binsim_loop.cli import main
from binsim_loop.scenario import load_scenario
from binsim_loop.simulation.streaming import render_scenario

ROOT = Path(__file__).resolve().parents[1]


def scenario(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


SHORT = """
seed = 3
[audio]
hrir = "{hrir}"
snr_db = 30
[source]
position = [1.0, 1.0]
[head]
waypoints = [[0.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0, 45.0]]
"""


def test_render_writes_wav_and_json(tmp_path, kemar_sofa):
    path = scenario(tmp_path, SHORT.format(hrir=kemar_sofa))
    out = tmp_path / "out"
    assert main(["render", str(path), "--out", str(out)]) == 0
    data, fs = soundfile.read(out / "binaural.wav")
    assert fs == 44100 and data.shape == (22050, 2)
    info = json.loads((out / "render.json").read_text())
    # the gain is fixed up front: the file is gain x the ears (to 24-bit steps), its RMS at least
    # HEADROOM_DB below -1 dBFS and its peak below full scale
    ears = render_scenario(load_scenario(path)).ears
    assert np.max(np.abs(data.T - info["gain"] * ears)) < 2**-23
    assert np.sqrt(np.mean(data**2)) < PEAK_LEVEL * 10 ** (-HEADROOM_DB / 20)
    assert 0.1 < np.abs(data).max() < 1.0
    assert info["seed"] == 3 and info["fs"] == 44100
    assert info["poses"]["heading_deg"] == [0.0, 45.0]
    assert info["gain"] > 0
    assert not list(out.glob(".*tmp"))  # no temporary left behind


def test_same_seed_same_wav(tmp_path, kemar_sofa):
    path = scenario(tmp_path, SHORT.format(hrir=kemar_sofa))
    main(["render", str(path), "--out", str(tmp_path / "a")])
    main(["render", str(path), "--out", str(tmp_path / "b")])
    a = (tmp_path / "a" / "binaural.wav").read_bytes()
    assert a == (tmp_path / "b" / "binaural.wav").read_bytes()


def test_sofa_at_another_rate_renders_at_scenario_rate(tmp_path, synthetic_sofa):
    path = scenario(tmp_path, SHORT.format(hrir=synthetic_sofa))
    main(["render", str(path), "--out", str(tmp_path / "o")])
    assert soundfile.info(tmp_path / "o" / "binaural.wav").samplerate == 44100


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[planner]\nhorizn = 3", "unknown key planner.horizn"),
        ('[audio]\nfs = "x"', "audio.fs: must be an integer"),
        ("[planner]\nphi_max_deg = 400", "planner.phi_max_deg: must be a number"),
        ('[audio]\nhrir = "missing.sofa"', "missing.sofa: no such SOFA file"),
        ('[audio]\nhrir = "bad.sofa"', "bad.sofa: not a readable SOFA file"),
        ('[source]\nsignal = "file"\nfile = "missing.wav"', "missing.wav: no such audio file"),
        ('[source]\nsignal = "file"\nfile = "bad.wav"', "bad.wav: not a readable audio file"),
        ("[source]\nposition = [0.0, 0.01]", "source.position: the source is inside the head"),
        ("[audio]\nfs = 44101", "cannot resample"),
    ],
)
def test_bad_input_exit_2_one_line(tmp_path, capsys, text, message):
    (tmp_path / "bad.sofa").write_bytes(b"\x00garbage")
    (tmp_path / "bad.wav").write_text("RIFF nonsense")
    path = scenario(
        tmp_path, text + "\n[head]\nduration_s = 0.2\n" if "[head]" not in text else text
    )
    out = tmp_path / "out"
    assert main(["render", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not (out / "binaural.wav").exists()


def test_console_entry_point_reports_without_traceback(tmp_path):
    path = scenario(tmp_path, "[planner]\nhorizon = -2\n")
    proc = subprocess.run(
        [sys.executable, "-m", "binsim_loop", "render", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "planner.horizon" in proc.stderr


def test_usage_error_is_exit_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["render"])
    assert info.value.code == 2
