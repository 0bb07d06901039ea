"""Frame-wise ITD: sign, sub-sample precision, calibration and the judged static accuracy."""

from __future__ import annotations

import numpy as np
import pytest
from cues_fixtures import *  # noqa: F403  (session fixtures)

from binsim_loop import cues
from binsim_loop.audio.signals import bandpass_noise
from binsim_loop.cues.itd_model import woodworth_itd

#: A pure (fractional) delay d on band-limited noise, per frame, s: the frame of the delayed ear
#: is not exactly the delayed frame (d of its 882 samples differ), which acts as a little noise.
PURE_DELAY_FRAME_TOL_S = 5e-6
#: The same averaged over a 1 s window (50 frames), s, plus a relative part: the Hann windows of
#: the two ears are misaligned by the delay itself, which biases the estimate towards 0 by about
#: 0.3 % (2 µs at 0.7 ms: negligible against the 10 µs target, and common to the calibration).
PURE_DELAY_WINDOW_TOL_S = 1e-6
PURE_DELAY_RELATIVE_BIAS = 0.004
#: The synthetic set's ears are exact Woodworth delays: its calibration must give them back, s.
SYNTHETIC_CALIBRATION_TOL_S = 0.1e-6
#: The judged static accuracy at SNR 20 dB (0.5 s renders), s.
MEDIAN_ERROR_S = 10e-6
P95_ERROR_S = 30e-6
#: Confidence of a coherent source at 20 dB (the head shadow makes the ears differ at the side:
#: the lowest is about 0.87, at ±90°), and of two independent noises.
COHERENT_CONFIDENCE = 0.8
INCOHERENT_CONFIDENCE = 0.5


def delayed_pair(delay_samples: float, fs: float, n: int, rng) -> np.ndarray:
    """Left = right delayed by ``delay_samples`` (exact phase ramp on a periodic signal)."""
    right = bandpass_noise(n, fs, rng)
    k = np.arange(n // 2 + 1)
    left = np.fft.irfft(np.fft.rfft(right) * np.exp(-2j * np.pi * k * delay_samples / n), n)
    return np.stack([left, right])


@pytest.mark.parametrize("delay_samples", [7.3, -12.85, 0.4, -30.2])
def test_pure_delay_sign_and_subsample_value(kemar_model, delay_samples):
    rng = np.random.default_rng(1)
    ears = delayed_pair(delay_samples, kemar_model.fs, int(kemar_model.fs), rng)
    itd, confidence = cues.frame_itd(ears, kemar_model)
    expected = delay_samples / kemar_model.fs  # left delayed: right ear leads: positive
    assert np.median(np.abs(itd - expected)) < PURE_DELAY_FRAME_TOL_S
    tol = PURE_DELAY_WINDOW_TOL_S + PURE_DELAY_RELATIVE_BIAS * abs(expected)
    assert abs(np.mean(itd) - expected) < tol
    assert np.all(np.sign(itd) == np.sign(expected))
    assert np.min(confidence) > 0.95
    assert abs(cues.window_itd(ears, kemar_model) - expected) < tol


def test_search_stays_within_physical_lags(kemar_model):
    rng = np.random.default_rng(2)
    itd, confidence = cues.frame_itd(rng.standard_normal((2, 44100)), kemar_model)
    assert np.all(np.abs(itd) <= kemar_model.max_lag_s + 1e-12)
    assert np.median(confidence) < INCOHERENT_CONFIDENCE


def test_synthetic_calibration_is_the_woodworth_delay(synthetic_model):
    from conftest import SYNTH_RADIUS_M

    expected = woodworth_itd(synthetic_model.measured_azimuths, SYNTH_RADIUS_M, 343.0)
    assert np.max(np.abs(synthetic_model.measured_itd_s - expected)) < SYNTHETIC_CALIBRATION_TOL_S


def _errors(renders, model):
    truth = model.itd(renders.theta)
    window = np.array([cues.window_itd(e, model) for e in renders.ears]) - truth
    median = np.array([np.median(cues.frame_itd(e, model)[0]) for e in renders.ears]) - truth
    return np.abs(window), np.abs(median)


@pytest.mark.parametrize("renders_name", ["kemar_renders_20db", "synthetic_renders_20db"])
def test_static_itd_error_against_calibration(request, renders_name):
    renders = request.getfixturevalue(renders_name)
    model = request.getfixturevalue(
        "kemar_model" if renders_name.startswith("kemar") else "synthetic_model"
    )
    for errors in _errors(renders, model):  # window ITD and median of the frame ITDs
        assert np.median(errors) <= MEDIAN_ERROR_S
        assert np.percentile(errors, 95) <= P95_ERROR_S


def test_confidence_is_high_for_a_source(kemar_model, kemar_renders_20db):
    conf = [np.median(cues.frame_itd(e, kemar_model)[1]) for e in kemar_renders_20db.ears]
    assert np.min(conf) > COHERENT_CONFIDENCE


def test_itd_at_0db_stays_unbiased(kemar_model, kemar_renders_0db):
    window, _ = _errors(kemar_renders_0db, kemar_model)
    assert np.median(window) <= MEDIAN_ERROR_S


def test_frames_and_times(kemar_model):
    ears = np.zeros((2, 5 * kemar_model.frame_len + 7))
    assert cues.frame_spectra(ears, kemar_model).shape[:2] == (5, 2)
    times = cues.frame_times(kemar_model, 5)
    np.testing.assert_allclose(np.diff(times), kemar_model.frame_s)
    assert times[0] == pytest.approx(kemar_model.frame_s / 2)
    with pytest.raises(ValueError, match="expected"):
        cues.frame_spectra(np.zeros((1, 100)), kemar_model)
