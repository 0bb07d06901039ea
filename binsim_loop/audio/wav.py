"""WAV reading and writing (the I/O edge for audio)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from binsim_loop.audio.signals import resample_signal
from binsim_loop.errors import AudioFileError
from binsim_loop.outputs import replacing

__all__ = ["PEAK_LEVEL", "read_mono_wav", "write_binaural_wav"]

#: Peak level of written WAV files, relative to full scale (-1 dBFS): never clipped.
PEAK_LEVEL = 10 ** (-1 / 20)


def read_mono_wav(path: str | Path, fs: float) -> np.ndarray:
    """Read a WAV (or any libsndfile format), mix it down to mono and resample it to ``fs``.

    Parameters
    ----------
    path : str or Path
    fs : float, Hz

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    AudioFileError
        The file is missing, unreadable, empty or silent.
    """
    import soundfile

    path = Path(path)
    if not path.is_file():
        raise AudioFileError(f"{path}: no such audio file")
    try:
        data, file_fs = soundfile.read(str(path), dtype="float64", always_2d=True)
    except Exception as error:  # libsndfile's errors
        raise AudioFileError(f"{path}: not a readable audio file ({error})") from None
    if data.size == 0:
        raise AudioFileError(f"{path}: the file holds no samples")
    mono = data.mean(axis=1)
    if not np.any(mono):
        raise AudioFileError(f"{path}: the file is silent")
    try:
        return resample_signal(mono, float(file_fs), fs)
    except ValueError as error:
        raise AudioFileError(f"{path}: {error}") from None


def write_binaural_wav(path: str | Path, ears: np.ndarray, fs: float) -> float:
    """Write ear signals scaled to a peak of `PEAK_LEVEL`, atomically.

    The file is written under a temporary name and renamed, so an interrupted run never leaves a
    truncated WAV that looks whole.

    Parameters
    ----------
    path : str or Path
    ears : ndarray, shape (2, n)
        Left ear first.
    fs : float, Hz

    Returns
    -------
    float
        The gain applied (file = gain × ``ears``).
    """
    import soundfile

    path = Path(path)
    peak = float(np.max(np.abs(ears))) if ears.size else 0.0
    gain = PEAK_LEVEL / peak if peak > 0 else 1.0
    with replacing(path) as tmp:
        soundfile.write(str(tmp), (gain * ears).T, int(round(fs)), subtype="PCM_24", format="WAV")
    return gain
