"""From a checked scenario to the pieces of a simulation: HRIRs, source signal, head motion.

This is where files are opened (through `sofa_io` and `audio_io`); what it returns is plain data
for the pure modules (`render`, `cues`, the filters and the planner).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binsim_loop.audio.activity import Activity, GatedSignal, envelope_activity
from binsim_loop.audio.hrir import HrirSet
from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource, add_sensor_noise
from binsim_loop.audio.room import Shoebox, on_floor, render_room, room_floor, room_model
from binsim_loop.audio.signals import BandpassNoise, bandpass_noise, noise_key, noise_rms_for_snr
from binsim_loop.audio.sofa_io import load_hrir_rings, load_hrir_set
from binsim_loop.audio.wav import open_wav_signal
from binsim_loop.cues import (
    calibrate,
    calibrate_sharpness,
    frame_spectra,
    frame_times,
    gcc_likelihood_of_spectra,
    hrtf_likelihood_of_spectra,
    mixture_summary,
)
from binsim_loop.cues.calibration import MIN_SIGMA_EXACT_DEG, MIN_SIGMA_MODEL_DEG
from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.cues.presence import (
    NOISELESS_FLOOR_DB,
    Listening,
    frame_energy,
    heard_frames,
    min_heard_frames,
)
from binsim_loop.errors import ScenarioError
from binsim_loop.estimation.gmukf import MixtureSettings, mixture_from_gaussian
from binsim_loop.estimation.ukf import UnscentedParams
from binsim_loop.geometry import head_to_world
from binsim_loop.planning.planner import OptimiserSettings
from binsim_loop.scenario import (
    MAX_DURATION_S,
    Scenario,
    check_waypoints_in_room,
)
from binsim_loop.simulation.loop import LoopSettings, RunResult, run_audio_loop, run_model_loop
from binsim_loop.simulation.memo import Memo
from binsim_loop.simulation.records import RunIdentity, file_sha256

__all__ = [
    "CueCalibrationInputs",
    "RenderResult",
    "calibrate_cues",
    "check_render",
    "check_run",
    "cue_model",
    "initial_pose",
    "itd_model_for",
    "listener",
    "load_scenario_hrirs",
    "loop_settings",
    "noise_rms_for_snr",
    "render_duration_s",
    "render_scenario",
    "run_identity",
    "run_scenario",
    "scenario_files",
    "scenario_rings",
    "scene_renderer",
    "scene_renderers",
    "scripted_track",
    "source_activity",
    "source_on_at_head",
    "source_signal",
]


def scenario_files(scenario: Scenario) -> dict[str, Path]:
    """Every file a run of ``scenario`` reads, by the key that names it."""
    files = {"audio.hrir": scenario.hrir_path}
    if scenario.cue_hrir_path != scenario.hrir_path:  # cues.hrir: the listener's model
        files["cues.hrir"] = scenario.cue_hrir_path
    if scenario.source.signal == "file":
        files["source.file"] = Path(scenario.source.file)
    return files


def run_identity(
    scenario: Scenario, job: dict | None = None, digests: dict | None = None
) -> RunIdentity:
    """What a run of ``scenario`` is computed from: the resolved scenario, its files' digests.

    Parameters
    ----------
    scenario : Scenario
        Resolved (after overrides).
    job : dict, optional
        A batch job's ``{"label", "strategy", "seed"}``.
    digests : dict, optional
        ``{path: SHA-256}`` of files already read (filled in here), so a batch reads each
        shared file once.

    Returns
    -------
    RunIdentity
    """
    from binsim_loop._version import __version__

    digests = {} if digests is None else digests
    files = {}
    for key, path in scenario_files(scenario).items():
        if path not in digests:
            digests[path] = file_sha256(path)
        files[key] = digests[path]
    return RunIdentity(scenario.to_dict(), files, dict(job or {}), __version__)


def load_scenario_hrirs(scenario: Scenario, memo: Memo | None = None) -> HrirSet:
    """The scenario's HRIR set at its sample rate (kept in ``memo`` by the file's content)."""
    path, fs = scenario.hrir_path, scenario.audio.fs
    if memo is None:
        return load_hrir_set(path, fs=fs)
    return memo.get(("hrir_set", file_sha256(path), fs), lambda: load_hrir_set(path, fs=fs))


def scenario_rings(scenario: Scenario, memo: Memo | None = None):
    """The SOFA file's elevation rings at the scenario's rate (kept in ``memo`` by content)."""
    path, fs = scenario.hrir_path, scenario.audio.fs
    if memo is None:
        return load_hrir_rings(path, fs=fs)
    return memo.get(("hrir_rings", file_sha256(path), fs), lambda: load_hrir_rings(path, fs=fs))


def source_signal(scenario: Scenario, n_samples: int, rng: np.random.Generator):
    """The source signal of a scenario, ``n_samples`` long, streamed (`binsim_loop.audio.signals`).

    Parameters
    ----------
    scenario : Scenario
    n_samples : int
    rng : numpy.random.Generator
        Draws the noise's key (unused for a file).

    Returns
    -------
    BandpassNoise or WavSignal
        Band-passed noise of unit RMS, or the file at unit RMS (looped or padded); read any
        stretch with `binsim_loop.audio.signals.padded_slice`.
    """
    src = scenario.source
    if src.signal == "file":
        return open_wav_signal(src.file, scenario.audio.fs, n_samples, loop=src.loop)
    fs = scenario.audio.fs
    return BandpassNoise(fs, src.center_hz, src.bandwidth_hz, noise_key(rng), n_samples)


def source_activity(scenario: Scenario, signal, n_samples: int) -> Activity:
    """When the scenario's source plays (``source.activity``), on the source's clock.

    Parameters
    ----------
    scenario : Scenario
    signal : ndarray or streamed signal
        The source signal (`source_signal`): ``"signal"`` reads the intervals off its envelope.
    n_samples : int
        The span that matters, samples.

    Returns
    -------
    Activity
        Always, for ``"always"`` and for band-passed noise under ``"signal"`` (it has no
        pauses).
    """
    activity = scenario.source.activity
    if activity == "always" or (activity == "signal" and scenario.source.signal != "file"):
        return Activity()
    if activity == "signal":
        period = signal.n_frames if signal.loop else None
        return envelope_activity(signal, scenario.audio.fs, n_samples, period=period)
    return Activity(activity)


def heard_source(scenario: Scenario, signal, activity: Activity):
    """The source as it plays: ``signal`` gated by explicit on-intervals, else as it is."""
    if isinstance(scenario.source.activity, tuple):
        return GatedSignal(signal, activity, scenario.audio.fs)
    return signal


def initial_pose(scenario: Scenario) -> np.ndarray:
    """Initial head pose ``(y, z, heading rad)`` in the world frame."""
    y, z = scenario.head.position
    return np.array([y, z, np.deg2rad(scenario.head.heading_deg)])


def render_duration_s(scenario: Scenario) -> float:
    """Length of a scripted render: ``head.duration_s``, else the last waypoint, else the run."""
    if scenario.head.duration_s is not None:
        return scenario.head.duration_s
    if scenario.head.waypoints:
        return max(scenario.head.waypoints[-1][0], 0.1)
    return scenario.run.steps * scenario.run.dt


def _refuse(scenario: Scenario, message: str) -> ScenarioError:
    """A `ScenarioError` with the scenario file's prefix, as `load_scenario` writes them."""
    return ScenarioError(f"{scenario.path}: {message}" if scenario.path else message)


