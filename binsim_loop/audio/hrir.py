"""HRIR sets of the horizontal plane and their interpolation in azimuth (pure numerics).

A `HrirSet` holds the measured directions of one elevation-0 ring, in the paper's azimuth
convention (θ in radians, positive to the right, 0 in front), sorted by θ. Reading a SOFA file
into one is `binsim_loop.audio.sofa_io.load_hrir_set`.

Interpolation between measured directions keeps the ITD and the spectrum continuous in θ: each
ear's onset delay is measured (fractional, on an oversampled response), the responses are
aligned by removing it (an exact phase ramp on an FFT grid), the aligned spectra and the
delays are interpolated linearly in θ between the two neighbouring measurements, and the delay
is put back as a phase ramp, i.e. a fractional delay. At a measured direction this gives back
the measured HRIR exactly.

Two helpers of the SOFA reader live here too, as pure numerics: `ear_evidence` (which
receiver the responses say is the left ear) and `delayed_responses` (SOFA's ``Data.Delay``
put into the responses).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.fft as sfft
import scipy.signal as ssig

from binsim_loop.audio.signals import resample_signal
from binsim_loop.geometry import wrap_angle

__all__ = [
    "AlignedSpectra",
    "HrirRings",
    "HrirSet",
    "EarEvidence",
    "aligned_spectra",
    "delayed_responses",
    "ear_evidence",
    "interpolate_hrir",
    "interpolation_weights",
    "nearest_hrir",
    "onset_delays",
    "peak_gain",
    "resample_hrir_set",
    "spectra_at",
]


@dataclass(frozen=True)
class HrirSet:
    """Head-related impulse responses of the horizontal plane.

    Frozen: its arrays are made read-only, and its onsets and content digest are computed
    once, at construction. Tables derived from a set (a renderer's aligned spectra) are keyed
    by its `digest`, so they follow its content, whatever object holds it.

    Attributes
    ----------
    fs : float, Hz
        Sample rate of ``hrirs``.
    azimuths : ndarray, shape (n_directions,), rad
        Measured directions, θ convention (positive to the right), sorted ascending in (-π, π].
    hrirs : ndarray, shape (n_directions, 2, n_taps)
        Ear 0 = left, ear 1 = right.
    distance_m : float, m
        Measurement distance r₀: at r₀ a response plays exactly as measured.
    name : str
        Where the set came from (a file path), for logs.
    onsets : ndarray, shape (n_directions, 2), samples
        Each response's onset delay (`onset_delays`), derived from ``hrirs``.
    digest : str
        SHA-256 of the rate, distance, directions and responses (hex).
    """

    fs: float
    azimuths: np.ndarray
    hrirs: np.ndarray
    distance_m: float
    name: str = ""
    onsets: np.ndarray = field(init=False, repr=False)
    digest: str = field(init=False, repr=False)

    def __post_init__(self):
        azimuths = np.array(self.azimuths, dtype=float)
        hrirs = np.array(self.hrirs, dtype=float)
        onsets = onset_delays(hrirs)
        for array in (azimuths, hrirs, onsets):
            array.flags.writeable = False
        # set once while the object is being built (the usual idiom of a frozen dataclass)
        object.__setattr__(self, "azimuths", azimuths)
        object.__setattr__(self, "hrirs", hrirs)
        object.__setattr__(self, "onsets", onsets)
        content = hashlib.sha256(np.array([self.fs, self.distance_m]).tobytes())
        content.update(azimuths.tobytes())
        content.update(hrirs.tobytes())
        object.__setattr__(self, "digest", content.hexdigest())

    @property
    def n_taps(self) -> int:
        """Length of each response, samples."""
        return self.hrirs.shape[-1]


def resample_hrir_set(hrir_set: HrirSet, fs: float) -> HrirSet:
    """Resample every response to ``fs`` (`binsim_loop.audio.signals.resample_signal`).

    Parameters
    ----------
    hrir_set : HrirSet
    fs : float, Hz
        Target sample rate.

    Returns
    -------
    HrirSet
        The same set at ``fs`` (``hrir_set`` itself when the rates already agree).

    Raises
    ------
    ValueError
        If the ratio of the rates is not a fraction with a denominator ≤ 1000.
    """
    if fs == hrir_set.fs:
        return hrir_set
    n_directions, n_ears, n_taps = hrir_set.hrirs.shape
    # one home for rational resampling: the signals' resampler, along axis 0 of (taps, responses)
    columns = hrir_set.hrirs.reshape(-1, n_taps).T
    resampled = resample_signal(columns, hrir_set.fs, fs)
    hrirs = np.ascontiguousarray(resampled.T).reshape(n_directions, n_ears, -1)
    return replace(hrir_set, fs=float(fs), hrirs=hrirs)


def peak_gain(hrir_set: HrirSet, band_hz: tuple[float, float] | None = None) -> float:
    """The largest magnitude response of the set: max over directions, ears and frequencies.

    No signal's RMS grows by more through one of the set's HRIRs, nor a signal confined to
    ``band_hz`` by more than the maximum over that band (a bound on the ears' level,
    `binsim_loop.audio.wav.gain_for_level`). Read on an FFT grid 4× the response length.

    Parameters
    ----------
    hrir_set : HrirSet
    band_hz : (float, float), Hz, optional
        Only frequencies in ``[low, high]`` (default: all).

    Returns
    -------
    float
        ``max |H(f)|``, linear.
    """
    n_fft = sfft.next_fast_len(4 * hrir_set.n_taps, real=True)
    magnitude = np.abs(sfft.rfft(hrir_set.hrirs, n_fft, axis=-1))
    if band_hz is not None:
        f = sfft.rfftfreq(n_fft, 1 / hrir_set.fs)
        magnitude = magnitude[..., (f >= band_hz[0]) & (f <= band_hz[1])]
    return float(magnitude.max())


def delayed_responses(responses: np.ndarray, delays: np.ndarray) -> np.ndarray:
    """Responses delayed by ``delays`` samples (SOFA's ``Data.Delay`` put into the responses).

    Whole samples are a shift; a fractional remainder is an exact phase ramp on an FFT grid
    twice as long as the result (band-limited, so a fractional delay rings a little).

    Parameters
    ----------
    responses : ndarray, shape (n_directions, n_ears, n_taps)
    delays : ndarray, shape (n_directions, n_ears) or (1, n_ears), samples
        Non-negative.

    Returns
    -------
    ndarray, shape (n_directions, n_ears, n_taps + ceil(max(delays)))
        Unchanged (a copy) when every delay is zero.
    """
    delays = np.broadcast_to(np.asarray(delays, dtype=float), responses.shape[:2])
    if np.any(delays < 0):
        raise ValueError("delays must be non-negative")
    n_taps = responses.shape[-1]
    n_out = n_taps + int(np.ceil(delays.max()))
    whole = np.floor(delays).astype(np.int64)
    fraction = delays - whole
    out = np.zeros(responses.shape[:2] + (n_out,))
    for shift in np.unique(whole):
        rows = whole == shift
        out[rows, shift : shift + n_taps] = responses[rows]
    if np.any(fraction > 0):
        n_fft = sfft.next_fast_len(2 * n_out)
        spectra = sfft.rfft(out, n_fft, axis=-1) * _phase_ramp(fraction, n_fft)
        out = sfft.irfft(spectra, n_fft, axis=-1)[..., :n_out]
    return out


@dataclass(frozen=True)
class EarEvidence:
    """What the responses say about which receiver is the left ear.

    For sources on the left (lateral coordinate ``l > 0``) the left ear is the louder and the
    earlier one. Over the most lateral directions, the level and onset differences between
    receiver 0 and receiver 1 are regressed on ``l`` (through the origin).

    Attributes
    ----------
    level_db : float, dB
        Slope of ``10 log10(E_0 / E_1)`` at ``l = 1``: positive when receiver 0 is the left ear.
    onset_s : float, s
        Slope of ``onset_1 - onset_0`` at ``l = 1``: positive when receiver 0 is the left ear.
    left : int or None
        The receiver that the data says is the left ear, or None when they do not say (a
        symmetric set, no lateral direction, or level and onset contradicting each other).
    """

    level_db: float
    onset_s: float
    left: int | None


#: Level slope below which the responses say nothing about the ear order, dB.
EAR_LEVEL_THRESHOLD_DB = 1.0
#: Onset slope below which the responses say nothing about the ear order, s.
EAR_ONSET_THRESHOLD_S = 20e-6
#: Directions used: those at least this fraction of the most lateral one's lateral coordinate.
EAR_LATERAL_FRACTION = 0.5
#: The most lateral direction must be at least this lateral (sin 12°) to tell the ears apart.
EAR_MIN_LATERAL = 0.2


def ear_evidence(responses: np.ndarray, lateral: np.ndarray, fs: float) -> EarEvidence:
    """Which receiver is the left ear, from the energy and the onsets of lateral directions.

    Parameters
    ----------
    responses : ndarray, shape (n_directions, 2, n_taps)
        In the file's receiver order.
    lateral : ndarray, shape (n_directions,)
        Each direction's coordinate along the interaural axis, towards the left, on the unit
        sphere: ``cos(elevation) sin(azimuth)`` in SOFA's convention (90° = left).
    fs : float, Hz

    Returns
    -------
    EarEvidence
    """
    lateral = np.asarray(lateral, dtype=float)
    reach = np.max(np.abs(lateral), initial=0.0)
    if reach < EAR_MIN_LATERAL:
        return EarEvidence(0.0, 0.0, None)
    use = np.abs(lateral) >= EAR_LATERAL_FRACTION * reach
    side, pairs = lateral[use], responses[use]
    energy = np.sum(pairs**2, axis=-1)
    floor = np.max(energy) * 1e-12 + np.finfo(float).tiny
    level = 10 * np.log10((energy[:, 0] + floor) / (energy[:, 1] + floor))
    onsets = onset_delays(pairs) / fs
    weight = np.sum(side**2)
    level_db = float(np.sum(side * level) / weight)
    onset_s = float(np.sum(side * (onsets[:, 1] - onsets[:, 0])) / weight)
    votes = 0
    if abs(level_db) >= EAR_LEVEL_THRESHOLD_DB:
        votes += 1 if level_db > 0 else -1
    if abs(onset_s) >= EAR_ONSET_THRESHOLD_S:
        votes += 1 if onset_s > 0 else -1
    left = None if votes == 0 else (0 if votes > 0 else 1)
    return EarEvidence(level_db, onset_s, left)


def onset_delays(hrirs: np.ndarray, threshold_db: float = -20.0, oversample: int = 8) -> np.ndarray:
    """Each response's onset: the first time its magnitude reaches ``threshold_db`` of its peak.

    Parameters
    ----------
    hrirs : ndarray, shape (..., n_taps)
    threshold_db : float, dB
        Onset threshold relative to the response's own peak magnitude.
    oversample : int
        Oversampling factor that makes the onset fractional.

    Returns
    -------
    ndarray, shape (...), samples
        Fractional onset delays.
    """
    up = np.abs(ssig.resample_poly(hrirs, oversample, 1, axis=-1))
    level = np.max(up, axis=-1, keepdims=True) * 10 ** (threshold_db / 20)
    first = np.argmax(up >= level, axis=-1)
    return first / oversample


def _phase_ramp(delay: np.ndarray, n_fft: int) -> np.ndarray:
    """``exp(-j 2π k delay / n_fft)`` for the rfft bins k: a delay of ``delay`` samples."""
    k = np.arange(n_fft // 2 + 1)
    return np.exp(-2j * np.pi * np.asarray(delay)[..., None] * k / n_fft)


#: Interpolated onset delays are rounded to 1/DELAY_STEPS of a sample (0.35 µs at 44.1 kHz).
#: Measured onsets are multiples of 1/8 sample, so they are kept exactly.
DELAY_STEPS = 64


@dataclass(frozen=True)
class AlignedSpectra:
    """Onset-aligned HRTFs on an FFT grid, with the tables that make interpolation cheap.

    Attributes
    ----------
    n_fft : int
        FFT length of the grid.
    azimuths : ndarray, shape (n_directions,), rad
    spectra : ndarray, shape (n_directions, 2, n_fft // 2 + 1), complex
        HRTFs with each ear's onset delay removed.
    steps : ndarray, shape (n_directions, 2, n_fft // 2 + 1), complex
        ``spectra[i + 1] - spectra[i]`` (circularly), for linear interpolation.
    onsets : ndarray, shape (n_directions, 2), samples
        The removed onset delays.
    whole_delays : ndarray, shape (n_whole, n_fft // 2 + 1), complex
        Phase ramps of delays 0, 1, …, n_whole - 1 samples.
    fraction_delays : ndarray, shape (DELAY_STEPS, n_fft // 2 + 1), complex
        Phase ramps of delays 0, 1/DELAY_STEPS, … of a sample.
    """

    n_fft: int
    azimuths: np.ndarray
    spectra: np.ndarray
    steps: np.ndarray
    onsets: np.ndarray
    whole_delays: np.ndarray
    fraction_delays: np.ndarray


def aligned_spectra(hrir_set: HrirSet, n_fft: int, dtype=np.complex128) -> AlignedSpectra:
    """Align every response on its onset, in the frequency domain.

    Parameters
    ----------
    hrir_set : HrirSet
    n_fft : int
        FFT length; at least ``n_taps`` (longer leaves room for interpolated delays).
    dtype : numpy dtype
        ``complex64`` halves the memory traffic of rendering (relative error about 1e-7).

    Returns
    -------
    AlignedSpectra
    """
    if n_fft < hrir_set.n_taps:
        raise ValueError(f"n_fft = {n_fft} is shorter than the {hrir_set.n_taps} HRIR taps")
    onsets = hrir_set.onsets
    spectra = sfft.rfft(hrir_set.hrirs, n_fft, axis=-1) * _phase_ramp(-onsets, n_fft)
    n_whole = int(np.ceil(onsets.max())) + 2
    return AlignedSpectra(
        n_fft=n_fft,
        azimuths=hrir_set.azimuths,
        spectra=spectra.astype(dtype),
        steps=(np.roll(spectra, -1, axis=0) - spectra).astype(dtype),
        onsets=onsets,
        whole_delays=_phase_ramp(np.arange(n_whole), n_fft).astype(dtype),
        fraction_delays=_phase_ramp(np.arange(DELAY_STEPS) / DELAY_STEPS, n_fft).astype(dtype),
    )


def interpolation_weights(azimuths: np.ndarray, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Neighbours and linear weights of θ on a sorted circular grid of directions.

    Parameters
    ----------
    azimuths : ndarray, shape (n_directions,), rad
        Sorted ascending, distinct modulo 2π.
    theta : float or ndarray, shape (m,), rad

    Returns
    -------
    lower, upper : ndarray of int, shape (m,)
        Indices of the measured directions on either side of θ (``upper = lower + 1``
        circularly).
    weight : ndarray, shape (m,)
        Weight of ``upper`` (``1 - weight`` for ``lower``), in [0, 1].
    """
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    n = len(azimuths)
    base = azimuths[0]
    offsets = np.mod(azimuths - base, 2 * np.pi)
    t = np.mod(theta - base, 2 * np.pi)
    lower = np.clip(np.searchsorted(offsets, t, side="right") - 1, 0, n - 1)
    upper = (lower + 1) % n
    span = np.mod(offsets[upper] - offsets[lower], 2 * np.pi)
    span = np.where(span == 0, 2 * np.pi, span)  # a single direction covers the circle
    weight = np.mod(t - offsets[lower], 2 * np.pi) / span
    return lower, upper, np.clip(weight, 0.0, 1.0)


def spectra_at(aligned: AlignedSpectra, theta) -> np.ndarray:
    """HRTFs at any azimuths: aligned spectra and onsets interpolated, onsets re-applied.

    Parameters
    ----------
    aligned : AlignedSpectra
    theta : float or ndarray, shape (m,), rad

    Returns
    -------
    ndarray, shape (m, 2, n_fft // 2 + 1), complex (the dtype of ``aligned``)
    """
    lower, upper, w = interpolation_weights(aligned.azimuths, theta)
    w = w[:, None]
    onsets = (1 - w) * aligned.onsets[lower] + w * aligned.onsets[upper]
    steps = np.rint(onsets * DELAY_STEPS).astype(np.int64)
    whole, fraction = np.divmod(steps, DELAY_STEPS)
    out = aligned.steps[lower]
    out *= w[..., None].astype(out.real.dtype)
    out += aligned.spectra[lower]
    out *= aligned.whole_delays[whole]
    out *= aligned.fraction_delays[fraction]
    return out


def interpolate_hrir(hrir_set: HrirSet, theta: float, margin: int = 32) -> np.ndarray:
    """The HRIR pair at any azimuth, interpolated as described in the module docstring.

    Parameters
    ----------
    hrir_set : HrirSet
    theta : float, rad
    margin : int, samples
        Extra length beyond ``n_taps`` for the interpolated delays.

    Returns
    -------
    ndarray, shape (2, n_taps + margin)
    """
    n_fft = sfft.next_fast_len(2 * (hrir_set.n_taps + margin))
    spectra = spectra_at(aligned_spectra(hrir_set, n_fft), theta)[0]
    return sfft.irfft(spectra, n_fft, axis=-1)[:, : hrir_set.n_taps + margin]


def nearest_hrir(hrir_set: HrirSet, theta: float) -> np.ndarray:
    """The measured HRIR pair nearest to θ.

    Parameters
    ----------
    hrir_set : HrirSet
    theta : float, rad

    Returns
    -------
    ndarray, shape (2, n_taps)
    """
    distance = np.abs(wrap_angle(hrir_set.azimuths - theta))
    return hrir_set.hrirs[int(np.argmin(distance))]


@dataclass(frozen=True)
class HrirRings:
    """The rings of constant elevation of an HRIR set, for sources above or below the ears.

    Attributes
    ----------
    elevations : ndarray, shape (n_rings,), rad
        Ascending; positive above the plane of the ears.
    rings : tuple of HrirSet
        One per elevation, each sorted by θ like a horizontal `HrirSet` (the same sample rate,
        length and distance).
    """

    elevations: np.ndarray
    rings: tuple

    def nearest(self, elevation: float) -> HrirSet:
        """The ring whose elevation is nearest to ``elevation`` (rad), clamped at the ends."""
        return self.rings[int(np.argmin(np.abs(self.elevations - elevation)))]
