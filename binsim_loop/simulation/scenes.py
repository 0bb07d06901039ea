"""Scenes: what the head hears and where it stands, as objects.

A **scene** holds everything of a run that is not the head's decision nor its belief: the truth
(where the source is, what it plays and when), how it is heard (the renderer, free field or a
room, the sensor noise, and the listener that turns ear signals into an azimuth
pseudo-likelihood; or, in model mode, the measurement of eq. (2)), and the ground the head
stands on (its start, the floor it may not leave, a goal). ``scene.start(seed, duration_s)``
gives the hearing of one run: a fresh object holding that run's state (the head's keyframes
so far, the ears heard, the sensor noise's level), its randomness drawn from the run's seed.

- `AudioScene`: the renderer through HRIRs (`binsim_loop.audio.render`, `binsim_loop.audio.room`)
  and a `binsim_loop.cues.Listener`. Its hearing renders each step as the head moved, adds the
  sensor noise (its level fixed by the first step, the source playing) and gives the
  listening window's `binsim_loop.cues.presence.Listening`.
- `ModelScene`: ``z = h̄(θ) + v`` of eq. (2) at each new pose (the paper's Fig. 3); the truth
  fixed, or drawn from a Gaussian per run.

Both are frozen and pickle, so a batch sends them to its workers (`binsim_loop.simulation.batch`).
`binsim_loop.simulation.build.scene_from_scenario` builds either from a scenario file.

Every random draw of a run comes from one child of ``np.random.SeedSequence(seed)``
(`run_generators`): the strategy's (0), the sensor noise's (1), the source signal's and a room's
tail (2), the truth's (3).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from binsim_loop.audio.activity import Activity
from binsim_loop.audio.hrir import HrirSet
from binsim_loop.audio.mix import played_together, render_mix
from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource
from binsim_loop.audio.room import Shoebox, render_room, room_model
from binsim_loop.audio.signals import SensorNoise, noise_key, noise_rms_for_snr
from binsim_loop.audio.source import Source
from binsim_loop.constants import DEFAULT_SOUND_SPEED
from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.cues.listener import Listener
from binsim_loop.cues.presence import NOISELESS_FLOOR_DB, Listening
from binsim_loop.estimation import ukf
from binsim_loop.estimation.beliefs import ItdMeasurement
from binsim_loop.gaussian import Gaussian
from binsim_loop.geometry import Rectangle, head_to_world, world_to_head

__all__ = [
    "AudioHearing",
    "AudioScene",
    "ModelHearing",
    "ModelScene",
    "RunGenerators",
    "run_generators",
]


@dataclass(frozen=True)
class RunGenerators:
    """The independent random streams of one run (children of its seed)."""

    strategy: np.random.Generator
    noise: np.random.Generator
    signal: np.random.Generator
    truth: np.random.Generator


def run_generators(seed: int) -> RunGenerators:
    """Children 0-3 of ``SeedSequence(seed)``: strategy, sensor noise, signal, truth."""
    children = np.random.SeedSequence(seed).spawn(4)
    return RunGenerators(*(np.random.default_rng(c) for c in children))


def _zero_pose() -> np.ndarray:
    return np.zeros(3)


@dataclass(frozen=True, eq=False)
class AudioScene:
    """A source, or several, heard through HRIRs by a head that listens with a `Listener`.

    Attributes
    ----------
    hrir_set : HrirSet
        The head that hears, at the scene's rate (``hrir_set.fs``).
    source : Source or tuple of Source
        Where the source is (world frame), what it plays and when; or several sources, each
        rendered along its own paths (its own image sources and tail in a room) at its own
        level, the ears summed (`binsim_loop.audio.mix`).
    listener : Listener or None
        The ear signals of a step → what its window heard (None: a scene only rendered).
    snr_db : float or None, dB
        Sensor noise: the clean ears' mean power over the noise power per ear, the source
        playing (all of them), over the first step; None: none.
    block : int, samples
        The renderer's filter-update interval.
    sound_speed : float, m/s
    room : Shoebox, optional
        A shoebox room (image sources and a late tail); None: free field.
    rings : HrirRings, optional
        The SOFA file's elevation rings (a room's image sources come from above and below).
    initial_pose : ndarray, shape (3,)
        The head's start ``(y, z, heading)`` in F_0, m, m, rad.
    floor : Rectangle, optional
        Where the head's centre may go (a room's floor short of its walls); None: anywhere.
    goal_world : ndarray, shape (2,), optional, m
        A position the head is asked to reach (reported in the run's record).
    goal_tolerance_m : float, m
    """

    hrir_set: HrirSet
    source: Source | tuple[Source, ...]
    listener: Listener | None
    snr_db: float | None = 40.0
    block: int = 256
    sound_speed: float = DEFAULT_SOUND_SPEED
    room: Shoebox | None = None
    rings: object | None = None
    initial_pose: np.ndarray = field(default_factory=_zero_pose)
    floor: Rectangle | None = None
    goal_world: np.ndarray | None = None
    goal_tolerance_m: float = 0.1

    @property
    def fs(self) -> float:
        """The sample rate, Hz."""
        return self.hrir_set.fs

    @property
    def sources(self) -> tuple[Source, ...]:
        """Every source of the scene, in its order."""
        return self.source if isinstance(self.source, tuple) else (self.source,)

    @property
    def source_world(self) -> np.ndarray:
        """The (first) source's position, world frame, shape (2,), m."""
        return np.asarray(self.sources[0].position, dtype=float)

    @property
    def sources_world(self) -> np.ndarray:
        """Every source's position, world frame, shape (n_sources, 2), m."""
        return np.array([s.position for s in self.sources], dtype=float).reshape(-1, 2)

    def played(self, fs: float, n_samples: int, rng: np.random.Generator):
        """What the scene plays: as heard, throughout, and when (`Source.played`).

        With several sources: `binsim_loop.audio.mix.Mix` signals and one `Activity` per
        source (`binsim_loop.audio.mix.played_together`), drawn in the sources' order.
        """
        if isinstance(self.source, tuple):
            return played_together(self.source, fs, n_samples, rng)
        return self.source.played(fs, n_samples, rng)

    def start(self, seed: int, duration_s: float) -> AudioHearing:
        """The hearing of one run of ``duration_s`` seconds (its source signal, tail, noise).

        Examples
        --------
        See `binsim_loop.simulation.loop.run_loop`.
        """
        gens = run_generators(seed)
        fs = self.fs
        n_samples = int(np.ceil(duration_s * fs)) + int(fs)
        heard, playing, activity = self.played(fs, n_samples, gens.signal)
        render = self.renderer(gens.signal)
        return AudioHearing(self, render, heard, playing, activity, gens.noise)

    def renderer(self, rng: np.random.Generator):
        """``render(signal, track, start, stop)``: the scene heard, without sensor noise.

        A room's diffuse tail is drawn from ``rng``, once, here (one per source, in the
        sources' order).

        Returns
        -------
        callable
            Clean ear signals, shape (2, stop - start), of samples ``[start, stop)`` of
            ``signal`` (a `binsim_loop.audio.mix.Mix` with several sources) along ``track``;
            exact in chunks.
        """
        renderer = Renderer(self.hrir_set, block=self.block, sound_speed=self.sound_speed)
        if not isinstance(self.source, tuple):
            return self._path_renderer(renderer, self.source_world, rng)
        parts = tuple(
            self._path_renderer(renderer, np.asarray(s.position, dtype=float), rng)
            for s in self.source
        )
        return functools.partial(render_mix, parts, tuple(s.gain for s in self.source))

    def _path_renderer(self, renderer: Renderer, position: np.ndarray, rng):
        """One source's paths to the ears: its direct path, or its room's images and tail."""
        if self.room is None:
            return functools.partial(_render_free_field, renderer, [VirtualSource(position)])
        model = room_model(
            self.room, position, self.hrir_set, renderer.sound_speed, rng, self.rings
        )
        return functools.partial(_render_in_room, renderer, model)


def _render_free_field(renderer, sources, signal, track, start, stop):
    return renderer.render(signal, sources, track, start, stop)


def _render_in_room(renderer, model, signal, track, start, stop):
    return render_room(renderer, signal, model, track, start, stop)


class AudioHearing:
    """One run's hearing in an `AudioScene`: the head's keyframes and the ears so far.

    Made by `AudioScene.start`; the loop calls `listen_first` (a listen prior) and `listen`
    after each step's motion.
    """

    def __init__(self, scene: AudioScene, render, heard, playing, activity: Activity, rng):
        self.scene = scene
        self._render, self._heard, self._playing = render, heard, playing
        self.activity = activity  # a tuple of them, one per source, with several sources
        self.source_world = scene.source_world
        self.sources_world = scene.sources_world
        self.source_names = tuple(s.name for s in scene.sources)
        self.times, self.poses = [0.0], [np.asarray(scene.initial_pose, dtype=float)]
        self.chunks: list[np.ndarray] = []
        self.noise_key = noise_key(rng)  # random access, as in a render
        self.noise: SensorNoise | None = None
        self.noise_rms: float | None = None
        self.floor_rms = 0.0

    @property
    def fs(self) -> float:
        """The sample rate, Hz."""
        return self.scene.fs

    def _hear(self, t0: float, t1: float) -> np.ndarray:
        """The ears over ``[t0, t1)`` s for the keyframes so far: clean + sensor noise."""
        fs = self.fs
        track = PoseTrack(np.array(self.times), np.array(self.poses))
        start, stop = int(round(t0 * fs)), int(round(t1 * fs))
        clean = self._render(self._heard, track, start, stop)
        snr = self.scene.snr_db
        if self.noise_rms is None:  # the first step fixes the noise, the source playing
            reference = clean
            if self._playing is not self._heard:  # a gated source: its signal throughout
                reference = self._render(self._playing, track, start, stop)
            if snr is not None:
                self.noise = SensorNoise.at_snr(reference, snr, self.noise_key)
            self.noise_rms = 0.0 if self.noise is None else self.noise.rms
            quiet = noise_rms_for_snr(reference, NOISELESS_FLOOR_DB)
            self.floor_rms = quiet if snr is None else self.noise_rms
        ears = clean if self.noise is None else self.noise.add(clean, start)
        self.chunks.append(ears)
        return ears

    def _playing_share(self, window_start: float, listening: Listening, pose) -> float:
        """The share of the window's frames during which the direct sound reached the head.

        With several sources: the direct sound of any of them.
        """
        if not isinstance(self.activity, tuple):
            if self.activity.always:
                return 1.0
            plays = self._plays(self.activity, self.source_world, window_start, listening, pose)
            return float(np.mean(plays))
        plays = [
            self._plays(a, p, window_start, listening, pose)
            for a, p in zip(self.activity, self.sources_world, strict=True)
        ]
        return float(np.mean(np.any(plays, axis=0)))

    def _plays(self, activity: Activity, position, window_start: float, listening, pose):
        """Whether a source's direct sound reached the head at each frame of the window."""
        r = float(np.hypot(*(np.asarray(position) - np.asarray(pose)[:2])))
        delay = (r - self.scene.hrir_set.distance_m) / self.scene.sound_speed
        return activity.plays(window_start + listening.frame_times_s - delay)

    def listen_first(self, listen_s: float) -> tuple[Listening, float]:
        """Listen still at the start for ``listen_s``: the window and its playing share."""
        ears = self._hear(0.0, listen_s)
        listening = self.scene.listener(ears, ears.shape[1], self.floor_rms)
        playing = self._playing_share(0.0, listening, self.poses[0])
        self.times.append(listen_s)
        self.poses.append(self.poses[0])
        return listening, playing

    def listen(
        self, t: float, dt: float, listen_s: float, pose: np.ndarray, new_pose: np.ndarray
    ) -> tuple[Listening, float]:
        """Move from ``pose`` to ``new_pose`` over ``dt - listen_s``, then listen ``listen_s``.

        Returns
        -------
        Listening
            Of the last ``listen_s`` of the step.
        float
            The window's playing share (the truth).
        """
        move_end = t + max(dt - listen_s, 0.0)
        if move_end > t:
            self.times.append(move_end)
            self.poses.append(new_pose)
        self.times.append(t + dt)
        self.poses.append(new_pose)
        ears = self._hear(t, t + dt)
        n_window = int(round(listen_s * self.fs))
        listening = self.scene.listener(ears, n_window, self.floor_rms)
        return listening, self._playing_share(t + dt - n_window / self.fs, listening, new_pose)

    @property
    def track(self) -> PoseTrack:
        """The head's keyframes so far (the motion that was rendered)."""
        return PoseTrack(np.array(self.times), np.array(self.poses))

    @property
    def ears(self) -> np.ndarray:
        """The ears heard so far, shape (2, n), before any output scaling."""
        return np.concatenate(self.chunks, axis=1)

    def facts(self) -> dict:
        """What the run's record keeps of its hearing: the sensor noise, the cue model."""
        cues = self.scene.listener.cues
        return {
            "noise_rms": self.noise_rms or 0.0,
            "cue_model": {
                "woodworth_radius_m": cues.woodworth_radius_m,
                "sine_coefficients_s": list(map(float, cues.sine_coefficients)),
            },
        }


@dataclass(frozen=True, eq=False)
class ModelScene:
    """Eq. (2) at each new pose: the ITD of the true source, plus Gaussian noise.

    Attributes
    ----------
    itd_model : ItdModel
        h̄ of eq. (2).
    itd_noise_s : float, s
        sqrt(R).
    source_world : ndarray, shape (2,), optional, m
        The true source, world frame.
    source_prior : Gaussian, optional
        Or the truth drawn per run from this Gaussian (head frame F_0 at the start), the
        average over runs then being the expectation the planner's J_N approximates.
    initial_pose, floor, goal_world, goal_tolerance_m
        As `AudioScene`.
    """

    itd_model: ItdModel
    itd_noise_s: float = 30e-6
    source_world: np.ndarray | None = None
    source_prior: Gaussian | None = None
    initial_pose: np.ndarray = field(default_factory=_zero_pose)
    floor: Rectangle | None = None
    goal_world: np.ndarray | None = None
    goal_tolerance_m: float = 0.1

    def __post_init__(self):
        if (self.source_world is None) == (self.source_prior is None):
            raise ValueError("give the source's position or a prior to draw it from, not both")

    def start(self, seed: int, duration_s: float = 0.0) -> ModelHearing:
        """The hearing of one run: its truth and its measurement noise."""
        gens = run_generators(seed)
        if self.source_prior is not None:
            x0 = gens.truth.multivariate_normal(self.source_prior.mean, self.source_prior.cov)
            source = head_to_world(x0, np.asarray(self.initial_pose, dtype=float))
        else:
            source = np.asarray(self.source_world, dtype=float)
        return ModelHearing(self, source, gens.noise)


class ModelHearing:
    """One run's measurements in a `ModelScene` (made by `ModelScene.start`)."""

    step_clock = True  # the record's times are k·dt

    def __init__(self, scene: ModelScene, source_world: np.ndarray, rng: np.random.Generator):
        self.scene, self.source_world, self.rng = scene, source_world, rng
        self.r = scene.itd_noise_s**2

    def listen(
        self, t: float, dt: float, listen_s: float, pose: np.ndarray, new_pose: np.ndarray
    ) -> tuple[ItdMeasurement, float]:
        """The measurement at ``new_pose``: ``z = h̄(θ) + v`` (eq. (2)); it always plays."""
        x_true = world_to_head(self.source_world, new_pose)
        z = ukf.simulate_measurement(x_true, self.scene.itd_model, self.r, self.rng)
        return ItdMeasurement(z, self.scene.itd_model.of_position, self.r), 1.0

    def facts(self) -> dict:
        """Nothing beyond the record's own columns."""
        return {}
