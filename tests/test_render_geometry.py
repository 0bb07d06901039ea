"""Geometry of what is heard: which ear leads, 1/r, and the extra propagation delay."""

import numpy as np
import scipy.signal as ssig

from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource

FS = 44100
#: Level of a doubled distance: 1/r gives -6.02 dB; allow rounding of the fractional delay.
LEVEL_TOL_DB = 0.05
#: Extra delay read by an 8x-upsampled cross-correlation: within 0.2 samples (4.5 us).
DELAY_TOL_S = 0.2 / FS


def lag_of_peak(a, b, fs, oversample=8):
    """Delay of b relative to a (seconds, > 0 when b lags), by upsampled cross-correlation."""
    a_up = ssig.resample_poly(a, oversample, 1)
    b_up = ssig.resample_poly(b, oversample, 1)
    xc = ssig.correlate(b_up, a_up, mode="full", method="fft")
    lags = ssig.correlation_lags(len(b_up), len(a_up), mode="full")
    return lags[np.argmax(xc)] / (oversample * fs)


def test_source_on_the_left_leads_and_is_louder(kemar):
    x = np.random.default_rng(0).standard_normal(FS // 2)
    ears = Renderer(kemar).render(
        x, [VirtualSource(np.array([2.0, 0.3]))], PoseTrack.static([0, 0, 0])
    )
    left, right = ears
    assert np.mean(left**2) > 2 * np.mean(right**2)
    assert lag_of_peak(left, right, FS) > 200e-6  # the right ear hears it later


def test_doubling_distance_is_minus_6_db_and_r_over_c_later(kemar):
    x = np.random.default_rng(1).standard_normal(FS)
    direction = np.array([-np.sin(0.4), np.cos(0.4)])
    renderer = Renderer(kemar)
    track = PoseTrack.static([0, 0, 0])
    r = 2.0
    near = renderer.render(x, [VirtualSource(r * direction)], track)
    far = renderer.render(x, [VirtualSource(2 * r * direction)], track)
    core = slice(4000, FS - 4000)
    level = 10 * np.log10(np.mean(far[:, core] ** 2) / np.mean(near[:, core] ** 2))
    assert abs(level - 20 * np.log10(0.5)) <= LEVEL_TOL_DB
    for ear in (0, 1):
        delay = lag_of_peak(near[ear], far[ear], FS)
        assert abs(delay - r / 343.0) <= DELAY_TOL_S


def test_source_at_measurement_distance_has_no_extra_delay_or_gain(kemar):
    """At r0 the rendering is the HRIR as measured; at r0 + 0.343 m it is 1 ms later."""
    x = np.random.default_rng(2).standard_normal(FS // 2)
    renderer = Renderer(kemar)
    track = PoseTrack.static([0, 0, 0])
    at_r0 = renderer.render(x, [VirtualSource(np.array([0, kemar.distance_m]))], track)
    later = renderer.render(x, [VirtualSource(np.array([0, kemar.distance_m + 0.343]))], track)
    reference = ssig.fftconvolve(x, kemar.hrirs[np.argmin(np.abs(kemar.azimuths))][0])[: len(x)]
    np.testing.assert_allclose(at_r0[0], reference, atol=1e-5 * np.abs(reference).max())
    assert abs(lag_of_peak(at_r0[0], later[0], FS) - 1e-3) <= DELAY_TOL_S
