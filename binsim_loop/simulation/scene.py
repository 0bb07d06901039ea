"""A scenario file's run: checked, built into a scene, a strategy and a prior, and run.

`run_scenario` is what ``binsim-loop run`` and a batch's worker call: `check_run`
(`binsim_loop.simulation.checks`), then the objects of `binsim_loop.simulation.build`, then
`binsim_loop.simulation.loop.simulate`. The builders and checks are re-exported here for the
callers that know them by this module.
"""

from __future__ import annotations

from binsim_loop.scenario import Scenario
from binsim_loop.simulation.build import (
    calibration_inputs,
    cue_model,
    initial_pose,
    itd_model_for,
    listener_from_scenario,
    load_hrirs,
    load_rings,
    planner_from_scenario,
    prior_from_scenario,
    render_duration_s,
    run_identity,
    scenario_files,
    scenario_shoebox,
    scene_from_scenario,
    scripted_track,
    source_from_scenario,
    strategy_from_scenario,
)
from binsim_loop.simulation.checks import check_render, check_run
from binsim_loop.simulation.loop import RunResult, simulate
from binsim_loop.simulation.memo import Memo

__all__ = [
    "calibration_inputs",
    "check_render",
    "check_run",
    "cue_model",
    "initial_pose",
    "itd_model_for",
    "listener_from_scenario",
    "load_cue_hrirs",
    "load_hrirs",
    "load_rings",
    "load_scenario_hrirs",
    "planner_from_scenario",
    "prior_from_scenario",
    "render_duration_s",
    "run_identity",
    "run_scenario",
    "scenario_files",
    "scenario_shoebox",
    "scene_from_scenario",
    "scripted_track",
    "source_from_scenario",
    "strategy_from_scenario",
]


def load_scenario_hrirs(scenario: Scenario, memo: Memo | None = None):
    """The head that hears (``audio.hrir``) at the scenario's rate."""
    return load_hrirs(scenario.hrir_path, scenario.audio.fs, memo)


def load_cue_hrirs(scenario: Scenario, memo: Memo | None = None):
    """The listener's model of its own head (``cues.hrir``, default ``audio.hrir``)."""
    return load_hrirs(scenario.cue_hrir_path, scenario.audio.fs, memo)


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
        Keeps the HRIRs, the cue calibration and the first plan for the next run (a batch's
        worker passes one); the numbers are the same with or without it.
    job : dict, optional
        The batch job (label, strategy, seed), recorded in the run's identity.

    Returns
    -------
    RunResult
        Its record carries the run's `RunIdentity`.

    Examples
    --------
    >>> from binsim_loop import load_scenario, run_scenario, shipped_scenario
    >>> scenario = load_scenario(shipped_scenario("paper_fig3.toml"), ["run.steps=3"])
    >>> record = run_scenario(scenario).record
    >>> record.steps, bool(record.final_entropy < record.entropy[0])
    (3, True)
    """
    check_run(scenario)
    identity = run_identity(scenario, job)
    shared = Memo() if memo is None else memo  # the scene and the planner share a calibration
    r = scenario.run
    return simulate(
        scene_from_scenario(scenario, shared),
        strategy_from_scenario(scenario, shared),
        prior_from_scenario(scenario),
        r.steps,
        r.dt,
        r.listen_s,
        scenario.seed,
        progress=progress,
        memo=memo,
        identity=identity,
    )
