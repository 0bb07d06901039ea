"""When the source plays: on-intervals, the gate they put on a signal, a signal's own envelope.

A source's **activity** is a set of on-intervals on the source's own clock (the time it emits,
seconds from the start; the head hears each instant ``(r - r₀)/c`` later, see
`binsim_loop.audio.render`). `Activity` is either *always* (no intervals: the signal plays as it
is) or a tuple of disjoint, increasing ``(t_on, t_off)`` intervals, possibly empty (a source
that never plays).

`GatedSignal` multiplies a signal by the activity's gate: 1 inside an interval, 0 outside, with
a raised-cosine ramp of `RAMP_S` inside each edge, so that switching makes no click. It streams
like any signal of `binsim_loop.audio.signals` (random access, exact in chunks).

`envelope_activity` reads the on-intervals off a signal's own envelope (a WAV with pauses): the
frames of `ENVELOPE_FRAME_S` whose RMS is within `ENVELOPE_FLOOR_DB` of the signal's RMS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binsim_loop.audio.signals import padded_slice

__all__ = [
    "ENVELOPE_FLOOR_DB",
    "ENVELOPE_FRAME_S",
    "RAMP_S",
    "Activity",
    "GatedSignal",
    "envelope_activity",
]

#: Length of the raised-cosine ramp at each edge of an on-interval, s (inside the interval).
RAMP_S = 0.005
#: Frame of the envelope that `envelope_activity` reads, s.
ENVELOPE_FRAME_S = 0.02
#: A frame plays when its RMS is within this of the whole signal's RMS, dB.
ENVELOPE_FLOOR_DB = -30.0


@dataclass(frozen=True)
class Activity:
    """When a source plays.

    Attributes
    ----------
    on_s : tuple of (float, float), or None
        Disjoint on-intervals ``(t_on, t_off)``, increasing, seconds of the source's clock;
        None: the source always plays (the signal as it is). An empty tuple: it never plays.
    """

    on_s: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self):
        if self.on_s is None:
            return
        on = tuple((float(a), float(b)) for a, b in self.on_s)
        for (a, b), nxt in zip(on, on[1:] + ((np.inf, np.inf),), strict=False):
            if not (np.isfinite(a) and np.isfinite(b) and 0 <= a < b <= nxt[0]):
                raise ValueError(f"on-interval ({a:g}, {b:g}) is not increasing and disjoint")
        object.__setattr__(self, "on_s", on)

    @property
    def always(self) -> bool:
        """Whether the source plays throughout (no gate)."""
        return self.on_s is None

    @property
    def never(self) -> bool:
        """Whether the source never plays."""
        return self.on_s is not None and len(self.on_s) == 0

    def plays(self, t_s) -> np.ndarray:
        """Whether the source plays at the times ``t_s`` (source clock).

        Parameters
        ----------
        t_s : float or ndarray, shape (n,), s

        Returns
        -------
        ndarray of bool, shape (n,)
        """
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        if self.on_s is None:
            return np.ones(t.shape, dtype=bool)
        if not self.on_s:
            return np.zeros(t.shape, dtype=bool)
        on = np.array(self.on_s)
        i = np.searchsorted(on[:, 0], t, side="right") - 1  # the last interval starting by t
        inside = (i >= 0) & (t < on[np.maximum(i, 0), 1])
        return inside

    def gate(self, lo: int, hi: int, fs: float, ramp_s: float = RAMP_S) -> np.ndarray:
        """The gain on source samples ``[lo, hi)``: 1 inside the intervals, 0 outside.

        Each edge ramps as a raised cosine over ``ramp_s`` inside its interval (over half the
        interval when it is shorter than two ramps).

        Parameters
        ----------
        lo, hi : int, samples
        fs : float, Hz
        ramp_s : float, s

        Returns
        -------
        ndarray, shape (hi - lo,)
            In [0, 1]; all ones when the source always plays.
        """
        if self.on_s is None:
            return np.ones(hi - lo)
        out = np.zeros(hi - lo)
        t_lo, t_hi = lo / fs, hi / fs
        for a, b in self.on_s:
            if b <= t_lo or a >= t_hi:
                continue
            s, e = max(int(np.floor(a * fs)), lo), min(int(np.ceil(b * fs)), hi)
            t = np.arange(s, e) / fs
            ramp = min(ramp_s, (b - a) / 2)
            x = np.clip(np.minimum(t - a, b - t) / ramp, 0.0, 1.0) if ramp > 0 else 1.0
            out[s - lo : e - lo] = 0.5 - 0.5 * np.cos(np.pi * x)
        return out

    def to_json(self) -> str | list:
        """``"always"`` or the list of ``[t_on, t_off]`` (what ``render.json`` records)."""
        return "always" if self.on_s is None else [list(pair) for pair in self.on_s]


@dataclass(frozen=True)
class GatedSignal:
    """A signal switched on and off by an `Activity`: ``signal[n] · gate[n]``.

    Attributes
    ----------
    signal : ndarray, shape (n,), or an object with ``samples(lo, hi)`` and ``len()``
    activity : Activity
    fs : float, Hz
    """

    signal: object
    activity: Activity
    fs: float

    def __len__(self) -> int:
        return len(self.signal)

    def samples(self, lo: int, hi: int) -> np.ndarray:
        """The gated signal on samples ``[lo, hi)``, zero outside the signal.

        Parameters
        ----------
        lo, hi : int, samples

        Returns
        -------
        ndarray, shape (hi - lo,)
        """
        gate = self.activity.gate(lo, hi, self.fs)
        if not np.any(gate):
            return gate
        return padded_slice(self.signal, lo, hi) * gate


def envelope_activity(
    signal,
    fs: float,
    n_samples: int,
    frame_s: float = ENVELOPE_FRAME_S,
    floor_db: float = ENVELOPE_FLOOR_DB,
    period: int | None = None,
) -> Activity:
    """The on-intervals of a signal read off its own envelope.

    A frame of ``frame_s`` plays when its RMS is at least ``floor_db`` relative to the RMS of
    the signal over ``[0, n_samples)`` (over one period when ``period`` is given); consecutive
    playing frames make one interval.

    Parameters
    ----------
    signal : ndarray, shape (n,), or an object with ``samples(lo, hi)``
    fs : float, Hz
    n_samples : int
        The span to read, samples.
    frame_s : float, s
    floor_db : float, dB
    period : int, optional
        The signal repeats with this period (a looped file): the envelope of one period is
        read and repeated.

    Returns
    -------
    Activity
        Never `Activity.always`: the intervals found (none for a silent signal).
    """
    frame = max(int(round(frame_s * fs)), 1)
    span = n_samples if period is None else min(period, n_samples)
    n_frames = -(-span // frame)
    power = np.zeros(n_frames)
    step = frame * max(1, (1 << 18) // frame)  # read in blocks of whole frames
    for lo in range(0, n_frames * frame, step):
        hi = min(lo + step, n_frames * frame)
        x = padded_slice(signal, lo, hi)[: min(hi, span) - lo]
        x = np.concatenate([x, np.zeros(hi - lo - len(x))])
        power[lo // frame : hi // frame] = np.mean(x.reshape(-1, frame) ** 2, axis=1)
    mean_power = float(np.sum(power * frame) / max(span, 1))
    on = power >= mean_power * 10 ** (floor_db / 10) if mean_power > 0 else power > 0
    starts = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int)])) == 1)
    stops = np.flatnonzero(np.diff(np.concatenate([on.astype(int), [0]])) == -1) + 1
    intervals = [
        (s * frame / fs, min(e * frame, span) / fs) for s, e in zip(starts, stops, strict=True)
    ]
    if period is not None and period < n_samples:
        repeated = []
        for r in range(-(-n_samples // period)):
            shift = r * period / fs
            for a, b in intervals:
                a, b = a + shift, min(b + shift, n_samples / fs)
                if a < b:
                    repeated.append((a, b))
        intervals = _merged(repeated)
    return Activity(tuple(intervals))


def _merged(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Touching intervals joined (a loop whose end and start both play)."""
    out: list[list[float]] = []
    for a, b in intervals:
        if out and a <= out[-1][1] + 1e-12:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]
