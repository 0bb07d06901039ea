"""Streamed renders of a scenario's scripted motion (``binsim-loop render``), block by block.

One path: `render_stream` sets a render up (its source signal streams, see
`binsim_loop.audio.signals`) and `RenderStream.blocks` renders, adds the sensor noise and
yields the ears block after block; the command line writes each block to the WAV as it comes
(`binsim_loop.audio.wav.write_binaural_stream`), `RenderStream.collect` keeps them in memory
(`render_scenario`). Memory is bounded by the block
(`STREAM_BLOCK`) and the HRIR length, not by the duration; the blocks are on a grid of absolute
samples, so a render's first seconds do not depend on its length.

Three things are fixed before the first block, so that nothing waits for the end:

- **the sensor noise** (``audio.snr_db``): its RMS is set by the clean ears' power over the
  first `SNR_REFERENCE_S` seconds (or the whole render if shorter), the source playing (its
  ``source.activity`` aside), as the closed loop sets it by its first step;
- **the source's length**: it plays on `SOURCE_RUN_ON_S` past the render's end, so a render is
  the first part of any longer one, bit for bit;
- **the WAV's scale** (`wav_gain`): from a bound on the ears' RMS, the source's (unit) RMS ×
  the HRIR set's largest gain in the source's band × ``r₀/r`` at the nearest the scripted head
  comes to the source, plus the sensor noise's RMS, with `binsim_loop.audio.wav.HEADROOM_DB`
  (or a recording's crest factor) of headroom for the peaks. A sample beyond full scale is
  clipped, counted and reported (none in a one-hour render of `render_circle.toml`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from binsim_loop.audio.activity import Activity
from binsim_loop.audio.hrir import HrirSet, peak_gain
from binsim_loop.audio.render import MIN_DISTANCE_M, PoseTrack
from binsim_loop.audio.signals import SensorNoise, noise_key
from binsim_loop.audio.wav import HEADROOM_DB, WavSignal, gain_for_level
from binsim_loop.errors import UserError
from binsim_loop.scenario import Scenario
from binsim_loop.simulation.build import (
    initial_pose,
    render_duration_s,
    scene_from_scenario,
    scripted_track,
)
from binsim_loop.simulation.checks import check_render

__all__ = [
    "SNR_REFERENCE_S",
    "SOURCE_RUN_ON_S",
    "STREAM_BLOCK",
    "RenderResult",
    "RenderStream",
    "nearest_distance",
    "render_scenario",
    "render_stream",
    "wav_gain",
]

#: Output samples per streamed block (about 6 s at 44.1 kHz).
STREAM_BLOCK = 1 << 18
#: The sensor noise's RMS refers to the clean ears' power over the first this many seconds, s.
SNR_REFERENCE_S = 1.0
#: The source plays on this long past the render's end, s: the last samples then hear what a
#: longer render hears there (the fractional delays, a nearing source and the HRIRs' onset
#: interpolation read a little ahead), so a render is the first part of any longer one.
SOURCE_RUN_ON_S = 1.0


def nearest_distance(track: PoseTrack, point: np.ndarray) -> float:
    """The least distance from ``point`` to the head's centre along ``track``.

    The positions are linear between the track's times (clamped outside), so the least
    distance is the least over its segments, each in closed form.

    Parameters
    ----------
    track : PoseTrack
    point : ndarray, shape (2,), m

    Returns
    -------
    float, m
    """
    p = track.poses[:, :2]
    a, b = p[:-1], p[1:]
    d = b - a
    length2 = np.sum(d**2, axis=1)
    t = np.clip(np.sum((point - a) * d, axis=1) / np.where(length2 > 0, length2, 1), 0, 1)
    closest = np.vstack([a + t[:, None] * d, p[-1:]])
    return float(np.min(np.hypot(*(closest - point).T)))


def wav_gain(
    scenario: Scenario, hrir_set: HrirSet, distance_m: float, noise_rms: float, signal=None
) -> float:
    """The WAV's scale, fixed up front (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    hrir_set : HrirSet
        The set the ears hear through.
    distance_m : float, m
        The nearest the head comes to the source (`nearest_distance`; in the closed loop, the
        distance at the start).
    noise_rms : float
        The sensor noise's RMS (0 without).
    signal : optional
        The source signal; a `WavSignal`'s crest factor widens the headroom.

    Returns
    -------
    float
        File = gain × ears.

    Notes
    -----
    With ``[[sources]]``, ``distance_m`` and ``signal`` are sequences, one per source, and the
    bound is the sum of the sources' bounds, each at its level (``level_db``).
    """
    if scenario.sources is None:
        level, crest_db = _source_level(scenario.source, hrir_set, distance_m, signal)
        return gain_for_level(level + noise_rms, crest_db)
    parts = [
        _source_level(src, hrir_set, d, x)
        for src, d, x in zip(scenario.sources, distance_m, signal, strict=True)
    ]
    gains = [10 ** (src.level_db / 20) for src in scenario.sources]
    level = sum(g * p[0] for g, p in zip(gains, parts, strict=True)) + noise_rms
    return gain_for_level(level, max(p[1] for p in parts))


def _source_level(src, hrir_set: HrirSet, distance_m: float, signal) -> tuple[float, float]:
    """One source's RMS bound at the ears (at unit level) and the headroom it needs, dB."""
    band = None
    if src.signal == "bandpass_noise":
        band = (src.center_hz - src.bandwidth_hz / 2, src.center_hz + src.bandwidth_hz / 2)
    near = hrir_set.distance_m / max(distance_m, MIN_DISTANCE_M)
    crest_db = HEADROOM_DB
    if isinstance(signal, WavSignal):
        crest_db = max(crest_db, 20 * np.log10(signal.crest))
    return peak_gain(hrir_set, band) * near, crest_db


