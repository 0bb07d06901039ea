"""What a source plays, as recipes: band-passed noise or a WAV file, and when it plays.

A recipe is frozen and small (it pickles to a worker with the scene); ``signal(fs, n, rng)``
makes the streamed signal of a run (`binsim_loop.audio.signals`, `binsim_loop.audio.wav`), its
randomness drawn from the run's generator.

Examples
--------
>>> import numpy as np
>>> from binsim_loop.audio.source import NoiseSignal
>>> noise = NoiseSignal(center_hz=1000.0, bandwidth_hz=1000.0)
>>> x = noise.signal(44100, 44100, np.random.default_rng(1))
>>> x.samples(0, 4).shape
(4,)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binsim_loop.audio.activity import Activity, GatedSignal, envelope_activity
from binsim_loop.audio.signals import BandpassNoise, noise_key

__all__ = ["FileSignal", "NoiseSignal", "Source"]


@dataclass(frozen=True)
class NoiseSignal:
    """White Gaussian noise band-passed to ``center_hz ± bandwidth_hz / 2``, unit RMS.

    Attributes
    ----------
    center_hz, bandwidth_hz : float, Hz
    """

    center_hz: float = 1000.0
    bandwidth_hz: float = 1000.0

    def signal(self, fs: float, n_samples: int, rng: np.random.Generator) -> BandpassNoise:
        """The run's noise, ``n_samples`` long, its key drawn from ``rng``."""
        return BandpassNoise(fs, self.center_hz, self.bandwidth_hz, noise_key(rng), n_samples)


@dataclass(frozen=True)
class FileSignal:
    """A WAV (any libsndfile format), mono-mixed, resampled, at unit RMS.

    Attributes
    ----------
    path : str
    loop : bool
        Repeat a file shorter than the run.
    """

    path: str
    loop: bool = True

    def signal(self, fs: float, n_samples: int, rng: np.random.Generator):
        """The file as a streamed signal (`binsim_loop.audio.wav.open_wav_signal`)."""
        from binsim_loop.audio.wav import open_wav_signal

        return open_wav_signal(Path(self.path), fs, n_samples, loop=self.loop)


@dataclass(frozen=True)
class Source:
    """A point source: where it is, what it plays and when.

    Attributes
    ----------
    position : ndarray, shape (2,), m
        ``(y, z)`` in the world frame F_0.
    signal : NoiseSignal or FileSignal
    activity : Activity or "signal"
        When it plays: on-intervals on its clock (`Activity`; the signal is gated), or
        ``"signal"``: its own envelope says (nothing is gated).
    level_db : float, dB
        Its level against the other sources of a scene (the signal's unit RMS times
        ``10^(level_db / 20)``); a source heard alone is heard the same at any level, since
        the sensor noise refers to the ears' power.
    name : str
        What a scene with several sources calls it (its records, plots and summaries).
    """

    position: tuple[float, float]
    signal: NoiseSignal | FileSignal = NoiseSignal()
    activity: Activity | str = Activity()
    level_db: float = 0.0
    name: str = ""

    @property
    def gain(self) -> float:
        """The amplitude factor of ``level_db``."""
        return float(10 ** (self.level_db / 20))

    def played(self, fs: float, n_samples: int, rng: np.random.Generator):
        """The run's signal as it plays, the signal itself and its activity.

        Returns
        -------
        heard : streamed signal
            Gated by the activity's intervals (the signal itself when it always plays or
            follows its own envelope).
        signal : streamed signal
            The source playing throughout (what the SNR refers to).
        activity : Activity
            Resolved: a file's envelope read for ``"signal"``.
        """
        signal = self.signal.signal(fs, n_samples, rng)
        if self.activity == "signal":
            if not isinstance(self.signal, FileSignal):  # noise has no pauses
                return signal, signal, Activity()
            period = signal.n_frames if signal.loop else None
            return signal, signal, envelope_activity(signal, fs, n_samples, period=period)
        if self.activity.always:
            return signal, signal, self.activity
        return GatedSignal(signal, self.activity, fs), signal, self.activity
