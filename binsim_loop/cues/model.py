"""The `CueModel`: what the cue extractors need, and the frame layout it is built on.

`binsim_loop.cues.calibration.calibrate` fills a `CueModel` from an HRIR set and a source
band; `binsim_loop.cues.itd` and `binsim_loop.cues.likelihood` read it. It lives on its own so
that the extractors and the calibration import it from here and none of them imports another
back.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.fft as sfft
from scipy.interpolate import CubicSpline

from binsim_loop.constants import DEFAULT_SOUND_SPEED
from binsim_loop.cues.itd_model import sine_series_itd
from binsim_loop.cues.presence import FALSE_ALARM_RATE

__all__ = [
    "ITD_ONLY_WEIGHT",
    "MIN_SIGMA_EXACT_DEG",
    "CueModel",
    "LayoutError",
    "analysis_layout",
    "itd_spline",
]

#: Weight of the ITD-only (GCC) likelihood mixed into the HRTF one
#: (see `binsim_loop.cues.likelihood.hrtf_likelihood`).
ITD_ONLY_WEIGHT = 0.1
#: Narrowest azimuth mode of a pseudo-likelihood when the listener's model is the very head that
#: hears (the simulation's exact case), deg: one step of the 1° grid.
MIN_SIGMA_EXACT_DEG = 1.0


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
        Narrowest mode a likelihood may have (`temper_to_resolution`): ``min_sigma_deg``, or
        one grid step if that is wider.
    itd_only_weight : float
        ε of `hrtf_likelihood`: weight of the ITD-only likelihood mixed into the HRTF one.
    false_alarm_rate : float
        α of the presence test (`binsim_loop.cues.presence`).
    presence_threshold : float
        A frame hears the source when its band energy exceeds this times σ², σ the sensor
        noise's RMS per ear: the ``1 - α`` quantile of the energy of noise alone.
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
    min_sigma_rad: float = np.deg2rad(MIN_SIGMA_EXACT_DEG)
    itd_only_weight: float = ITD_ONLY_WEIGHT
    false_alarm_rate: float = FALSE_ALARM_RATE
    presence_threshold: float = 0.0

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
        return itd_spline(self.measured_azimuths, self.measured_itd_s)(
            np.mod(np.atleast_1d(theta) - self.measured_azimuths[0], 2 * np.pi)
            + self.measured_azimuths[0]
        )

    def sine_itd(self, theta) -> np.ndarray:
        """The fitted sine series ``Σ b_m sin(mθ)`` (s) at ``theta`` (rad)."""
        return sine_series_itd(np.asarray(theta, dtype=float), self.sine_coefficients)


def itd_spline(azimuths: np.ndarray, itd_s: np.ndarray) -> CubicSpline:
    """Periodic cubic spline through measured ITDs, on ``[azimuths[0], azimuths[0] + 2π]``.

    Parameters
    ----------
    azimuths : ndarray, shape (n_directions,), rad
        Increasing, within one turn.
    itd_s : ndarray, shape (n_directions,), s

    Returns
    -------
    scipy.interpolate.CubicSpline
        Read it at ``mod(θ - azimuths[0], 2π) + azimuths[0]`` (`CueModel.itd` does).
    """
    x = np.concatenate([azimuths, [azimuths[0] + 2 * np.pi]])
    y = np.concatenate([itd_s, [itd_s[0]]])
    return CubicSpline(x, y, bc_type="periodic")


class LayoutError(ValueError):
    """A frame or band that the cue analysis cannot use.

    Attributes
    ----------
    part : {"frame", "band"}
        Which of the two is at fault.
    """

    def __init__(self, part: str, message: str):
        super().__init__(message)
        self.part = part


def analysis_layout(
    fs: float, frame_s: float, center_hz: float, bandwidth_hz: float, max_lag_s: float
) -> tuple[int, int, np.ndarray, np.ndarray]:
    """The frame layout of the cue extractors: frame length, FFT length, band bins, frequencies.

    Frames of ``frame_s`` are zero-padded to an FFT long enough for the linear
    cross-correlation up to ``max_lag_s``; the band ``center_hz ± bandwidth_hz / 2`` keeps the
    rfft bins inside it. `calibrate` builds its `CueModel` on this layout, and a caller can
    check settings with it before any calibration work.

    Parameters
    ----------
    fs : float, Hz
    frame_s : float, s
    center_hz, bandwidth_hz : float, Hz
    max_lag_s : float, s
        Largest |ITD| searched.

    Returns
    -------
    frame_len : int, samples
    n_fft : int
    bins : ndarray of int, shape (n_bins,)
    freqs_hz : ndarray, shape (n_bins,), Hz

    Raises
    ------
    LayoutError
        Its ``part`` ``"frame"``: frames too short for the lags; ``"band"``: a band outside
        0 … fs/2, or of fewer than 3 bins.

    Examples
    --------
    >>> frame_len, n_fft, bins, freqs = analysis_layout(44100.0, 0.02, 1000.0, 1000.0, 1e-3)
    >>> frame_len, n_fft, len(bins)
    (882, 945, 22)
    """
    frame_len = int(round(frame_s * fs))
    max_lag = int(np.ceil(max_lag_s * fs))
    if frame_len < 4 * max_lag:
        raise LayoutError(
            "frame",
            f"frames of {frame_s * 1e3:g} ms are too short for lags up to {max_lag_s * 1e3:g} ms",
        )
    low, high = center_hz - bandwidth_hz / 2, center_hz + bandwidth_hz / 2
    if not (0 < low < high < fs / 2):
        raise LayoutError("band", f"band {low:g}-{high:g} Hz does not fit in 0-{fs / 2:g} Hz")
    n_fft = sfft.next_fast_len(frame_len + max_lag)
    freqs = np.fft.rfftfreq(n_fft, 1 / fs)
    bins = np.flatnonzero((freqs >= low) & (freqs <= high))
    if len(bins) < 3:
        raise LayoutError(
            "band", f"the band {low:g}-{high:g} Hz holds fewer than 3 bins of {n_fft}"
        )
    return frame_len, n_fft, bins, freqs[bins]
