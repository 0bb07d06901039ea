"""From a checked scenario to the pieces of a simulation: HRIRs, source signal, head motion.

This is where files are opened (through `sofa_io` and `audio_io`); what it returns is plain data
for the pure modules (`render`, `cues`, the filters and the planner).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binsim_loop.audio_io import read_mono_wav
from binsim_loop.hrir import HrirSet
from binsim_loop.render import PoseTrack, Renderer, VirtualSource, add_sensor_noise
from binsim_loop.scenario import Scenario
from binsim_loop.signals import bandpass_noise, fit_length
from binsim_loop.sofa_io import load_hrir_set

__all__ = [
    "RenderResult",
    "initial_pose",
    "load_scenario_hrirs",
    "noise_rms_for_snr",
    "render_duration_s",
    "render_scenario",
    "scripted_track",
    "source_signal",
]


def load_scenario_hrirs(scenario: Scenario) -> HrirSet:
    """The scenario's HRIR set at its sample rate."""
    return load_hrir_set(scenario.hrir_path, fs=scenario.audio.fs)


def source_signal(scenario: Scenario, n_samples: int, rng: np.random.Generator) -> np.ndarray:
    """The source signal of a scenario, ``n_samples`` long.

    Parameters
    ----------
    scenario : Scenario
    n_samples : int
    rng : numpy.random.Generator
        Draws the noise (unused for a file).

    Returns
    -------
    ndarray, shape (n_samples,)
        Band-passed noise of unit RMS, or the file normalised to unit RMS (looped or padded).
    """
    src = scenario.source
    if src.signal == "file":
        x = read_mono_wav(src.file, scenario.audio.fs)
        x = x / np.sqrt(np.mean(x**2))
        return fit_length(x, n_samples, loop=src.loop)
    return bandpass_noise(n_samples, scenario.audio.fs, rng, src.center_hz, src.bandwidth_hz)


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


def noise_rms_for_snr(ears: np.ndarray, snr_db: float) -> float:
    """Sensor-noise RMS giving ``snr_db``: the ears' mean power over the noise power per ear."""
    return float(np.sqrt(np.mean(ears**2)) * 10 ** (-snr_db / 20))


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
    rng = np.random.default_rng(scenario.seed)
    fs = scenario.audio.fs
    hrir_set = load_scenario_hrirs(scenario)
    n = int(round(render_duration_s(scenario) * fs))
    signal = source_signal(scenario, n, rng)
    track = scripted_track(scenario)
    renderer = Renderer(hrir_set, block=scenario.audio.block, sound_speed=scenario.planner.sound_speed)
    ears = renderer.render(signal, [VirtualSource(np.array(scenario.source.position))], track)
    noise_rms = 0.0
    if scenario.audio.snr_db is not None:
        noise_rms = noise_rms_for_snr(ears, scenario.audio.snr_db)
        ears = add_sensor_noise(ears, noise_rms, rng)
    return RenderResult(ears, float(fs), track, noise_rms)
