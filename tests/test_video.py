"""``run --video`` and ``render --video``: run.mp4 decodes, holds binaural.wav, shows the pose.

The references are independent of the encoder: ``binaural.wav`` (written by soundfile), the
head's pose from the run's `PoseTrack` at the frame's time, mapped to pixels by the world
axes' transform, and the head found in the *decoded* picture by its colour.
"""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from binsim_loop.cli import main

ROOT = Path(__file__).resolve().parents[1]
FIG2 = str(ROOT / "scenarios" / "paper_fig2.toml")
FIG3 = str(ROOT / "scenarios" / "paper_fig3.toml")
WALK = str(ROOT / "scenarios" / "render_walk.toml")

needs_av = pytest.mark.skipif(
    importlib.util.find_spec("av") is None, reason='PyAV not installed ("[video]" extra)'
)

#: AAC at 320 kbit/s keeps the waveform: 0.99999 measured for paper_fig2's 1 kHz band of
#: noise, 0.9995 for render_walk's 0.5-7.5 kHz noise; the bar of the issue is 0.99.
MIN_CORRELATION = 0.99
#: The least-squares gain from the WAV to the soundtrack: 1, less what AAC's quantiser shrinks
#: (0.994 measured for broadband noise).
GAIN_TOLERANCE = 0.02
#: A colour distance (0-255 RGB) that takes in the head's face after yuv420p and x264, and
#: nothing else of the picture (no other artist uses an orange).
FACE_DISTANCE = 60
#: Pixels between the head's centroid in the decoded frame and the pose mapped through the
#: axes: the centroid of a ~40-pixel disc is found to ~0.3 px; the nose's base lies on the rim
#: and the ears cover the rim symmetrically; chroma subsampling blurs its edge by 1 px.
POSITION_PX = 1.5
#: Degrees between the nose's direction in the picture and the heading (a ~15-pixel nose).
HEADING_DEG = 8.0

RUN_SETS = ["run.steps=3", "planner.horizon=1"]
# a fast walk with a turn: 0.56 m/s, 20 deg/s, so one frame (40 ms) moves the head ~4 px
WALK_SETS = ["head.waypoints=[[0.0, 0.0, 0.0, 0.0], [3.0, 0.3, 1.65, 60.0]]"]


def _decode(path):
    """``(frames (n, h, w, 3) uint8, frame times s, audio (2, m) float, info dict)``."""
    import av

    with av.open(str(path)) as container:
        video, audio = container.streams.video[0], container.streams.audio[0]
        info = {
            "width": video.codec_context.width,
            "height": video.codec_context.height,
            "fps": float(video.average_rate),
            "video_start": float(video.start_time * video.time_base),
            "audio_start": float(audio.start_time * audio.time_base),
            "audio_rate": audio.codec_context.sample_rate,
            "audio_channels": audio.codec_context.channels,
            "duration_s": container.duration / 1e6,
            "video_codec": video.codec_context.name,
            "audio_codec": audio.codec_context.name,
        }
        pictures, times, sound = [], [], []
        for packet in container.demux(video, audio):
            for frame in packet.decode():
                if packet.stream.type == "video":
                    pictures.append(frame.to_ndarray(format="rgb24"))
                    times.append(float(frame.pts * frame.time_base))
                else:
                    sound.append(frame.to_ndarray())
    order = np.argsort(times)
    return np.array(pictures)[order], np.array(times)[order], np.concatenate(sound, 1), info


def _read_wav(path):
    import soundfile

    data, fs = soundfile.read(str(path), always_2d=True)
    return data.T, fs


def _head_pixels(picture, face, box):
    """Centroid ``(column, row)`` of the pixels of the head's face colour inside ``box``."""
    (c0, r0), (c1, r1) = box
    crop = picture[r0:r1, c0:c1].astype(float)
    near = np.linalg.norm(crop - face, axis=-1) < FACE_DISTANCE
    rows, cols = np.nonzero(near)
    assert len(rows) > 50, "the head is not in the picture"
    return np.array([cols.mean() + c0, rows.mean() + r0])


def _nose_direction(picture, nose, centre, radius_px):
    """Angle (rad, picture's x right, y up) from the head's centre to its nose's pixels."""
    r0, r1 = int(centre[1] - 3 * radius_px), int(centre[1] + 3 * radius_px)
    c0, c1 = int(centre[0] - 3 * radius_px), int(centre[0] + 3 * radius_px)
    crop = picture[r0:r1, c0:c1].astype(float)
    rows, cols = np.nonzero(np.linalg.norm(crop - nose, axis=-1) < FACE_DISTANCE)
    d = np.array([cols.mean() + c0 - centre[0], -(rows.mean() + r0 - centre[1])])
    return np.arctan2(d[1], d[0])


