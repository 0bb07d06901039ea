"""Is the source there? Each cue frame tested against the sensor noise alone.

A listening window is analysed frame by frame (`binsim_loop.cues.itd.frame_spectra`). A frame
*hears the source* when its energy in the source band, over both ears,
``E = Σ_ears Σ_band |Y(f)|²``, exceeds what the sensor noise alone gives but at the false-alarm
rate α (`FALSE_ALARM_RATE`). Under noise alone (white, Gaussian, RMS σ per ear, the ears
independent) ``E / σ²`` has a fixed distribution set by the frame's window, FFT length and band
bins: a weighted sum of χ²₁ variables whose weights are the eigenvalues of the analysis
(`noise_energy_weights`). Its ``1 - α`` quantile, the **threshold**, is computed once per
analysis layout, exactly (`noise_energy_quantile`); at run time the test is
``E > threshold · σ²`` with σ the sensor noise's RMS.

A window keeps only the frames that hear the source. It updates the belief when it holds at least
`min_heard_frames` of them: a share of the window (``cues.min_heard_share``), and never fewer
than a window of noise alone reaches with probability at most α (the binomial tail of
independent frames), so a silent window updates the belief with probability at most α as well.
A window that hears the source in only a few frames is one where it starts or stops (or a
room's tail rings on after it stopped): its few frames are the least reliable, and the share
keeps them out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.stats import binom

__all__ = [
    "FALSE_ALARM_RATE",
    "Listening",
    "NOISELESS_FLOOR_DB",
    "frame_energy",
    "heard_frames",
    "heard_frames_track",
    "min_heard_frames",
    "noise_energy_quantile",
    "noise_energy_weights",
    "noise_rms_from_quietest",
]

#: Probability that a frame of sensor noise alone is taken for the source (and, through
#: `min_heard_frames`, that a window of it updates the belief).
FALSE_ALARM_RATE = 0.01
#: Without sensor noise, the detector assumes a noise floor this far below the clean ears'
#: power (the SNR the likelihoods' sharpness is calibrated at in that case), dB.
NOISELESS_FLOOR_DB = 60.0


def frame_energy(spectra: np.ndarray) -> np.ndarray:
    """Energy of each frame in the source band, both ears summed.

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
        From `binsim_loop.cues.itd.frame_spectra`.

    Returns
    -------
    ndarray, shape (n_frames,)
        ``Σ_ears Σ_bins |Y|²``, in the ears' units squared.
    """
    return np.sum(spectra.real**2 + spectra.imag**2, axis=(1, 2))


def noise_energy_weights(window: np.ndarray, n_fft: int, bins: np.ndarray) -> np.ndarray:
    """The weights λ of `frame_energy` for unit-variance white noise: ``E = Σ λ_i z_i²``.

    For one ear, the band spectrum of a frame ``x`` is ``Y_k = Σ_n w_n x_n e^{-2πjkn/N}``, so
    ``Σ_k |Y_k|² = ‖R x‖²`` with ``R`` the real and imaginary parts of those rows stacked; for
    white ``x`` of unit variance that is ``Σ λ_i z_i²`` over the eigenvalues λ of ``R Rᵀ``,
    ``z_i`` independent standard normal.

    Parameters
    ----------
    window : ndarray, shape (frame_len,)
    n_fft : int
    bins : ndarray of int, shape (n_bins,)

    Returns
    -------
    ndarray, shape (2 n_bins,)
        One ear's eigenvalues (non-negative).
    """
    n = np.arange(len(window))
    phase = 2 * np.pi * np.outer(np.asarray(bins), n) / n_fft
    rows = np.vstack([np.cos(phase) * window, np.sin(phase) * window])
    return np.clip(np.linalg.eigvalsh(rows @ rows.T), 0.0, None)


def noise_energy_quantile(
    window: np.ndarray, n_fft: int, bins: np.ndarray, false_alarm: float = FALSE_ALARM_RATE
) -> float:
    """The ``1 - false_alarm`` quantile of `frame_energy` for unit-variance white noise.

    The energy of a frame of noise alone at both ears is ``Q = Σ λ_i z_i²`` over the weights
    of `noise_energy_weights` (each ear's, twice). Its tail probability is computed exactly by
    Imhof's inversion of the characteristic function (Imhof, Biometrika 1961),
    ``P(Q > x) = 1/2 + (1/π) ∫₀^∞ sin θ(u) / (u ρ(u)) du``, with
    ``θ(u) = ½ Σ arctan(λ_i u) - ½ x u`` and ``ρ(u) = Π (1 + λ_i² u²)^{1/4}``, and the
    quantile found by root bracketing: deterministic, without Monte Carlo error.

    Parameters
    ----------
    window : ndarray, shape (frame_len,)
        The analysis window of a frame.
    n_fft : int
        Its FFT length (zero-padded).
    bins : ndarray of int, shape (n_bins,)
        The rfft bins of the band.
    false_alarm : float
        In (0, 1).

    Returns
    -------
    float
        Per unit noise variance: multiply by σ² (the noise's variance per ear).
    """
    if not 0 < false_alarm < 1:
        raise ValueError(f"false_alarm = {false_alarm!r} is not in (0, 1)")
    weights = np.tile(noise_energy_weights(window, n_fft, bins), 2)  # two ears
    scale = float(weights.sum())  # E[Q]: the quantile is found on Q / E[Q]
    lam = weights[weights > 1e-12 * weights.max()] / scale
    upper = 1.0 + 20.0 * np.sqrt(2.0 * np.sum(lam**2)) + 10.0 * lam.max()
    x = brentq(lambda q: _imhof_tail(q, lam) - false_alarm, 0.0, upper, xtol=1e-10)
    return float(x * scale)


def _imhof_tail(x: float, lam: np.ndarray, tol: float = 1e-9) -> float:
    """``P(Σ λ_i z_i² > x)`` by Imhof's integral (see `noise_energy_quantile`).

    Simpson's rule on a uniform grid of ``u``: fine enough for the integrand's two scales
    (``1 / max λ`` in the arctangents, the period ``4π / x`` of the linear phase), long enough
    that ``1 / ρ(u)`` has fallen below ``tol`` (ρ grows as ``u^{n/2}`` for n weights: the
    analysis layout's three bins or more give n ≥ 12).
    """

    def log_rho(u):
        return 0.25 * np.sum(np.log1p(np.multiply.outer(u, lam) ** 2), axis=-1)

    end = 1.0 / lam.max()
    while log_rho(np.array([end]))[0] < -np.log(tol):
        end *= 2
    h = min(0.05 / lam.max(), 0.25 / max(x, 1e-12))
    n = min(int(np.ceil(end / h / 2)) * 2, MAX_IMHOF_POINTS)
    u = np.linspace(0.0, end, n + 1)
    f = np.empty(n + 1)
    f[0] = 0.5 * (np.sum(lam) - x)  # the limit at u = 0
    for lo in range(1, n + 1, 8192):  # bounded temporaries
        v = u[lo : lo + 8192]
        theta = 0.5 * np.sum(np.arctan(np.multiply.outer(v, lam)), axis=-1) - 0.5 * x * v
        f[lo : lo + 8192] = np.sin(theta) * np.exp(-log_rho(v)) / v
    weights = np.ones(n + 1)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
    return 0.5 + (end / n / 3.0) * float(weights @ f) / np.pi


#: Most grid points of Imhof's integral.
MAX_IMHOF_POINTS = 1 << 20


def heard_frames(
    spectra: np.ndarray,
    noise_rms: float,
    threshold: float,
    history: np.ndarray | None = None,
    gate: float = 0.0,
) -> np.ndarray:
    """Which frames hear the source.

    A frame hears it when its band energy ``E`` exceeds the noise's false-alarm quantile,
    ``E > threshold · σ²``, and is at least ``gate`` times the loudest frame so far (of
    ``history``, then of the window up to it): a steady source's frames stay close to each
    other, while a room's tail, once the source has stopped, falls by 60 dB over its
    reverberation time.

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
    noise_rms : float
        σ, the sensor noise's RMS per ear, in the ears' units (0: every frame with any energy
        passes the noise test).
    threshold : float
        `noise_energy_quantile` of the analysis layout.
    history : ndarray, shape (n_before,), optional
        `frame_energy` of the frames just before the window.
    gate : float
        In [0, 1); 0: no gate.

    Returns
    -------
    ndarray of bool, shape (n_frames,)
    """
    energy = frame_energy(spectra)
    before = 0.0 if history is None or len(history) == 0 else float(np.max(history))
    loudest = np.maximum.accumulate(np.maximum(energy, before)) if len(energy) else energy
    return _heard(energy, noise_rms, threshold, loudest, gate)


def _heard(energy, noise_rms, threshold, loudest, gate) -> np.ndarray:
    """The noise test, and the gate against ``loudest`` (each frame's reference) if any."""
    heard = energy > threshold * noise_rms**2
    if gate > 0:
        heard &= energy >= gate * loudest
    return heard


def heard_frames_track(
    spectra: np.ndarray, noise_rms: float, threshold: float, gate: float, memory_frames: int
) -> np.ndarray:
    """`heard_frames` of a whole recording, the gate against the last ``memory_frames`` frames.

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
    noise_rms : float
    threshold : float
    gate : float
        In [0, 1); 0: no gate.
    memory_frames : int
        The loudest of this frame and the ``memory_frames - 1`` before it is the reference.

    Returns
    -------
    ndarray of bool, shape (n_frames,)
    """
    from scipy.ndimage import maximum_filter1d

    energy = frame_energy(spectra)
    loudest = energy
    if gate > 0 and len(energy):
        size = max(int(memory_frames), 1)
        loudest = maximum_filter1d(energy, size=size, origin=(size - 1) // 2, mode="nearest")
        loudest = np.maximum(loudest, energy)
    return _heard(energy, noise_rms, threshold, loudest, gate)


def noise_rms_from_quietest(
    spectra: np.ndarray, window: np.ndarray, n_fft: int, bins: np.ndarray, share: float = 0.05
) -> float | None:
    """The sensor noise's RMS estimated from the quietest frames of a recording, if it has any.

    The ``share`` quantile of the frames' band energy is taken for that of noise alone (whose
    ``share`` quantile per unit variance is `noise_energy_quantile` at ``1 - share``), when it
    lies at least `QUIET_CONTRAST_DB` below the median frame: a recording with pauses. A
    recording without such quiet frames (a source playing throughout) gives None: its noise
    cannot be told from its source.

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
    window, n_fft, bins
        The analysis layout.
    share : float
        In (0, 1).

    Returns
    -------
    float or None
        In the recording's units.
    """
    energy = frame_energy(spectra)
    low, median = np.quantile(energy, [share, 0.5])
    if not low < median * 10 ** (-QUIET_CONTRAST_DB / 10):
        return None
    return float(np.sqrt(low / noise_energy_quantile(window, n_fft, bins, 1.0 - share)))


#: The quietest frames of a recording count as noise alone when they lie this far below its
#: median frame, dB (noise alone spreads over 2 dB or so between those two quantiles).
QUIET_CONTRAST_DB = 10.0


def min_heard_frames(
    n_frames: int, false_alarm: float = FALSE_ALARM_RATE, min_share: float = 0.0
) -> int:
    """The fewest heard frames that let a window of ``n_frames`` update the belief.

    The larger of ``ceil(min_share · n_frames)`` and the smallest ``m ≥ 1`` with
    ``P(Binomial(n_frames, α) ≥ m) ≤ α``: a window of noise alone (each frame a false alarm
    with probability α, independently: the frames do not overlap) updates the belief with
    probability at most α.

    Parameters
    ----------
    n_frames : int
    false_alarm : float
        α.
    min_share : float
        In [0, 1]: the share of the window that must hear the source.

    Returns
    -------
    int
        Between 1 and ``n_frames``.
    """
    m = np.arange(1, n_frames + 1)
    tail = binom.sf(m - 1, n_frames, false_alarm)  # P(X >= m)
    ok = np.flatnonzero(tail <= false_alarm)
    fewest = int(m[ok[0]]) if len(ok) else n_frames
    return int(min(max(fewest, int(np.ceil(min_share * n_frames - 1e-9))), max(n_frames, 1)))


@dataclass(frozen=True)
class Listening:
    """What one listening window heard.

    Attributes
    ----------
    heard : ndarray of bool, shape (n_frames,)
        Which frames heard the source (`heard_frames`).
    frame_times_s : ndarray, shape (n_frames,), s
        Each frame's centre, from the window's start.
    modes : AzimuthMixture or None
        The azimuth mixture of the heard frames' pseudo-likelihood; None when too few frames
        heard the source (`min_heard_frames`): the belief is then not updated.
    likelihood : ndarray, shape (n_grid,), or None
        That pseudo-likelihood (sums to 1), or None.
    azimuths : ndarray, shape (n_grid,), rad, or None
        The grid it is on (the listener's, `binsim_loop.cues.mixture.azimuth_grid`).
    """

    heard: np.ndarray
    frame_times_s: np.ndarray
    modes: object | None = None
    likelihood: np.ndarray | None = None
    azimuths: np.ndarray | None = None

    @property
    def updates(self) -> bool:
        """Whether the window heard enough of the source to update the belief."""
        return self.modes is not None

    @property
    def heard_share(self) -> float:
        """Share of the window's frames that heard the source."""
        return float(np.mean(self.heard)) if len(self.heard) else 0.0
