"""Fixtures of the cue tests (imported by ``tests/test_cues_*.py``; conftest.py is shared).

The ear signals are made by the renderer (`binsim_loop.audio.render.Renderer`), not by
`binsim_loop.cues.simulate_window`, so the cue extractor is checked against an independent path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from binsim_loop import cues
from binsim_loop.audio.hrir import HrirSet
from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource, add_sensor_noise
from binsim_loop.audio.signals import bandpass_noise, noise_rms_for_snr

#: The judged static condition: 0.5 s of band-passed noise per azimuth.
STATIC_DURATION_S = 0.5
#: Off-grid azimuths added to the measured ones.
N_OFF_GRID = 20


def render_static(
    hrir_set: HrirSet,
    theta: float,
    duration_s: float,
    snr_db: float | None,
    rng: np.random.Generator,
    renderer: Renderer | None = None,
) -> np.ndarray:
    """Band-passed noise (1 kHz ± 500 Hz) from θ at the measurement distance, head still.

    Noise power per ear = mean clean power of the two ears / 10^(snr/10).

    Returns
    -------
    ndarray, shape (2, n)
    """
    renderer = Renderer(hrir_set) if renderer is None else renderer
    n = int(round(duration_s * hrir_set.fs))
    signal = bandpass_noise(n, hrir_set.fs, rng)
    r = hrir_set.distance_m
    source = VirtualSource(np.array([-r * np.sin(theta), r * np.cos(theta)]))
    ears = renderer.render(signal, [source], PoseTrack.static([0.0, 0.0, 0.0]))
    if snr_db is None:
        return ears
    return add_sensor_noise(ears, noise_rms_for_snr(ears, snr_db), rng)


@dataclass(frozen=True)
class StaticRenders:
    """Static renders at every measured azimuth plus off-grid ones, at one SNR."""

    theta: np.ndarray  # (n,), rad
    ears: list  # n arrays of shape (2, n_samples)
    snr_db: float


def static_renders(hrir_set: HrirSet, snr_db: float, seed: int) -> StaticRenders:
    """Renders at the measured azimuths and `N_OFF_GRID` random ones (seeded)."""
    rng = np.random.default_rng(seed)
    theta = np.concatenate([hrir_set.azimuths, rng.uniform(-np.pi, np.pi, N_OFF_GRID)])
    renderer = Renderer(hrir_set)
    ears = [render_static(hrir_set, t, STATIC_DURATION_S, snr_db, rng, renderer) for t in theta]
    return StaticRenders(theta, ears, snr_db)


@pytest.fixture(scope="session")
def kemar_model(kemar):
    """The cue model of the KEMAR set, 1 kHz ± 500 Hz, 20 ms frames (seeded sharpness)."""
    return cues.calibrate(kemar)


@pytest.fixture(scope="session")
def synthetic_model(synthetic):
    """The cue model of the synthetic spherical-head set (48 kHz, 256 taps, 10° grid)."""
    return cues.calibrate(synthetic)


@pytest.fixture(scope="session")
def kemar_renders_20db(kemar):
    """72 measured + 20 off-grid static KEMAR renders, 0.5 s, SNR 20 dB."""
    return static_renders(kemar, 20.0, seed=11)


@pytest.fixture(scope="session")
def kemar_renders_0db(kemar):
    """72 measured + 20 off-grid static KEMAR renders, 0.5 s, SNR 0 dB."""
    return static_renders(kemar, 0.0, seed=12)


@pytest.fixture(scope="session")
def synthetic_renders_20db(synthetic):
    """36 measured + 20 off-grid static renders of the synthetic set, 0.5 s, SNR 20 dB."""
    return static_renders(synthetic, 20.0, seed=13)
