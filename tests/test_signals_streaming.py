"""Streamed source signals: the band-passed noise against its specification, random access.

The noise is checked against what `BandpassNoise` promises, independently of how it is made:
a Welch spectrum (Kaiser window, sidelobes below -130 dB) of a long draw for the band, and
slices of differently cut signals for the streaming.
"""

import numpy as np
import pytest
import scipy.signal as ssig

from binsim_loop.audio.signals import (
    BANDPASS_ATTENUATION_DB,
    NOISE_CHUNK,
    BandpassNoise,
    WhiteNoise,
    band_fir,
    bandpass_noise,
    noise_rms_for_snr,
    padded_slice,
)

FS = 44100.0
KEY = (7, 8, 9, 10)
#: Stop-band power density of the realised noise below the pass band's, dB: the FIR is designed
#: for 100 dB; the Welch estimate's own leakage (Kaiser β = 20) sits lower still.
STOP_BAND_DB = -95.0
#: Pass band flat within ± this (Welch estimate of 20 s: ±0.25 dB of scatter per 10 Hz bin
#: averaged over 80 bins), dB.
PASS_BAND_DB = 0.3
#: Mean power of 20 s of a 1 kHz-wide noise: about 2·10⁴ degrees of freedom, σ ≈ 1 %.
POWER_TOL = 0.05


@pytest.fixture(scope="module")
def long_noise():
    n = int(20 * FS)
    return BandpassNoise(FS, 1000.0, 1000.0, KEY, n).samples(0, n)


def welch(x):
    return ssig.welch(x, FS, window=("kaiser", 20.0), nperseg=8192, noverlap=6144, detrend=False)


