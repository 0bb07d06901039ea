"""``binsim-loop cues``: outputs, the truth from render.json, and one-line errors (exit 2)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import soundfile
from cues_fixtures import render_static

from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource
from binsim_loop.audio.signals import bandpass_noise
from binsim_loop.cli import main
from binsim_loop.geometry import wrap_angle

#: A still head, source at θ = -45°: best azimuths of the 0.25 s windows within this, deg.
BEST_TOL_DEG = 3.0
#: Frame ITDs at the truth's calibrated ITD within this (median), µs.
ITD_TOL_US = 10.0


def write_wav(path, ears, fs):
    soundfile.write(str(path), (0.5 * ears / np.max(np.abs(ears))).T, int(fs), subtype="FLOAT")
    return path


@pytest.fixture(scope="module")
def turning_recording(tmp_path_factory, kemar):
    """3 s: head still for 1 s, then turning 90° left over 2 s; source at (1.5, 1.5) m."""
    folder = tmp_path_factory.mktemp("rec")
    fs = kemar.fs
    signal = bandpass_noise(int(3 * fs), fs, np.random.default_rng(0))
    poses = np.array([[0, 0, 0], [0, 0, 0], [0, 0, -np.pi / 2]])
    track = PoseTrack(np.array([0.0, 1.0, 3.0]), poses)
    ears = Renderer(kemar).render(signal, [VirtualSource(np.array([1.5, 1.5]))], track)
    wav = write_wav(folder / "binaural.wav", ears, fs)
    (folder / "render.json").write_text(
        json.dumps(
            {
                "fs": fs,
                "hrir": "kemar",
                "gain": 1.0,
                "seed": 0,
                "source_position": [1.5, 1.5],
                "poses": {
                    "t_s": [0.0, 1.0, 3.0],
                    "y": [0, 0, 0],
                    "z": [0, 0, 0],
                    "heading_deg": [0.0, 0.0, -90.0],
                },
            }
        )
    )
    return wav


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("extractor", ["hrtf", "gcc"])
def test_writes_csv_and_plots(turning_recording, kemar_sofa, tmp_path, extractor, capsys):
    out = tmp_path / "out"
    status = main(
        [
            "cues",
            str(turning_recording),
            "--hrir",
            str(kemar_sofa),
            "--out",
            str(out),
            "--extractor",
            extractor,
        ]
    )
    assert status == 0
    assert "render.json" in capsys.readouterr().out
    rows = read_rows(out / "cues.csv")
    assert list(rows[0]) == [
        "t_s",
        "itd_us",
        "best_azimuth_deg",
        "mirror_azimuth_deg",
        "confidence",
        "true_azimuth_deg",
        "true_itd_us",
        "itd_error_us",
        "heard",
    ]
    assert len(rows) == 150  # 3 s of 20 ms frames: one row per frame
    confidence = np.array([float(r["confidence"]) for r in rows])
    assert np.all((confidence >= 0) & (confidence <= 1)) and np.median(confidence) > 0.8
    assert all(r["heard"] == "1" for r in rows[1:])  # the source plays throughout
    t = np.array([float(r["t_s"]) for r in rows])
    np.testing.assert_allclose(t[:2], [0.01, 0.03])
    # still head (frames whose whole 0.25 s window lies in the first second): θ = -45°; the
    # first frames' windows are truncated at the onset, where GCC's front/back is a coin toss
    still = (t > 0.125) & (t < 0.85)
    best = np.array([float(r["best_azimuth_deg"]) for r in rows])
    mirror = np.array([float(r["mirror_azimuth_deg"] or "nan") for r in rows])
    assert np.all(np.abs(best[still] + 45.0) < BEST_TOL_DEG)
    assert np.all(np.abs(wrap_angle(np.deg2rad(mirror[still] + 135.0))) < np.deg2rad(6.0))
    itd = np.array([float(r["itd_us"]) for r in rows])
    assert np.all(itd[still] < 0)  # source on the left: the left ear leads
    for name in ("itd.png", "likelihood.png"):
        assert (out / name).stat().st_size > 10_000
    assert not list(out.glob(".*tmp"))


def test_frames_of_a_pause_are_marked_unheard(kemar, tmp_path, capsys):
    """On 1 s, off 1 s, on 1 s at 30 dB: the off second's frames are noise alone."""
    fs = kemar.fs
    rng = np.random.default_rng(5)
    signal = bandpass_noise(int(3 * fs), fs, rng)
    signal[int(fs) : int(2 * fs)] = 0.0
    ears = Renderer(kemar).render(
        signal, [VirtualSource(np.array([1.0, 1.0]))], PoseTrack.static(np.zeros(3))
    )
    on = np.concatenate([ears[:, : int(fs)], ears[:, int(2 * fs) :]], axis=1)
    noise_rms = float(np.sqrt(np.mean(on**2))) * 10 ** (-30 / 20)
    heard_ears = ears + noise_rms * rng.standard_normal(ears.shape)
    soundfile.write(str(tmp_path / "binaural.wav"), heard_ears.T, int(fs), subtype="FLOAT")
    out = tmp_path / "out"
    args = ["cues", str(tmp_path / "binaural.wav"), "--out", str(out)]
    assert main([*args, "--noise-rms", repr(noise_rms)]) == 0
    rows = read_rows(out / "cues.csv")
    t = np.array([float(r["t_s"]) for r in rows])
    heard = np.array([r["heard"] == "1" for r in rows])
    silent = (t > 1.03) & (t < 1.97)  # clear of the HRIRs' 12 ms ring-out
    assert np.mean(heard[silent]) <= 0.03  # a 1 % false-alarm rate, 47 frames
    assert np.all(heard[(t < 0.98) | (t > 2.03)])
    # without the noise level: estimated from the quietest frames (a third of them are noise)
    assert main([*args]) == 0
    assert "quietest" in capsys.readouterr().err
    estimated = np.array([r["heard"] == "1" for r in read_rows(out / "cues.csv")])
    assert np.mean(estimated[silent]) <= 0.05 and np.mean(estimated[~silent]) > 0.95


