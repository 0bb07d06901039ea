"""GCC-PHAT ITD of frames of ear signals, restricted to the source band.

The ear signals (channel 0 = left) are cut into consecutive, non-overlapping frames of
``frame_s`` seconds, Hann-windowed and zero-padded to ``n_fft`` (long enough for the linear
cross-correlation over every physically possible lag). Only the rfft bins of the source band
``center_hz ± bandwidth_hz / 2`` are kept.

The cross-spectrum ``G = Y_L conj(Y_R)`` of a frame, phase-transformed (``G / |G|``), gives
the band-limited correlation ``r(τ) = Re Σ_k Ĝ_k exp(j 2π f_k τ) / n_bins``, evaluated in
closed form at any lag. Its maximum over ``|τ| ≤ max_lag_s`` is found on a coarse lag grid
and refined by Newton steps on the analytic derivatives (sub-sample precision with no
interpolation bias). ``r`` peaks at ``τ = t_left - t_right``: **positive when the right ear
leads**. The confidence of a frame is the normalised correlation coefficient of the
band-limited ear signals at that lag, in [0, 1].
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft

from binsim_loop.constants import TINY
from binsim_loop.cues.model import CueModel

__all__ = [
    "frame_itd",
    "frame_spectra",
    "frame_times",
    "itd_from_cross_spectra",
    "phat_cross_spectra",
    "window_itd",
]

#: Largest physically possible |ITD| searched, s (a human or KEMAR head stays below 0.9 ms).
MAX_LAG_S = 1e-3
#: Spacing of the coarse lag grid of the ITD search, as a fraction of the band's top period.
COARSE_LAG_FRACTION = 1 / 16
#: Newton refinement steps of the correlation peak.
NEWTON_STEPS = 4


def frame_spectra(ears: np.ndarray, model: CueModel) -> np.ndarray:
    """Band spectra of the consecutive frames of the ear signals.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        Left ear first, at ``model.fs``. Trailing samples that do not fill a frame are ignored.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_frames, 2, n_bins), complex
        ``n_frames = n // model.frame_len``.
    """
    ears = np.asarray(ears, dtype=float)
    if ears.ndim != 2 or ears.shape[0] != 2:
        raise ValueError(f"ears have shape {ears.shape}, expected (2, n)")
    n_frames = ears.shape[1] // model.frame_len
    frames = ears[:, : n_frames * model.frame_len].reshape(2, n_frames, model.frame_len)
    spectra = sfft.rfft(frames * model.window, model.n_fft, axis=-1)[..., model.bins]
    return spectra.transpose(1, 0, 2)


def frame_times(model: CueModel, n_frames: int) -> np.ndarray:
    """Centre time of each frame.

    Parameters
    ----------
    model : CueModel
    n_frames : int

    Returns
    -------
    ndarray, shape (n_frames,), s
    """
    return (np.arange(n_frames) + 0.5) * model.frame_len / model.fs


def phat_cross_spectra(spectra: np.ndarray) -> np.ndarray:
    """Phase-transformed cross-spectra ``G / |G|``, ``G = Y_L conj(Y_R)``.

    Parameters
    ----------
    spectra : ndarray, shape (..., 2, n_bins), complex
        Left ear first.

    Returns
    -------
    ndarray, shape (..., n_bins), complex
        Unit magnitude (0 where a bin is empty).
    """
    cross = spectra[..., 0, :] * np.conj(spectra[..., 1, :])
    return cross / np.maximum(np.abs(cross), TINY)


def itd_from_cross_spectra(cross: np.ndarray, model: CueModel) -> tuple[np.ndarray, np.ndarray]:
    """The lag of the maximum of the band-limited correlation of cross-spectra.

    ``r(τ) = Re Σ_k cross_k exp(j 2π f_k τ) / n_bins`` is searched over
    ``|τ| ≤ model.max_lag_s``: on the coarse lag grid first, then by Newton steps on the exact
    derivatives of ``r`` (bounded to one coarse step around the best coarse lag).

    Parameters
    ----------
    cross : ndarray, shape (n, n_bins), complex
        Cross-spectra ``Y_L conj(Y_R)`` (phase-transformed or not) on ``model.freqs_hz``.
    model : CueModel

    Returns
    -------
    itd_s : ndarray, shape (n,), s
        Positive when the right ear leads.
    peak : ndarray, shape (n,)
        ``r`` at the peak.
    """
    cross = np.atleast_2d(cross)
    coarse = (cross @ model.coarse_kernel).real
    best = np.argmax(coarse, axis=1)
    step = model.coarse_lags_s[1] - model.coarse_lags_s[0]
    tau0 = model.coarse_lags_s[best]
    tau = tau0.copy()
    omega = 2 * np.pi * model.freqs_hz
    c = cross / len(omega)
    for _ in range(NEWTON_STEPS):
        e = c * np.exp(1j * omega * tau[:, None])
        d1 = (e @ (1j * omega)).real
        d2 = -(e.real @ omega**2)
        newton = np.where(d2 < 0, -d1 / np.where(d2 < 0, d2, -1.0), 0.0)
        tau = np.clip(tau + newton, tau0 - step, tau0 + step)
    tau = np.clip(tau, -model.max_lag_s, model.max_lag_s)
    peak = (c * np.exp(1j * omega * tau[:, None])).sum(axis=1).real
    return tau, peak


def frame_itd(ears: np.ndarray, model: CueModel) -> tuple[np.ndarray, np.ndarray]:
    """GCC-PHAT ITD of every frame, with its confidence.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        Left ear first, at ``model.fs``.
    model : CueModel

    Returns
    -------
    itd_s : ndarray, shape (n_frames,), s
        ``t_left - t_right``: positive when the right ear leads. Frame centres: `frame_times`.
    confidence : ndarray, shape (n_frames,)
        Normalised correlation coefficient of the band-limited ear signals at ``itd_s``, in
        [0, 1]: near 1 for a single clean source, near 0 for noise alone.
    """
    spectra = frame_spectra(ears, model)
    itd_s, _ = itd_from_cross_spectra(phat_cross_spectra(spectra), model)
    return itd_s, _correlation_coefficient(spectra, itd_s, model)


def window_itd(ears: np.ndarray, model: CueModel) -> float:
    """One ITD for a whole window: the peak of the frames' summed GCC-PHAT correlation.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
    model : CueModel

    Returns
    -------
    float, s
        Positive when the right ear leads.
    """
    summed = phat_cross_spectra(frame_spectra(ears, model)).sum(axis=0)
    return float(itd_from_cross_spectra(summed[None, :], model)[0][0])


def _correlation_coefficient(spectra: np.ndarray, itd_s: np.ndarray, model: CueModel):
    """Normalised band-limited cross-correlation of each frame at its ITD, clipped to [0, 1]."""
    cross = spectra[:, 0, :] * np.conj(spectra[:, 1, :])
    phase = np.exp(2j * np.pi * model.freqs_hz * itd_s[:, None])
    num = (cross * phase).sum(axis=1).real
    power = (np.abs(spectra) ** 2).sum(axis=-1)  # (n_frames, 2)
    energy = np.sqrt(power[:, 0] * power[:, 1])
    return np.clip(num / np.maximum(energy, TINY), 0.0, 1.0)
