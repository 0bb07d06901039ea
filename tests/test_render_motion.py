"""A turning head: the ITD must follow the HRIRs' and the filter updates must not click."""

import numpy as np
import pytest
import scipy.signal as ssig

from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource
from binsim_loop.audio.signals import bandpass_noise
from binsim_loop.geometry import azimuth, world_to_head

FS = 44100
#: The issue's bound on the median ITD error while turning at 30 deg/s.
ITD_MEDIAN_TOL_S = 15e-6
#: The issue's click criterion: HF share of a fast turn at most 3 dB above the static one.
CLICK_TOL_DB = 3.0


def xcorr_itd(left, right, fs, max_lag_s=1e-3, oversample=16):
    """ITD = t_left - t_right (s) of each row pair, by upsampled cross-correlation."""
    left_up = ssig.resample_poly(left, oversample, 1, axis=-1)
    right_up = ssig.resample_poly(right, oversample, 1, axis=-1)
    n = left_up.shape[-1]
    spec = np.fft.rfft(left_up, 2 * n) * np.conj(np.fft.rfft(right_up, 2 * n))
    xc = np.fft.irfft(spec, 2 * n)  # xc[k] = sum left[i + k] right[i]: peak at k = t_left - t_right
    max_lag = int(max_lag_s * fs * oversample)
    lags = np.concatenate([np.arange(0, max_lag + 1), np.arange(-max_lag, 0)])
    window = np.concatenate([xc[..., : max_lag + 1], xc[..., -max_lag:]], axis=-1)
    return lags[np.argmax(window, axis=-1)] / (oversample * fs)


@pytest.mark.slow
def test_itd_follows_the_hrirs_while_turning(kemar):
    """360 deg at 30 deg/s; ITD of 20 ms frames vs the HRIR ITD at the true relative azimuth."""
    rng = np.random.default_rng(7)
    duration = 12.0
    x = bandpass_noise(int(duration * FS), FS, rng, 1000.0, 1000.0)
    track = PoseTrack(np.array([0.0, duration]), np.array([[0, 0, 0], [0, 0, 2 * np.pi]]))
    source = np.array([0.0, kemar.distance_m])
    ears = Renderer(kemar).render(x, [VirtualSource(source)], track)

    # the HRIRs' own ITD (same estimator, on the HRIRs filtered to the band), per direction
    band = bandpass_noise(FS // 4, FS, np.random.default_rng(8), 1000.0, 1000.0)
    probe = np.stack(
        [[ssig.fftconvolve(band, h)[: len(band)] for h in pair] for pair in kemar.hrirs]
    )
    hrir_itd = xcorr_itd(probe[:, 0, 2000:], probe[:, 1, 2000:], FS)

    frame = int(0.02 * FS)
    starts = np.arange(frame, ears.shape[1] - 2 * frame, frame)
    idx = starts[:, None] + np.arange(frame)
    measured = xcorr_itd(ears[0][idx], ears[1][idx], FS)
    centre_t = (starts + frame / 2) / FS
    rel = world_to_head(source, track.at(centre_t))
    theta = azimuth(rel[:, 0], rel[:, 1])
    # interpolate the HRIR ITD in theta, circularly
    az = np.concatenate([kemar.azimuths - 2 * np.pi, kemar.azimuths, kemar.azimuths + 2 * np.pi])
    expected = np.interp(theta, az, np.tile(hrir_itd, 3))
    error = np.abs(measured - expected)
    assert np.median(error) <= ITD_MEDIAN_TOL_S
    # and the sign convention: source on the right (theta > 0) gives ITD > 0
    lateral = np.abs(np.abs(theta) - np.pi / 2) < np.deg2rad(30)
    assert np.all(np.sign(measured[lateral]) == np.sign(theta[lateral]))


def kaiser_bandpass_noise(n, rng, low=500.0, high=1500.0, numtaps=4001):
    """Noise through a long Kaiser-window FIR band-pass: nothing above 3 kHz to speak of."""
    taps = ssig.firwin(numtaps, [low, high], pass_zero=False, fs=FS, window=("kaiser", 12.0))
    return ssig.fftconvolve(rng.standard_normal(n + numtaps), taps)[numtaps : numtaps + n]


def hf_share(ears, cutoff_hz=4000.0):
    f, psd = ssig.welch(ears, FS, nperseg=4096, axis=-1)
    psd = psd.sum(axis=0)
    return psd[f >= cutoff_hz].sum() / psd.sum()


def test_fast_turn_does_not_click(kemar):
    """A 90 deg/s turn adds no more than 3 dB to the share of energy above 4 kHz."""
    rng = np.random.default_rng(11)
    duration = 4.0
    x = kaiser_bandpass_noise(int(duration * FS), rng)
    source = [VirtualSource(np.array([0.5, 1.8]))]
    renderer = Renderer(kemar)
    static = renderer.render(x, source, PoseTrack.static([0, 0, 0]))
    turn = PoseTrack(
        np.array([0.0, duration]), np.array([[0, 0, 0], [0, 0, np.deg2rad(90 * duration)]])
    )
    moving = renderer.render(x, source, turn)
    core = slice(FS // 4, -FS // 4)
    excess_db = 10 * np.log10(hf_share(moving[:, core]) / hf_share(static[:, core]))
    assert excess_db <= CLICK_TOL_DB


def test_walking_toward_the_source_is_heard_doppler_shifted(kemar):
    """A head walking at 1 m/s straight at the source hears f·(1 + v/c), louder as r₀/r.

    The ear signal is read at t - (r(t) - r₀)/c with r(t) = r_start - v·t, so a tone's phase
    advances at f·(1 + v/c) (the Doppler shift of a receiver moving towards a source), and its
    amplitude follows r₀/r(t) once the HRIR's own gain is divided out.
    """
    speed, f0, c = 1.0, 1000.0, 343.0
    duration = 1.5
    t = np.arange(int(duration * FS)) / FS
    tone = np.sin(2 * np.pi * f0 * t)
    r_start = 3.0
    track = PoseTrack(np.array([0.0, duration]), np.array([[0, 0, 0], [speed * duration, 0, 0]]))
    ears = Renderer(kemar, sound_speed=c).render(
        tone, [VirtualSource(np.array([r_start, 0.0]))], track
    )

    keep = (t > 0.2) & (t < 1.3)  # away from the onset and the end
    analytic = ssig.hilbert(ears[0])[keep]
    phase = np.unwrap(np.angle(analytic))
    heard_hz = np.polyfit(t[keep], phase, 1)[0] / (2 * np.pi)
    assert abs(heard_hz - f0 * (1 + speed / c)) < 0.01  # the shift itself is 2.92 Hz

    envelope = np.abs(analytic)
    r = r_start - speed * t[keep]
    gain = envelope * r / kemar.distance_m  # the HRIR's gain at 1 kHz: constant
    assert np.std(gain[2000:-2000]) / np.mean(gain[2000:-2000]) < 0.002