def _delay_s(scenario: Scenario, head_yz) -> float:
    """Time the direct sound takes from the source to a head at ``head_yz`` (m), s."""
    distance = float(np.hypot(*(np.asarray(scenario.source.position) - np.asarray(head_yz))))
    return distance / scenario.planner.sound_speed


def _check_source_file(scenario: Scenario) -> None:
    """A source WAV that holds samples, read from its header before any work."""
    if scenario.source.signal != "file":
        return
    import soundfile

    path = scenario.source.file
    try:
        frames = soundfile.info(path).frames
    except Exception as error:  # libsndfile's errors
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        message = f"source.file: {path}: not a readable audio file ({reason})"
        raise _refuse(scenario, message) from None
    if frames == 0:
        raise _refuse(scenario, f"source.file: {path}: the file holds no samples")


def _check_cue_layout(scenario: Scenario) -> None:
    """The cue calibration's frame and band (`calibration.analysis_layout`), before any work."""
    from binsim_loop.cues.calibration import _analysis_layout
    from binsim_loop.cues.itd import MAX_LAG_S

    src, frame_s = scenario.source, scenario.cues.frame_s
    try:
        _analysis_layout(scenario.audio.fs, frame_s, src.center_hz, src.bandwidth_hz, MAX_LAG_S)
    except ValueError as error:
        key = "cues.frame_s" if "frames of" in str(error) else "source.bandwidth_hz"
        raise _refuse(
            scenario, f"{key}: {error} (cues.frame_s = {frame_s:g} s, the cues' analysis frame)"
        ) from None


