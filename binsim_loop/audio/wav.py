"""WAV reading and writing (the I/O edge for audio), both in blocks.

Reading: `open_wav_signal` checks a file in one pass over blocks (finite, not all zero),
mixes it down to mono and gives a streamed signal (`WavSignal`) that the renderer reads
stretch by stretch: a file at the render's rate is read from disk by seeking, one at another
rate is resampled whole once (memory bounded by the file, not by the render's length).

Writing: `write_binaural_stream` writes blocks of ear signals as they are rendered, scaled by a
gain fixed up front (`gain_for_level`), atomically.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binsim_loop.audio.signals import resample_signal
from binsim_loop.errors import AudioFileError
from binsim_loop.notices import note
from binsim_loop.outputs import replacing

__all__ = [
    "HEADROOM_DB",
    "PEAK_LEVEL",
    "WavSignal",
    "WavStats",
    "gain_for_level",
    "open_wav_signal",
    "read_mono_wav",
    "write_binaural_stream",
    "write_binaural_wav",
]

#: Full scale less 1 dB: the level the WAV's scale aims its headroom at.
PEAK_LEVEL = 10 ** (-1 / 20)
#: Headroom between the bound on the ears' RMS and `PEAK_LEVEL`, dB: Gaussian noise passes
#: 5.6 σ (15 dB) about once in 10⁸ samples, and its RMS at the ears stays below the bound.
HEADROOM_DB = 15.0
#: Frames per read when a WAV is checked.
READ_BLOCK = 1 << 16


def gain_for_level(level: float, crest_db: float = HEADROOM_DB) -> float:
    """The WAV's scale for ears whose RMS is at most ``level``: fixed before the first sample.

    ``gain = PEAK_LEVEL / (10^(crest_db/20) · level)``: the file's RMS stays at least
    ``crest_db`` below -1 dBFS, so clipping needs a peak ``crest_db`` above the bound on the
    RMS (`write_binaural_stream` counts any clipped sample).

    Parameters
    ----------
    level : float
        Bound on the RMS of the ear signals, in their units (> 0).
    crest_db : float, dB
        Headroom for the peaks: `HEADROOM_DB`, or a recording's own crest factor if larger.

    Returns
    -------
    float
        File = gain × ears.
    """
    if not level > 0:
        raise ValueError(f"level {level!r} must be positive")
    return PEAK_LEVEL / (10 ** (crest_db / 20) * level)


@dataclass(frozen=True)
class WavSignal:
    """A WAV file as a streamed mono source signal at unit RMS (see `open_wav_signal`).

    Attributes
    ----------
    path : Path
    n_frames : int
        The file's length at the render's rate, samples.
    rms : float
        The file's RMS (mono, at the render's rate); samples are divided by it.
    crest : float
        The file's peak over its RMS (the signal's peak, at unit RMS).
    n_samples : int
        The signal's length: zero from there on.
    loop : bool
        Repeat the file to fill ``n_samples``; otherwise silence after its end.
    data : ndarray, shape (n_frames,), optional
        The resampled file in memory (None: read from disk, at the render's rate).
    """

    path: Path
    n_frames: int
    rms: float
    crest: float
    n_samples: int
    loop: bool = True
    data: np.ndarray | None = None

    def __len__(self) -> int:
        return self.n_samples

    def _file(self, a: int, b: int) -> np.ndarray:
        """The file's mono samples ``[a, b)``, ``0 ≤ a ≤ b ≤ n_frames``."""
        if self.data is not None:
            return self.data[a:b]
        import soundfile

        with soundfile.SoundFile(str(self.path)) as f:
            f.seek(a)
            return f.read(b - a, dtype="float64", always_2d=True).mean(axis=1)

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
        if not self.loop:
            b = min(b, self.n_frames)
        while a < b:  # one run of the file per period
            start = a % self.n_frames
            take = min(b - a, self.n_frames - start)
            out[a - lo : a - lo + take] = self._file(start, start + take)
            a += take
        return out / self.rms


def open_wav_signal(path: str | Path, fs: float, n_samples: int, loop: bool = True) -> WavSignal:
    """Check a WAV (or any libsndfile format) and stream it as a mono signal at ``fs``.

    One pass over the file in blocks checks that its samples are finite and not all zero and
    measures its RMS. More than one channel is mixed down (their mean), a file at another
    rate is resampled whole (polyphase); each says so in a note on standard error.

    Parameters
    ----------
    path : str or Path
    fs : float, Hz
        The render's rate.
    n_samples : int
        The signal's length (looped or padded to it).
    loop : bool

    Returns
    -------
    WavSignal

    Raises
    ------
    AudioFileError
        The file is missing, unreadable, empty, silent or holds NaN or infinite samples, or
        its rate cannot be resampled to ``fs``.
    """
    import soundfile

    path = Path(path)
    if not path.is_file():
        raise AudioFileError(f"{path}: no such audio file")
    try:
        f = soundfile.SoundFile(str(path))
    except Exception as error:  # libsndfile's errors
        raise AudioFileError(f"{path}: not a readable audio file ({error})") from None
    with f:
        file_fs, channels, frames = float(f.samplerate), f.channels, f.frames
        resample = file_fs != fs
        power, peak, kept = 0.0, 0.0, []
        for block in f.blocks(READ_BLOCK, dtype="float64", always_2d=True):
            if not np.all(np.isfinite(block)):
                raise AudioFileError(f"{path}: the file holds NaN or infinite samples")
            mono = block.mean(axis=1)
            peak = max(peak, float(np.abs(mono).max(initial=0.0)))
            power += float(np.sum(mono**2))
            if resample:
                kept.append(mono)
    if frames == 0:
        raise AudioFileError(f"{path}: the file holds no samples")
    if peak == 0:
        raise AudioFileError(f"{path}: the file is silent (every sample is zero)")
    if channels > 1:
        note(f"{path}: {channels} channels, mixed down to mono")
    data = None
    if resample:
        try:
            data = resample_signal(np.concatenate(kept), file_fs, fs)
        except ValueError as error:
            raise AudioFileError(f"{path}: {error}") from None
        note(f"{path}: {file_fs:g} Hz, resampled to {fs:g} Hz")
        data.flags.writeable = False
        frames, power = len(data), float(np.sum(data**2))
        peak = float(np.abs(data).max())
    rms = float(np.sqrt(power / frames))
    return WavSignal(path, frames, rms, peak / rms, n_samples, loop, data)


def read_mono_wav(path: str | Path, fs: float) -> np.ndarray:
    """A WAV file, checked, mixed down to mono and at ``fs``, collected (`open_wav_signal`).

    Parameters
    ----------
    path : str or Path
    fs : float, Hz

    Returns
    -------
    ndarray, shape (n,)
        In the file's units (not normalised).
    """
    wav = open_wav_signal(path, fs, n_samples=0)
    wav = WavSignal(wav.path, wav.n_frames, 1.0, wav.crest, wav.n_frames, False, wav.data)
    return wav.samples(0, wav.n_frames)


@dataclass(frozen=True)
class WavStats:
    """What `write_binaural_stream` wrote.

    Attributes
    ----------
    n_frames : int
        Samples per ear.
    gain : float
        File = gain × ears.
    peak : float
        Largest magnitude before clipping, relative to full scale.
    clipped : int
        Samples (over both ears) beyond full scale, clipped to it.
    """

    n_frames: int
    gain: float
    peak: float
    clipped: int


def write_binaural_stream(
    path: str | Path, blocks: Iterable[np.ndarray], fs: float, gain: float
) -> WavStats:
    """Write blocks of ear signals, scaled by ``gain``, as one 24-bit WAV, atomically.

    Each block is scaled and written as it comes, so memory holds one block. The file is
    written under a temporary name and renamed when the last block is in: an interrupted or
    failed render (the blocks raise) never leaves a truncated WAV that looks whole.

    Parameters
    ----------
    path : str or Path
    blocks : iterable of ndarray, shape (2, m)
        Consecutive ear signals, left ear first.
    fs : float, Hz
    gain : float
        Fixed up front (`gain_for_level`); samples beyond full scale are clipped and counted.

    Returns
    -------
    WavStats
    """
    import soundfile

    n, peak, clipped = 0, 0.0, 0
    with replacing(Path(path)) as tmp:
        with soundfile.SoundFile(
            str(tmp), "w", int(round(fs)), 2, subtype="PCM_24", format="WAV"
        ) as f:
            for block in blocks:
                scaled = gain * np.asarray(block, dtype=float)
                magnitude = np.abs(scaled)
                if scaled.size:
                    peak = max(peak, float(magnitude.max()))
                clipped += int(np.count_nonzero(magnitude > 1.0))
                f.write(np.clip(scaled, -1.0, 1.0).T)
                n += scaled.shape[1]
    return WavStats(n, gain, peak, clipped)


def write_binaural_wav(path: str | Path, ears: np.ndarray, fs: float, gain: float) -> WavStats:
    """Write ear signals in memory to a 2-channel 24-bit PCM WAV (`write_binaural_stream` of one block).

    Parameters
    ----------
    path : str or Path
        Written to a temporary name beside it, then renamed.
    ears : ndarray, shape (2, n)
        Left ear first.
    fs : float, Hz
    gain : float
        File = gain × ears; samples beyond full scale are clipped (and counted).

    Returns
    -------
    WavStats
        ``n_frames``, ``gain``, ``peak`` (before clipping, of full scale) and ``clipped``.
    """
    return write_binaural_stream(path, [ears], fs, gain)
