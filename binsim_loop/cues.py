"""Binaural cues: frame-wise ITD, azimuth pseudo-likelihoods and their Gaussian-mixture summary.

Pure numerics: ear signals and an `HrirSet` in, arrays and small frozen dataclasses out.

Analysis
    The ear signals (channel 0 = left) are cut into consecutive, non-overlapping frames of
    ``frame_s`` seconds, Hann-windowed and zero-padded to ``n_fft`` (long enough for the linear
    cross-correlation over every physically possible lag). Only the rfft bins of the source band
    ``center_hz ± bandwidth_hz / 2`` are kept.

ITD (GCC-PHAT restricted to the band)
    The cross-spectrum ``G = Y_L conj(Y_R)`` of a frame, phase-transformed (``G / |G|``), gives
    the band-limited correlation ``r(τ) = Re Σ_k Ĝ_k exp(j 2π f_k τ) / n_bins``, evaluated in
    closed form at any lag. Its maximum over ``|τ| ≤ max_lag_s`` is found on a coarse lag grid
    and refined by Newton steps on the analytic derivatives (sub-sample precision with no
    interpolation bias). ``r`` peaks at ``τ = t_left - t_right``: **positive when the right ear
    leads**, as in DESIGN.md. The confidence of a frame is the normalised correlation
    coefficient of the band-limited ear signals at that lag, in [0, 1].

Calibration
    The ITD of each measured direction of the HRIR set is measured with the same estimator on the
    expected cross-spectrum of the band-limited HRIRs, ``H_L conj(H_R)`` on the analysis bins,
    and interpolated by a periodic cubic spline into a continuous ``ITD(θ)``. The paper's
    measurement model h̄ of eq. (2) is fitted to those ITDs: Woodworth-Schlosberg with a fitted
    head radius and the odd-harmonic sine series ``Σ b_m sin(mθ)``, m = 1, 3, 5
    (`binsim_loop.itd_model`).

Pseudo-likelihoods on the 1° grid θ_i = -180°, -179°, …, 179°
    Both are ``p(y | θ) ∝ exp(κ S(θ))`` with ``S`` a score summed over the frames of a window and
    κ a sharpness:

    - ``gcc``: ``S(θ) = Σ_frames r(ITD(θ))``, the phase-transformed correlation read at the
      calibrated lag.
    - ``hrtf`` (Portello, Danès & Argentieri, IROS 2013): per bin and frame, the share of the
      energy of the binaural spectrum ``Y = [Y_L, Y_R]`` that lies along the interaural transfer
      vector ``v(θ) = [1, H_R(f, θ) / H_L(f, θ)]``, ``|v^H Y|² / (|v|² |Y|²)`` in [0, 1],
      averaged over the band's bins and summed over frames. It only needs three statistics per
      bin and window (see `hrtf_statistics`), so a window costs two small matrix products.

    A front/back pair of directions has nearly the same ITD, hence two modes. The sharpness κ is
    calibrated by Monte Carlo (`calibrate_sharpness`): simulated windows at random azimuths, κ
    chosen so that the local (Laplace) spread of the likelihood at the mode nearest the truth
    matches the actual errors (median normalised squared error = median of χ²₁). A likelihood
    sharper than the grid can show is flattened to a one-step-wide mode
    (`temper_to_resolution`). With the HRIRs it was calibrated on, the HRTF criterion tells
    front from back by spectral detail and nearly erases the mirror mode; it is therefore mixed
    with weight ε (0.1) with the ITD-only likelihood, which keeps the cone of confusion alive
    (`hrtf_likelihood`).

Gaussian-mixture summary
    `mixture_summary` splits the circular grid into the basins of the likelihood's local maxima
    (watershed at the minima between them), merges basins lighter than ``min_weight`` into a
    neighbour, moment-matches a Gaussian to each (wrap-aware) and splits the components that
    fit badly until the total variation to the likelihood is small: an `AzimuthMixture`.

Typical use, once per run and then once per window::

    model = calibrate(hrir_set, center_hz=1000, bandwidth_hz=1000, frame_s=0.02)
    p = hrtf_likelihood(ears[:, -n_window:], model)     # (360,), sums to 1
    mixture = mixture_summary(model.grid, p)            # for the Gaussian-mixture filter
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.fft as sfft
import scipy.signal as ssig
from scipy.interpolate import CubicSpline

from binsim_loop.geometry import wrap_angle
from binsim_loop.hrir import HrirSet, interpolate_hrir, interpolation_weights, onset_delays
from binsim_loop.itd_model import (
    DEFAULT_SOUND_SPEED,
    fit_sine_series,
    fit_woodworth_radius,
    sine_series_itd,
)
from binsim_loop.signals import bandpass_noise

__all__ = [
    "AzimuthMixture",
    "CueModel",
    "azimuth_grid",
    "calibrate",
    "calibrate_sharpness",
    "frame_spectra",
    "front_back_peaks",
    "frame_times",
    "frame_itd",
    "gcc_likelihood",
    "gcc_likelihood_track",
    "gcc_scores",
    "hrtf_at_frequencies",
    "hrtf_likelihood",
    "hrtf_likelihood_track",
    "hrtf_scores",
    "hrtf_statistics",
    "itd_from_cross_spectra",
    "likelihood_from_log",
    "mixture_summary",
    "phat_cross_spectra",
    "simulate_window",
    "temper_to_resolution",
    "window_frames",
    "window_itd",
]

#: Largest physically possible |ITD| searched, s (a human or KEMAR head stays below 0.9 ms).
MAX_LAG_S = 1e-3
#: Spacing of the coarse lag grid of the ITD search, as a fraction of the band's top period.
COARSE_LAG_FRACTION = 1 / 16
#: Newton refinement steps of the correlation peak.
NEWTON_STEPS = 4
#: Median of a χ² variable with one degree of freedom: the target of the sharpness calibration.
CHI2_1_MEDIAN = 0.454936423119572
#: Default SNR of the Monte Carlo sharpness calibration, dB (the judged static condition).
SHARPNESS_SNR_DB = 20.0
#: Default window of the Monte Carlo sharpness calibration, s.
SHARPNESS_WINDOW_S = 0.25
#: Simulated windows of the Monte Carlo sharpness calibration.
SHARPNESS_TRIALS = 64
#: Log-likelihood depth below the maximum within which a mode's curvature counts, nats.
TEMPER_DEPTH = 20.0
#: Weight of the ITD-only (GCC) likelihood mixed into the HRTF one (see `hrtf_likelihood`).
ITD_ONLY_WEIGHT = 0.1
#: Modes lighter than this are merged into a neighbour by `mixture_summary`.
MIN_MODE_WEIGHT = 1e-3
#: Total variation between a mixture summary and its likelihood below which no mode is split.
MIXTURE_TOLERANCE = 0.04
#: Most components of a mixture summary.
MAX_COMPONENTS = 8
#: EM iterations after each split of a mixture component.
EM_ITERATIONS = 25
#: EM stops early when no mean or spread moves by more than this, rad ...
EM_TOLERANCE_RAD = 1e-5
#: ... and no weight by more than this.
EM_TOLERANCE_WEIGHT = 1e-5
#: Guard against dividing by an empty bin.
_TINY = 1e-300


def azimuth_grid(step_deg: float = 1.0) -> np.ndarray:
    """The likelihood grid over [-180°, 180°).

    Parameters
    ----------
    step_deg : float, deg
        Grid step; 360 must be a multiple of it.

    Returns
    -------
    ndarray, shape (360 / step_deg,), rad
        ``-π, -π + step, …, π - step``.
    """
    n = int(round(360.0 / step_deg))
    if not np.isclose(n * step_deg, 360.0):
        raise ValueError(f"360 deg is not a multiple of the grid step {step_deg:g} deg")
    return np.deg2rad(-180.0 + step_deg * np.arange(n))


@dataclass(frozen=True)
class AzimuthMixture:
    """A Gaussian mixture on the circle of azimuths (each component wrapped).

    Attributes
    ----------
    means : ndarray, shape (m,), rad
        Component means θ, in (-π, π], sorted by decreasing weight.
    variances : ndarray, shape (m,), rad²
    weights : ndarray, shape (m,)
        Probability mass of each mode, summing to 1.
    """

    means: np.ndarray
    variances: np.ndarray
    weights: np.ndarray

    def __len__(self) -> int:
        return len(self.means)

    def density(self, theta, n_wraps: int = 2) -> np.ndarray:
        """Probability density of the wrapped mixture.

        Parameters
        ----------
        theta : float or ndarray, shape (n,), rad
        n_wraps : int
            Images ``θ + 2πk``, ``|k| ≤ n_wraps``, summed for each component.

        Returns
        -------
        ndarray, shape (n,), 1/rad
        """
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        d = wrap_angle(theta[:, None] - self.means[None, :])
        shifts = 2 * np.pi * np.arange(-n_wraps, n_wraps + 1)
        x = d[..., None] + shifts
        var = self.variances[None, :, None]
        g = np.exp(-0.5 * x**2 / var) / np.sqrt(2 * np.pi * var)
        return g.sum(axis=-1) @ self.weights

    def cell_masses(self, grid: np.ndarray) -> np.ndarray:
        """Probability of each grid cell ``[θ_i - Δ/2, θ_i + Δ/2)`` of a uniform circular grid.

        Parameters
        ----------
        grid : ndarray, shape (n,), rad
            Uniform grid covering the circle (e.g. `azimuth_grid`).

        Returns
        -------
        ndarray, shape (n,)
            Sums to 1 (up to the wrapped tails beyond ±(2 n_wraps + 1)π).
        """
        from scipy.special import ndtr

        step = 2 * np.pi / len(grid)
        d = wrap_angle(grid[:, None] - self.means[None, :])
        shifts = 2 * np.pi * np.arange(-2, 3)
        sigma = np.sqrt(self.variances)[None, :, None]
        upper = ndtr((d[..., None] + shifts + step / 2) / sigma)
        lower = ndtr((d[..., None] + shifts - step / 2) / sigma)
        return (upper - lower).sum(axis=-1) @ self.weights


@dataclass(frozen=True)
class CueModel:
    """Everything the cue extractors need, computed once from an HRIR set and the source band.

    Build it with `calibrate`. All arrays are read-only in spirit (the dataclass is frozen).

    Attributes
    ----------
    fs : float, Hz
        Sample rate of the ear signals (and of the HRIR set it was calibrated on).
    frame_len : int, samples
        Frame length (frames do not overlap).
    n_fft : int
        FFT length of a frame (zero-padded).
    window : ndarray, shape (frame_len,)
        Analysis window (Hann).
    bins : ndarray of int, shape (n_bins,)
        rfft bins of the source band.
    freqs_hz : ndarray, shape (n_bins,), Hz
    center_hz, bandwidth_hz : float, Hz
        The source band.
    max_lag_s : float, s
        Largest |ITD| searched.
    coarse_lags_s : ndarray, shape (n_lags,), s
        Coarse lag grid of the ITD search.
    coarse_kernel : ndarray, shape (n_bins, n_lags), complex
        ``exp(j 2π f_k τ_l) / n_bins``.
    measured_azimuths : ndarray, shape (n_directions,), rad
        Measured directions of the HRIR set.
    measured_itd_s : ndarray, shape (n_directions,), s
        The estimator's ITD on each measured HRIR pair (the calibration).
    grid : ndarray, shape (n_grid,), rad
        Likelihood grid (`azimuth_grid`).
    grid_itd_s : ndarray, shape (n_grid,), s
        Calibrated ``ITD(θ)`` on the grid.
    gcc_kernel : ndarray, shape (n_bins, n_grid), complex
        ``exp(j 2π f_k ITD(θ_i)) / n_bins``: reads the correlation at the calibrated lags.
    hrtf_left_share, hrtf_right_share : ndarray, shape (n_grid, n_bins)
        ``|H_L|² / D`` and ``|H_R|² / D``, ``D = |H_L|² + |H_R|²``.
    hrtf_cross : ndarray, shape (n_grid, n_bins), complex
        ``conj(H_L) H_R / D``. With the two shares, the normalised interaural transfer vector.
    sine_coefficients : ndarray, shape (3,), s
        ``b_1, b_3, b_5`` of the sine series fitted to ``measured_itd_s``.
    sine_rms_s : float, s
        RMS residual of that fit.
    woodworth_radius_m : float, m
        Head radius of the Woodworth-Schlosberg model fitted to ``measured_itd_s``.
    woodworth_rms_s : float, s
        RMS residual of that fit.
    sound_speed : float, m/s
    gcc_sharpness, hrtf_sharpness : float
        κ of each pseudo-likelihood, per frame (``log p = κ Σ_frames score``).
    min_sigma_rad : float, rad
        Narrowest mode a likelihood may have (`temper_to_resolution`); one grid step.
    itd_only_weight : float
        ε of `hrtf_likelihood`: weight of the ITD-only likelihood mixed into the HRTF one.
    """

    fs: float
    frame_len: int
    n_fft: int
    window: np.ndarray = field(repr=False)
    bins: np.ndarray = field(repr=False)
    freqs_hz: np.ndarray = field(repr=False)
    center_hz: float
    bandwidth_hz: float
    max_lag_s: float
    coarse_lags_s: np.ndarray = field(repr=False)
    coarse_kernel: np.ndarray = field(repr=False)
    measured_azimuths: np.ndarray = field(repr=False)
    measured_itd_s: np.ndarray = field(repr=False)
    grid: np.ndarray = field(repr=False)
    grid_itd_s: np.ndarray = field(repr=False)
    gcc_kernel: np.ndarray = field(repr=False)
    hrtf_left_share: np.ndarray = field(repr=False)
    hrtf_right_share: np.ndarray = field(repr=False)
    hrtf_cross: np.ndarray = field(repr=False)
    sine_coefficients: np.ndarray
    sine_rms_s: float
    woodworth_radius_m: float
    woodworth_rms_s: float
    sound_speed: float = DEFAULT_SOUND_SPEED
    gcc_sharpness: float = 1.0
    hrtf_sharpness: float = 1.0
    min_sigma_rad: float = np.deg2rad(1.0)
    itd_only_weight: float = ITD_ONLY_WEIGHT

    @property
    def frame_s(self) -> float:
        """Frame length, s."""
        return self.frame_len / self.fs

    def itd(self, theta) -> np.ndarray:
        """The calibrated, continuous ``ITD(θ)`` (periodic cubic spline through the measurements).

        Parameters
        ----------
        theta : float or ndarray, shape (n,), rad

        Returns
        -------
        ndarray, shape (n,), s
        """
        return _itd_spline(self.measured_azimuths, self.measured_itd_s)(
            np.mod(np.atleast_1d(theta) - self.measured_azimuths[0], 2 * np.pi)
            + self.measured_azimuths[0]
        )

    def sine_itd(self, theta) -> np.ndarray:
        """The fitted sine series ``Σ b_m sin(mθ)`` (s) at ``theta`` (rad)."""
        return sine_series_itd(np.asarray(theta, dtype=float), self.sine_coefficients)


# ---------------------------------------------------------------------------------------------
# Frames and the ITD estimator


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
    return cross / np.maximum(np.abs(cross), _TINY)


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
    return np.clip(num / np.maximum(energy, _TINY), 0.0, 1.0)


# ---------------------------------------------------------------------------------------------
# Pseudo-likelihoods


def gcc_scores(spectra: np.ndarray, model: CueModel) -> np.ndarray:
    """GCC-PHAT correlation read at the calibrated lags, summed over frames.

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
        From `frame_spectra`.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_grid,)
        ``Σ_frames r(ITD(θ_i))``; each frame contributes at most 1.
    """
    return (phat_cross_spectra(spectra).sum(axis=0) @ model.gcc_kernel).real


def hrtf_statistics(spectra: np.ndarray) -> np.ndarray:
    """Per-frame statistics of the HRTF criterion: the normalised binaural spectral matrix.

    For ``Y = [Y_L, Y_R]`` and ``P = |Y_L|² + |Y_R|²``: ``|Y_L|²/P``, ``|Y_R|²/P`` and
    ``Y_L conj(Y_R) / P``. The share of ``Y`` along a unit vector ``u = [H_L, H_R] / √D`` is
    ``|u^H Y|² / P = (|H_L|²|Y_L|² + |H_R|²|Y_R|² + 2 Re(conj(H_L) H_R Y_L conj(Y_R))) / (D P)``,
    linear in these statistics, so a window's score only needs their sums over frames.

    Parameters
    ----------
    spectra : ndarray, shape (..., 2, n_bins), complex

    Returns
    -------
    ndarray, shape (..., 3, n_bins), complex
        ``|Y_L|²/P``, ``|Y_R|²/P`` (real-valued) and ``Y_L conj(Y_R)/P``.
    """
    left, right = spectra[..., 0, :], spectra[..., 1, :]
    power = np.abs(left) ** 2 + np.abs(right) ** 2
    inv = 1.0 / np.maximum(power, _TINY)
    stats = [np.abs(left) ** 2 * inv, np.abs(right) ** 2 * inv, left * np.conj(right) * inv]
    return np.stack(stats, axis=-2)


def _hrtf_score_from_statistics(stats: np.ndarray, model: CueModel) -> np.ndarray:
    """``Σ_frames mean_bins share(θ)`` from summed statistics: (..., 3, n_bins) → (..., n_grid)."""
    n_bins = stats.shape[-1]
    score = stats[..., 0, :].real @ model.hrtf_left_share.T
    score += stats[..., 1, :].real @ model.hrtf_right_share.T
    score += 2 * (stats[..., 2, :] @ model.hrtf_cross.T).real
    return score / n_bins


def hrtf_scores(spectra: np.ndarray, model: CueModel) -> np.ndarray:
    """Share of the binaural spectrum along the interaural transfer vector, summed over frames.

    Portello, Danès & Argentieri (IROS 2013): per bin and frame,
    ``|v^H Y|² / (|v|² |Y|²)`` with ``v(θ) = [1, H_R(f, θ) / H_L(f, θ)]``, in [0, 1]; averaged
    over the band's bins, summed over frames.

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
        From `frame_spectra`.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_grid,)
        Each frame contributes at most 1.
    """
    return _hrtf_score_from_statistics(hrtf_statistics(spectra).sum(axis=0), model)


def likelihood_from_log(log_likelihood: np.ndarray) -> np.ndarray:
    """Normalise log pseudo-likelihoods into probabilities over the grid.

    Parameters
    ----------
    log_likelihood : ndarray, shape (..., n_grid)

    Returns
    -------
    ndarray, shape (..., n_grid)
        Non-negative, each row summing to 1.
    """
    p = np.exp(log_likelihood - np.max(log_likelihood, axis=-1, keepdims=True))
    return p / p.sum(axis=-1, keepdims=True)


def temper_to_resolution(
    log_likelihood: np.ndarray, grid_step: float, min_sigma: float
) -> np.ndarray:
    """Flatten a log-likelihood just enough that no mode is narrower than ``min_sigma``.

    A mode narrower than the grid step cannot be represented on the grid (nor summarised by a
    Gaussian read on it), so when the sharpest mode within `TEMPER_DEPTH` nats of the maximum
    has a curvature ``c > 1 / min_sigma²`` (discrete second difference at its peak), the whole
    log-likelihood is multiplied by ``1 / (c min_sigma²)``. Wider likelihoods are unchanged.

    Parameters
    ----------
    log_likelihood : ndarray, shape (..., n_grid)
        On a uniform circular grid.
    grid_step : float, rad
    min_sigma : float, rad

    Returns
    -------
    ndarray, shape (..., n_grid)
    """
    log_likelihood = np.asarray(log_likelihood, dtype=float)
    up = np.roll(log_likelihood, -1, axis=-1)
    down = np.roll(log_likelihood, 1, axis=-1)
    curvature = -(up - 2 * log_likelihood + down) / grid_step**2
    top = np.max(log_likelihood, axis=-1, keepdims=True)
    peaks = (log_likelihood > down) & (log_likelihood >= up)
    peaks &= log_likelihood >= top - TEMPER_DEPTH
    sharpest = np.max(np.where(peaks, curvature, 0.0), axis=-1, keepdims=True)
    factor = 1.0 / np.maximum(sharpest * min_sigma**2, 1.0)
    return log_likelihood * factor


def _likelihood(score: np.ndarray, sharpness: float, model: CueModel) -> np.ndarray:
    """``exp(κ S)`` tempered to the model's resolution, normalised; shape (..., n_grid)."""
    step = 2 * np.pi / len(model.grid)
    return likelihood_from_log(temper_to_resolution(sharpness * score, step, model.min_sigma_rad))


