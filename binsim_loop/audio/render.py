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
   `binsim_loop.audio.hrir`), by FFT, and the results are overlap-added.

A room is a list of `VirtualSource` (the direct path and its image sources, each with its own gain
and wall filter) rendered through the same machinery: their filtered spectra are summed before the
one inverse FFT per block, so extra image sources cost a forward FFT each.

`Renderer.render_many_sources` is the faster path for many static sources (a room's tens of image
sources): **one** forward FFT per block of the dry source signal is shared by all of them. For
source ``v`` at block ``b`` the propagation delay ``d_v(b)`` (samples, at the block's pose) is split
as ``q·B + rest`` with ``0 ≤ rest < B``; block ``b`` then takes the transformed dry segment of block
``b - q`` and delays it by ``rest`` as a phase ramp (the FFT is ``B`` samples longer than the exact
path's, so the ramp cannot wrap), with the gain ``r₀/r`` of the block. For a static head this is
the exact path with an ideal band-limited fractional delay; for a moving head the delay steps from
block to block and the crossfade smooths the steps (an approximate Doppler shift).

Rendering is exact in chunks: the block grid, and the grid of passes that filter
`CHUNK_BLOCKS` blocks at a time, are tied to absolute sample indices, so rendering ``[a, b)``
and then ``[b, c)`` gives the same samples as rendering ``[a, c)``, bit for bit. That is what
lets a render stream (`binsim_loop.simulation.streaming`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.fft as sfft
from numpy.lib.stride_tricks import sliding_window_view

from binsim_loop.audio.hrir import (
    DELAY_STEPS,
    AlignedSpectra,
    HrirSet,
    aligned_spectra,
    interpolation_weights,
    spectra_at,
)
from binsim_loop.audio.signals import padded_slice
from binsim_loop.constants import DEFAULT_SOUND_SPEED
from binsim_loop.geometry import azimuth, world_to_head

__all__ = [
    "PoseTrack",
    "Renderer",
    "VirtualSource",
    "add_sensor_noise",
    "constant_delay",
    "crossfade_window",
    "fractional_delay",
]

#: Extra FFT room for the interpolated onset delays beyond the HRIR length, samples.
DELAY_MARGIN = 32
#: Blocks filtered per pass: small enough for the arrays to stay in cache.
CHUNK_BLOCKS = 64
#: Closest a source may come to the centre of the head, m (about the head's radius).
MIN_DISTANCE_M = 0.09
#: Blocks per pass of `Renderer.render_many_sources` (its spectra are summed over many sources).
SHARED_CHUNK_BLOCKS = 16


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
    hrirs : HrirSet, optional
        The responses to play this source through instead of the renderer's own, e.g. the ring
        of the file nearest to an image source's elevation (`binsim_loop.audio.hrir.HrirRings`); the
        same sample rate, distance and at most as many taps. Interpolated in azimuth alike.
    """

    position: np.ndarray
    gain: float = 1.0
    fir: np.ndarray | None = None
    height: float = 0.0
    hrirs: HrirSet | None = None


def _sinc_table(half_width: int, n_fractions: int) -> np.ndarray:
    """Kaiser-windowed sinc weights, shape (n_fractions + 1, 2·half_width), for fractions k/n."""
    taps = np.arange(-half_width + 1, half_width + 1)
    x = (np.arange(n_fractions + 1) / n_fractions)[:, None] - taps
    window = np.i0(8.0 * np.sqrt(np.clip(1 - (x / half_width) ** 2, 0, 1))) / np.i0(8.0)
    return (np.sinc(x) * window).astype(np.float32)


#: Half-width of the fractional-delay interpolator (it reads 2·FD_HALF_WIDTH samples).
FD_HALF_WIDTH = 8
#: Fractional delays are rounded to 1/FRACTIONS of a sample (0.02 µs at 44.1 kHz).
FRACTIONS = 1024


def fractional_delay(
    signal: np.ndarray, read_at: np.ndarray, half_width: int = FD_HALF_WIDTH
) -> np.ndarray:
    """Read ``signal`` at fractional sample positions (Kaiser-windowed sinc interpolation).

    Parameters
    ----------
    signal : ndarray, shape (n,), or a streamed signal (`binsim_loop.audio.signals`)
        Zero outside ``[0, n)``.
    read_at : ndarray, shape (m,), samples
        Positions to read at; whole numbers are read exactly.
    half_width : int
        The interpolator uses ``2·half_width`` neighbouring samples.

    Returns
    -------
    ndarray, shape (m,)
    """
    read_at = np.asarray(read_at, dtype=float)
    if len(read_at) == 0:
        return np.zeros(0)
    padded, lo = _padded(signal, read_at.min(), read_at.max(), half_width)
    out = np.empty(len(read_at))
    for c in range(0, len(read_at), _FD_CHUNK):  # chunks whose temporaries stay in cache
        sl = slice(c, c + _FD_CHUNK)
        out[sl] = _interpolate(padded, read_at[sl], half_width, lo)
    return out


def _padded(
    signal: np.ndarray, first: float, last: float, half_width: int
) -> tuple[np.ndarray, int]:
    """The stretch of ``signal`` that reads on ``[first, last]`` need, float32, and its offset.

    ``padded[j] = signal[j + lo]``, zero outside the signal.
    """
    lo = int(np.floor(first)) - half_width
    hi = int(np.floor(last)) + half_width + 2
    return padded_slice(signal, lo, hi).astype(np.float32), lo


def _interpolate(
    padded: np.ndarray, at: np.ndarray, half_width: int, offset: int = 0
) -> np.ndarray:
    """``padded`` read at positions ``at`` (samples, each at least ``half_width`` from the ends).

    ``padded[j]`` is sample ``j + offset`` of the signal and ``at`` are the signal's own
    (absolute) positions, so the fraction of a position does not depend on which stretch was
    cut out: the same position reads the same sample, bit for bit.
    """
    base = np.floor(at)
    index = np.rint((at - base) * FRACTIONS).astype(np.intp)
    # row i of the window view holds padded[i : i + 2·half_width]
    windows = sliding_window_view(padded, 2 * half_width)
    neighbours = windows[base.astype(np.intp) - offset - half_width + 1]
    return np.einsum("ij,ij->i", neighbours, _sinc(half_width)[index])


@functools.lru_cache(maxsize=4)
def _sinc(half_width: int, n_fractions: int = FRACTIONS) -> np.ndarray:
    """The interpolator's table (`_sinc_table`), read-only: a pure function of its arguments."""
    table = _sinc_table(half_width, n_fractions)
    table.flags.writeable = False
    return table


def constant_delay(
    signal: np.ndarray, start: int, stop: int, delay: float, half_width: int = FD_HALF_WIDTH
) -> np.ndarray:
    """``signal`` delayed by a constant ``delay`` on output samples ``[start, stop)``.

    The same interpolator as `fractional_delay` (it gives the same samples), as one short FIR:
    a constant delay is a time-invariant filter.

    Parameters
    ----------
    signal : ndarray, shape (n,), or a streamed signal (`binsim_loop.audio.signals`)
    start, stop : int, samples
    delay : float, samples

    Returns
    -------
    ndarray, shape (stop - start,)
    """
    first = start - delay
    base = int(np.floor(first))
    frac = first - base
    if frac == 0:
        return padded_slice(signal, base, base + stop - start)
    weights = _sinc(half_width)[int(np.rint(frac * FRACTIONS))]
    lo = base - half_width + 1
    stretch = padded_slice(signal, lo, lo + stop - start + 2 * half_width - 1)
    return np.correlate(stretch, weights.astype(float), mode="valid")


#: Samples per pass of the fractional-delay reader (its temporaries then stay in cache).
_FD_CHUNK = 1 << 14


def _linear(n: np.ndarray, first: int, step: int, values: np.ndarray) -> np.ndarray:
    """``values`` (at samples ``first + i·step``) interpolated linearly at ``n``, held beyond.

    Written out rather than `numpy.interp`, whose two code paths (chosen by the array sizes)
    may round differently: a sample must not depend on the stretch it was rendered in.
    """
    u = np.clip((n - first) / step, 0, len(values) - 1)
    i = np.minimum(np.floor(u).astype(np.intp), len(values) - 2)
    w = u - i
    return values[i] * (1 - w) + values[i + 1] * w


def _whole_chunks(first: int, last: int, chunk: int) -> tuple[int, int]:
    """Blocks ``[first, last]`` widened to whole passes of ``chunk`` blocks on an absolute grid.

    A block is then always filtered in the same pass, at the same row of the same batched FFT,
    and its output summed in the same order, whatever range is rendered: rendering in chunks
    of any size gives the same samples bit for bit (a batched FFT of fewer rows can round
    differently), so a render's first seconds do not depend on its length.
    """
    first -= first % chunk
    last += -(last - first + 1) % chunk
    return first, last


def _overlap_add(out: np.ndarray, y: np.ndarray, b0: int, block: int) -> None:
    """Add the blocks' outputs ``y``, shape (nb, 2, n_fft), into ``out`` (2, n) in place.

    Block ``b0 + i`` of the chunk starts at sample ``(b0 + i)·block`` of ``out``; ``n_fft`` is a
    multiple of ``block``, so the sum is a few strided additions.
    """
    nb, _, n_fft = y.shape
    n_parts = n_fft // block
    parts = y.reshape(nb, 2, n_parts, block).transpose(2, 1, 0, 3).reshape(n_parts, 2, -1)
    for j in range(n_parts):
        at = (b0 + j) * block
        out[:, at : at + nb * block] += parts[j]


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

    Notes
    -----
    The renderer owns its tables: the aligned spectra of its own set, built at construction,
    and those of other sets its sources bring (`VirtualSource.hrirs`) and of the shared-FFT
    path, built on first use and keyed by the set's content (`HrirSet.digest`) and FFT size.
    They are derived data: nothing rendered depends on what was rendered before.
    """

    hrir_set: HrirSet
    block: int = 256
    sound_speed: float = DEFAULT_SOUND_SPEED
    aligned: AlignedSpectra = field(init=False, repr=False)
    _tables: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        if self.block < 1:
            raise ValueError("block must be at least one sample")
        n_fft = self.block * -(
            -(2 * self.block + self.hrir_set.n_taps + DELAY_MARGIN) // self.block
        )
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
        signal : ndarray, shape (n,), or a streamed signal (`binsim_loop.audio.signals`)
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
        first, last = _whole_chunks(first, last, CHUNK_BLOCKS)
        lo = (first - 1) * block  # the propagated signal is needed on [lo, hi)
        hi = (last + 1) * block
        n_blocks = last - first + 1
        block_poses = track.at(np.arange(first, last + 1) * block / self.fs)
        # the propagation reads the poses one block beyond either end, so that the distance is
        # interpolated (not held) on the whole of [lo, hi): a sample then does not depend on
        # where the rendered range ends
        edge_poses = track.at(np.arange(first - 1, last + 2) * block / self.fs)
        # a head that only turns: a time-invariant delay. Decided from the whole track, not
        # the range's poses, so that every range of a render takes the same path
        in_place = bool(np.all(track.poses[:, :2] == track.poses[0, :2]))
        propagated = [
            self._propagate(signal, source, lo, hi, edge_poses, in_place) for source in sources
        ]
        directions = []
        for source in sources:
            rel = world_to_head(source.position, block_poses)
            directions.append(azimuth(rel[:, 0], rel[:, 1]))
        firs = [None if s.fir is None else sfft.rfft(s.fir, n_fft) for s in sources]
        window = crossfade_window(block).astype(np.float32)

        out = np.zeros((2, hi - lo + n_fft))
        for b0 in range(0, n_blocks, CHUNK_BLOCKS):
            b1 = min(b0 + CHUNK_BLOCKS, n_blocks)
            spectrum = None
            for x_v, theta, fir, source in zip(propagated, directions, firs, sources, strict=True):
                # segment b covers [lo + b·B, lo + b·B + 2B), centred on block b's pose
                seg = sliding_window_view(x_v[b0 * block : (b1 + 1) * block], 2 * block)[::block]
                x = sfft.rfft(seg * window, n_fft, axis=-1)
                h = spectra_at(self._aligned_for(source), theta[b0:b1])
                if fir is not None:
                    h *= fir.astype(h.dtype)
                h *= (source.gain * x)[:, None, :]
                spectrum = h if spectrum is None else spectrum + h
            _overlap_add(out, sfft.irfft(spectrum, n_fft, axis=-1), b0, block)
        return out[:, start - lo : stop - lo]

    def _propagate(
        self,
        signal: np.ndarray,
        source: VirtualSource,
        lo: int,
        hi: int,
        block_poses: np.ndarray,
        in_place: bool,
    ) -> np.ndarray:
        """The source signal at the centre of the head on samples ``[lo, hi)``.

        Delay ``(r - r₀)/c`` and gain ``r₀/r``, with ``r`` computed at the block centres
        ``lo, lo + B, …, hi`` (``block_poses``, one per centre) and interpolated linearly in
        between; a constant delay when ``in_place`` (the head only turns, on the whole track).
        """
        r_blocks = self._distance(source, block_poses)
        r0 = self.hrir_set.distance_m
        samples_per_m = self.fs / self.sound_speed
        if in_place:  # a head turning in place: a time-invariant delay
            delay = float((r_blocks[0] - r0) * samples_per_m)
            return (constant_delay(signal, lo, hi, delay) * (r0 / r_blocks[0])).astype(np.float32)
        centres = lo + self.block * np.arange(len(block_poses))
        # r is interpolated linearly between the centres (and held beyond them), so the delay
        # stays within its values there
        delays = (r_blocks - r0) * samples_per_m
        padded, p_lo = _padded(signal, lo - delays.max(), hi - 1 - delays.min(), FD_HALF_WIDTH)
        out = np.empty(hi - lo, dtype=np.float32)
        for c in range(lo, hi, _FD_CHUNK):  # chunks whose temporaries stay in cache
            n = np.arange(c, min(c + _FD_CHUNK, hi))
            r = _linear(n, centres[0], self.block, r_blocks)
            read_at = n - (r - r0) * samples_per_m
            heard = _interpolate(padded, read_at, FD_HALF_WIDTH, p_lo)
            out[c - lo : c - lo + len(n)] = heard * (r0 / r)
        return out

    @staticmethod
    def _distance(source: VirtualSource, poses: np.ndarray) -> np.ndarray:
        """Distance from ``source`` to the centre of the head at ``poses`` (m, clamped)."""
        planar = np.hypot(*(np.asarray(source.position)[:, None] - poses[:, :2].T))
        return np.maximum(np.hypot(planar, source.height), MIN_DISTANCE_M)

    def _check_hrirs(self, hrirs: HrirSet) -> None:
        own = self.hrir_set
        if hrirs.fs != own.fs or hrirs.distance_m != own.distance_m or hrirs.n_taps > own.n_taps:
            raise ValueError(
                f"a source's HRIRs ({hrirs.name}) must have the renderer's sample rate and "
                f"distance and at most {own.n_taps} taps"
            )

    def _aligned_for(self, source: VirtualSource) -> AlignedSpectra:
        """The exact path's aligned spectra of a source's HRIRs."""
        if source.hrirs is None or source.hrirs is self.hrir_set:
            return self.aligned
        key = (source.hrirs.digest, self.aligned.n_fft)
        if key not in self._tables:
            self._check_hrirs(source.hrirs)
            self._tables[key] = aligned_spectra(
                source.hrirs, self.aligned.n_fft, dtype=np.complex64
            )
        return self._tables[key]

    def _shared_for(self, hrirs: HrirSet | None) -> AlignedSpectra:
        """`render_many_sources`' aligned spectra (on its longer FFT grid) of a set of HRIRs."""
        hrirs = self.hrir_set if hrirs is None else hrirs
        n_fft = self.aligned.n_fft + self.block
        key = (hrirs.digest, n_fft)
        if key not in self._tables:
            self._check_hrirs(hrirs)
            self._tables[key] = aligned_spectra(hrirs, n_fft, dtype=np.complex64)
        return self._tables[key]

    @property
    def _shared(self) -> _SharedTables:
        """Tables of `render_many_sources`, built on first use."""
        if "shared" in self._tables:
            return self._tables["shared"]
        aligned = self._shared_for(None)
        n_fft = aligned.n_fft
        # room for the largest onset of any set with at most n_taps taps, plus a block
        n_whole = self.hrir_set.n_taps + self.block + 2
        k = np.arange(n_fft // 2 + 1)
        whole = np.exp(-2j * np.pi * np.arange(n_whole)[:, None] * k / n_fft).astype(np.complex64)
        self._tables["shared"] = _SharedTables(aligned, whole)
        return self._tables["shared"]

    def render_many_sources(
        self,
        signal: np.ndarray,
        sources: list[VirtualSource],
        track: PoseTrack,
        start: int = 0,
        stop: int | None = None,
    ) -> np.ndarray:
        """Render many static sources of one signal, sharing one forward FFT per block.

        The same inputs and output as `render`; see the module docstring for the approximation.
        The propagation delay is taken at each block's pose (rounded to 1/DELAY_STEPS of a
        sample together with the HRIR's onset). Exact in chunks, like `render`.

        Parameters
        ----------
        signal : ndarray, shape (n,), or a streamed signal (`binsim_loop.audio.signals`)
            The source signal, sample 0 emitted at t = 0 (as heard at r₀); zero outside.
        sources : list of VirtualSource
            The direct path and any image sources. Their ``fir`` must be shorter than ``block``.
        track : PoseTrack
        start, stop : int, samples
            Output range; ``stop`` defaults to ``len(signal)``.

        Returns
        -------
        ndarray, shape (2, stop - start)
            Left ear first.
        """
        stop = len(signal) if stop is None else stop
        tables = self._shared
        aligned = tables.aligned
        block, n_fft, fs = self.block, aligned.n_fft, self.fs
        r0 = self.hrir_set.distance_m
        first = (start - n_fft) // block  # earliest block whose output reaches `start`
        last = (stop + block) // block  # latest block whose window starts before `stop`
        first, last = _whole_chunks(first, last, SHARED_CHUNK_BLOCKS)
        blocks = np.arange(first, last + 1)
        block_poses = track.at(blocks * block / fs)
        n_blocks = len(blocks)

        # per source and block: which dry segment, the remaining delay, gain, HRTF weights
        plans = []
        for source in sources:
            if source.fir is not None and len(source.fir) >= block:
                raise ValueError(f"a source's fir has {len(source.fir)} taps, expected < {block}")
            r = self._distance(source, block_poses)
            q = np.floor((r - r0) / self.sound_speed * fs / block).astype(np.int64)
            # block b's segment reaches the ears centred on b·B + rest: take the pose there
            poses = block_poses
            for _ in range(2):
                rest = (r - r0) / self.sound_speed * fs - q * block
                poses = track.at((blocks * block + rest) / fs)
                r = self._distance(source, poses)
            rest = (r - r0) / self.sound_speed * fs - q * block
            rel = world_to_head(source.position, poses)
            hrtfs = self._shared_for(source.hrirs)
            lower, upper, w = interpolation_weights(hrtfs.azimuths, azimuth(rel[:, 0], rel[:, 1]))
            onsets = (1 - w[:, None]) * hrtfs.onsets[lower] + w[:, None] * hrtfs.onsets[upper]
            steps = np.rint((onsets + rest[:, None]) * DELAY_STEPS).astype(np.int64)
            steps = np.clip(steps, 0, DELAY_STEPS * len(tables.whole_delays) - 1)
            whole, fraction = np.divmod(steps, DELAY_STEPS)
            shape = np.ones(n_fft // 2 + 1, np.complex64) * np.float32(source.gain)
            if source.fir is not None:
                shape *= sfft.rfft(source.fir, n_fft).astype(np.complex64)
            plans.append(
                (
                    hrtfs,
                    blocks - q,
                    lower,
                    w.astype(np.float32),
                    whole,
                    fraction,
                    (r0 / r).astype(np.float32),
                    shape,
                )
            )
        window = crossfade_window(block).astype(np.float32)

        lo = (first - 1) * block  # block b's output starts at (b - 1)·B
        out = np.zeros((2, (n_blocks + 1) * block + n_fft))
        for b0 in range(0, n_blocks, SHARED_CHUNK_BLOCKS):
            b1 = min(b0 + SHARED_CHUNK_BLOCKS, n_blocks)
            seg_lo = min(int(p[1][b0:b1].min()) for p in plans)
            seg_hi = max(int(p[1][b0:b1].max()) for p in plans) + 1
            # dry segment k covers samples [(k - 1)·B, (k + 1)·B), zero outside the signal
            dry = padded_slice(signal, (seg_lo - 1) * block, (seg_hi + 1) * block)
            dry = dry.astype(np.float32)
            seg = sliding_window_view(dry, 2 * block)[::block]
            spectra_dry = sfft.rfft(seg * window, n_fft, axis=-1)  # (segments, bins)
            spectrum = np.zeros((b1 - b0, 2, n_fft // 2 + 1), np.complex64)
            for hrtfs, seg_index, lower, w, whole, fraction, gain, shape in plans:
                low = lower[b0:b1]
                h = hrtfs.steps[low]
                h *= w[b0:b1, None, None]
                h += hrtfs.spectra[low]
                h *= tables.whole_delays[whole[b0:b1]]
                h *= aligned.fraction_delays[fraction[b0:b1]]
                x = spectra_dry[seg_index[b0:b1] - seg_lo]
                x *= gain[b0:b1, None]
                x *= shape
                h *= x[:, None, :]
                spectrum += h
            _overlap_add(out, sfft.irfft(spectrum, n_fft, axis=-1), b0, block)
        return out[:, start - lo : stop - lo]


@dataclass(frozen=True)
class _SharedTables:
    """What `Renderer.render_many_sources` precomputes: HRTFs on its longer FFT grid.

    Attributes
    ----------
    aligned : AlignedSpectra
        On ``n_fft`` = the exact path's FFT length + ``block``.
    whole_delays : ndarray, shape (n_whole, n_fft // 2 + 1), complex64
        Phase ramps of 0, 1, … samples: up to the largest onset + ``block`` + 1.
    """

    aligned: AlignedSpectra
    whole_delays: np.ndarray