@dataclass(frozen=True)
class RenderStream:
    """A scenario's render, set up: everything fixed before the first block.

    Attributes
    ----------
    render : callable
        ``render(track, start, stop)``: the clean ears, shape (2, stop - start).
    track : PoseTrack
    fs : float, Hz
    n_samples : int
        Length of the render, samples.
    noise_rms : float
        The sensor noise's RMS (0 without), in the ears' units.
    noise : SensorNoise or None
        The sensor noise, random access (None: none).
    gain : float
        The WAV's scale (`wav_gain`).
    distance_m : float, m
        The source's distance from the head at the start (for messages).
    arrival_s : float, s
        When its sound first reaches the head, ``(r - r₀)/c`` (for messages).
    head : ndarray, shape (2, m)
        The clean ears' first ``m`` samples, already rendered (the SNR's reference): the
        blocks take them from here rather than render them twice (the same samples, since the
        renderer is exact in chunks).
    activity : Activity or tuple of Activity
        When the source plays (``source.activity``, on the source's clock); one per source
        with ``[[sources]]``.
    """

    render: Callable[[PoseTrack, int, int], np.ndarray]
    track: PoseTrack
    fs: float
    n_samples: int
    noise_rms: float
    noise: SensorNoise | None
    gain: float
    distance_m: float
    arrival_s: float
    head: np.ndarray = field(default_factory=lambda: np.zeros((2, 0)))
    activity: Activity | tuple = field(default_factory=Activity)

    @property
    def never(self) -> bool:
        """Whether no source ever plays."""
        if isinstance(self.activity, tuple):
            return all(a.never for a in self.activity)
        return self.activity.never

    @property
    def always(self) -> bool:
        """Whether every source plays throughout."""
        if isinstance(self.activity, tuple):
            return all(a.always for a in self.activity)
        return self.activity.always

    def _arrival(self) -> str:
        return (
            f"the source is {self.distance_m:.1f} m from the head, so its sound arrives after "
            f"{self.arrival_s:.2f} s"
        )

    def _clean(self, start: int, stop: int) -> np.ndarray:
        """The clean ears on ``[start, stop)``: from `head` where it reaches, rendered beyond."""
        m = self.head.shape[1]
        if start >= m:
            return self.render(self.track, start, stop)
        kept = self.head[:, start : min(stop, m)]
        if stop <= m:
            return kept.copy()
        return np.concatenate([kept, self.render(self.track, m, stop)], axis=1)

    def blocks(self, block: int = STREAM_BLOCK) -> Iterator[np.ndarray]:
        """The heard ears (clean + sensor noise), block after block.

        Parameters
        ----------
        block : int, samples
            Block length; the samples do not depend on it.

        Yields
        ------
        ndarray, shape (2, m)
            ``m = block``, the last one shorter.

        Raises
        ------
        UserError
            The clean ears are not finite, or all zero (raised after the last block).
        """
        heard = False
        for start in range(0, self.n_samples, block):
            stop = min(start + block, self.n_samples)
            ears = self._clean(start, stop)
            if not np.all(np.isfinite(ears)):
                raise UserError(
                    f"the rendered ears are not finite (NaN or infinity) from {start / self.fs:.2f} s"
                )
            heard = heard or bool(np.any(ears))
            if self.noise is not None:
                ears = self.noise.add(ears, start)
            yield ears
        if not heard and not self.never:  # a source told never to play is silent
            if not self.always:
                raise UserError(
                    "source.activity: the rendered ears are silent: the source plays at no "
                    f"time its sound reaches the head within the render ({self._arrival()})"
                )
            raise UserError(f"the rendered ears are silent: {self._arrival()}")

    def collect(self, block: int = STREAM_BLOCK) -> np.ndarray:
        """All the blocks, in memory.

        Returns
        -------
        ndarray, shape (2, n_samples)
        """
        parts = list(self.blocks(block))
        return np.concatenate(parts, axis=1) if parts else np.zeros((2, 0))