def scenario_shoebox(scenario: Scenario) -> Shoebox | None:
    """The scenario's room for the room numerics (SI units), or None in free field."""
    if scenario.room is None:
        return None
    return scenario.room.shoebox(scenario.planner.sound_speed)


def check_render(scenario: Scenario) -> None:
    """What a render needs beyond the scenario's own checks: a length, a source heard in it.

    Raises
    ------
    ScenarioError
        The render is longer than `MAX_DURATION_S`, shorter than one block, or the sound
        reaches the head only in its second half (it would be mostly silent).
    """
    key = (
        "head.duration_s"
        if scenario.head.duration_s is not None
        else ("head.waypoints" if scenario.head.waypoints else "run.steps")
    )
    duration = render_duration_s(scenario)
    if duration > MAX_DURATION_S:
        raise _refuse(
            scenario, f"{key}: a render of {duration:g} s is longer than {MAX_DURATION_S:g} s"
        )
    block_s = scenario.audio.block / scenario.audio.fs
    if duration < block_s:
        raise _refuse(
            scenario,
            f"{key}: a render of {duration:g} s is shorter than one audio.block ({block_s:.3g} s)",
        )
    check_waypoints_in_room(scenario)
    _check_source_file(scenario)
    start = scripted_track(scenario).poses[0, :2]
    delay = _delay_s(scenario, start)
    if delay > duration / 2:
        raise _refuse(
            scenario,
            f"source.position: its sound takes {delay:.3g} s to reach the head, more than half "
            f"the render ({duration:g} s); bring it closer or render longer",
        )


def check_run(scenario: Scenario) -> None:
    """What a run in audio mode needs beyond the scenario's checks: the first listen hears.

    Raises
    ------
    ScenarioError
        The direct sound reaches the head after the middle of the first listening window.
    """
    calibrated = scenario.run.measurement == "audio" or scenario.planner.itd_model != "woodworth"
    if calibrated:
        _check_cue_layout(scenario)
    if scenario.run.measurement != "audio":
        return
    _check_source_file(scenario)
    r = scenario.run
    first = 0.0 if scenario.prior.kind == "listen" else r.dt - r.listen_s
    delay = _delay_s(scenario, scenario.head.position)
    if delay > first + r.listen_s / 2:
        raise _refuse(
            scenario,
            f"source.position: its sound takes {delay:.3g} s to reach the head, after the "
            f"middle of the first listening window ({first:g}-{first + r.listen_s:g} s); "
            "bring it closer or lengthen run.dt",
        )


def scripted_track(scenario: Scenario) -> PoseTrack:
    """The head's scripted motion: the waypoints, or the initial pose held still."""
    if not scenario.head.waypoints:
        return PoseTrack.static(initial_pose(scenario))
    w = np.array(scenario.head.waypoints)
    return PoseTrack(w[:, 0], np.column_stack([w[:, 1], w[:, 2], np.deg2rad(w[:, 3])]))


