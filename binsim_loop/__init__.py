"""binsim-loop: active binaural localization in simulation (Bustamante & Danès, IROS 2017).

The public names, importable from ``binsim_loop`` directly::

    from binsim_loop import load_scenario, run_scenario, plan_controls

The pipeline, a folder per stage:

- `binsim_loop.audio`: SOFA files and HRIRs, source signals, the moving-head renderer, rooms, WAV;
- `binsim_loop.cues`: ITD, azimuth pseudo-likelihoods, their mixture, calibration, ITD models;
- `binsim_loop.estimation`: the square-root UKF and its Gaussian mixture;
- `binsim_loop.planning`: the N-step planner (rewards, optimiser);
- `binsim_loop.simulation`: scene, closed loop, run records, batches, statistics, figures;

with `binsim_loop.geometry` (frames, eq. (3)) and `binsim_loop.dual` (forward-mode AD) on the
ground floor, and the edges (`scenario`, `outputs`, `cli`, `plotting`) around them.
"""

from binsim_loop._version import __version__

#: Public name → the module that defines it (imported on first use, so that `binsim_loop.cli`
#: starts fast and importing the package costs nothing until a name is used).
_EXPORTS = {
    "AudioFileError": "binsim_loop.errors",
    "AzimuthMixture": "binsim_loop.cues",
    "ControlLimits": "binsim_loop.planning.planner",
    "CueModel": "binsim_loop.cues",
    "Gaussian": "binsim_loop.gaussian",
    "HrirFileError": "binsim_loop.errors",
    "HrirSet": "binsim_loop.audio.hrir",
    "ItdModel": "binsim_loop.cues.itd_model",
    "MeasurementModel": "binsim_loop.planning.measurement",
    "Memo": "binsim_loop.simulation.memo",
    "Mixture": "binsim_loop.estimation.gmukf",
    "MixtureSettings": "binsim_loop.estimation.gmukf",
    "OptimiserSettings": "binsim_loop.planning.planner",
    "Plan": "binsim_loop.planning.planner",
    "Planner": "binsim_loop.planning.planner",
    "PoseTrack": "binsim_loop.audio.render",
    "Renderer": "binsim_loop.audio.render",
    "RunIdentity": "binsim_loop.simulation.records",
    "RunRecord": "binsim_loop.simulation.records",
    "Scenario": "binsim_loop.scenario",
    "ScenarioError": "binsim_loop.errors",
    "SquareRootUKF": "binsim_loop.estimation.ukf",
    "UnscentedParams": "binsim_loop.estimation.ukf",
    "UserError": "binsim_loop.errors",
    "VirtualSource": "binsim_loop.audio.render",
    "azimuth": "binsim_loop.geometry",
    "bandpass_noise": "binsim_loop.audio.signals",
    "calibrate": "binsim_loop.cues",
    "expected_entropy": "binsim_loop.planning.planner",
    "expected_entropy_and_gradient": "binsim_loop.planning.planner",
    "frame_itd": "binsim_loop.cues",
    "gcc_likelihood": "binsim_loop.cues",
    "head_to_world": "binsim_loop.geometry",
    "hrtf_likelihood": "binsim_loop.cues",
    "interpolate_hrir": "binsim_loop.audio.hrir",
    "load_hrir_set": "binsim_loop.audio.sofa_io",
    "load_scenario": "binsim_loop.scenario",
    "mixture_summary": "binsim_loop.cues",
    "motion": "binsim_loop.geometry",
    "nearest_hrir": "binsim_loop.audio.hrir",
    "plan_controls": "binsim_loop.planning.planner",
    "plan_controls_mixture": "binsim_loop.planning.planner",
    "pose_after_control": "binsim_loop.geometry",
    "render_scenario": "binsim_loop.simulation.scene",
    "run_identity": "binsim_loop.simulation.scene",
    "run_scenario": "binsim_loop.simulation.scene",
    "sine_series_itd": "binsim_loop.cues.itd_model",
    "woodworth_itd": "binsim_loop.cues.itd_model",
    "world_to_head": "binsim_loop.geometry",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'binsim_loop' has no attribute {name!r}")


def __dir__():
    return __all__
