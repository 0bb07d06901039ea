"""Calibration of the cue extractors on an HRIR set and a source band: `calibrate`.

`calibrate` fills the `CueModel` of `binsim_loop.cues.model`.

The ITD of each measured direction of the HRIR set is measured with the estimator of
`binsim_loop.cues.itd` on the expected cross-spectrum of the band-limited HRIRs,
``H_L conj(H_R)`` on the analysis bins, and interpolated by a periodic cubic spline into a
continuous ``ITD(θ)``. The paper's measurement model h̄ of eq. (2) is fitted to those ITDs:
Woodworth-Schlosberg with a fitted head radius and the odd-harmonic sine series
``Σ b_m sin(mθ)``, m = 1, 3, 5 (`binsim_loop.cues.itd_model`).

The HRTFs on the analysis bins are the renderer's: onset-aligned spectra interpolated in θ
(`binsim_loop.audio.hrir.aligned_spectra`, `spectra_at`), on an FFT grid that holds the bins.
The sharpness κ of each pseudo-likelihood is calibrated by Monte Carlo
(`calibrate_sharpness`): windows rendered by `binsim_loop.audio.render.Renderer` (a still head)
at random azimuths, κ chosen so that the local (Laplace) spread of the likelihood at the mode
nearest the truth matches the actual errors (median normalised squared error = median of χ²₁).

A set whose cues do not change with azimuth in the band (the same response everywhere, say)
cannot localize anything: `calibrate` refuses it with a `binsim_loop.errors.HrirFileError`
naming the set and the band.

Typical use, once per run and then once per window::

    model = calibrate(hrir_set, center_hz=1000, bandwidth_hz=1000, frame_s=0.02)
    p = hrtf_likelihood(ears[:, -n_window:], model)     # (360,), sums to 1
    mixture = mixture_summary(model.grid, p)            # for the Gaussian-mixture filter
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import scipy.signal as ssig

from binsim_loop.audio.hrir import HrirSet, aligned_spectra, spectra_at
from binsim_loop.audio.render import (
    DELAY_MARGIN,
    PoseTrack,
    Renderer,
    VirtualSource,
    add_sensor_noise,
)
from binsim_loop.audio.signals import bandpass_noise, noise_rms_for_snr
from binsim_loop.constants import DEFAULT_SOUND_SPEED, TINY
from binsim_loop.cues.itd import (
    COARSE_LAG_FRACTION,
    MAX_LAG_S,
    frame_spectra,
    itd_from_cross_spectra,
)
from binsim_loop.cues.itd_model import (
    fit_sine_series,
    fit_woodworth_radius,
    sine_series_itd,
)
from binsim_loop.cues.likelihood import gcc_scores, hrtf_scores
from binsim_loop.cues.mixture import azimuth_grid
from binsim_loop.cues.model import (
    ITD_ONLY_WEIGHT,
    MIN_SIGMA_EXACT_DEG,
    CueModel,
    analysis_layout,
    itd_spline,
)
from binsim_loop.cues.presence import FALSE_ALARM_RATE, noise_energy_quantile
from binsim_loop.errors import HrirFileError
from binsim_loop.geometry import wrap_angle

__all__ = [
    "CueModel",
    "analysis_layout",
    "calibrate",
    "calibrate_sharpness",
    "hrtf_on_bins",
    "simulate_window",
]

#: Median of a χ² variable with one degree of freedom: the target of the sharpness calibration.
CHI2_1_MEDIAN = 0.454936423119572
#: Default SNR of the Monte Carlo sharpness calibration, dB (the judged static condition).
SHARPNESS_SNR_DB = 20.0
#: Default window of the Monte Carlo sharpness calibration, s.
SHARPNESS_WINDOW_S = 0.25
#: Simulated windows of the Monte Carlo sharpness calibration.
SHARPNESS_TRIALS = 64
#: Narrowest azimuth mode of a pseudo-likelihood when the listener's model is of another head
#: than the one that hears (`MIN_SIGMA_EXACT_DEG` is the exact case), deg: how far a listener
#: may trust the model of its own head, since a floor as narrow as the grid lets a biased model
#: lock the filter onto biased bearings (README, "HRIRs").
MIN_SIGMA_MODEL_DEG = 2.0
#: A set whose ITD varies less than this over all azimuths (in the band) has no ITD cue, s.
FLAT_ITD_S = 2e-6
#: ... and whose normalised interaural transfer vector varies less than this, no spectral cue.
FLAT_SPECTRUM = 1e-3


def hrtf_on_bins(hrir_set: HrirSet, theta, n_fft: int, bins: np.ndarray) -> np.ndarray:
    """HRTFs at any azimuths on rfft bins, interpolated exactly as the renderer interpolates.

    The bins ``k`` of an ``n_fft``-point grid at the set's rate are bins ``m·k`` of an FFT grid
    ``m`` times longer and at least as long as the responses, on which
    `binsim_loop.audio.hrir.aligned_spectra` aligns the measured spectra and
    `binsim_loop.audio.hrir.spectra_at` interpolates them. At a measured direction this is the
    DTFT of the measured response.

    Parameters
    ----------
    hrir_set : HrirSet
    theta : ndarray, shape (m,), rad
    n_fft : int
        FFT length of the analysis grid.
    bins : ndarray of int, shape (n_bins,)
        rfft bins of that grid (frequencies ``bins · fs / n_fft``).

    Returns
    -------
    ndarray, shape (m, 2, n_bins), complex
    """
    factor = -(-hrir_set.n_taps // n_fft)
    aligned = aligned_spectra(hrir_set, factor * n_fft)
    return spectra_at(aligned, np.atleast_1d(theta))[..., factor * np.asarray(bins)]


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
    min_sigma_deg: float = MIN_SIGMA_EXACT_DEG,
    false_alarm_rate: float = FALSE_ALARM_RATE,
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
    min_sigma_deg : float, deg
        Narrowest mode of a likelihood: `MIN_SIGMA_EXACT_DEG` when the ears are those of
        ``hrir_set``, `MIN_SIGMA_MODEL_DEG` for a listener whose model is of another head.
    false_alarm_rate : float
        α of the presence test: its threshold is the ``1 - α`` quantile of the band energy of
        a frame of noise alone (`binsim_loop.cues.presence.noise_energy_quantile`).

    Returns
    -------
    CueModel
        Its narrowest likelihood mode (``min_sigma_rad``) is ``min_sigma_deg``, or one grid
        step if that is wider.

    Raises
    ------
    ValueError
        Settings that do not fit (band, frames, ``itd_only_weight``).
    HrirFileError
        The set's cues do not change with azimuth in the band (one line naming the set).
    """
    if not 0.0 <= itd_only_weight <= 1.0:
        raise ValueError(f"itd_only_weight = {itd_only_weight:g} is not in [0, 1]")
    fs = float(hrir_set.fs)
    frame_len, n_fft, bins, freqs = analysis_layout(fs, frame_s, center_hz, bandwidth_hz, max_lag_s)
    n_bins = len(bins)
    step = COARSE_LAG_FRACTION / freqs[-1]
    n_half = int(np.ceil(max_lag_s / step))
    coarse_lags = np.linspace(-n_half * step, n_half * step, 2 * n_half + 1)
    coarse_kernel = np.exp(2j * np.pi * np.outer(freqs, coarse_lags)) / n_bins

    grid = azimuth_grid(grid_step_deg)
    window = ssig.get_window("hann", frame_len)
    threshold = noise_energy_quantile(window, n_fft, bins, false_alarm_rate)
    base = CueModel(
        fs=fs,
        frame_len=frame_len,
        n_fft=n_fft,
        window=window,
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
        min_sigma_rad=float(np.deg2rad(max(min_sigma_deg, grid_step_deg))),
        itd_only_weight=float(itd_only_weight),
        false_alarm_rate=float(false_alarm_rate),
        presence_threshold=threshold,
    )
    # the same estimator on the expected cross-spectrum of each measured pair
    measured = hrtf_on_bins(hrir_set, hrir_set.azimuths, n_fft, bins)
    cross = measured[:, 0] * np.conj(measured[:, 1])
    measured_itd, _ = itd_from_cross_spectra(cross / np.maximum(np.abs(cross), TINY), base)
    grid_itd = itd_spline(hrir_set.azimuths, measured_itd)(
        np.mod(grid - hrir_set.azimuths[0], 2 * np.pi) + hrir_set.azimuths[0]
    )
    sine = fit_sine_series(hrir_set.azimuths, measured_itd)
    sine_residual = sine_series_itd(hrir_set.azimuths, sine) - measured_itd
    sine_rms = float(np.sqrt(np.mean(sine_residual**2)))
    radius, woodworth_rms = fit_woodworth_radius(hrir_set.azimuths, measured_itd, sound_speed)

    h = hrtf_on_bins(hrir_set, grid, n_fft, bins)
    power = np.maximum(np.abs(h[:, 0]) ** 2 + np.abs(h[:, 1]) ** 2, TINY)
    _refuse_flat_cues(hrir_set, measured_itd, h, power, center_hz, bandwidth_hz)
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