def scene_renderer(
    scenario: Scenario,
    hrir_set: HrirSet,
    signal: np.ndarray,
    rng: np.random.Generator,
    memo: Memo | None = None,
) -> Callable[[PoseTrack, int, int], np.ndarray]:
    """``render(track, start, stop)``: the scenario's scene (free field or its room) heard.

    Parameters
    ----------
    scenario : Scenario
    hrir_set : HrirSet
        At the scenario's rate.
    signal : ndarray, shape (n,), or a streamed signal
        The source signal.
    rng : numpy.random.Generator
        Draws a room's diffuse tail (once, here).
    memo : Memo, optional
        Keeps the SOFA file's elevation rings for the next run.

    Returns
    -------
    callable
        Clean ear signals, shape (2, stop - start); exact in chunks.
    """
    return scene_renderers(scenario, hrir_set, [signal], rng, memo)[0]


def scene_renderers(
    scenario: Scenario,
    hrir_set: HrirSet,
    signals: list,
    rng: np.random.Generator,
    memo: Memo | None = None,
) -> list[Callable[[PoseTrack, int, int], np.ndarray]]:
    """`scene_renderer` of several source signals in one scene (one room, one tail drawn).

    Returns
    -------
    list of callable
        One ``render(track, start, stop)`` per signal.
    """
    renderer = Renderer(
        hrir_set, block=scenario.audio.block, sound_speed=scenario.planner.sound_speed
    )
    source = np.array(scenario.source.position, dtype=float)
    if scenario.room is None:
        sources = [VirtualSource(source)]
        return [
            functools.partial(_render_free_field, renderer, signal, sources) for signal in signals
        ]
    rings = scenario_rings(scenario, memo)
    room = scenario_shoebox(scenario)
    model = room_model(room, source, hrir_set, renderer.sound_speed, rng, rings)
    return [functools.partial(_render_in_room, renderer, signal, model) for signal in signals]


def _render_free_field(renderer, signal, sources, track, start, stop):
    return renderer.render(signal, sources, track, start, stop)


def _render_in_room(renderer, signal, model, track, start, stop):
    return render_room(renderer, signal, model, track, start, stop)


def source_on_at_head(scenario: Scenario, activity: Activity, r0_m: float):
    """``source_on(times_s, pose)``: whether the direct sound reaches a still head then.

    The source's clock lags the head's by the propagation delay ``(r - r₀)/c`` of the
    renderer (`binsim_loop.audio.render`), ``r`` the distance from the source to the head.

    Parameters
    ----------
    scenario : Scenario
    activity : Activity
    r0_m : float, m
        The HRIR set's measurement distance.

    Returns
    -------
    callable
        ``(times_s (n,), pose (3,)) -> bool (n,)``.
    """
    source = np.array(scenario.source.position, dtype=float)
    speed = scenario.planner.sound_speed

    def source_on(times_s: np.ndarray, pose: np.ndarray) -> np.ndarray:
        r = float(np.hypot(*(source - np.asarray(pose)[:2])))
        return activity.plays(np.asarray(times_s) - (r - r0_m) / speed)

    return source_on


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
    """Render a scenario's scripted head motion (``binsim-loop render``).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    RenderResult
    """
    from binsim_loop.simulation.streaming import render_stream

    stream = render_stream(scenario)  # one path: the streamed render, collected
    return RenderResult(stream.collect(), stream.fs, stream.track, stream.noise_rms)


# --------------------------------------------------------------------------- the closed loop


# -- which head the listener models (cues.hrir): calibration and ITD fit, not the rendering --
def load_cue_hrirs(scenario: Scenario, memo: Memo | None = None) -> HrirSet:
    """The listener's model of its own head (``cues.hrir``, default ``audio.hrir``) at its rate."""
    path, fs = scenario.cue_hrir_path, scenario.audio.fs
    if memo is None:
        return load_hrir_set(path, fs=fs)
    return memo.get(("hrir_set", file_sha256(path), fs), lambda: load_hrir_set(path, fs=fs))


