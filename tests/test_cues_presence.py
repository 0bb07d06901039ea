"""The presence test: each frame against the sensor noise, at a stated false-alarm rate.

Checked against independent paths: the threshold against frames of white noise analysed by a
direct FFT (not the eigenvalue weights it is computed from), the window rule against the
binomial tail computed by summation, the energy against Parseval on a direct rfft.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.fft as sfft
import scipy.signal as ssig

from binsim_loop.cues import calibrate, frame_spectra
from binsim_loop.cues.presence import (
    FALSE_ALARM_RATE,
    frame_energy,
    heard_frames,
    min_heard_frames,
    noise_energy_quantile,
    noise_energy_weights,
)

#: Frames of white noise per Monte Carlo check: the false-alarm rate's standard error at 1 % is
#: then sqrt(0.01 · 0.99 / 20000) = 0.07 %; the checks allow four of them.
N_NOISE_FRAMES = 20_000
FA_TOLERANCE = 4 * math.sqrt(FALSE_ALARM_RATE * (1 - FALSE_ALARM_RATE) / N_NOISE_FRAMES)


def _layout(frame_len: int, n_fft: int, lo: int, hi: int):
    return ssig.get_window("hann", frame_len), n_fft, np.arange(lo, hi)


@pytest.mark.parametrize(
    "frame_len, n_fft, lo, hi",
    [(882, 945, 20, 43), (441, 512, 10, 13), (441, 512, 6, 80)],
)
def test_threshold_gives_the_stated_false_alarm_rate_on_white_noise(frame_len, n_fft, lo, hi):
    window, n_fft, bins = _layout(frame_len, n_fft, lo, hi)
    threshold = noise_energy_quantile(window, n_fft, bins)
    rng = np.random.default_rng(2024)
    hits = 0
    for _ in range(N_NOISE_FRAMES // 5_000):
        noise = rng.standard_normal((5_000, 2, frame_len)) * 3.0  # σ = 3
        spectra = sfft.rfft(noise * window, n_fft, axis=-1)[..., bins]
        hits += np.count_nonzero(frame_energy(spectra) > threshold * 9.0)
    assert abs(hits / N_NOISE_FRAMES - FALSE_ALARM_RATE) < FA_TOLERANCE


def test_noise_weights_give_the_exact_mean_energy():
    """E[Σ|Y_k|²] = Σ_k Σ_n w_n² for unit white noise (each bin), per ear."""
    window, n_fft, bins = _layout(882, 945, 20, 43)
    weights = noise_energy_weights(window, n_fft, bins)
    expected = len(bins) * np.sum(window**2)
    # bins 20..42 of 945 are neither DC nor Nyquist: every bin carries the full window energy
    assert np.isclose(weights.sum(), expected, rtol=1e-10)


def test_frame_energy_is_the_band_energy_of_both_ears(kemar):
    model = calibrate(kemar, 1000.0, 1000.0, sharpness_snr_db=None)
    rng = np.random.default_rng(1)
    ears = rng.standard_normal((2, 5 * model.frame_len))
    energy = frame_energy(frame_spectra(ears, model))
    frames = ears.reshape(2, 5, model.frame_len).transpose(1, 0, 2) * model.window
    direct = np.abs(np.fft.rfft(frames, model.n_fft, axis=-1)[..., model.bins]) ** 2
    assert np.allclose(energy, direct.sum(axis=(1, 2)), rtol=1e-10)


def test_calibrated_threshold_is_the_quantile_of_the_model_layout(kemar):
    model = calibrate(kemar, 1000.0, 1000.0, sharpness_snr_db=None)
    assert model.presence_threshold == noise_energy_quantile(model.window, model.n_fft, model.bins)
    assert model.false_alarm_rate == FALSE_ALARM_RATE


@pytest.mark.parametrize("n_frames", [1, 12, 25, 37, 50, 200])
@pytest.mark.parametrize("alpha", [0.01, 0.05])
def test_min_heard_frames_is_the_binomial_point(n_frames, alpha):
    def tail(m):  # P(Binomial(n, α) ≥ m), by summation
        return sum(
            math.comb(n_frames, j) * alpha**j * (1 - alpha) ** (n_frames - j)
            for j in range(m, n_frames + 1)
        )

    m = min_heard_frames(n_frames, alpha)
    assert tail(m) <= alpha + 1e-15
    assert m == 1 or tail(m - 1) > alpha


def test_min_heard_frames_takes_the_share_when_larger():
    assert min_heard_frames(25, 0.01, 0.5) == 13
    assert min_heard_frames(25, 0.01, 0.0) == 3
    assert min_heard_frames(25, 0.01, 1.0) == 25


def test_gate_keeps_out_frames_far_below_the_loudest_so_far():
    spectra = np.zeros((6, 2, 3), dtype=complex)
    levels = np.array([1.0, 1.0, 0.5, 0.01, 0.002, 1.0])  # the source, its tail, back again
    spectra[:, 0, 0] = np.sqrt(levels)
    heard = heard_frames(spectra, noise_rms=0.0, threshold=1.0, history=np.array([1.2]), gate=0.1)
    assert heard.tolist() == [True, True, True, False, False, True]
    louder_history = heard_frames(spectra, 0.0, 1.0, history=np.array([20.0]), gate=0.1)
    assert louder_history.tolist() == [False] * 6
    no_gate = heard_frames(spectra, 0.0, 1.0)
    assert no_gate.all()


def test_noise_test_scales_with_the_noise_variance():
    spectra = np.full((1, 2, 1), 1.0 + 0j)  # energy 2
    assert heard_frames(spectra, noise_rms=1.0, threshold=1.9)[0]
    assert not heard_frames(spectra, noise_rms=1.0, threshold=2.1)[0]
    assert not heard_frames(spectra, noise_rms=2.0, threshold=0.6)[0]  # 0.6 · 4 = 2.4 > 2
