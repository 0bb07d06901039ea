"""WAV sources: checked in one pass (finite, not all zero), mixed down and resampled with a
note, and streamed; the errors are one line naming the file."""

import logging

import numpy as np
import pytest
import scipy.signal as ssig
import soundfile

from binsim_loop.audio.wav import open_wav_signal, read_mono_wav
from binsim_loop.cli import main
from binsim_loop.errors import AudioFileError, UserError

FS = 44100


def wav(path, data, fs=FS, subtype="FLOAT"):
    soundfile.write(str(path), data, fs, subtype=subtype)
    return path


def test_non_finite_samples_are_refused(tmp_path):
    x = np.random.default_rng(0).standard_normal(100_000)
    x[70_000] = np.nan
    path = wav(tmp_path / "nan.wav", x)
    with pytest.raises(AudioFileError, match=r"nan\.wav: the file holds NaN or infinite") as info:
        open_wav_signal(path, FS, 1000)
    assert isinstance(info.value, UserError) and "\n" not in str(info.value)


def test_a_silent_file_is_refused(tmp_path):
    path = wav(tmp_path / "zero.wav", np.zeros((5000, 2)))
    with pytest.raises(AudioFileError, match=r"zero\.wav: the file is silent"):
        open_wav_signal(path, FS, 1000)


def test_stereo_is_mixed_down_with_a_note(tmp_path, caplog):
    rng = np.random.default_rng(1)
    data = rng.standard_normal((3000, 2))
    path = wav(tmp_path / "st.wav", data)
    with caplog.at_level(logging.WARNING, logger="binsim_loop"):
        mono = read_mono_wav(path, FS)
    np.testing.assert_allclose(mono, data.astype(np.float32).mean(axis=1))
    assert [r.getMessage() for r in caplog.records] == [f"{path}: 2 channels, mixed down to mono"]


def test_another_rate_is_resampled_with_a_note(tmp_path, caplog):
    x = np.sin(2 * np.pi * 440 * np.arange(22050) / 22050)
    path = wav(tmp_path / "lo.wav", x, fs=22050)
    with caplog.at_level(logging.WARNING, logger="binsim_loop"):
        y = read_mono_wav(path, FS)
    expected = ssig.resample_poly(x.astype(np.float32).astype(float), 2, 1)
    np.testing.assert_allclose(y, expected, rtol=1e-12, atol=1e-12)
    assert [r.getMessage() for r in caplog.records] == [f"{path}: 22050 Hz, resampled to 44100 Hz"]


@pytest.mark.parametrize("loop", [True, False])
@pytest.mark.parametrize("rate", [FS, 22050])
def test_the_stream_is_the_file_looped_at_unit_rms(tmp_path, loop, rate):
    """Any stretch of the stream equals the same stretch of the whole file, looped or padded."""
    x = np.random.default_rng(2).standard_normal(10_000)
    path = wav(tmp_path / "x.wav", x, fs=rate)
    whole = read_mono_wav(path, FS)
    n = 3 * len(whole) + 123
    expected = np.tile(whole, 4)[:n] if loop else np.concatenate([whole, np.zeros(n - len(whole))])
    expected = expected / np.sqrt(np.mean(whole**2))
    signal = open_wav_signal(path, FS, n, loop=loop)
    np.testing.assert_allclose(signal.samples(0, n), expected, rtol=1e-12, atol=1e-12)
    parts = np.concatenate([signal.samples(a, a + 777) for a in range(-777, n + 777, 777)])
    np.testing.assert_array_equal(parts[777 : 777 + n], signal.samples(0, n))
    assert not np.any(parts[:777]) and not np.any(parts[777 + n :])


def test_render_refuses_a_nan_wav_in_one_line(tmp_path, kemar_sofa, capsys):
    x = np.ones(1000)
    x[3] = np.inf
    wav(tmp_path / "bad.wav", x)
    (tmp_path / "s.toml").write_text(
        f'[audio]\nhrir = "{kemar_sofa}"\n[source]\nsignal = "file"\nfile = "bad.wav"\n'
        "[head]\nduration_s = 0.2\n"
    )
    assert main(["render", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.wav: the file holds NaN or infinite samples" in err