def cue_rings(scenario: Scenario, memo: Memo | None = None):
    """The elevation rings of the listener's model (a room's calibration renders through them)."""
    path, fs = scenario.cue_hrir_path, scenario.audio.fs
    if memo is None:
        return load_hrir_rings(path, fs=fs)
    return memo.get(("hrir_rings", file_sha256(path), fs), lambda: load_hrir_rings(path, fs=fs))


# -- end of cues.hrir --


@dataclass(frozen=True)
class CueCalibrationInputs:
    """Everything the cue calibration of a scenario reads (its memo key).

    Attributes
    ----------
    hrir_sha256 : str
        The SOFA file (its horizontal ring, and its elevation rings in a room).
    fs : int, Hz
    center_hz, bandwidth_hz : float, Hz
        The source band.
    frame_s : float, s
    sound_speed : float, m/s
    snr_db : float or None, dB
        Sensor noise of the sharpness calibration (None: `SHARPNESS_SNR_NO_NOISE_DB`).
    room : binsim_loop.audio.room.Shoebox or None
    source_position : tuple or None, m
        In a room: where the source is (the listening distance and the reflections).
    head_pose : tuple or None
        In a room: the head's start ``(y, z, heading rad)``.
    block : int or None, samples
        In a room: the renderer's block.
    min_sigma_deg : float, deg
        Narrowest mode of the pseudo-likelihood (``cues.min_sigma_deg``, resolved).
    """

    hrir_sha256: str
    fs: int
    center_hz: float
    bandwidth_hz: float
    frame_s: float
    sound_speed: float
    snr_db: float | None
    room: Shoebox | None = None
    source_position: tuple | None = None
    head_pose: tuple | None = None
    block: int | None = None
    min_sigma_deg: float = MIN_SIGMA_EXACT_DEG

    @classmethod
    def of(cls, scenario: Scenario) -> CueCalibrationInputs:
        """The inputs of ``scenario``'s calibration (the room's only in a room)."""
        room = scenario_shoebox(scenario)
        model_sha256 = file_sha256(scenario.cue_hrir_path)
        min_sigma = scenario.cues.min_sigma_deg
        if min_sigma is None:  # exact when the listener's model is the head that hears
            exact = model_sha256 == file_sha256(scenario.hrir_path)
            min_sigma = MIN_SIGMA_EXACT_DEG if exact else MIN_SIGMA_MODEL_DEG
        return cls(
            hrir_sha256=model_sha256,  # cues.hrir: the listener's model
            fs=scenario.audio.fs,
            center_hz=scenario.source.center_hz,
            bandwidth_hz=scenario.source.bandwidth_hz,
            frame_s=scenario.cues.frame_s,
            sound_speed=scenario.planner.sound_speed,
            snr_db=scenario.audio.snr_db,
            room=room,
            source_position=None if room is None else tuple(scenario.source.position),
            head_pose=None if room is None else tuple(initial_pose(scenario).tolist()),
            block=None if room is None else scenario.audio.block,
            min_sigma_deg=float(min_sigma),
        )


def calibrate_cues(inputs: CueCalibrationInputs, hrir_set: HrirSet, rings=None):
    """The cue extractor calibrated on an HRIR set, a source band, sensor noise and a room.

    The calibration belongs to these inputs, not to a run: its Monte Carlo (at ``snr_db``) is
    seeded with 0. In a room the sharpness is calibrated on windows rendered in that very room
    (`room_listening`), so the pseudo-likelihood is as broad as the reflections make the
    errors (about 10 s).

    Parameters
    ----------
    inputs : CueCalibrationInputs
    hrir_set : HrirSet
        The horizontal ring of the file ``inputs.hrir_sha256``, at ``inputs.fs``.
    rings : HrirRings, optional
        Its elevation rings (needed in a room).

    Returns
    -------
    CueModel
    """
    sharpness_snr = SHARPNESS_SNR_NO_NOISE_DB if inputs.snr_db is None else inputs.snr_db
    model = calibrate(
        hrir_set,
        center_hz=inputs.center_hz,
        bandwidth_hz=inputs.bandwidth_hz,
        frame_s=inputs.frame_s,
        sound_speed=inputs.sound_speed,
        sharpness_snr_db=None if inputs.room is not None else sharpness_snr,
        seed=0,
        min_sigma_deg=inputs.min_sigma_deg,
    )
    if inputs.room is None:
        return model
    gcc_k, hrtf_k = calibrate_sharpness(
        model,
        hrir_set,
        sharpness_snr,
        rng=np.random.default_rng(0),
        simulate=room_listening(inputs, hrir_set, rings),
    )
    return dataclasses.replace(model, gcc_sharpness=gcc_k, hrtf_sharpness=hrtf_k)