def test_band_power_inside_versus_outside(long_noise):
    f, p = welch(long_noise)
    inside = (f >= 600) & (f <= 1400)  # the flat pass band (edges 500-600, 1400-1500 Hz)
    outside = (f <= 450) | (f >= 1550)  # the stop band, a Welch bin's width off the edges
    pass_level = np.mean(p[inside])
    assert 10 * np.log10(np.max(p[outside]) / pass_level) < STOP_BAND_DB
    # flat: 10 Hz-wide averages of the pass band within ±PASS_BAND_DB
    bands = p[inside][: inside.sum() // 2 * 2].reshape(-1, 2).mean(axis=1)
    smooth = np.convolve(bands, np.ones(40) / 40, mode="valid")
    assert np.all(np.abs(10 * np.log10(smooth / pass_level)) < PASS_BAND_DB)
    assert np.mean(long_noise**2) == pytest.approx(1.0, rel=POWER_TOL)


def test_fir_meets_its_design():
    """The filter: -6 dB at 550 / 1450 Hz, 1 ± 1e-4 in 600-1400 Hz, ≥ 100 dB down outside."""
    fir = band_fir(FS, 500.0, 1500.0, 100.0)
    assert len(fir.taps) % 2 == 1 and np.allclose(fir.taps, fir.taps[::-1])  # linear phase
    f, h = ssig.freqz(fir.taps, worN=1 << 18, fs=FS)
    gain = np.abs(h) / np.abs(h[np.argmin(np.abs(f - 1000))])
    assert np.all(np.abs(gain[(f >= 600) & (f <= 1400)] - 1) < 1e-4)
    stop = (f <= 500) | (f >= 1500)
    assert 20 * np.log10(gain[stop].max()) < -BANDPASS_ATTENUATION_DB + 0.1
    for edge in (550.0, 1450.0):
        assert 20 * np.log10(gain[np.argmin(np.abs(f - edge))]) == pytest.approx(-6.02, abs=0.1)
    assert np.sum(fir.taps**2) == pytest.approx(1.0)  # unit noise gain


@pytest.mark.parametrize(("center", "width"), [(500.0, 1000.0), (21050.0, 2000.0)])
def test_low_pass_and_high_pass_bands(center, width):
    """A band from 0 Hz is a low-pass, one up to fs/2 a high-pass; both keep their band."""
    n = int(4 * FS)
    x = BandpassNoise(FS, center, width, KEY, n).samples(0, n)
    f, p = welch(x)
    low, high = center - width / 2, center + width / 2
    inside = (f >= low + 0.1 * width) & (f <= high - 0.1 * width)
    outside = (f < low - 50) | (f > high + 50)
    assert 10 * np.log10(np.max(p[outside]) / np.mean(p[inside])) < STOP_BAND_DB


def test_first_samples_do_not_depend_on_the_length():
    short = BandpassNoise(FS, 1000.0, 1000.0, KEY, 30_000).samples(0, 30_000)
    long = BandpassNoise(FS, 1000.0, 1000.0, KEY, 300_000).samples(0, 300_000)
    np.testing.assert_array_equal(short, long[:30_000])


@pytest.mark.parametrize("block", [1, 999, NOISE_CHUNK, 100_003])
def test_any_stretch_is_the_same_samples(block):
    """Random access: blocks of any size, and stretches off either end, are the same samples."""
    n = 250_000
    noise = BandpassNoise(FS, 1000.0, 1000.0, KEY, n)
    whole = noise.samples(0, n)
    if block > 1:
        parts = [noise.samples(a, min(a + block, n)) for a in range(0, n, block)]
        np.testing.assert_array_equal(np.concatenate(parts), whole)
    else:  # single samples, spot-checked
        for i in (0, 1, 13_555, 13_556, 200_000, n - 1):
            assert noise.samples(i, i + 1)[0] == whole[i]
    edge = noise.samples(-100, 100)
    np.testing.assert_array_equal(edge[:100], 0)
    np.testing.assert_array_equal(edge[100:], whole[:100])
    np.testing.assert_array_equal(noise.samples(n - 5, n + 5)[5:], 0)


def test_bandpass_noise_is_the_stream_collected():
    a = bandpass_noise(5000, FS, np.random.default_rng(1))
    b = bandpass_noise(5000, FS, np.random.default_rng(1))
    c = bandpass_noise(5000, FS, np.random.default_rng(2))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_white_noise_streams_and_is_white():
    noise = WhiteNoise(KEY, channels=2)
    whole = noise.samples(-70_000, 130_000)
    parts = [noise.samples(a, min(a + 7_000, 130_000)) for a in range(-70_000, 130_000, 7_000)]
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
    assert whole.shape == (2, 200_000)
    assert np.var(whole) == pytest.approx(1.0, rel=0.01)
    assert abs(np.corrcoef(whole)[0, 1]) < 0.01  # independent ears
    assert abs(np.corrcoef(whole[0, :-1], whole[0, 1:])[0, 1]) < 0.01  # white
    other = WhiteNoise((1, 2, 3, 4), channels=2).samples(0, 1000)
    assert not np.allclose(other, whole[:, 70_000:71_000])


def test_padded_slice_zero_outside():
    x = np.arange(1.0, 6.0)
    np.testing.assert_array_equal(padded_slice(x, -2, 3), [0, 0, 1, 2, 3])
    np.testing.assert_array_equal(padded_slice(x, 3, 8), [4, 5, 0, 0, 0])
    np.testing.assert_array_equal(padded_slice(x, 7, 9), [0, 0])
    np.testing.assert_array_equal(padded_slice(np.stack([x, -x]), 4, 6), [[5, 0], [-5, 0]])


def test_snr_to_noise_rms():
    """Closed form: ears of mean power 4 (RMS 2) at 20 dB → noise RMS 0.2."""
    clean = np.stack([np.full(100, 2.0), np.full(100, -2.0)])
    assert noise_rms_for_snr(clean, 20.0) == pytest.approx(0.2)
    assert noise_rms_for_snr(clean, 0.0) == pytest.approx(2.0)
