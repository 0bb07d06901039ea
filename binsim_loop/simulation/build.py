"""From a checked scenario to the objects of a run: scene, strategy, prior.

Scenario files and the command line build exactly the objects a user builds in code
(`binsim_loop.simulation.scenes`, `binsim_loop.simulation.strategies`,
`binsim_loop.estimation.beliefs`); this is where files are opened (through `sofa_io` and the
WAV reader) and where scenario keys turn into SI units.

A `Memo` (a batch worker's) keeps what runs share: the HRIR sets, their elevation rings and the
cue calibration, each under a key holding everything it reads (the files' SHA-256, the rate,
`CueCalibrationInputs`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from binsim_loop.audio.activity import Activity
from binsim_loop.audio.hrir import HrirSet
from binsim_loop.audio.render import PoseTrack
from binsim_loop.audio.room import Shoebox, room_floor
from binsim_loop.audio.sofa_io import load_hrir_rings, load_hrir_set
from binsim_loop.audio.source import FileSignal, NoiseSignal, Source
from binsim_loop.cues.calibration import MIN_SIGMA_EXACT_DEG, MIN_SIGMA_MODEL_DEG
from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.cues.listener import Listener
from binsim_loop.cues.scene_calibration import CueCalibrationInputs, calibrate_cues
from binsim_loop.cues.segregation import SegregatingListener
from binsim_loop.estimation.association import DetectionModel
from binsim_loop.estimation.bank import BankSettings, SourceBank
from binsim_loop.estimation.beliefs import (
    FilterSettings,
    GaussianMixtureUKF,
    ListenPrior,
    SquareRootUKF,
)
from binsim_loop.estimation.exact import (
    GridBelief,
    GridSettings,
    ParticleBelief,
    ParticleSettings,
    belief_seed,
)
from binsim_loop.estimation.gmukf import MixtureSettings
from binsim_loop.estimation.ukf import UnscentedParams
from binsim_loop.gaussian import Gaussian
from binsim_loop.planning import ControlLimits, Goal, MeasurementModel, OptimiserSettings, Planner
from binsim_loop.scenario import Scenario
from binsim_loop.simulation.memo import CALIBRATIONS, Memo
from binsim_loop.simulation.records import RunIdentity, file_sha256
from binsim_loop.simulation.scenes import AudioScene, ModelScene
from binsim_loop.simulation.strategies import NStep, Random, RotateToward, Static

__all__ = [
    "STRATEGY_BUILDERS",
    "bank_settings",
    "calibration_inputs",
    "cue_model",
    "initial_pose",
    "itd_model_for",
    "listener_from_scenario",
    "load_hrirs",
    "load_rings",
    "planner_from_scenario",
    "prior_from_scenario",
    "render_duration_s",
    "run_identity",
    "scenario_files",
    "scenario_shoebox",
    "scene_from_scenario",
    "scripted_track",
    "source_from_scenario",
    "sources_from_scenario",
    "strategy_from_scenario",
    "unscented_params",
]


def _memoised(memo: Memo | None, key, compute):
    return compute() if memo is None else memo.get(key, compute)


def load_hrirs(path: Path, fs: int, memo: Memo | None = None) -> HrirSet:
    """The horizontal ring of a SOFA file at ``fs`` (kept in ``memo`` by the file's content)."""
    key = ("hrir_set", file_sha256(path), fs)
    return _memoised(memo, key, lambda: load_hrir_set(path, fs=fs))


def load_rings(path: Path, fs: int, memo: Memo | None = None):
    """The elevation rings of a SOFA file at ``fs`` (kept in ``memo`` by the file's content)."""
    key = ("hrir_rings", file_sha256(path), fs)
    return _memoised(memo, key, lambda: load_hrir_rings(path, fs=fs))


def scenario_files(scenario: Scenario) -> dict[str, Path]:
    """Every file a run of ``scenario`` reads, by the key that names it."""
    files = {"audio.hrir": scenario.hrir_path}
    if scenario.cue_hrir_path != scenario.hrir_path:  # cues.hrir: the listener's model
        files["cues.hrir"] = scenario.cue_hrir_path
    if scenario.sources is not None:
        for i, src in enumerate(scenario.sources, start=1):
            if src.signal == "file":
                files[f"sources[{i}].file"] = Path(src.file)
    elif scenario.source.signal == "file":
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


def scripted_track(scenario: Scenario) -> PoseTrack:
    """The head's scripted motion: the waypoints, or the initial pose held still."""
    if not scenario.head.waypoints:
        return PoseTrack.static(initial_pose(scenario))
    w = np.array(scenario.head.waypoints)
    return PoseTrack(w[:, 0], np.column_stack([w[:, 1], w[:, 2], np.deg2rad(w[:, 3])]))


def scenario_shoebox(scenario: Scenario) -> Shoebox | None:
    """The scenario's room for the room numerics (SI units), or None in free field."""
    if scenario.room is None:
        return None
    return scenario.room.shoebox(scenario.planner.sound_speed)


def source_from_scenario(scenario: Scenario) -> Source:
    """The source of ``[source]``: its position, its signal's recipe, when it plays."""
    return _source(scenario.source)


def sources_from_scenario(scenario: Scenario) -> Source | tuple[Source, ...]:
    """The scene's source: ``[source]``'s, or those of the ``[[sources]]`` tables (a tuple)."""
    if scenario.sources is None:
        return source_from_scenario(scenario)
    return tuple(
        dataclasses.replace(_source(src), level_db=src.level_db, name=src.name)
        for src in scenario.sources
    )


def _source(src) -> Source:
    """A `Source` of one source's keys (``[source]`` or a ``[[sources]]`` table)."""
    if src.signal == "file":
        signal = FileSignal(str(src.file), src.loop)
    else:
        signal = NoiseSignal(src.center_hz, src.bandwidth_hz)
    activity = src.activity
    if activity == "always":
        activity = Activity()
    elif activity != "signal":
        activity = Activity(activity)
    return Source(tuple(float(v) for v in src.position), signal, activity)


def calibration_inputs(scenario: Scenario) -> CueCalibrationInputs:
    """Everything ``scenario``'s cue calibration reads (the room's only in a room)."""
    room = scenario_shoebox(scenario)
    model_sha256 = file_sha256(scenario.cue_hrir_path)
    min_sigma = scenario.cues.min_sigma_deg
    if min_sigma is None:  # exact when the listener's model is the head that hears
        exact = model_sha256 == file_sha256(scenario.hrir_path)
        min_sigma = MIN_SIGMA_EXACT_DEG if exact else MIN_SIGMA_MODEL_DEG
    center_hz, bandwidth_hz = scenario.cue_band
    return CueCalibrationInputs(
        hrir_sha256=model_sha256,  # cues.hrir: the listener's model
        fs=scenario.audio.fs,
        center_hz=center_hz,
        bandwidth_hz=bandwidth_hz,
        frame_s=scenario.cues.frame_s,
        sound_speed=scenario.planner.sound_speed,
        snr_db=scenario.audio.snr_db,
        room=room,
        source_position=None if room is None else tuple(scenario.source.position),
        head_pose=None if room is None else tuple(initial_pose(scenario).tolist()),
        block=None if room is None else scenario.audio.block,
        min_sigma_deg=float(min_sigma),
    )


def cue_model(scenario: Scenario, memo: Memo | None = None):
    """The scenario's calibrated cue extractor (`calibrate_cues`) on its listener's model.

    The listener's model of its own head is ``cues.hrir`` (default ``audio.hrir``); the memo's
    key is `CueCalibrationInputs`, everything the calibration reads. Without a memo the
    process's own (`binsim_loop.simulation.memo.CALIBRATIONS`) keeps it.
    """
    inputs = calibration_inputs(scenario)
    path, fs = scenario.cue_hrir_path, scenario.audio.fs
    hrir_set = load_hrirs(path, fs, memo)
    rings = load_rings(path, fs, memo) if scenario.room is not None else None
    calibrations = CALIBRATIONS if memo is None else memo
    return calibrations.get(("cue_model", inputs), lambda: calibrate_cues(inputs, hrir_set, rings))


def listener_from_scenario(scenario: Scenario, memo: Memo | None = None) -> Listener:
    """The listener of ``[cues]``: the calibrated extractor and its presence test.

    With ``[[sources]]``, a `SegregatingListener`: each window's cells localized by the source
    that dominates them, at ``tracking.resolution_deg``.
    """
    c = scenario.cues
    args = (cue_model(scenario, memo), c.extractor, c.min_heard_share, c.tail_gate_db)
    if scenario.sources is not None:
        resolution = float(np.deg2rad(scenario.tracking.resolution_deg))
        return SegregatingListener(*args, resolution=resolution)
    return Listener(*args)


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


def _itd_model(scenario: Scenario, memo: Memo | None) -> ItdModel:
    """`itd_model_for`, calibrating the cues only when the model is fitted to them."""
    needs_cues = scenario.planner.itd_model != "woodworth"
    return itd_model_for(scenario, cue_model(scenario, memo) if needs_cues else None)


def _floor(scenario: Scenario):
    room = scenario_shoebox(scenario)
    return None if room is None else room_floor(room)


def _goal(scenario: Scenario) -> dict:
    goal = scenario.planner.goal
    return {
        "goal_world": None if goal is None else np.array(goal, dtype=float),
        "goal_tolerance_m": scenario.planner.goal_tolerance_m,
    }


def scene_from_scenario(scenario: Scenario, memo: Memo | None = None, listener: bool = True):
    """The scenario's scene: an `AudioScene`, or a `ModelScene` in model mode.

    Parameters
    ----------
    scenario : Scenario
    memo : Memo, optional
        Keeps the HRIRs and the cue calibration for the next scene.
    listener : bool
        Calibrate the listener (a scripted render hears without one).

    Returns
    -------
    AudioScene or ModelScene
    """
    if scenario.run.measurement == "model":
        truth = {"source_world": np.array(scenario.source.position, dtype=float)}
        if scenario.run.truth == "prior":
            truth = {"source_prior": Gaussian(scenario.prior.mean, scenario.prior.cov)}
        return ModelScene(
            _itd_model(scenario, memo),
            scenario.planner.itd_noise_us * 1e-6,
            initial_pose=initial_pose(scenario),
            floor=_floor(scenario),
            **truth,
            **_goal(scenario),
        )
    path, fs = scenario.hrir_path, scenario.audio.fs
    room = scenario_shoebox(scenario)
    return AudioScene(
        hrir_set=load_hrirs(path, fs, memo),
        source=sources_from_scenario(scenario),
        listener=listener_from_scenario(scenario, memo) if listener else None,
        snr_db=scenario.audio.snr_db,
        block=scenario.audio.block,
        sound_speed=scenario.planner.sound_speed,
        room=room,
        rings=None if room is None else load_rings(path, fs, memo),
        initial_pose=initial_pose(scenario),
        floor=_floor(scenario),
        **_goal(scenario),
    )


def unscented_params(scenario: Scenario) -> UnscentedParams:
    """The sigma points of ``planner.ut_*`` (the planner's and the filter's)."""
    p = scenario.planner
    return UnscentedParams(p.ut_alpha, p.ut_beta, p.ut_kappa)


def planner_from_scenario(scenario: Scenario, memo: Memo | None = None) -> Planner:
    """The N-step planner of ``[planner]``: reward, horizon, limits with the walls, model, goal."""
    p = scenario.planner
    floor = _floor(scenario) if p.walls else None
    goal = None
    if p.goal is not None and p.goal_weight != 0:
        goal = Goal(np.array(p.goal, dtype=float), p.goal_weight)
    measurement = MeasurementModel.from_noise_std(_itd_model(scenario, memo), p.itd_noise_us * 1e-6)
    return Planner(
        reward=p.reward,
        horizon=p.horizon,
        limits=ControlLimits(p.r_max, float(np.deg2rad(p.phi_max_deg)), floor),
        measurement=measurement,
        optimiser=OptimiserSettings(n_starts=p.random_starts),
        goal=goal,
        params=unscented_params(scenario),
    )


def strategy_from_scenario(scenario: Scenario, memo: Memo | None = None):
    """The strategy ``planner.strategy`` names (`STRATEGY_BUILDERS`)."""
    return STRATEGY_BUILDERS[scenario.planner.strategy](scenario, memo)


def _nstep(scenario: Scenario, memo: Memo | None) -> NStep:
    p = scenario.planner
    separation = (0.0, 0.0)
    if scenario.tracking is not None:
        t = scenario.tracking
        separation = (t.separation_weight, float(np.deg2rad(t.separation_deg)))
    planner = planner_from_scenario(scenario, memo)
    return NStep(planner, p.receding, p.belief, p.min_source_distance_m, separation)


#: ``planner.strategy`` → the strategy it builds, from the scenario (and a memo).
STRATEGY_BUILDERS = {
    "nstep": _nstep,
    "static": lambda scenario, memo: Static(),
    "random": lambda s, memo: Random(s.planner.r_max, float(np.deg2rad(s.planner.phi_max_deg))),
    "rotate_toward": lambda s, memo: RotateToward(float(np.deg2rad(s.planner.phi_max_deg))),
}


def prior_from_scenario(scenario: Scenario):
    """The prior of ``[prior]`` and ``[filter]``, for the scenario's fidelity.

    Returns
    -------
    SquareRootUKF, GaussianMixtureUKF, ListenPrior, SourceBank, GridBelief or ParticleBelief
        ``filter.kind = "gmukf"``: in model mode one srUKF; in audio mode a one-component
        GMsrUKF, or a listen prior; with ``[[sources]]``, a bank of them (`bank_settings`),
        empty until a window is heard. ``"grid"`` or ``"particle"``: that belief
        (`_exact_prior`).
    """
    f, prior = scenario.filter, scenario.prior
    if f.kind != "gmukf":
        return _exact_prior(scenario)
    params = unscented_params(scenario)
    if scenario.run.measurement == "model":
        return SquareRootUKF.from_gaussian(prior.mean, prior.cov, FilterSettings(f.q_std_m, params))
    mixture = MixtureSettings(f.prune_below, f.merge_distance, f.max_components, params)
    settings = {"settings": mixture, "q_std_m": f.q_std_m, "handoff": f.handoff}
    if scenario.sources is not None:
        unheard = ListenPrior(prior.range_m, prior.n_ranges, **settings)
        return SourceBank(unheard=unheard, settings=bank_settings(scenario))
    if prior.kind == "listen":
        return ListenPrior(prior.range_m, prior.n_ranges, **settings)
    return GaussianMixtureUKF.from_gaussian(prior.mean, prior.cov, **settings)


def _exact_prior(scenario: Scenario):
    """The grid or particle belief of ``filter.kind`` (`binsim_loop.estimation.exact`).

    The prior of ``[prior]``: its Gaussian, or (``prior.kind = "listen"``, audio mode) uniform
    in azimuth and range; the particles draw from the run's seed (`belief_seed`).
    """
    f, prior = scenario.filter, scenario.prior
    handoff = "moment_matched" if scenario.run.measurement == "model" else f.handoff
    options = {"q_std_m": f.q_std_m, "handoff": handoff}
    listen = scenario.run.measurement == "audio" and prior.kind == "listen"
    if f.kind == "grid":
        options["settings"] = GridSettings(points=f.grid_points)
        if listen:
            return GridBelief.listen_prior(prior.range_m, **options)
        return GridBelief.from_gaussian(prior.mean, prior.cov, **options)
    options["settings"] = ParticleSettings(f.particles, f.resample_below)
    seed = belief_seed(scenario.seed)
    if listen:
        return ParticleBelief.listen_prior(seed, prior.range_m, **options)
    return ParticleBelief.from_gaussian(prior.mean, prior.cov, seed, **options)


def bank_settings(scenario: Scenario) -> BankSettings:
    """The bank's association, births and deaths of ``[tracking]``."""
    t = scenario.tracking
    return BankSettings(
        count=t.count,
        detection=DetectionModel(
            t.detection_probability, t.masked_detection_probability, t.clutter_rate
        ),  # fmt: skip
        birth_existence=t.birth_existence,
        survival=t.survival_probability,
        confirm_existence=t.confirm_existence,
        death_existence=t.death_existence,
        resolution=float(np.deg2rad(t.resolution_deg)),
        min_detection_weight=t.min_detection_weight,
        plan_weights=t.plan_weights,
    )