def cue_model(scenario: Scenario, hrir_set: HrirSet, memo: Memo | None = None):
    """The scenario's calibrated cue extractor (`calibrate_cues`), kept in ``memo``.

    The memo's key is `CueCalibrationInputs`: everything the calibration reads.
    """
    inputs = CueCalibrationInputs.of(scenario)
    rings = cue_rings(scenario, memo) if scenario.room is not None else None  # cues.hrir
    if memo is None:
        return calibrate_cues(inputs, hrir_set, rings)
    return memo.get(("cue_model", inputs), lambda: calibrate_cues(inputs, hrir_set, rings))


def room_listening(inputs: CueCalibrationInputs, hrir_set: HrirSet, rings):
    """``simulate(theta, n, snr_db, rng)`` in the inputs' room, for `calibrate_sharpness`.

    A still head at its start hears band-passed noise from azimuth θ at the source's distance
    (brought closer where a wall is nearer), after 0.3 s of reverberation building up.
    """
    room = inputs.room
    pose = np.array(inputs.head_pose, dtype=float)
    distance = float(np.hypot(*(np.array(inputs.source_position) - pose[:2])))
    renderer = Renderer(hrir_set, block=inputs.block, sound_speed=inputs.sound_speed)
    track = PoseTrack.static(pose)
    lead = int(0.3 * hrir_set.fs)

    floor = room_floor(room)

    def simulate(theta, n, snr_db, rng):
        direction = np.array([-np.sin(theta), np.cos(theta)])
        for r in distance * 0.8 ** np.arange(12):  # the farthest spot inside the room
            source = head_to_world(r * direction, pose)
            if on_floor(room, source) and on_floor(room, pose[:2]):
                break
        else:  # a wall nearer still (a head close to it): 90 % of the way there
            far = head_to_world(100.0 * direction, pose)
            source = pose[:2] + 0.9 * floor.reach(pose[:2], far) * (far - pose[:2])
        model = room_model(room, source, hrir_set, renderer.sound_speed, rng, rings)
        signal = bandpass_noise(lead + n, hrir_set.fs, rng, inputs.center_hz, inputs.bandwidth_hz)
        ears = render_room(renderer, signal, model, track, lead, lead + n)
        if snr_db is None:
            return ears
        return add_sensor_noise(ears, noise_rms_for_snr(ears, snr_db), rng)

    return simulate


#: SNR of the sharpness calibration when the scenario has no sensor noise, dB (the noise floor
#: the presence detector then assumes).
SHARPNESS_SNR_NO_NOISE_DB = NOISELESS_FLOOR_DB


def itd_model_for(scenario: Scenario, cues=None) -> ItdModel:
    """h̄ of eq. (2) as the scenario names it; the fitted models need the cue calibration."""
    p = scenario.planner
    if p.itd_model == "woodworth":
        return ItdModel.woodworth(p.head_radius_m, p.sound_speed)
    if cues is None:
        raise ValueError("a fitted ITD model needs the cue calibration")
    if p.itd_model == "fitted_woodworth":
        return ItdModel.woodworth(cues.woodworth_radius_m, p.sound_speed)
    return ItdModel.sine(cues.sine_coefficients)


