"""Several sources heard together: their signals played side by side, their renders summed.

A scene with several sources renders each along its own paths (in free field its direct path;
in a room its own image sources and its own late tail) and sums the ear signals, each scaled by
its source's level (`binsim_loop.audio.source.Source.level_db`). Sound adds linearly at the
ears, so the sum is exactly what one render of all of them would give.

- `Mix`: the sources' streamed signals, one per source, as the renderer of a mixture takes them.
- `played_together`: each source's signal as it plays and as it would play throughout
  (`binsim_loop.audio.source.Source.played`), drawn in the sources' order from one generator.
- `render_mix`: the sum of the sources' renders.

Examples
--------
Two sources in free field, the sum of their renders:

>>> import numpy as np
>>> from binsim_loop.audio.mix import Mix, render_mix
>>> def alone(signal, track, start, stop):  # a stand-in renderer: the signal at both ears
...     return np.vstack([signal[start:stop]] * 2)
>>> mix = Mix((np.ones(4), np.arange(4.0)))
>>> render_mix((alone, alone), (1.0, 0.5), mix, None, 0, 4)
array([[1. , 1.5, 2. , 2.5],
       [1. , 1.5, 2. , 2.5]])
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from binsim_loop.audio.activity import Activity

__all__ = ["Mix", "played_together", "render_mix"]


@dataclass(frozen=True, eq=False)
class Mix:
    """The signals of several sources, in the scene's order of its sources.

    Attributes
    ----------
    signals : tuple
        One streamed signal (`binsim_loop.audio.signals`) or array, shape (n,), per source.
    """

    signals: tuple

    def __len__(self) -> int:
        return max(len(s) for s in self.signals)


def played_together(
    sources: Sequence, fs: float, n_samples: int, rng: np.random.Generator
) -> tuple[Mix, Mix, tuple[Activity, ...]]:
    """Every source's signal as it plays, the signals themselves, and when each plays.

    Each source draws from ``rng`` in turn (`binsim_loop.audio.source.Source.played`), so the
    first source draws what it would draw alone.

    Parameters
    ----------
    sources : sequence of Source
    fs : float, Hz
    n_samples : int
    rng : numpy.random.Generator

    Returns
    -------
    heard : Mix
        The signals gated by their activities.
    playing : Mix
        The signals playing throughout (what the SNR refers to); ``heard`` itself when no
        source is gated.
    activities : tuple of Activity
        Resolved, one per source.
    """
    heard, playing, activities = [], [], []
    for source in sources:
        h, p, a = source.played(fs, n_samples, rng)
        heard.append(h)
        playing.append(p)
        activities.append(a)
    heard_mix = Mix(tuple(heard))
    ungated = all(h is p for h, p in zip(heard, playing, strict=True))
    return heard_mix, heard_mix if ungated else Mix(tuple(playing)), tuple(activities)


def render_mix(
    parts: Sequence[Callable],
    gains: Sequence[float],
    mix: Mix,
    track,
    start: int,
    stop: int,
) -> np.ndarray:
    """The ear signals of several sources: each rendered alone, scaled by its gain, summed.

    Parameters
    ----------
    parts : sequence of callable
        ``part(signal, track, start, stop)``: one source's clean ears, shape (2, stop - start)
        (its direct path, or its image sources and tail in a room).
    gains : sequence of float
        Each source's amplitude factor.
    mix : Mix
        The signals, one per part.
    track : PoseTrack
    start, stop : int, samples

    Returns
    -------
    ndarray, shape (2, stop - start)
        Left ear first.
    """
    out = None
    for part, gain, signal in zip(parts, gains, mix.signals, strict=True):
        ears = part(signal, track, start, stop)
        if gain != 1.0:
            ears = gain * ears
        out = ears if out is None else out + ears
    return out