def _mix_itd_only(hrtf_p: np.ndarray, gcc_p: np.ndarray, model: CueModel) -> np.ndarray:
    """``(1 - ε) p_hrtf + ε p_gcc``: the HRTF likelihood keeping the cone of confusion."""
    return (1 - model.itd_only_weight) * hrtf_p + model.itd_only_weight * gcc_p


def gcc_likelihood(ears: np.ndarray, model: CueModel) -> np.ndarray:
    """Azimuth pseudo-likelihood of a window from the GCC-PHAT correlation at ``ITD(θ)``.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        One window of ear signals (left first), at ``model.fs``; at least one frame long.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_grid,)
        ``p(y | θ_i) ∝ exp(κ Σ_frames r(ITD(θ_i)))`` on ``model.grid`` (tempered by
        `temper_to_resolution`), normalised to sum 1.
    """
    spectra = frame_spectra(ears, model)
    _require_frames(spectra)
    return _likelihood(gcc_scores(spectra, model), model.gcc_sharpness, model)


def hrtf_likelihood(ears: np.ndarray, model: CueModel) -> np.ndarray:
    """Azimuth pseudo-likelihood of a window from the HRTF criterion of Portello et al. (2013).

    ``p = (1 - ε) p_share + ε p_gcc``, ``p_share ∝ exp(κ Σ_frames share(θ))`` (tempered by
    `temper_to_resolution`) and ``p_gcc`` the `gcc_likelihood`, ``ε = model.itd_only_weight``.
    With the very HRIRs it was calibrated on, the share criterion tells front from back by
    spectral detail alone and would all but erase the mirror mode; that detail is the part of
    an HRTF least likely to hold for the head actually listening, so the ITD-only likelihood
    (whose front and back modes are equally high) keeps the front/back ambiguity alive with
    probability ε, for the filter and head motion to resolve.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        One window of ear signals (left first), at ``model.fs``; at least one frame long.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_grid,)
        On ``model.grid``, normalised to sum 1.
    """
    spectra = frame_spectra(ears, model)
    _require_frames(spectra)
    share = _likelihood(hrtf_scores(spectra, model), model.hrtf_sharpness, model)
    gcc = _likelihood(gcc_scores(spectra, model), model.gcc_sharpness, model)
    return _mix_itd_only(share, gcc, model)