def loop_settings(scenario: Scenario) -> LoopSettings:
    """The loop's settings in SI units."""
    p, f = scenario.planner, scenario.filter
    params = UnscentedParams(p.ut_alpha, p.ut_beta, p.ut_kappa)
    return LoopSettings(
        steps=scenario.run.steps,
        dt=scenario.run.dt,
        listen_s=scenario.run.listen_s,
        strategy=p.strategy,
        horizon=p.horizon,
        receding=p.receding,
        r_max=p.r_max,
        phi_max=float(np.deg2rad(p.phi_max_deg)),
        itd_noise_s=p.itd_noise_us * 1e-6,
        params=params,
        q_std_m=f.q_std_m,
        handoff=f.handoff,
        mixture=MixtureSettings(f.prune_below, f.merge_distance, f.max_components, params),
        source_world=np.array(scenario.source.position, dtype=float),
        initial_pose=initial_pose(scenario),
        floor=None if scenario.room is None else room_floor(scenario_shoebox(scenario)),
        reward=p.reward,
        belief=p.belief,
        optimiser=OptimiserSettings(n_starts=p.random_starts),
        goal_world=None if p.goal is None else np.array(p.goal, dtype=float),
        goal_weight=p.goal_weight,
        goal_tolerance_m=p.goal_tolerance_m,
        plan_walls=p.walls,
        min_source_distance=p.min_source_distance_m,
    )