def _rgb(colour):
    from matplotlib.colors import to_rgb

    return np.array(to_rgb(colour)) * 255


def _world_box(frames):
    """The world axes' pixel box ``((col0, row0), (col1, row1))``."""
    bbox = frames.world_ax.get_window_extent()
    h = frames.settings.height
    return (int(bbox.x0) + 2, int(h - bbox.y1) + 2), (int(bbox.x1) - 2, int(h - bbox.y0) - 2)


def _check_soundtrack(sound, wav, fs, info, hold_s):
    """The soundtrack is binaural.wav (left with left), starting with the picture."""
    n = wav.shape[1]
    assert info["audio_rate"] == fs and info["audio_channels"] == 2
    assert info["audio_start"] == 0.0 and info["video_start"] == 0.0
    assert sound.shape[1] >= n + int(hold_s * fs) - 1
    for ch in range(2):
        r = np.corrcoef(sound[ch, :n], wav[ch])[0, 1]
        assert r >= MIN_CORRELATION, f"channel {ch}: correlation {r:.4f}"
        # scaled identically: the least-squares gain from the WAV to the soundtrack is 1
        gain = np.dot(sound[ch, :n], wav[ch]) / np.dot(wav[ch], wav[ch])
        assert gain == pytest.approx(1.0, abs=GAIN_TOLERANCE)
        # in sync: the cross-correlation peaks at lag 0 (sample-exact)
        lags = np.arange(-20, 21)
        m = min(n, 44100) - 40
        c = [np.dot(sound[ch, 20 + lag : 20 + lag + m], wav[ch, 20 : 20 + m]) for lag in lags]
        assert lags[int(np.argmax(c))] == 0
    # the hold is silent
    assert np.max(np.abs(sound[:, n + 2048 :])) < 1e-3


@pytest.mark.slow
@needs_av
def test_run_video_decodes_holds_the_wav_and_shows_the_pose(tmp_path):
    from binsim_loop.plotting.video import HEAD_FACE, HEAD_NOSE, RunFrames, VideoSettings
    from binsim_loop.scenario import load_scenario
    from binsim_loop.simulation.scene import run_scenario

    out = tmp_path / "run"
    args = ["run", FIG2, *[f"--set={s}" for s in RUN_SETS], "--quiet", "--video"]
    assert main([*args, "--out", str(out)]) == 0
    pictures, times, sound, info = _decode(out / "run.mp4")
    wav, fs = _read_wav(out / "binaural.wav")
    settings = VideoSettings()
    # 3 steps of 1 s, then the final picture held 1 s: 100 frames at 25 frames/s
    assert (info["width"], info["height"], info["fps"]) == (1280, 720, 25.0)
    assert (info["video_codec"], info["audio_codec"]) == ("h264", "aac")
    assert len(pictures) == 100
    np.testing.assert_allclose(times, np.arange(100) / 25, atol=1e-9)
    assert info["duration_s"] == pytest.approx(4.0, abs=0.03)
    _check_soundtrack(sound, wav, fs, info, settings.hold_s)

    # the same run in-process (same seed: the same record) gives the pose at any time
    result = run_scenario(load_scenario(FIG2, RUN_SETS))
    steps = np.loadtxt(out / "steps.csv", delimiter=",", skiprows=1, usecols=(2, 3))
    np.testing.assert_allclose(result.record.pose[:, :2], steps, atol=1e-12)
    frames = RunFrames(result.track, wav.shape[1] / fs, result.record.source_world, result.record)
    box = _world_box(frames)
    for t in (0.0, 0.2, 0.36, 1.12, 1.8, 2.24, 3.0, 3.6):  # moving, listening, the hold
        i = int(round(t * 25))
        pose = result.track.at([min(t, 3.0)])[0]
        expected = frames.world_to_pixel(pose[None, :2])[0]
        found = _head_pixels(pictures[i], _rgb(HEAD_FACE), box)
        assert np.hypot(*(found - expected)) < POSITION_PX, (t, found, expected)
        # the nose points along the heading: (y, z) front (-sin h, cos h) → page (cos h, -sin h)
        angle = _nose_direction(pictures[i], _rgb(HEAD_NOSE), found, 20)
        expected_angle = np.arctan2(-np.sin(pose[2]), np.cos(pose[2]))
        miss = np.rad2deg(abs(np.angle(np.exp(1j * (angle - expected_angle)))))
        assert miss < HEADING_DEG, (t, miss)

    # a later command without --video leaves no stale run.mp4 behind
    assert main(["run", FIG3, "--out", str(out), "--quiet"]) == 0
    assert not (out / "run.mp4").exists()