def _require_frames(spectra: np.ndarray) -> None:
    if len(spectra) == 0:
        raise ValueError("the window is shorter than one frame")


def _centred_window_sums(per_frame: np.ndarray, half_width: int) -> np.ndarray:
    """Sums over frames ``f - half_width … f + half_width`` (truncated at the ends), axis 0."""
    n = len(per_frame)
    csum = np.concatenate([np.zeros_like(per_frame[:1]), np.cumsum(per_frame, axis=0)])
    f = np.arange(n)
    hi = np.minimum(f + half_width + 1, n)
    lo = np.maximum(f - half_width, 0)
    return csum[hi] - csum[lo]


def window_frames(model: CueModel, window_s: float) -> int:
    """Frames per window of the likelihood tracks: 2h + 1, h = round(window_s / frame_s) // 2.

    Parameters
    ----------
    model : CueModel
    window_s : float, s

    Returns
    -------
    int
        Odd, at least 1.
    """
    return 2 * (max(int(round(window_s / model.frame_s)), 1) // 2) + 1


def _track_gcc_scores(spectra: np.ndarray, model: CueModel, window_s: float) -> np.ndarray:
    per_frame = phat_cross_spectra(spectra)
    summed = _centred_window_sums(per_frame, window_frames(model, window_s) // 2)
    return (summed @ model.gcc_kernel).real


def gcc_likelihood_track(ears: np.ndarray, model: CueModel, window_s: float) -> np.ndarray:
    """`gcc_likelihood` of the window centred on every frame.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        Left ear first, at ``model.fs``.
    model : CueModel
    window_s : float, s
        Each window holds the `window_frames` frames centred on its frame, truncated at the
        ends of the signal.

    Returns
    -------
    ndarray, shape (n_frames, n_grid)
        Each row normalised to sum 1; frame centres at `frame_times`.
    """
    spectra = frame_spectra(ears, model)
    return _likelihood(_track_gcc_scores(spectra, model, window_s), model.gcc_sharpness, model)


def hrtf_likelihood_track(ears: np.ndarray, model: CueModel, window_s: float) -> np.ndarray:
    """`hrtf_likelihood` of the window centred on every frame.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        Left ear first, at ``model.fs``.
    model : CueModel
    window_s : float, s
        As in `gcc_likelihood_track`.

    Returns
    -------
    ndarray, shape (n_frames, n_grid)
        Each row normalised to sum 1; frame centres at `frame_times`.
    """
    spectra = frame_spectra(ears, model)
    stats = _centred_window_sums(hrtf_statistics(spectra), window_frames(model, window_s) // 2)
    share = _likelihood(_hrtf_score_from_statistics(stats, model), model.hrtf_sharpness, model)
    gcc = _likelihood(_track_gcc_scores(spectra, model, window_s), model.gcc_sharpness, model)
    return _mix_itd_only(share, gcc, model)


# ---------------------------------------------------------------------------------------------
# Gaussian-mixture summary


def mixture_summary(
    grid: np.ndarray,
    likelihood: np.ndarray,
    min_weight: float = MIN_MODE_WEIGHT,
    tolerance: float = MIXTURE_TOLERANCE,
    max_components: int = MAX_COMPONENTS,
) -> AzimuthMixture:
    """Summarise a pseudo-likelihood on the circle as a Gaussian mixture, one component per mode.

    1. **Modes.** The circular grid is split into the basins of attraction of the local maxima
       (boundaries at the lowest point between two neighbouring maxima); a basin whose mass is
       below ``min_weight`` is merged into the neighbour it shares the higher boundary with.
       Each basin gives a component: weight = its mass, mean and variance = its moments
       measured from its peak (so the wrap at ±π does not matter), then refined by weighted EM
       on the grid (far, light tails of a basin would otherwise inflate its variance).
    2. **Fit.** The likelihood is read as samples of a density, so the mixture's density times
       the grid step should match it. While their total variation exceeds ``tolerance`` (a
       mode that is not Gaussian: the flat-topped, skewed lump where the front and back modes
       merge near ±90°), the component with the largest share of the misfit is split in two
       (means ``μ ± σ/√2``, variances ``σ²/2``: the same first two moments) and the mixture is
       refitted by weighted EM on the grid, up to ``max_components``.

    Variances are at least ``(Δ/2)²`` for a grid step Δ.

    Parameters
    ----------
    grid : ndarray, shape (n,), rad
        Uniform circular grid, ascending (e.g. `azimuth_grid`).
    likelihood : ndarray, shape (n,)
        Non-negative, not all zero (any normalisation).
    min_weight : float
        Smallest mass of a mode.
    tolerance : float
        Total variation at which the fit stops splitting components.
    max_components : int
        Most components of the result (at least the number of modes found).

    Returns
    -------
    AzimuthMixture
        Components sorted by decreasing weight; weights sum to 1.
    """
    grid = np.asarray(grid, dtype=float)
    p = np.asarray(likelihood, dtype=float)
    if p.shape != grid.shape or np.any(p < 0) or not np.any(p > 0):
        raise ValueError("the likelihood must be non-negative, not all zero, one value per angle")
    p = p / p.sum()
    step = 2 * np.pi / len(p)
    if np.all(p == p[0]):  # constant likelihood: one component, the uniform's moments
        return AzimuthMixture(np.array([0.0]), np.array([np.pi**2 / 3]), np.array([1.0]))
    means, variances, weights = _basin_components(grid, p, min_weight)
    # the basins' moments are inflated by far, light tails: EM first, split only if still poor
    means, variances, weights = _em_on_grid(grid, p, means, variances, weights, step)
    for _ in range(max(max_components - len(means), 0)):
        misfit = np.abs(_sampled_components(grid, means, variances, weights).sum(axis=1) - p)
        if 0.5 * misfit.sum() <= tolerance:
            break
        owner = np.argmax(_sampled_components(grid, means, variances, weights), axis=1)
        j = int(np.argmax(np.bincount(owner, weights=misfit, minlength=len(means))))
        half = np.sqrt(variances[j] / 2)
        means = np.concatenate([means, [wrap_angle(means[j] + half)]])
        means[j] = wrap_angle(means[j] - half)
        variances = np.concatenate([variances, [variances[j] / 2]])
        variances[j] /= 2
        weights = np.concatenate([weights, [weights[j] / 2]])
        weights[j] /= 2
        means, variances, weights = _em_on_grid(grid, p, means, variances, weights, step)
    keep = weights >= min_weight * 1e-3
    order = np.argsort(weights[keep])[::-1]
    weights = weights[keep][order]
    return AzimuthMixture(
        means=wrap_angle(means[keep][order]).reshape(-1),
        variances=variances[keep][order],
        weights=weights / weights.sum(),
    )


def _sampled_components(grid, means, variances, weights) -> np.ndarray:
    """``w_j N(θ_i; μ_j, σ_j²) Δ`` (nearest image), shape (n_grid, m)."""
    step = 2 * np.pi / len(grid)
    d = wrap_angle(grid[:, None] - means[None, :]).reshape(len(grid), -1)
    return weights * np.exp(-0.5 * d**2 / variances) / np.sqrt(2 * np.pi * variances) * step


def _em_on_grid(grid, p, means, variances, weights, step, iterations: int = EM_ITERATIONS):
    """Weighted EM of a circular Gaussian mixture to grid probabilities ``p`` (nearest image)."""
    floor = (step / 2) ** 2
    for _ in range(iterations):
        g = _sampled_components(grid, means, variances, weights)
        resp = g / np.maximum(g.sum(axis=1, keepdims=True), _TINY) * p[:, None]
        mass = np.maximum(resp.sum(axis=0), _TINY)
        d = wrap_angle(grid[:, None] - means[None, :]).reshape(len(grid), -1)
        shift = (resp * d).sum(axis=0) / mass
        means = wrap_angle(means + shift).reshape(-1)
        new_variances = np.maximum((resp * (d - shift) ** 2).sum(axis=0) / mass, floor)
        new_weights = mass / mass.sum()
        converged = (
            np.max(np.abs(shift)) < EM_TOLERANCE_RAD
            and np.max(np.abs(new_weights - weights)) < EM_TOLERANCE_WEIGHT
            and np.max(np.abs(np.sqrt(new_variances) - np.sqrt(variances))) < EM_TOLERANCE_RAD
        )
        variances, weights = new_variances, new_weights
        if converged:
            break
    return means, variances, weights


def _basin_components(grid: np.ndarray, p: np.ndarray, min_weight: float):
    """One moment-matched component per basin of attraction of the maxima of ``p`` (sum 1)."""
    n = len(p)
    step = 2 * np.pi / n
    # roll so the global minimum comes first: no basin then crosses the ends of the array
    shift = int(np.argmin(p))
    q = np.roll(p, -shift)
    is_peak = (q > np.roll(q, 1)) & (q >= np.roll(q, -1))
    peaks = list(np.flatnonzero(is_peak))
    if not peaks:  # constant likelihood: one component, the uniform distribution's moments
        return np.array([0.0]), np.array([np.pi**2 / 3]), np.array([1.0])
    # basin j spans [starts[j], starts[j + 1]); boundaries at the minima between peaks
    pairs = zip(peaks[:-1], peaks[1:], strict=True)
    starts = [0] + [a + 1 + int(np.argmin(q[a + 1 : b])) for a, b in pairs]
    csum = np.concatenate([[0.0], np.cumsum(q)])

    def mass(j):
        end = starts[j + 1] if j + 1 < len(starts) else n
        return csum[end] - csum[starts[j]]

    while len(peaks) > 1:
        masses = [mass(j) for j in range(len(peaks))]
        j = int(np.argmin(masses))
        if masses[j] >= min_weight:
            break
        # saddle heights on either side (the ends of the array are the global minimum)
        left = q[starts[j] - 1] if j > 0 else -1.0
        right = q[starts[j + 1]] if j + 1 < len(starts) else -1.0
        other = j - 1 if left >= right else j + 1
        keep = other if q[peaks[other]] >= q[peaks[j]] else j
        lo, hi = min(j, other), max(j, other)
        peaks[lo] = peaks[keep]
        del peaks[hi]
        del starts[hi]

    means, variances, weights = [], [], []
    idx = np.arange(n)
    for j, peak in enumerate(peaks):
        end = starts[j + 1] if j + 1 < len(starts) else n
        w = q[starts[j] : end]
        d = (idx[starts[j] : end] - peak) * step
        weight = w.sum()
        if weight <= 0:
            continue
        mean_d = np.dot(w, d) / weight
        means.append(wrap_angle(grid[(peak + shift) % n] + mean_d))
        variances.append(max(np.dot(w, (d - mean_d) ** 2) / weight, (step / 2) ** 2))
        weights.append(weight)
    return np.asarray(means), np.asarray(variances), np.asarray(weights) / np.sum(weights)


def front_back_peaks(grid: np.ndarray, likelihood: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The best azimuth of each likelihood and its front/back counterpart.

    ``best`` is the global maximum; ``mirror`` the highest local maximum on the other side of
    the interaural axis (``cos θ`` of the other sign; θ = ±90° counts as front), which for a
    real head sits near, not exactly at, ``π - best``. Both are refined by a parabola through
    the log-likelihood at the grid point and its neighbours.

    Parameters
    ----------
    grid : ndarray, shape (n_grid,), rad
        Uniform circular grid.
    likelihood : ndarray, shape (..., n_grid)
        Non-negative.

    Returns
    -------
    best, mirror : ndarray, shape (...), rad
        In (-π, π]; ``mirror`` is NaN where the other side holds no local maximum.
    """
    p = np.asarray(likelihood, dtype=float)
    step = 2 * np.pi / len(grid)
    log_p = np.log(np.maximum(p, _TINY))
    up, down = np.roll(log_p, -1, axis=-1), np.roll(log_p, 1, axis=-1)
    peaks = (log_p > down) & (log_p >= up)
    best = np.argmax(log_p, axis=-1)
    front = np.cos(grid) >= -1e-12
    other = front[None, :] != front[best][..., None] if p.ndim > 1 else front != front[best]
    candidates = np.where(peaks & other, log_p, -np.inf)
    mirror = np.argmax(candidates, axis=-1)
    has_mirror = np.isfinite(np.take_along_axis(candidates, mirror[..., None], axis=-1)[..., 0])

    def refine(i):
        ii = i[..., None]
        a = np.take_along_axis(down, ii, axis=-1)[..., 0]
        b = np.take_along_axis(log_p, ii, axis=-1)[..., 0]
        c = np.take_along_axis(up, ii, axis=-1)[..., 0]
        second = a - 2 * b + c
        offset = np.where(second < 0, 0.5 * (a - c) / np.where(second < 0, second, -1.0), 0.0)
        return wrap_angle(grid[i] + np.clip(offset, -0.5, 0.5) * step)

    return refine(best), np.where(has_mirror, refine(mirror), np.nan)


# ---------------------------------------------------------------------------------------------
# Calibration


def _itd_spline(azimuths: np.ndarray, itd_s: np.ndarray) -> CubicSpline:
    """Periodic cubic spline through the measured ITDs, on ``[azimuths[0], azimuths[0] + 2π]``."""
    x = np.concatenate([azimuths, [azimuths[0] + 2 * np.pi]])
    y = np.concatenate([itd_s, [itd_s[0]]])
    return CubicSpline(x, y, bc_type="periodic")


def hrtf_at_frequencies(hrir_set: HrirSet, theta, freqs_hz: np.ndarray) -> np.ndarray:
    """HRTFs at any azimuths and frequencies, interpolated as `binsim_loop.hrir` does.

    Each measured response's DTFT is evaluated at ``freqs_hz``, its onset delay removed, the
    aligned spectra and the onsets interpolated linearly in θ between the neighbouring
    measurements, and the delay put back (the renderer's interpolation, at any frequency).

    Parameters
    ----------
    hrir_set : HrirSet
    theta : ndarray, shape (m,), rad
    freqs_hz : ndarray, shape (n_f,), Hz

    Returns
    -------
    ndarray, shape (m, 2, n_f), complex
    """
    n = np.arange(hrir_set.n_taps)
    omega = 2 * np.pi * np.asarray(freqs_hz, dtype=float) / hrir_set.fs  # rad / sample
    spectra = hrir_set.hrirs @ np.exp(-1j * np.outer(n, omega))  # (n_dir, 2, n_f)
    onsets = onset_delays(hrir_set.hrirs)  # (n_dir, 2), samples
    aligned = spectra * np.exp(1j * onsets[..., None] * omega)
    lower, upper, w = interpolation_weights(hrir_set.azimuths, theta)
    w = w[:, None]
    onset = (1 - w) * onsets[lower] + w * onsets[upper]
    mixed = (1 - w[..., None]) * aligned[lower] + w[..., None] * aligned[upper]
    return mixed * np.exp(-1j * onset[..., None] * omega)


def _analysis_layout(fs: float, frame_s: float, center_hz: float, bandwidth_hz: float, max_lag_s):
    """Frame length, FFT length, band bins and their frequencies."""
    frame_len = int(round(frame_s * fs))
    max_lag = int(np.ceil(max_lag_s * fs))
    if frame_len < 4 * max_lag:
        raise ValueError(
            f"frames of {frame_s * 1e3:g} ms are too short for lags up to {max_lag_s * 1e3:g} ms"
        )
    low, high = center_hz - bandwidth_hz / 2, center_hz + bandwidth_hz / 2
    if not (0 < low < high < fs / 2):
        raise ValueError(f"band {low:g}-{high:g} Hz does not fit in 0-{fs / 2:g} Hz")
    n_fft = sfft.next_fast_len(frame_len + max_lag)
    freqs = np.fft.rfftfreq(n_fft, 1 / fs)
    bins = np.flatnonzero((freqs >= low) & (freqs <= high))
    if len(bins) < 3:
        raise ValueError(f"the band {low:g}-{high:g} Hz holds fewer than 3 bins of {n_fft}")
    return frame_len, n_fft, bins, freqs[bins]


def calibrate(
    hrir_set: HrirSet,
    center_hz: float = 1000.0,
    bandwidth_hz: float = 1000.0,
    frame_s: float = 0.02,
    max_lag_s: float = MAX_LAG_S,
    grid_step_deg: float = 1.0,
    sound_speed: float = DEFAULT_SOUND_SPEED,
    sharpness_snr_db: float | None = SHARPNESS_SNR_DB,
    sharpness_window_s: float = SHARPNESS_WINDOW_S,
    sharpness_trials: int = SHARPNESS_TRIALS,
    seed: int = 0,
    itd_only_weight: float = ITD_ONLY_WEIGHT,
) -> CueModel:
    """Build the cue model of an HRIR set and a source band: calibrated ITD(θ), h̄ fits, sharpness.

    Parameters
    ----------
    hrir_set : HrirSet
        At the sample rate of the ear signals to analyse.
    center_hz, bandwidth_hz : float, Hz
        The source band (the paper: 1 kHz and 1 kHz).
    frame_s : float, s
        Frame length.
    max_lag_s : float, s
        Largest |ITD| searched.
    grid_step_deg : float, deg
        Step of the likelihood grid.
    sound_speed : float, m/s
        For the Woodworth fit.
    sharpness_snr_db : float or None, dB
        SNR of the Monte Carlo sharpness calibration (`calibrate_sharpness`); ``None`` leaves
        both sharpnesses at 1.
    sharpness_window_s : float, s
        Window length of the Monte Carlo calibration.
    sharpness_trials : int
        Simulated windows of the Monte Carlo calibration.
    seed : int
        Seed of the Monte Carlo calibration.
    itd_only_weight : float
        ε of `hrtf_likelihood`, in [0, 1].

    Returns
    -------
    CueModel
        Its narrowest likelihood mode (``min_sigma_rad``) is one grid step.
    """
    if not 0.0 <= itd_only_weight <= 1.0:
        raise ValueError(f"itd_only_weight = {itd_only_weight:g} is not in [0, 1]")
    fs = float(hrir_set.fs)
    frame_len, n_fft, bins, freqs = _analysis_layout(
        fs, frame_s, center_hz, bandwidth_hz, max_lag_s
    )
    n_bins = len(bins)
    step = COARSE_LAG_FRACTION / freqs[-1]
    n_half = int(np.ceil(max_lag_s / step))
    coarse_lags = np.linspace(-n_half * step, n_half * step, 2 * n_half + 1)
    coarse_kernel = np.exp(2j * np.pi * np.outer(freqs, coarse_lags)) / n_bins

    grid = azimuth_grid(grid_step_deg)
    base = CueModel(
        fs=fs,
        frame_len=frame_len,
        n_fft=n_fft,
        window=ssig.get_window("hann", frame_len),
        bins=bins,
        freqs_hz=freqs,
        center_hz=float(center_hz),
        bandwidth_hz=float(bandwidth_hz),
        max_lag_s=float(max_lag_s),
        coarse_lags_s=coarse_lags,
        coarse_kernel=coarse_kernel,
        measured_azimuths=hrir_set.azimuths,
        measured_itd_s=np.zeros(len(hrir_set.azimuths)),
        grid=grid,
        grid_itd_s=np.zeros(len(grid)),
        gcc_kernel=np.zeros((n_bins, len(grid)), dtype=complex),
        hrtf_left_share=np.zeros((len(grid), n_bins)),
        hrtf_right_share=np.zeros((len(grid), n_bins)),
        hrtf_cross=np.zeros((len(grid), n_bins), dtype=complex),
        sine_coefficients=np.zeros(3),
        sine_rms_s=np.nan,
        woodworth_radius_m=np.nan,
        woodworth_rms_s=np.nan,
        sound_speed=float(sound_speed),
        min_sigma_rad=float(np.deg2rad(grid_step_deg)),
        itd_only_weight=float(itd_only_weight),
    )
    # the same estimator on the expected cross-spectrum of each measured pair
    measured = hrtf_at_frequencies(hrir_set, hrir_set.azimuths, freqs)
    cross = measured[:, 0] * np.conj(measured[:, 1])
    measured_itd, _ = itd_from_cross_spectra(cross / np.maximum(np.abs(cross), _TINY), base)
    grid_itd = _itd_spline(hrir_set.azimuths, measured_itd)(
        np.mod(grid - hrir_set.azimuths[0], 2 * np.pi) + hrir_set.azimuths[0]
    )
    sine = fit_sine_series(hrir_set.azimuths, measured_itd)
    sine_residual = sine_series_itd(hrir_set.azimuths, sine) - measured_itd
    sine_rms = float(np.sqrt(np.mean(sine_residual**2)))
    radius, woodworth_rms = fit_woodworth_radius(hrir_set.azimuths, measured_itd, sound_speed)

    h = hrtf_at_frequencies(hrir_set, grid, freqs)
    power = np.maximum(np.abs(h[:, 0]) ** 2 + np.abs(h[:, 1]) ** 2, _TINY)
    model = replace(
        base,
        measured_itd_s=measured_itd,
        grid_itd_s=grid_itd,
        gcc_kernel=np.exp(2j * np.pi * np.outer(freqs, grid_itd)) / n_bins,
        hrtf_left_share=np.abs(h[:, 0]) ** 2 / power,
        hrtf_right_share=np.abs(h[:, 1]) ** 2 / power,
        hrtf_cross=np.conj(h[:, 0]) * h[:, 1] / power,
        sine_coefficients=np.asarray(sine, dtype=float),
        sine_rms_s=sine_rms,
        woodworth_radius_m=float(radius),
        woodworth_rms_s=float(woodworth_rms),
    )
    if sharpness_snr_db is None:
        return model
    gcc_k, hrtf_k = calibrate_sharpness(
        model,
        hrir_set,
        snr_db=sharpness_snr_db,
        window_s=sharpness_window_s,
        n_trials=sharpness_trials,
        rng=np.random.default_rng(seed),
    )
    return replace(model, gcc_sharpness=gcc_k, hrtf_sharpness=hrtf_k)


def simulate_window(
    hrir_set: HrirSet,
    theta: float,
    n_samples: int,
    snr_db: float | None,
    rng: np.random.Generator,
    center_hz: float = 1000.0,
    bandwidth_hz: float = 1000.0,
) -> np.ndarray:
    """Ear signals of band-passed noise from a static direction, with sensor noise.

    The source signal is convolved with the HRIR pair interpolated at θ (`interpolate_hrir`);
    the noise power per ear is the mean clean power of the two ears over ``10^(snr/10)``.

    Parameters
    ----------
    hrir_set : HrirSet
    theta : float, rad
    n_samples : int
    snr_db : float or None, dB
        ``None`` for no sensor noise.
    rng : numpy.random.Generator
    center_hz, bandwidth_hz : float, Hz

    Returns
    -------
    ndarray, shape (2, n_samples)
    """
    pair = interpolate_hrir(hrir_set, theta)
    n_ir = pair.shape[-1]
    source = bandpass_noise(n_samples + n_ir, hrir_set.fs, rng, center_hz, bandwidth_hz)
    ears = ssig.fftconvolve(source[None, :], pair, axes=-1)[:, n_ir : n_ir + n_samples]
    if snr_db is None:
        return ears
    noise_rms = np.sqrt(np.mean(ears**2)) * 10 ** (-snr_db / 20)
    return ears + noise_rms * rng.standard_normal(ears.shape)


def _peak_error_and_curvature(score: np.ndarray, theta: float, grid: np.ndarray):
    """Error and curvature of the local maximum of a smooth score nearest to θ.

    The peak is refined by a parabola through the grid point and its neighbours.

    Returns
    -------
    error : float, rad
        Refined peak position minus θ (wrapped).
    curvature : float, 1/rad²
        ``-score''`` at the peak (≥ 0).
    """
    step = 2 * np.pi / len(grid)
    up, down = np.roll(score, -1), np.roll(score, 1)
    peaks = np.flatnonzero((score > down) & (score >= up))
    i = peaks[int(np.argmin(np.abs(wrap_angle(grid[peaks] - theta))))]
    second = up[i] - 2 * score[i] + down[i]
    offset = 0.5 * (down[i] - up[i]) / second if second < 0 else 0.0
    return float(wrap_angle(grid[i] + offset * step - theta)), float(max(-second, 0.0) / step**2)


def calibrate_sharpness(
    model: CueModel,
    hrir_set: HrirSet,
    snr_db: float = SHARPNESS_SNR_DB,
    window_s: float = SHARPNESS_WINDOW_S,
    n_trials: int = SHARPNESS_TRIALS,
    rng: np.random.Generator | None = None,
    simulate=None,
) -> tuple[float, float]:
    """Monte Carlo sharpness κ of both pseudo-likelihoods.

    ``n_trials`` windows of band-passed noise at azimuths drawn uniformly on the circle are
    simulated (`simulate_window`, or ``simulate``: a room, say). In each, the mode of the score ``S`` nearest the truth gives
    the actual error ``e`` (its peak, refined by a parabola) and the curvature ``c = -S''`` there;
    the likelihood ``exp(κ S)`` has the local (Laplace) variance ``1 / (κ c)``. κ is set so that
    the median of the normalised squared error ``e² κ c`` is the median of χ²₁ (0.455): the
    likelihood's spread then matches the spread of the actual errors, robustly to the occasional
    wrong mode, and independently of the grid step. Since scores are sums over frames, κ is per
    frame and carries over to other window lengths.

    Parameters
    ----------
    model : CueModel
        Calibrated apart from the sharpness.
    hrir_set : HrirSet
        The set ``model`` was calibrated on.
    snr_db : float, dB
        Sensor noise of the simulated windows (`simulate_window`).
    window_s : float, s
    n_trials : int
    rng : numpy.random.Generator, optional
        Default: seed 0.
    simulate : callable, optional
        ``simulate(theta, n_samples, snr_db, rng) -> ears (2, n_samples)``: the listening
        conditions to calibrate for; default the anechoic `simulate_window` of ``hrir_set``.

    Returns
    -------
    gcc_sharpness, hrtf_sharpness : float
        Per frame.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    if simulate is None:

        def simulate(theta, n, snr, gen):
            return simulate_window(
                hrir_set, theta, n, snr, gen, model.center_hz, model.bandwidth_hz
            )

    n_samples = max(int(round(window_s * model.fs)), model.frame_len)
    truth = rng.uniform(-np.pi, np.pi, n_trials)
    products = np.empty((2, n_trials))
    for i, theta in enumerate(truth):
        ears = simulate(theta, n_samples, snr_db, rng)
        spectra = frame_spectra(ears, model)
        for e, score in enumerate((gcc_scores(spectra, model), hrtf_scores(spectra, model))):
            error, curvature = _peak_error_and_curvature(score, theta, model.grid)
            products[e, i] = error**2 * curvature
    median = np.maximum(np.median(products, axis=1), _TINY)
    gcc_k, hrtf_k = CHI2_1_MEDIAN / median
    return float(gcc_k), float(hrtf_k)