def prior_in_head_frame(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's Gaussian prior, in F_0 (the head frame at k = 0)."""
    return np.array(scenario.prior.mean, dtype=float), np.array(scenario.prior.cov, dtype=float)


def true_source_from_prior(scenario: Scenario) -> np.ndarray:
    """A source position drawn from the Gaussian prior (``run.truth = "prior"``), world frame.

    With the truth distributed as the prior, the average over runs of the posterior entropy is
    the expectation the planner's J_N approximates (eqs. (5)-(9)); with a fixed source it is
    that expectation conditioned on one position.
    """
    rng = np.random.default_rng(np.random.SeedSequence(scenario.seed).spawn(4)[3])
    mean, cov = prior_in_head_frame(scenario)
    x0 = rng.multivariate_normal(mean, cov)
    return head_to_world(x0, initial_pose(scenario))


def listener(scenario: Scenario, cues) -> Callable[[np.ndarray, int, float], Listening]:
    """Ear signals of one step → what its listening window heard.

    The window is the last ``n_window`` samples; what came before it in the step (the head
    moving) is its history. Each frame of the window is tested for the source
    (`binsim_loop.cues.presence.heard_frames`: its band energy above the sensor noise's
    false-alarm point, and within ``cues.tail_gate_db`` of the loudest frame of the step so
    far, which keeps out a room's tail ringing on after the source stopped). The
    pseudo-likelihood and its mixture are those of the frames that heard it, when there are
    enough of them (`binsim_loop.cues.presence.min_heard_frames`).

    Returns
    -------
    callable
        ``listen(ears, n_window, noise_rms) -> Listening``: ``ears`` shape (2, m) with
        ``m >= n_window``, ``noise_rms`` the sensor noise's RMS per ear (the detector's σ).
        The likelihood is on ``cues.grid`` (shape (n_grid,), summing to 1).
    """
    min_share = scenario.cues.min_heard_share
    gate = 10 ** (-scenario.cues.tail_gate_db / 10)
    if scenario.cues.extractor == "hrtf":
        likelihood = hrtf_likelihood_of_spectra
    else:
        likelihood = gcc_likelihood_of_spectra

    def listen(ears: np.ndarray, n_window: int, noise_rms: float) -> Listening:
        split = ears.shape[1] - min(n_window, ears.shape[1])
        window, before = ears[:, split:], ears[:, :split]
        spectra = frame_spectra(window, cues)
        n_before = split // cues.frame_len  # whole frames, ending where the window starts
        history = frame_energy(frame_spectra(before[:, split - n_before * cues.frame_len :], cues))
        heard = heard_frames(spectra, noise_rms, cues.presence_threshold, history, gate)
        times = frame_times(cues, len(spectra))
        fewest = min_heard_frames(len(heard), cues.false_alarm_rate, min_share)
        if np.count_nonzero(heard) < fewest:
            return Listening(heard, times)
        p = likelihood(spectra if heard.all() else spectra[heard], cues)
        return Listening(heard, times, mixture_summary(cues.grid, p), p)

    return listen


def run_scenario(
    scenario: Scenario, progress=None, memo: Memo | None = None, job: dict | None = None
) -> RunResult:
    """Run a scenario's closed loop, in the fidelity it asks for.

    Parameters
    ----------
    scenario : Scenario
    progress : callable, optional
        ``progress(k, steps)`` after each step.
    memo : Memo, optional
        Keeps the HRIRs and the cue calibration for the next run (a batch's worker passes
        one); the numbers are the same with or without it.
    job : dict, optional
        The batch job (label, strategy, seed), recorded in the run's identity.

    Returns
    -------
    RunResult
        Its record carries the run's `RunIdentity`.
    """
    check_run(scenario)
    identity = run_identity(scenario, job)
    result = _run(scenario, progress, memo)
    goal = scenario.planner.goal
    result.record = result.record.replace(
        identity=identity,
        goal_world=None if goal is None else np.array(goal, dtype=float),
        goal_tolerance_m=scenario.planner.goal_tolerance_m,
    )
    return result


def _run(scenario: Scenario, progress, memo: Memo | None) -> RunResult:
    settings = loop_settings(scenario)
    kwargs = {} if progress is None else {"progress": progress}
    mean, cov = prior_in_head_frame(scenario)
    if scenario.run.truth == "prior":
        if scenario.prior.kind != "gaussian":
            raise ScenarioError('run.truth: "prior" needs a "gaussian" prior')
        settings = dataclasses.replace(settings, source_world=true_source_from_prior(scenario))
    if scenario.run.measurement == "model":
        if scenario.prior.kind != "gaussian":
            raise ScenarioError('prior.kind: model mode needs a "gaussian" prior')
        cues = None
        if scenario.planner.itd_model != "woodworth":
            cues = cue_model(scenario, load_cue_hrirs(scenario, memo), memo)  # cues.hrir
        model = itd_model_for(scenario, cues)
        return run_model_loop(settings, model, mean, cov, scenario.seed, memo=memo, **kwargs)

    hrir_set = load_scenario_hrirs(scenario, memo)
    cues = cue_model(scenario, load_cue_hrirs(scenario, memo), memo)  # cues.hrir: the model
    model = itd_model_for(scenario, cues)
    fs = scenario.audio.fs
    t_total = scenario.run.steps * scenario.run.dt + scenario.run.listen_s
    signal_rng = np.random.default_rng(np.random.SeedSequence(scenario.seed).spawn(3)[2])
    n_samples = int(np.ceil(t_total * fs)) + fs
    signal = source_signal(scenario, n_samples, signal_rng)
    activity = source_activity(scenario, signal, n_samples)
    heard = heard_source(scenario, signal, activity)
    if heard is signal:
        render = reference = scene_renderer(scenario, hrir_set, signal, signal_rng, memo)
    else:  # the SNR refers to the source playing
        render, reference = scene_renderers(scenario, hrir_set, [heard, signal], signal_rng, memo)
    prior = None if scenario.prior.kind == "listen" else mixture_from_gaussian(mean, cov)
    result = run_audio_loop(
        settings,
        model,
        render,
        fs,
        listener(scenario, cues),
        prior,
        scenario.prior.range_m,
        scenario.prior.n_ranges,
        scenario.audio.snr_db,
        scenario.seed,
        reference_render=reference,
        source_on=source_on_at_head(scenario, activity, hrir_set.distance_m),
        **kwargs,
    )
    result.activity = activity
    cue_facts = {
        "woodworth_radius_m": cues.woodworth_radius_m,
        "sine_coefficients_s": list(map(float, cues.sine_coefficients)),
    }
    result.record = result.record.replace(
        extra={**result.record.extra, "cue_model": cue_facts}, likelihood_grid=cues.grid
    )
    return result
