"""What a run or a render needs beyond the scenario's own checks, checked before any work.

Each refusal is a `ScenarioError` of one line naming the key, with the scenario file's prefix
(as `binsim_loop.scenario.load_scenario` writes them).
"""

from __future__ import annotations

import numpy as np

from binsim_loop.cues.itd import MAX_LAG_S
from binsim_loop.cues.model import LayoutError, analysis_layout
from binsim_loop.errors import ScenarioError
from binsim_loop.scenario import Scenario, named_sources
from binsim_loop.scenario.loading import check_waypoints_in_room
from binsim_loop.scenario.validators import MAX_DURATION_S
from binsim_loop.simulation.build import render_duration_s, scripted_track

__all__ = ["check_render", "check_run"]


def _refuse(scenario: Scenario, message: str) -> ScenarioError:
    """A `ScenarioError` with the scenario file's prefix, as `load_scenario` writes them."""
    return ScenarioError(f"{scenario.path}: {message}" if scenario.path else message)


def _delay_s(scenario: Scenario, head_yz, source=None) -> float:
    """Time the direct sound takes from the source to a head at ``head_yz`` (m), s."""
    position = (scenario.source if source is None else source).position
    distance = float(np.hypot(*(np.asarray(position) - np.asarray(head_yz))))
    return distance / scenario.planner.sound_speed


def check_source_file(scenario: Scenario) -> None:
    """Every source WAV holds samples, read from its header before any work."""
    for prefix, src in named_sources(scenario):
        if src.signal != "file":
            continue
        import soundfile

        path = src.file
        try:
            frames = soundfile.info(path).frames
        except Exception as error:  # libsndfile's errors
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            message = f"{prefix}.file: {path}: not a readable audio file ({reason})"
            raise _refuse(scenario, message) from None
        if frames == 0:
            raise _refuse(scenario, f"{prefix}.file: {path}: the file holds no samples")


def check_cue_layout(scenario: Scenario) -> None:
    """The cue calibration's frame and band (`binsim_loop.cues.model.analysis_layout`)."""
    (center, width), frame_s = scenario.cue_band, scenario.cues.frame_s
    try:
        analysis_layout(scenario.audio.fs, frame_s, center, width, MAX_LAG_S)
    except LayoutError as error:
        band = "source.bandwidth_hz" if scenario.sources is None else "sources[1].bandwidth_hz"
        if scenario.cues.bandwidth_hz is not None:
            band = "cues.bandwidth_hz"
        key = "cues.frame_s" if error.part == "frame" else band
        raise _refuse(
            scenario, f"{key}: {error} (cues.frame_s = {frame_s:g} s, the cues' analysis frame)"
        ) from None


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
    check_source_file(scenario)
    start = scripted_track(scenario).poses[0, :2]
    for prefix, src in named_sources(scenario):
        delay = _delay_s(scenario, start, src)
        if delay > duration / 2:
            raise _refuse(
                scenario,
                f"{prefix}.position: its sound takes {delay:.3g} s to reach the head, more than "
                f"half the render ({duration:g} s); bring it closer or render longer",
            )


def check_run(scenario: Scenario) -> None:
    """What a run needs beyond the scenario's checks, before any work.

    A prior and a truth that go together, a cue analysis that fits, and, in audio mode, a
    first listen that hears.

    Raises
    ------
    ScenarioError
        Naming the key: a model-mode or drawn truth without a Gaussian prior, a drawn truth in
        audio mode, frames or a band the cues cannot use, an unreadable source file, or a
        direct sound reaching the head after the middle of the first listening window.
    """
    calibrated = scenario.run.measurement == "audio" or scenario.planner.itd_model != "woodworth"
    if calibrated:
        check_cue_layout(scenario)
    if scenario.sources is not None:
        if scenario.run.measurement != "audio":
            raise _refuse(scenario, 'run.measurement: [[sources]] are heard in "audio" mode only')
        if scenario.prior.kind != "listen":
            raise _refuse(
                scenario,
                "prior.kind: with [[sources]] every belief is born from what is heard: set "
                'prior.kind = "listen" (its range_m and n_ranges shape the births)',
            )
    if scenario.run.truth == "prior" and scenario.prior.kind != "gaussian":
        raise _refuse(scenario, 'run.truth: "prior" needs a "gaussian" prior')
    if scenario.run.measurement != "audio":
        if scenario.prior.kind != "gaussian":
            raise _refuse(scenario, 'prior.kind: model mode needs a "gaussian" prior')
        return
    if scenario.run.truth == "prior":
        raise _refuse(
            scenario,
            'run.truth: "prior" draws the source in model mode only; in audio mode it is '
            "rendered at source.position",
        )
    check_source_file(scenario)
    r = scenario.run
    first = 0.0 if scenario.prior.kind == "listen" else r.dt - r.listen_s
    for prefix, src in named_sources(scenario):
        delay = _delay_s(scenario, scenario.head.position, src)
        if delay > first + r.listen_s / 2:
            raise _refuse(
                scenario,
                f"{prefix}.position: its sound takes {delay:.3g} s to reach the head, after "
                f"the middle of the first listening window ({first:g}-{first + r.listen_s:g} "
                "s); bring it closer or lengthen run.dt",
            )
