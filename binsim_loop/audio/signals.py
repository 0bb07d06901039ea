"""Source signals: seeded band-passed white noise, or a recording (pure numerics)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import scipy.signal as ssig

__all__ = ["bandpass_noise", "fit_length", "resample_signal"]


def bandpass_noise(
    n_samples: int,
    fs: float,
    rng: np.random.Generator,
    center_hz: float = 1000.0,
    bandwidth_hz: float = 1000.0,
    taper: float = 0.1,
) -> np.ndarray:
    """White Gaussian noise band-passed to ``center_hz ± bandwidth_hz / 2``, unit RMS.

    The band is cut in the frequency domain with cosine-tapered edges, so the signal has no
    energy outside the band at all (a Butterworth filter would leak): band-limited cues are
    then exactly band-limited, and spectral clicks of a renderer cannot hide under leakage.

    Parameters
    ----------
    n_samples : int
    fs : float, Hz
    rng : numpy.random.Generator
    center_hz, bandwidth_hz : float, Hz
        Centre and width of the pass band (the paper: 1 kHz and 1 kHz).
    taper : float
        Width of each cosine edge as a fraction of ``bandwidth_hz``, inside the band.

    Returns
    -------
    ndarray, shape (n_samples,)
        Unit RMS.
    """
    low, high = center_hz - bandwidth_hz / 2, center_hz + bandwidth_hz / 2
    if not 0 <= low < high <= fs / 2:
        raise ValueError(f"band {low:g}-{high:g} Hz does not fit in 0-{fs / 2:g} Hz")
    spectrum = np.fft.rfft(rng.standard_normal(n_samples))
    f = np.fft.rfftfreq(n_samples, 1 / fs)
    edge = max(taper * bandwidth_hz, 1e-9)
    rise = np.clip((f - low) / edge, 0, 1)
    fall = np.clip((high - f) / edge, 0, 1)
    gain = np.sin(0.5 * np.pi * np.minimum(rise, fall)) ** 2
    x = np.fft.irfft(spectrum * gain, n_samples)
    return x / np.sqrt(np.mean(x**2))


def resample_signal(signal: np.ndarray, fs_in: float, fs_out: float) -> np.ndarray:
    """Resample by a rational factor (polyphase, anti-aliased).

    Parameters
    ----------
    signal : ndarray, shape (n,)
    fs_in, fs_out : float, Hz

    Returns
    -------
    ndarray, shape (about n · fs_out / fs_in,)
    """
    if fs_in == fs_out:
        return np.asarray(signal, dtype=float)
    ratio = Fraction(fs_out / fs_in).limit_denominator(1000)
    if abs(float(ratio) - fs_out / fs_in) > 1e-9:
        raise ValueError(f"cannot resample {fs_in:g} Hz to {fs_out:g} Hz by a rational factor")
    return ssig.resample_poly(signal, ratio.numerator, ratio.denominator)


def fit_length(signal: np.ndarray, n_samples: int, loop: bool = True) -> np.ndarray:
    """Loop (or zero-pad) and cut a signal to ``n_samples``.

    Parameters
    ----------
    signal : ndarray, shape (n,)
    n_samples : int
    loop : bool
        Repeat the signal to fill the length; otherwise pad with zeros.

    Returns
    -------
    ndarray, shape (n_samples,)
    """
    if len(signal) >= n_samples:
        return signal[:n_samples]
    if loop and len(signal):
        return np.tile(signal, -(-n_samples // len(signal)))[:n_samples]
    return np.concatenate([signal, np.zeros(n_samples - len(signal))])