def test_itd_follows_the_turn(turning_recording, kemar_sofa, kemar, tmp_path):
    from binsim_loop import cues

    main(["cues", str(turning_recording), "--hrir", str(kemar_sofa), "--out", str(tmp_path)])
    rows = read_rows(tmp_path / "cues.csv")
    t = np.array([float(r["t_s"]) for r in rows])
    itd = np.array([float(r["itd_us"]) for r in rows]) * 1e-6
    heading = np.interp(t, [0, 1, 3], [0, 0, -np.pi / 2])
    truth = wrap_angle(-np.arctan2(1.5, 1.5) - heading)
    expected = cues.calibrate(kemar, sharpness_snr_db=None).itd(truth)
    assert np.median(np.abs(itd - expected)) * 1e6 < ITD_TOL_US


def test_resamples_the_hrirs_to_the_wav_rate(synthetic_sofa, kemar, tmp_path):
    """A 44.1 kHz WAV with the 48 kHz synthetic set: the HRIRs are resampled, no error."""
    ears = render_static(kemar, np.deg2rad(30), 0.5, None, np.random.default_rng(1))
    wav = write_wav(tmp_path / "x.wav", ears, kemar.fs)
    argv = ["cues", str(wav), "--hrir", str(synthetic_sofa), "--out", str(tmp_path / "o")]
    assert main(argv) == 0
    rows = read_rows(tmp_path / "o" / "cues.csv")
    assert len(rows) == 25