def _bound(render, signal, track, start, stop):
    """``render(signal, track, start, stop)`` with the signal bound (picklable)."""
    return render(signal, track, start, stop)


@dataclass(frozen=True)
class RenderResult:
    """What `render_scenario` heard.

    Attributes
    ----------
    ears : ndarray, shape (2, n)
        Left ear first, in the source's units (not scaled for a file).
    fs : float, Hz
    track : PoseTrack
    noise_rms : float
        0 without sensor noise.
    """

    ears: np.ndarray
    fs: float
    track: PoseTrack
    noise_rms: float


def render_scenario(scenario: Scenario) -> RenderResult:
    """Render a scenario's scripted head motion (``binsim-loop render``), in memory.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    RenderResult
    """
    stream = render_stream(scenario)  # one path: the streamed render, collected
    return RenderResult(stream.collect(), stream.fs, stream.track, stream.noise_rms)


def render_stream(scenario: Scenario) -> RenderStream:
    """Set up the render of ``scenario``'s scripted head motion.

    The draws, from ``default_rng(scenario.seed)``: the source noise's key, a room's diffuse
    tail, the sensor noise's key.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    RenderStream

    Raises
    ------
    UserError
        ``audio.snr_db`` is set but the clean ears are silent over the SNR's reference.
    """
    check_render(scenario)
    rng = np.random.default_rng(scenario.seed)
    fs = float(scenario.audio.fs)
    n = int(round(render_duration_s(scenario) * fs))
    n_source = n + int(round(SOURCE_RUN_ON_S * fs))
    scene = scene_from_scenario(scenario, listener=False)
    hrir_set = scene.hrir_set
    heard, signal, activity = scene.played(fs, n_source, rng)
    track = scripted_track(scenario)
    sources = scene.sources_world
    clean = scene.renderer(rng)
    render = functools.partial(_bound, clean, heard)
    playing = render if heard is signal else functools.partial(_bound, clean, signal)
    start = initial_pose(scenario)[:2]
    distance = float(np.min(np.hypot(*(sources - start).T)))  # the nearest source
    arrival = max(distance - hrir_set.distance_m, 0.0) / scenario.planner.sound_speed
    noise_rms, noise, reference = 0.0, None, np.zeros((2, 0))
    if scenario.audio.snr_db is not None:
        reference = playing(track, 0, min(n, int(round(SNR_REFERENCE_S * fs))))
        if not np.any(reference):
            setup = RenderStream(render, track, fs, n, 0.0, None, 1.0, distance, arrival)
            raise UserError(
                f"audio.snr_db: the clean ears are silent over the first {SNR_REFERENCE_S:g} s, "
                f"the SNR's reference ({setup._arrival()})"
            )
        noise = SensorNoise.at_snr(reference, scenario.audio.snr_db, noise_key(rng))
        noise_rms = noise.rms
    if scenario.sources is None:
        gain = wav_gain(scenario, hrir_set, nearest_distance(track, sources[0]), noise_rms, signal)
    else:
        nearest = [nearest_distance(track, p) for p in sources]
        gain = wav_gain(scenario, hrir_set, nearest, noise_rms, signal.signals)
    head = reference if heard is signal else np.zeros((2, 0))  # the heard ears' first samples
    return RenderStream(
        render, track, fs, n, noise_rms, noise, gain, distance, arrival, head, activity
    )
