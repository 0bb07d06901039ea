"""Calibration: the ITD table of the HRIR set, the h̄ fits, the HRTFs on the analysis bins."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from cues_fixtures import *  # noqa: F403  (session fixtures)

from binsim_loop import cues
from binsim_loop.audio.hrir import interpolate_hrir, resample_hrir_set
from binsim_loop.cues.itd_model import woodworth_itd

#: The judged fit of the sine series to the KEMAR calibration, s.
SINE_RMS_S = 20e-6
#: Woodworth radius fitted to KEMAR low-passed at 1.5 kHz (DESIGN.md: about 0.10 m), m.
KEMAR_RADIUS_RANGE_M = (0.09, 0.11)
#: The KEMAR set is exactly left/right mirrored: ITD(-θ) = -ITD(θ) to rounding, s.
MIRROR_TOL_S = 1e-9
#: `hrtf_on_bins` at a measured direction is the DTFT of the HRIR (float rounding).
DTFT_RTOL = 1e-9
#: Off the grid it is the renderer's interpolated HRIR (whose delays are rounded to 1/64 sample).
INTERPOLATION_RTOL = 0.03


def test_sine_series_fits_kemar(kemar_model):
    assert kemar_model.sine_rms_s <= SINE_RMS_S
    residual = kemar_model.sine_itd(kemar_model.measured_azimuths) - kemar_model.measured_itd_s
    assert np.sqrt(np.mean(residual**2)) == pytest.approx(kemar_model.sine_rms_s)


def test_woodworth_radius_of_kemar(kemar_model):
    lo, hi = KEMAR_RADIUS_RANGE_M
    assert lo <= kemar_model.woodworth_radius_m <= hi
    model = woodworth_itd(kemar_model.measured_azimuths, kemar_model.woodworth_radius_m)
    rms = np.sqrt(np.mean((model - kemar_model.measured_itd_s) ** 2))
    assert rms == pytest.approx(kemar_model.woodworth_rms_s)


def test_synthetic_set_gives_its_own_radius(synthetic_model):
    from conftest import SYNTH_RADIUS_M

    assert synthetic_model.woodworth_radius_m == pytest.approx(SYNTH_RADIUS_M, rel=1e-4)


def test_calibration_is_odd_and_continuous(kemar, kemar_model):
    theta = kemar_model.measured_azimuths
    mirrored = kemar_model.itd(-theta)
    np.testing.assert_allclose(mirrored, -kemar_model.measured_itd_s, atol=MIRROR_TOL_S)
    np.testing.assert_allclose(kemar_model.itd(theta), kemar_model.measured_itd_s, atol=1e-12)
    # the table on the grid is the spline, and the spline is smooth on a fine grid
    np.testing.assert_allclose(kemar_model.itd(kemar_model.grid), kemar_model.grid_itd_s)
    fine = np.linspace(-np.pi, np.pi, 7201)
    assert np.max(np.abs(np.diff(kemar_model.itd(fine)))) < 2e-6  # < 2 µs per 0.05°
    assert np.all(np.abs(kemar_model.grid_itd_s) < kemar_model.max_lag_s)


def test_hrtf_at_measured_directions_is_the_dtft(kemar, kemar_model):
    freqs = kemar_model.freqs_hz
    h = cues.hrtf_on_bins(kemar, kemar.azimuths[[3, 20, 50]], kemar_model.n_fft, kemar_model.bins)
    n = np.arange(kemar.n_taps)
    direct = kemar.hrirs[[3, 20, 50]] @ np.exp(-2j * np.pi * np.outer(n, freqs) / kemar.fs)
    np.testing.assert_allclose(h, direct, rtol=DTFT_RTOL, atol=1e-12)


def test_hrtf_off_grid_matches_the_interpolated_hrir(kemar, kemar_model):
    theta = np.deg2rad(37.3)
    pair = interpolate_hrir(kemar, theta)
    n = np.arange(pair.shape[-1])
    freqs = kemar_model.freqs_hz
    direct = pair @ np.exp(-2j * np.pi * np.outer(n, freqs) / kemar.fs)
    h = cues.hrtf_on_bins(kemar, np.array([theta]), kemar_model.n_fft, kemar_model.bins)[0]
    assert np.max(np.abs(h - direct)) / np.max(np.abs(direct)) < INTERPOLATION_RTOL


def test_works_at_another_sample_rate(kemar):
    model = cues.calibrate(resample_hrir_set(kemar, 48000.0), sharpness_snr_db=None)
    assert model.fs == 48000.0
    assert model.frame_len == 960
    assert model.sine_rms_s <= SINE_RMS_S
    assert model.woodworth_radius_m == pytest.approx(0.10, abs=0.01)


def test_sharpness_is_seeded_and_positive(kemar, kemar_model):
    again = cues.calibrate_sharpness(
        dataclasses.replace(kemar_model), kemar, rng=np.random.default_rng(0)
    )
    assert again == pytest.approx((kemar_model.gcc_sharpness, kemar_model.hrtf_sharpness))
    assert kemar_model.gcc_sharpness > 0 and kemar_model.hrtf_sharpness > 0


def test_bad_settings_are_refused(kemar):
    with pytest.raises(ValueError, match="band"):
        cues.calibrate(kemar, center_hz=22000.0, bandwidth_hz=2000.0, sharpness_snr_db=None)
    with pytest.raises(ValueError, match="too short"):
        cues.calibrate(kemar, frame_s=0.002, sharpness_snr_db=None)
    with pytest.raises(ValueError, match="itd_only_weight"):
        cues.calibrate(kemar, itd_only_weight=1.5, sharpness_snr_db=None)