def _refuse_flat_cues(hrir_set, measured_itd, h, power, center_hz, bandwidth_hz) -> None:
    """Refuse a set whose ITD and interaural spectra do not change with azimuth in the band."""
    itd_spread = float(np.ptp(measured_itd))
    vector = np.concatenate(
        [
            np.abs(h[:, 0]) ** 2 / power,
            np.abs(h[:, 1]) ** 2 / power,
            np.conj(h[:, 0]) * h[:, 1] / power,
        ],
        axis=1,
    )
    spectral_spread = float(np.max(np.abs(vector - vector.mean(axis=0))))
    if itd_spread < FLAT_ITD_S and spectral_spread < FLAT_SPECTRUM:
        raise HrirFileError(
            f"{hrir_set.name or 'the HRIR set'}: no direction cues in the source band "
            f"{center_hz - bandwidth_hz / 2:g}-{center_hz + bandwidth_hz / 2:g} Hz (over all "
            "azimuths the ITD varies by "
            f"{itd_spread * 1e6:.2g} us and the interaural spectra by {spectral_spread:.2g}): "
            "it cannot tell one direction from another"
        )


def simulate_window(
    hrir_set: HrirSet,
    theta: float,
    n_samples: int,
    snr_db: float | None,
    rng: np.random.Generator,
    center_hz: float = 1000.0,
    bandwidth_hz: float = 1000.0,
    renderer: Renderer | None = None,
) -> np.ndarray:
    """Ear signals of band-passed noise from a static direction, with sensor noise.

    A still head at the origin hears the source at the measurement distance from azimuth θ,
    through `binsim_loop.audio.render.Renderer` (the same path as every render); the window
    starts once the responses have filled. The noise power per ear is the mean clean power of
    the two ears over ``10^(snr/10)``.

    Parameters
    ----------
    hrir_set : HrirSet
    theta : float, rad
    n_samples : int
    snr_db : float or None, dB
        ``None`` for no sensor noise.
    rng : numpy.random.Generator
    center_hz, bandwidth_hz : float, Hz
    renderer : Renderer, optional
        A renderer of ``hrir_set`` to reuse (built when omitted).

    Returns
    -------
    ndarray, shape (2, n_samples)
    """
    renderer = Renderer(hrir_set) if renderer is None else renderer
    lead = hrir_set.n_taps + DELAY_MARGIN
    source = bandpass_noise(n_samples + lead, hrir_set.fs, rng, center_hz, bandwidth_hz)
    r = hrir_set.distance_m
    at = VirtualSource(np.array([-r * np.sin(theta), r * np.cos(theta)]))  # θ = -atan2(y, z)
    ears = renderer.render(source, [at], _STILL_HEAD, lead, lead + n_samples)
    if snr_db is None:
        return ears
    return add_sensor_noise(ears, noise_rms_for_snr(ears, snr_db), rng)


#: A head at the origin, facing +z, that does not move.
_STILL_HEAD = PoseTrack.static(np.zeros(3))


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
    if len(peaks) == 0:  # a flat score: no mode, no curvature
        return float(np.pi), 0.0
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
        renderer = Renderer(hrir_set)

        def simulate(theta, n, snr, gen):
            return simulate_window(
                hrir_set, theta, n, snr, gen, model.center_hz, model.bandwidth_hz, renderer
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
    median = np.median(products, axis=1)
    if not np.all(median > TINY):  # most windows found no mode near the truth: no curvature
        raise HrirFileError(
            f"{hrir_set.name or 'the HRIR set'}: the pseudo-likelihoods of the band "
            f"{model.center_hz - model.bandwidth_hz / 2:g}-"
            f"{model.center_hz + model.bandwidth_hz / 2:g} Hz have no mode to calibrate "
            "(flat scores in most simulated windows)"
        )
    gcc_k, hrtf_k = CHI2_1_MEDIAN / median
    return float(gcc_k), float(hrtf_k)
