"""Source signals that stream: seeded band-passed white noise, sensor noise (pure numerics).

A **signal** here is anything the renderer can read a stretch of: a plain array (zero outside
``[0, n)``) or an object with ``samples(lo, hi)`` and ``len()`` (`BandpassNoise`, a WAV file's
`binsim_loop.audio.wav.WavSignal`). `padded_slice` is the one way to read either.

The noise is **random access**: white Gaussian noise is drawn in chunks of `NOISE_CHUNK`
samples on a grid fixed to absolute sample indices, chunk ``c`` from its own generator
(``SeedSequence(key, spawn_key=(c,))``), and band-passed by a linear-phase FIR, chunk by chunk
on a grid of its own (overlap-save). Any stretch ``[lo, hi)`` is computed from the chunks that
cover it and the same chunk always gives the same numbers, so:

- a render's first seconds do not depend on its length (the length only cuts the end);
- a render streamed in blocks of any size gives the same samples, bit for bit;
- memory is bounded by the stretch asked for, not by the signal's length.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import scipy.fft as sfft
import scipy.signal as ssig

__all__ = [
    "BANDPASS_ATTENUATION_DB",
    "NOISE_CHUNK",
    "BandpassNoise",
    "SensorNoise",
    "WhiteNoise",
    "band_fir",
    "bandpass_noise",
    "noise_key",
    "noise_rms_for_snr",
    "padded_slice",
    "resample_signal",
]

#: White-noise samples per generator: the grid the draws are tied to.
NOISE_CHUNK = 1 << 15
#: Stop-band attenuation the band-pass FIR is designed for (Kaiser window), dB.
BANDPASS_ATTENUATION_DB = 100.0


def padded_slice(signal, lo: int, hi: int) -> np.ndarray:
    """``signal[lo:hi]``, with zeros where the range leaves the signal.

    Parameters
    ----------
    signal : ndarray, shape (n,) or (channels, n), or an object with ``samples(lo, hi)``
        Zero outside ``[0, n)``.
    lo, hi : int, samples
        Any integers with ``lo <= hi`` (negative or past the end are fine).

    Returns
    -------
    ndarray, shape (hi - lo,) or (channels, hi - lo)
        The array's own dtype (float64 for a streamed signal).
    """
    if hasattr(signal, "samples"):
        return signal.samples(lo, hi)
    signal = np.asarray(signal)
    out = np.zeros(signal.shape[:-1] + (hi - lo,), dtype=signal.dtype)
    a, b = max(lo, 0), min(hi, signal.shape[-1])
    if b > a:
        out[..., a - lo : b - lo] = signal[..., a:b]
    return out


def noise_key(rng: np.random.Generator) -> tuple[int, ...]:
    """A key for `WhiteNoise` drawn from ``rng`` (128 bits): randomness passed in, once."""
    return tuple(int(k) for k in rng.integers(0, 2**32, size=4, dtype=np.uint64))


@dataclass(frozen=True)
class WhiteNoise:
    """White Gaussian noise of unit variance on every integer sample index, random access.

    Attributes
    ----------
    key : tuple of int
        Entropy of the draws (`noise_key`).
    channels : int
        Independent channels (2 for sensor noise at the two ears).
    """

    key: tuple[int, ...]
    channels: int = 1

    def _chunk(self, c: int) -> np.ndarray:
        """Chunk ``c``: samples ``[c·NOISE_CHUNK, (c + 1)·NOISE_CHUNK)``, shape (channels, chunk)."""
        spawn_key = (0, c) if c >= 0 else (1, -c)
        seq = np.random.SeedSequence(self.key, spawn_key=spawn_key)
        return np.random.default_rng(seq).standard_normal((self.channels, NOISE_CHUNK))

    def samples(self, lo: int, hi: int) -> np.ndarray:
        """Noise on samples ``[lo, hi)``.

        Parameters
        ----------
        lo, hi : int, samples

        Returns
        -------
        ndarray, shape (channels, hi - lo)
        """
        out = np.empty((self.channels, hi - lo))
        for c in range(lo // NOISE_CHUNK, -(-hi // NOISE_CHUNK)):
            a, b = max(lo, c * NOISE_CHUNK), min(hi, (c + 1) * NOISE_CHUNK)
            out[:, a - lo : b - lo] = self._chunk(c)[:, a - c * NOISE_CHUNK : b - c * NOISE_CHUNK]
        return out


@dataclass(frozen=True)
class BandFir:
    """A linear-phase band-pass FIR and its overlap-save grid.

    Attributes
    ----------
    taps : ndarray, shape (L,)
        Odd length (type I), scaled so that filtered unit-variance white noise has unit variance.
    n_fft : int
        FFT length of one overlap-save chunk.
    spectrum : ndarray, shape (n_fft // 2 + 1,), complex
        ``rfft(taps, n_fft)``.
    """

    taps: np.ndarray
    n_fft: int
    spectrum: np.ndarray

    @property
    def hop(self) -> int:
        """Output samples per overlap-save chunk: ``n_fft - L + 1``."""
        return self.n_fft - len(self.taps) + 1


@functools.lru_cache(maxsize=8)
def band_fir(
    fs: float, low: float, high: float, edge: float, attenuation_db: float = BANDPASS_ATTENUATION_DB
) -> BandFir:
    """The Kaiser-window FIR of `BandpassNoise`: stop band outside ``[low, high]``.

    A pure function of its arguments (its arrays are read-only), hence cached.

    Parameters
    ----------
    fs : float, Hz
    low, high : float, Hz
        Stop-band edges: the filter passes ``[low + edge, high - edge]`` (gain 1 ± 10⁻⁵) and
        stops below ``low`` and above ``high`` by ``attenuation_db``; ``low = 0`` is a
        low-pass, ``high = fs/2`` a high-pass.
    edge : float, Hz
        Width of each transition band, inside the band.
    attenuation_db : float, dB

    Returns
    -------
    BandFir
    """
    numtaps, beta = ssig.kaiserord(attenuation_db, edge / (fs / 2))
    numtaps |= 1  # odd: type I, a whole-sample delay, free to pass fs/2
    cutoffs = ([low + edge / 2] if low > 0 else []) + ([high - edge / 2] if high < fs / 2 else [])
    if cutoffs:
        taps = ssig.firwin(numtaps, cutoffs, window=("kaiser", beta), pass_zero=low <= 0, fs=fs)
    else:  # the whole spectrum: white noise as it is
        taps = np.ones(1)
    taps = taps / np.sqrt(np.sum(taps**2))
    n_fft = sfft.next_fast_len(max(4 * len(taps), 1 << 14), real=True)
    spectrum = sfft.rfft(taps, n_fft)
    taps.flags.writeable = False
    spectrum.flags.writeable = False
    return BandFir(taps, n_fft, spectrum)


@dataclass(frozen=True)
class BandpassNoise:
    """White Gaussian noise band-passed to ``center_hz ± bandwidth_hz / 2``, unit RMS, streamed.

    Sample ``n`` is ``y[n] = Σₖ h[k] w[n + L - 1 - k]`` for ``0 ≤ n < n_samples`` (zero
    elsewhere), with ``w`` the `WhiteNoise` of ``key`` and ``h`` the `band_fir` of the band: a
    Kaiser-window linear-phase FIR with its transitions inside the band (each ``taper ×
    bandwidth_hz`` wide, -6 dB at ``taper/2`` in from the band's edges) and
    `BANDPASS_ATTENUATION_DB` of stop-band attenuation outside it. The filter is normalised to
    unit noise gain, so the signal has unit RMS in expectation (not rescaled to its realised
    RMS, which would make every sample depend on the length).

    Attributes
    ----------
    fs : float, Hz
    center_hz, bandwidth_hz : float, Hz
        Centre and width of the band (the paper: 1 kHz and 1 kHz).
    key : tuple of int
        The white noise's entropy (`noise_key`).
    n_samples : int
        Length; the signal is zero from there on.
    taper : float
        Width of each transition as a fraction of ``bandwidth_hz``, inside the band.
    """

    fs: float
    center_hz: float
    bandwidth_hz: float
    key: tuple[int, ...]
    n_samples: int
    taper: float = 0.1

    def __post_init__(self):
        low, high = self.center_hz - self.bandwidth_hz / 2, self.center_hz + self.bandwidth_hz / 2
        if not 0 <= low < high <= self.fs / 2:
            raise ValueError(f"band {low:g}-{high:g} Hz does not fit in 0-{self.fs / 2:g} Hz")
        if not 0 < self.taper <= 0.5:
            raise ValueError(f"taper {self.taper:g} must be in (0, 0.5]")

    @property
    def fir(self) -> BandFir:
        """The band-pass filter (`band_fir`)."""
        low = self.center_hz - self.bandwidth_hz / 2
        high = self.center_hz + self.bandwidth_hz / 2
        return band_fir(float(self.fs), low, high, self.taper * self.bandwidth_hz)

    def __len__(self) -> int:
        return self.n_samples

    def samples(self, lo: int, hi: int) -> np.ndarray:
        """The signal on samples ``[lo, hi)``, zero outside ``[0, n_samples)``.

        Parameters
        ----------
        lo, hi : int, samples

        Returns
        -------
        ndarray, shape (hi - lo,)
        """
        out = np.zeros(hi - lo)
        a, b = max(lo, 0), min(hi, self.n_samples)
        if b <= a:
            return out
        fir = self.fir
        hop, n_fft, n_taps = fir.hop, fir.n_fft, len(fir.taps)
        first, last = a // hop, -(-b // hop) - 1
        # the white noise under all the passes, drawn once: pass c reads [c·hop, c·hop + n_fft)
        white = WhiteNoise(self.key).samples(first * hop, last * hop + n_fft)[0]
        for c in range(first, last + 1):
            w = white[(c - first) * hop : (c - first) * hop + n_fft]
            y = sfft.irfft(sfft.rfft(w) * fir.spectrum, n_fft)[n_taps - 1 :]  # overlap-save
            s, e = max(a, c * hop), min(b, (c + 1) * hop)
            out[s - lo : e - lo] = y[s - c * hop : e - c * hop]
        return out


def bandpass_noise(
    n_samples: int,
    fs: float,
    rng: np.random.Generator,
    center_hz: float = 1000.0,
    bandwidth_hz: float = 1000.0,
    taper: float = 0.1,
) -> np.ndarray:
    """`BandpassNoise` of a key drawn from ``rng``, collected: ``n_samples`` of it.

    Parameters
    ----------
    n_samples : int
    fs : float, Hz
    rng : numpy.random.Generator
        Draws the key (`noise_key`).
    center_hz, bandwidth_hz : float, Hz
    taper : float

    Returns
    -------
    ndarray, shape (n_samples,)
        Unit RMS in expectation.
    """
    noise = BandpassNoise(fs, center_hz, bandwidth_hz, noise_key(rng), n_samples, taper)
    return noise.samples(0, n_samples)


def noise_rms_for_snr(clean: np.ndarray, snr_db: float) -> float:
    """Sensor-noise RMS giving ``snr_db``: the clean ears' mean power over the noise power per ear.

    Parameters
    ----------
    clean : ndarray, shape (2, n)
        The clean ear signals the SNR refers to.
    snr_db : float, dB

    Returns
    -------
    float
        In the units of ``clean``.
    """
    return float(np.sqrt(np.mean(np.square(clean))) * 10 ** (-snr_db / 20))


@dataclass(frozen=True)
class SensorNoise:
    """The ears' self noise: independent white noise at each ear, random access, at an RMS.

    Attributes
    ----------
    rms : float
        Per ear, in the ears' units.
    noise : WhiteNoise
        Two channels of unit variance.
    """

    rms: float
    noise: WhiteNoise

    @classmethod
    def at_snr(cls, reference: np.ndarray, snr_db: float, key: tuple[int, ...]) -> SensorNoise:
        """The noise whose level gives ``snr_db`` against the clean ears ``reference`` (2, n)."""
        return cls(noise_rms_for_snr(reference, snr_db), WhiteNoise(key, channels=2))

    def add(self, clean: np.ndarray, start: int) -> np.ndarray:
        """``clean`` (2, n), samples ``[start, start + n)``, with the noise of those samples."""
        return clean + self.rms * self.noise.samples(start, start + clean.shape[1])


def resample_signal(signal: np.ndarray, fs_in: float, fs_out: float) -> np.ndarray:
    """Resample by a rational factor (polyphase, anti-aliased).

    Parameters
    ----------
    signal : ndarray, shape (n, ...)
        Resampled along axis 0.
    fs_in, fs_out : float, Hz

    Returns
    -------
    ndarray, shape (about n · fs_out / fs_in, ...)
    """
    if fs_in == fs_out:
        return np.asarray(signal, dtype=float)
    ratio = Fraction(fs_out / fs_in).limit_denominator(1000)
    if abs(float(ratio) - fs_out / fs_in) > 1e-9:
        raise ValueError(f"cannot resample {fs_in:g} Hz to {fs_out:g} Hz by a rational factor")
    return ssig.resample_poly(signal, ratio.numerator, ratio.denominator)
