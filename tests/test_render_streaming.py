"""Streamed renders: the first seconds of a long render are the short render, bit for bit;
the block size changes no sample; silent or non-finite output is refused; the gain is fixed.

At small scale, the property the one-hour render is held to (`benchmarks/render.py` measures
its memory and speed): a 1.2 s render is the first 1.2 s of a 3 s one.
"""

import numpy as np
import pytest
import soundfile

from binsim_loop.audio.render import PoseTrack
from binsim_loop.audio.wav import HEADROOM_DB, PEAK_LEVEL
from binsim_loop.cli import main
from binsim_loop.errors import UserError
from binsim_loop.scenario import load_scenario
from binsim_loop.simulation.streaming import (
    RenderStream,
    nearest_distance,
    render_scenario,
    render_stream,
)

MOVING = """
seed = 5
[audio]
hrir = "{hrir}"
snr_db = {snr}
[source]
position = [{y}, 1.2]
[head]
duration_s = {duration}
waypoints = [[0.0, 0.0, 0.0, 0.0], [2.0, 0.3, 0.4, 120.0]]
"""

ROOM = """
[room]
dimensions_m = [5.0, 4.0, 3.0]
origin_m = [2.0, 1.5]
rt60_s = 0.4
max_order = 1
tail = true
"""


def scenario_file(tmp_path, kemar_sofa, duration, snr=30, y=0.8, extra="", name="s.toml"):
    path = tmp_path / name
    path.write_text(MOVING.format(hrir=kemar_sofa, snr=snr, y=y, duration=duration) + extra)
    return path


@pytest.mark.parametrize("room", [False, True], ids=["free field", "room"])
def test_first_seconds_of_a_long_render_are_the_short_render(tmp_path, kemar_sofa, room):
    extra = ROOM if room else ""
    short = load_scenario(scenario_file(tmp_path, kemar_sofa, 1.2, extra=extra, name="a.toml"))
    long = load_scenario(scenario_file(tmp_path, kemar_sofa, 3.0, extra=extra, name="b.toml"))
    a = render_stream(short)
    b = render_stream(long)
    assert a.noise_rms == b.noise_rms and a.gain == b.gain
    ears_a = a.collect(block=20_000)  # and in blocks of another size: still the same samples
    ears_b = b.collect()
    assert ears_a.shape[1] == round(1.2 * 44100)
    np.testing.assert_array_equal(ears_a, ears_b[:, : ears_a.shape[1]])


def test_the_wav_files_agree_to_the_bit(tmp_path, kemar_sofa):
    for duration, name in ((1.2, "a"), (3.0, "b")):
        path = scenario_file(tmp_path, kemar_sofa, duration, name=f"{name}.toml")
        assert main(["render", str(path), "--out", str(tmp_path / name)]) == 0
    a, _ = soundfile.read(tmp_path / "a" / "binaural.wav", dtype="int32")
    b, _ = soundfile.read(tmp_path / "b" / "binaural.wav", dtype="int32")
    np.testing.assert_array_equal(a, b[: len(a)])


@pytest.mark.parametrize("block", [1000, 44_100, 1 << 17])
def test_block_size_changes_no_sample(tmp_path, kemar_sofa, block):
    stream = render_stream(load_scenario(scenario_file(tmp_path, kemar_sofa, 2.5)))
    reference = stream.collect(block=7_777)
    np.testing.assert_array_equal(stream.collect(block=block), reference)


def test_render_scenario_is_the_stream_collected(tmp_path, kemar_sofa):
    scenario = load_scenario(scenario_file(tmp_path, kemar_sofa, 0.5))
    result = render_scenario(scenario)
    np.testing.assert_array_equal(result.ears, render_stream(scenario).collect())
    assert result.noise_rms > 0


def test_sensor_noise_sets_the_snr_of_the_first_second(tmp_path, kemar_sofa):
    """The noise is what the ears get beyond the clean render: its power is the clean first
    second's over 10^(snr/10)."""
    scenario = load_scenario(scenario_file(tmp_path, kemar_sofa, 2.0, snr=10))
    stream = render_stream(scenario)
    clean = stream.render(stream.track, 0, stream.n_samples)
    noise = stream.collect() - clean
    first = clean[:, :44100]
    snr = 10 * np.log10(np.mean(first**2) / np.mean(noise**2))
    assert snr == pytest.approx(10.0, abs=0.1)  # 2 x 88200 draws: ±0.02 dB of scatter


def test_gain_is_fixed_up_front_and_nothing_clips(tmp_path, kemar_sofa):
    """The file's RMS stays HEADROOM_DB below -1 dBFS, even for a head near the source."""
    path = scenario_file(tmp_path, kemar_sofa, 2.0, snr=0, y=0.3)
    out = tmp_path / "o"
    assert main(["render", str(path), "--out", str(out)]) == 0
    data, _ = soundfile.read(out / "binaural.wav")
    assert np.sqrt(np.mean(data**2)) < PEAK_LEVEL * 10 ** (-HEADROOM_DB / 20)
    assert np.abs(data).max() < 1.0


def test_a_source_too_far_to_be_heard_is_refused(tmp_path, kemar_sofa, capsys):
    """500 m away, its sound arrives after 1.5 s: a 0.5 s render would be silent (refused at once)."""
    path = scenario_file(tmp_path, kemar_sofa, 0.5, snr=30, y=500.0)
    out = tmp_path / "o"
    assert main(["render", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "source.position" in err and "1.46 s to reach" in err
    assert not out.exists()  # refused before any work
    path.write_text(path.read_text().replace("snr_db = 30\n", ""))
    assert main(["render", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "source.position" in err
    assert not out.exists()


def test_non_finite_output_is_refused():
    def render(track, start, stop):
        ears = np.ones((2, stop - start))
        ears[:, stop - start - 1 :] = np.nan if stop > 5000 else 1.0
        return ears

    stream = RenderStream(
        render, PoseTrack.static([0, 0, 0]), 44100.0, 9000, 0, None, 1.0, 1.0, 0.0
    )
    with pytest.raises(UserError, match="not finite"):
        stream.collect(block=4096)


def test_silent_output_is_refused():
    """A render whose clean ears are all zero (the sound never arrives) is an error, not a WAV."""

    def render(track, start, stop):
        return np.zeros((2, stop - start))

    stream = RenderStream(
        render, PoseTrack.static([0, 0, 0]), 44100.0, 9000, 0, None, 1.0, 400.0, 1.2
    )
    with pytest.raises(UserError, match="silent"):
        stream.collect(block=4096)


def test_nearest_distance_along_the_track():
    track = PoseTrack(np.array([0.0, 1.0, 2.0]), np.array([[-2, 1, 0], [2, 1, 0], [2, 5, 0]]))
    assert nearest_distance(track, np.array([0.0, 0.0])) == pytest.approx(1.0)
    assert nearest_distance(track, np.array([3.0, 4.0])) == pytest.approx(1.0)
    assert nearest_distance(PoseTrack.static([0, 0, 0]), np.array([3.0, 4.0])) == 5.0