@needs_av
def test_render_video_frame_at_t_shows_the_pose_at_t(tmp_path):
    from binsim_loop.cli.cues import read_render_truth
    from binsim_loop.plotting.video import HEAD_FACE, RunFrames

    out = tmp_path / "walk"
    assert (
        main(["render", WALK, *[f"--set={s}" for s in WALK_SETS], "--video", "--out", str(out)])
        == 0
    )
    pictures, times, sound, info = _decode(out / "run.mp4")
    wav, fs = _read_wav(out / "binaural.wav")
    assert wav.shape[1] == pytest.approx(3.0 * fs, abs=1)
    assert len(pictures) == 100 and info["fps"] == 25.0
    _check_soundtrack(sound, wav, fs, info, 1.0)
    assert json.loads((out / "render.json").read_text())["duration_s"] == pytest.approx(3.0)

    source, track = read_render_truth(out / "render.json")
    frames = RunFrames(track, wav.shape[1] / fs, source)
    box = _world_box(frames)
    offsets = np.arange(-3, 4)  # frames
    for t in (0.4, 1.2, 2.0, 2.6):
        i = int(round(t * 25))
        found = _head_pixels(pictures[i], _rgb(HEAD_FACE), box)
        miss = [
            np.hypot(*(found - frames.world_to_pixel(track.at([t + j / 25])[0][None, :2])[0]))
            for j in offsets
        ]
        assert miss[3] < POSITION_PX, (t, miss)
        # the picture is in step with the clock: the pose one frame earlier or later fits worse
        assert offsets[int(np.argmin(miss))] == 0, (t, miss)


def test_video_without_pyav_says_how_to_install_before_any_work(tmp_path, monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "av", None)  # import av → ImportError
    for command, scenario in (("run", FIG2), ("render", WALK)):
        out = tmp_path / command
        assert main([command, scenario, "--out", str(out), "--video"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1
        assert 'pip install -e ".[video]"' in err and 'pip install "av>=14"' in err
        assert err.startswith(f"binsim-loop {command}: error: --video: needs PyAV")
        assert not out.exists()


@needs_av
def test_video_of_a_model_run_is_refused_in_one_line(tmp_path, capsys):
    out = tmp_path / "model"
    assert main(["run", FIG3, "--out", str(out), "--video"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'run.measurement = "audio"' in err
    assert not out.exists()


def test_ear_levels_of_sines_are_their_rms_in_db():
    from binsim_loop.plotting.video import ear_levels

    fs = 8000.0
    t = np.arange(int(fs)) / fs
    ears = np.stack([0.5 * np.sin(2 * np.pi * 100 * t), 0.05 * np.sin(2 * np.pi * 100 * t)])
    times, db = ear_levels(ears, fs, window_s=0.1)  # 10 periods per window
    np.testing.assert_allclose(times, np.arange(10) * 0.1 + 0.05)
    np.testing.assert_allclose(db[0], 20 * np.log10(0.5 / np.sqrt(2)), atol=1e-9)
    np.testing.assert_allclose(db[1], 20 * np.log10(0.05 / np.sqrt(2)), atol=1e-9)


def test_room_walls_enclose_the_scene_with_the_room_s_edges():
    from binsim_loop.plotting.video import room_walls
    from binsim_loop.scenario import load_scenario

    office = load_scenario(ROOT / "scenarios" / "room_office.toml")
    walls = room_walls(office.room.shoebox())
    length, width, _ = office.room.dimensions_m
    edges = np.linalg.norm(np.diff(np.vstack([walls, walls[:1]]), axis=0), axis=1)
    np.testing.assert_allclose(edges, [length, width, length, width], atol=1e-12)

    def inside(point):  # on the same side of every edge of the (convex) floor plan
        a, b = walls, np.roll(walls, -1, axis=0)
        cross = (b - a)[:, 0] * (point - a)[:, 1] - (b - a)[:, 1] * (point - a)[:, 0]
        return bool(np.all(cross > 0) or np.all(cross < 0))

    assert inside(np.zeros(2)) and inside(np.array(office.source.position))
    assert room_walls(None) is None
