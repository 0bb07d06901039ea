"""The moving-head binaural renderer (pure numerics: arrays in, ear signals out).

What reaches the ears from a static point source while the head moves:

1. **Propagation**, per sample and shared by both ears: the source signal delayed by
   ``(r - r₀)/c`` and scaled by ``r₀/r``, with ``r`` the distance from the source to the centre of
   the head and ``r₀`` the HRIR set's measurement distance (so at ``r₀`` an HRIR plays exactly as
   measured). The delay varies smoothly with the head's motion (a windowed-sinc fractional delay
   line), so a moving head hears Doppler.
2. **The head**, per block of ``block`` samples: the propagated signal is cut into segments of
   ``2·block`` samples with a smooth window; consecutive windows overlap by half and sum to one,
   so between two filter updates the output crossfades from one filter to the next over one
   block and the crossfade runs to completion before the next update. Each segment is filtered by
   the HRIR pair of the relative azimuth at the segment's centre (interpolated in θ, see
   `binsim_loop.hrir`), by FFT, and the results are overlap-added.

A room is a list of `VirtualSource` (the direct path and its image sources, each with its own gain
and wall filter) rendered through the same machinery: their filtered spectra are summed before the
one inverse FFT per block, so extra image sources cost a forward FFT each.

Rendering is exact in chunks: the block grid is tied to absolute sample indices, so rendering
``[a, b)`` and then ``[b, c)`` gives the same samples as rendering ``[a, c)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.fft as sfft
from numpy.lib.stride_tricks import sliding_window_view

from binsim_loop.geometry import azimuth, world_to_head
from binsim_loop.hrir import AlignedSpectra, HrirSet, aligned_spectra, spectra_at

__all__ = [
    "PoseTrack",
    "Renderer",
    "VirtualSource",
    "add_sensor_noise",
    "crossfade_window",
    "fractional_delay",
]

#: Extra FFT room for the interpolated onset delays beyond the HRIR length, samples.
DELAY_MARGIN = 32
#: Blocks filtered per pass: small enough for the arrays to stay in cache.
CHUNK_BLOCKS = 64
#: Closest a source may come to the centre of the head, m (about the head's radius).
MIN_DISTANCE_M = 0.09


@dataclass(frozen=True)
class PoseTrack:
    """Head poses over time, linearly interpolated (clamped outside the given times).

    Attributes
    ----------
    times_s : ndarray, shape (K,), s
        Increasing times.
    poses : ndarray, shape (K, 3)
        ``(y, z, heading)`` in the world frame: metres, metres, radians (heading positive to
        the right, not wrapped, so that a full turn interpolates as a turn).
    """

    times_s: np.ndarray
    poses: np.ndarray

    def __post_init__(self):
        times = np.atleast_1d(np.asarray(self.times_s, dtype=float))
        poses = np.atleast_2d(np.asarray(self.poses, dtype=float))
        if poses.shape != (len(times), 3):
            raise ValueError(f"poses have shape {poses.shape}, expected ({len(times)}, 3)")
        if np.any(np.diff(times) <= 0):
            raise ValueError("pose times must increase")
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "poses", poses)

    @classmethod
    def static(cls, pose) -> PoseTrack:
        """A head that does not move."""
        return cls(np.array([0.0]), np.asarray(pose, dtype=float)[None, :])

    def at(self, t_s) -> np.ndarray:
        """Poses at times ``t_s``.

        Parameters
        ----------
        t_s : ndarray, shape (m,), s

        Returns
        -------
        ndarray, shape (m, 3)
        """
        t_s = np.atleast_1d(np.asarray(t_s, dtype=float))
        return np.stack([np.interp(t_s, self.times_s, p) for p in self.poses.T], axis=-1)


@dataclass(frozen=True)
class VirtualSource:
    """A point source at a fixed place in the world: the direct path or an image source.

    Attributes
    ----------
    position : ndarray, shape (2,), m
        ``(y, z)`` in the world frame.
    gain : float
        Broadband factor on top of ``r₀/r`` (a reflection's wall attenuation; 1 in free field).
    fir : ndarray, shape (n,), optional
        An extra filter (frequency-dependent wall absorption), applied with the HRIR.
    height : float, m
        Height of the source above the plane of the ears (image sources of a room's floor and
        ceiling). The HRIRs are of the horizontal ring, so the height only lengthens the path:
        ``r = sqrt(planar² + height²)``.
    """

    position: np.ndarray
    gain: float = 1.0
    fir: np.ndarray | None = None
    height: float = 0.0


def _sinc_table(half_width: int, n_fractions: int) -> np.ndarray:
    """Kaiser-windowed sinc weights, shape (n_fractions + 1, 2·half_width), for fractions k/n."""
    taps = np.arange(-half_width + 1, half_width + 1)
    x = (np.arange(n_fractions + 1) / n_fractions)[:, None] - taps
    window = np.i0(8.0 * np.sqrt(np.clip(1 - (x / half_width) ** 2, 0, 1))) / np.i0(8.0)
    return (np.sinc(x) * window).astype(np.float32)


#: Fractional delays are rounded to 1/FRACTIONS of a sample (0.02 µs at 44.1 kHz).
FRACTIONS = 1024
_SINC = {}


def fractional_delay(signal: np.ndarray, read_at: np.ndarray, half_width: int = 8) -> np.ndarray:
    """Read ``signal`` at fractional sample positions (Kaiser-windowed sinc interpolation).

    Parameters
    ----------
    signal : ndarray, shape (n,)
        Zero outside ``[0, n)``.
    read_at : ndarray, shape (m,), samples
        Positions to read at; when all are whole numbers they are read exactly.
    half_width : int
        The interpolator uses ``2·half_width`` neighbouring samples.

    Returns
    -------
    ndarray, shape (m,)
    """
    read_at = np.asarray(read_at, dtype=float)
    base = np.floor(read_at)
    frac = read_at - base
    # padded[j] = signal[j - pad]; positions outside the signal read zeros
    pad = half_width + 1
    padded = np.concatenate([np.zeros(pad), signal, np.zeros(pad)]).astype(np.float32)
    base = np.clip(base.astype(np.int64) + pad, half_width - 1, len(padded) - half_width - 1)
    if not np.any(frac):
        return padded[base].astype(float)
    if half_width not in _SINC:
        _SINC[half_width] = _sinc_table(half_width, FRACTIONS)
    weights = _SINC[half_width][np.rint(frac * FRACTIONS).astype(np.int64)]
    # row i of `neighbours` holds padded[base_i - half_width + 1 : base_i + half_width + 1]
    neighbours = sliding_window_view(padded, 2 * half_width)[base - half_width + 1]
    return np.einsum("ij,ij->i", neighbours, weights).astype(float)


def crossfade_window(block: int) -> np.ndarray:
    """The segment window: ``g(1 - |m|/B)`` for ``m = -B … B-1``, ``g(u) = sin²(π/2 · sin²(πu/2))``.

    ``g(u) + g(1 - u) = 1``, so windows a hop of ``B`` apart sum to one and a static filter is
    rendered exactly. ``g`` and its first three derivatives vanish at both ends: the crossfade
    between two filters is so smooth that it spreads no measurable energy out of the signal's
    band (a linear ramp, or a plain raised cosine, leaks 15-35 dB more above a 1.5 kHz band
    during a 90°/s turn).

    Parameters
    ----------
    block : int, samples

    Returns
    -------
    ndarray, shape (2 * block,)
    """
    u = 1 - np.abs(np.arange(-block, block)) / block
    return np.sin(np.pi / 2 * np.sin(np.pi * u / 2) ** 2) ** 2


def add_sensor_noise(ears: np.ndarray, noise_rms: float, rng: np.random.Generator) -> np.ndarray:
    """Add white Gaussian sensor noise, independent per ear.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
    noise_rms : float
        Standard deviation of the noise, in the units of ``ears``.
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (2, n)
    """
    return ears + noise_rms * rng.standard_normal(ears.shape)


@dataclass(frozen=True)
class Renderer:
    """Binaural rendering of static sources heard by a moving head.

    Parameters
    ----------
    hrir_set : HrirSet
        At the sample rate of the signals to render.
    block : int, samples
        Filter-update interval (and crossfade length); ≤ 256 at 44.1 kHz.
    sound_speed : float, m/s
    """

    hrir_set: HrirSet
    block: int = 256
    sound_speed: float = 343.0
    aligned: AlignedSpectra = field(init=False, repr=False)

    def __post_init__(self):
        if self.block < 1:
            raise ValueError("block must be at least one sample")
        n_fft = self.block * -(-(2 * self.block + self.hrir_set.n_taps + DELAY_MARGIN) // self.block)
        object.__setattr__(
            self, "aligned", aligned_spectra(self.hrir_set, n_fft, dtype=np.complex64)
        )

    @property
    def fs(self) -> float:
        """Sample rate, Hz."""
        return self.hrir_set.fs

    def render(
        self,
        signal: np.ndarray,
        sources: list[VirtualSource],
        track: PoseTrack,
        start: int = 0,
        stop: int | None = None,
    ) -> np.ndarray:
        """Render ear signals for output samples ``[start, stop)``.

        Parameters
        ----------
        signal : ndarray, shape (n,)
            The source signal, sample 0 emitted at t = 0 (as heard at r₀); zero outside.
        sources : list of VirtualSource
            The direct path and any image sources.
        track : PoseTrack
            The head's poses over time.
        start, stop : int, samples
            Output range; ``stop`` defaults to ``len(signal)``.

        Returns
        -------
        ndarray, shape (2, stop - start)
            Left ear first.
        """
        stop = len(signal) if stop is None else stop
        block, n_fft = self.block, self.aligned.n_fft
        first = (start - n_fft) // block  # earliest block whose output reaches `start`
        last = (stop + block) // block  # latest block whose window starts before `stop`
        lo = (first - 1) * block  # the propagated signal is needed on [lo, hi)
        hi = (last + 1) * block
        n_blocks = last - first + 1
        block_poses = track.at(np.arange(first, last + 1) * block / self.fs)
        propagated = [self._propagate(signal, source, lo, hi, block_poses) for source in sources]
        directions = []
        for source in sources:
            rel = world_to_head(source.position, block_poses)
            directions.append(azimuth(rel[:, 0], rel[:, 1]))
        firs = [None if s.fir is None else sfft.rfft(s.fir, n_fft) for s in sources]
        window = crossfade_window(block).astype(np.float32)

        out = np.zeros((2, hi - lo + n_fft))
        n_parts = n_fft // block
        for b0 in range(0, n_blocks, CHUNK_BLOCKS):
            b1 = min(b0 + CHUNK_BLOCKS, n_blocks)
            spectrum = None
            for x_v, theta, fir, source in zip(propagated, directions, firs, sources, strict=True):
                # segment b covers [lo + b·B, lo + b·B + 2B), centred on block b's pose
                seg = sliding_window_view(x_v[b0 * block : (b1 + 1) * block], 2 * block)[::block]
                x = sfft.rfft(seg * window, n_fft, axis=-1)
                h = spectra_at(self.aligned, theta[b0:b1])
                if fir is not None:
                    h *= fir.astype(h.dtype)
                h *= (source.gain * x)[:, None, :]
                spectrum = h if spectrum is None else spectrum + h
            y = sfft.irfft(spectrum, n_fft, axis=-1)  # (blocks, 2, n_fft)
            nb = b1 - b0
            parts = y.reshape(nb, 2, n_parts, block).transpose(2, 1, 0, 3).reshape(n_parts, 2, -1)
            for j in range(n_parts):
                at = (b0 + j) * block
                out[:, at : at + nb * block] += parts[j]
        return out[:, start - lo : stop - lo]

    def _propagate(
        self, signal: np.ndarray, source: VirtualSource, lo: int, hi: int, block_poses: np.ndarray
    ) -> np.ndarray:
        """The source signal at the centre of the head on samples ``[lo, hi)``.

        Delay ``(r - r₀)/c`` and gain ``r₀/r``, with ``r`` computed at the block centres
        ``lo + B, lo + 2B, …`` and interpolated linearly in between.
        """
        planar = np.hypot(*(np.asarray(source.position)[:, None] - block_poses[:, :2].T))
        r_blocks = np.maximum(np.hypot(planar, source.height), MIN_DISTANCE_M)
        n = np.arange(lo, hi)
        centres = lo + self.block * np.arange(1, len(block_poses) + 1)
        r = np.interp(n, centres, r_blocks)
        r0 = self.hrir_set.distance_m
        delay = (r - r0) / self.sound_speed * self.fs
        return (fractional_delay(signal, n - delay) * (r0 / r)).astype(np.float32)