def _error(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    return err


def test_errors_are_one_line(tmp_path, kemar_sofa, kemar, capsys):
    out = str(tmp_path / "out")
    ears = render_static(kemar, 0.3, 0.3, None, np.random.default_rng(2))
    good = write_wav(tmp_path / "good.wav", ears, kemar.fs)
    mono = tmp_path / "mono.wav"
    soundfile.write(str(mono), ears[0] / 4, int(kemar.fs))
    junk = tmp_path / "junk.wav"
    junk.write_bytes(b"not audio at all")
    bad_sofa = tmp_path / "bad.sofa"
    bad_sofa.write_bytes(b"nope")
    hrir = ["--hrir", str(kemar_sofa), "--out", out]
    assert "missing.wav: no such audio file" in _error(
        ["cues", str(tmp_path / "missing.wav"), *hrir], capsys
    )
    assert "junk.wav: not a readable audio file" in _error(["cues", str(junk), *hrir], capsys)
    assert "1 channel(s), expected 2" in _error(["cues", str(mono), *hrir], capsys)
    assert "no such SOFA file" in _error(
        ["cues", str(good), "--hrir", str(tmp_path / "none.sofa"), "--out", out], capsys
    )
    assert "bad.sofa: not a readable SOFA file" in _error(
        ["cues", str(good), "--hrir", str(bad_sofa), "--out", out], capsys
    )
    assert "--window-s" in _error(["cues", str(good), *hrir, "--window-s", "0.001"], capsys)
    assert "--frame-s" in _error(["cues", str(good), *hrir, "--frame-s", "0"], capsys)
    assert "--center-hz" in _error(["cues", str(good), *hrir, "--center-hz", "21900"], capsys)
    assert not (tmp_path / "out" / "cues.csv").exists()


def test_bad_render_json_is_named(tmp_path, kemar_sofa, kemar, capsys):
    ears = render_static(kemar, 0.3, 0.3, None, np.random.default_rng(3))
    wav = write_wav(tmp_path / "binaural.wav", ears, kemar.fs)
    (tmp_path / "render.json").write_text('{"source_position": [1, 2]}')
    err = _error(
        ["cues", str(wav), "--hrir", str(kemar_sofa), "--out", str(tmp_path / "o")], capsys
    )
    assert "render.json: not a usable render.json" in err


def test_default_hrir_and_the_truth_of_a_render(tmp_path, kemar, capsys):
    """``render`` then ``cues`` without --hrir: the shipped set, the render.json's truth."""
    from binsim_loop import cues
    from binsim_loop.scenario import shipped_scenario

    out = tmp_path / "r"
    scenario = str(shipped_scenario("render_circle.toml"))
    assert main(["render", scenario, "--out", str(out), "--set", "head.duration_s=3"]) == 0
    assert main(["cues", str(out / "binaural.wav"), "--out", str(tmp_path / "c")]) == 0
    assert "(true azimuth from render.json)" in capsys.readouterr().out
    info = json.loads((out / "render.json").read_text())
    rows = read_rows(tmp_path / "c" / "cues.csv")
    t = np.array([float(r["t_s"]) for r in rows])
    itd = np.array([float(r["itd_us"]) for r in rows]) * 1e-6
    from binsim_loop.cli.cues import read_render_truth, true_azimuth

    truth = true_azimuth(*read_render_truth(out / "render.json"), t)
    expected = cues.calibrate(kemar, sharpness_snr_db=None).itd(truth)
    assert info["hrir"].endswith("mit_kemar_normal_pinna.sofa")
    assert np.median(np.abs(itd - expected)) * 1e6 < ITD_TOL_US
    # the columns of what itd.png draws: the truth, its calibrated ITD and the error (0.01 us
    # and 0.01 deg: the CSV's rounding)
    column = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    np.testing.assert_allclose(column["true_azimuth_deg"], np.rad2deg(truth), atol=0.006)
    np.testing.assert_allclose(column["true_itd_us"], expected * 1e6, atol=0.006)
    np.testing.assert_allclose(
        column["itd_error_us"], column["itd_us"] - column["true_itd_us"], atol=0.011
    )


@pytest.mark.parametrize(
    "poses",
    [
        # a run's keyframes: each step's move then its still listening, times repeated at jumps
        {
            "t_s": [0.0, 0.5, 1.0, 1.0, 1.5],
            "y": [0, 0, 0, 0, 0],
            "z": [0, 0, 0, 0, 0],
            "heading_deg": [0, 0, 0, 0, 0],
        },
        [[0.0, 0, 0, 0], [2.0, 0, 0, 0]],  # rows
        {"t_s": 0.0, "y": 0.0, "z": 0.0, "heading_deg": 0.0},  # one pose, scalars
    ],
)
def test_render_json_variants_are_read(tmp_path, kemar_sofa, kemar, poses, capsys):
    ears = render_static(kemar, -np.pi / 4, 0.5, None, np.random.default_rng(5))
    wav = write_wav(tmp_path / "binaural.wav", ears, kemar.fs)
    document = {"source_position": [1.0, 1.0], "poses": poses, "extra": {"anything": [1, 2]}}
    (tmp_path / "render.json").write_text(json.dumps(document))
    assert main(["cues", str(wav), "--out", str(tmp_path / "o")]) == 0
    assert "(true azimuth from render.json)" in capsys.readouterr().out


@pytest.mark.parametrize(
    "document",
    [
        "[1, 2]",
        '{"source_position": [1, 2], "poses": {"t_s": [0, 1], "y": [0], "z": [0], "heading_deg": [0]}}',
        '{"source_position": [1, NaN], "poses": [[0, 0, 0, 0]]}',
        '{"source_position": [1, 2], "poses": [[0, 0, 0]]}',
        '{"source_position": [1, 2], "poses": []}',
        "{not json",
    ],
)
def test_unusable_render_json_is_one_line(tmp_path, kemar, document, capsys):
    ears = render_static(kemar, 0.3, 0.3, None, np.random.default_rng(3))
    wav = write_wav(tmp_path / "binaural.wav", ears, kemar.fs)
    (tmp_path / "render.json").write_text(document)
    err = _error(["cues", str(wav), "--out", str(tmp_path / "o")], capsys)
    assert "render.json: not a usable render.json" in err


@pytest.mark.slow
def test_the_truth_of_a_run(tmp_path, capsys):
    """``run`` writes render.json too: ``cues`` overlays the truth on a run's WAV."""
    from binsim_loop.scenario import shipped_scenario

    out = tmp_path / "run"
    scenario = str(shipped_scenario("paper_fig2.toml"))
    assert main(["run", scenario, "--out", str(out), "--quiet", "--set", "run.steps=2"]) == 0
    assert main(["cues", str(out / "binaural.wav"), "--out", str(tmp_path / "c")]) == 0
    assert "(true azimuth from render.json)" in capsys.readouterr().out
    rows = read_rows(tmp_path / "c" / "cues.csv")
    best = np.array([float(r["best_azimuth_deg"]) for r in rows])
    # the source at (1.5, 1.5) m is 45° to the left at the start; the head turns towards it
    assert -50 < np.median(best[:10]) < -40


@pytest.mark.parametrize(
    ("samples", "message"),
    [
        (lambda n: np.full((n, 2), np.nan), "NaN or infinite"),
        (lambda n: np.zeros((n, 2)), "left and right channel(s) are silent"),
        (lambda n: np.column_stack([np.ones(n) * 0.1, np.zeros(n)]), "right channel(s) are silent"),
    ],
)
def test_wav_samples_are_checked(tmp_path, samples, message, capsys):
    wav = tmp_path / "bad.wav"
    soundfile.write(str(wav), samples(4410), 44100, subtype="FLOAT")
    err = _error(["cues", str(wav), "--out", str(tmp_path / "o")], capsys)
    assert "bad.wav" in err and message in err
