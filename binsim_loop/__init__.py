"""binsim-loop: active binaural localization in simulation (Bustamante & Danès, IROS 2017).

The public names, importable from ``binsim_loop`` directly, by task:

- **From a scenario file**: `load_scenario`, `run_scenario` (the closed loop of a file, as
  ``binsim-loop run``), `shipped_scenario`, `shipped_hrir_path` (the MIT KEMAR set shipped).
- **A scene in code** (what the head hears and where it stands): `AudioScene` (HRIRs, a
  `Source` playing a `NoiseSignal` or a `FileSignal` with an `Activity`, a `Listener` built
  on `calibrate`) or `ModelScene` (eq. (2)); HRIRs from `load_hrir_set`.
- **Beliefs** (predict, update, hand off): `SquareRootUKF`, `GaussianMixtureUKF`,
  `ListenPrior` (a model-mode measurement: `binsim_loop.estimation.ItdMeasurement`), and the
  beliefs that keep all the information, `GridBelief` and `ParticleBelief`.
- **Planning**: `Planner`, planning from a `Gaussian` (its limits and measurement model:
  `binsim_loop.planning.ControlLimits`, `MeasurementModel` of an `ItdModel`).
- **Strategies**: `NStep` (the planner, receding or open loop), `Static`, `Random`,
  `RotateToward`, or any class with ``controls(belief, pose, rng)``.
- **Running**: `run_loop` (one run → `RunRecord`), `Experiment` and `run_seeds` (many seeds,
  on a local pool or a Dask cluster).
- **Rendering**: `Renderer` of a `VirtualSource` along a `PoseTrack`, `write_binaural_wav`.
- **Errors**: `UserError` (a user's mistake: one line naming the key or file).

The pipeline, a folder per stage: `binsim_loop.audio` (SOFA, HRIRs, signals, the renderer,
rooms, WAV), `binsim_loop.cues` (ITD, pseudo-likelihoods, presence, calibration, the
listener), `binsim_loop.estimation` (the filters and beliefs), `binsim_loop.planning` (the
N-step planner), `binsim_loop.simulation` (scenes, strategies, the loop, records, batches), on
the ground floor `binsim_loop.geometry` (frames, eq. (3)), `binsim_loop.dual` (forward-mode
AD) and `binsim_loop.gaussian`; the edges (`scenario`, `outputs`, `cli`, `plotting`) around
them. Each subpackage exports its own public names.

Examples
--------
>>> from binsim_loop import Gaussian, Planner
>>> plan = Planner(horizon=2).plan(Gaussian([1.06, 1.06], [[0.126, 0.124], [0.124, 0.126]]))
>>> plan.controls.shape
(2, 3)
"""

from binsim_loop._lazy import lazy_exports
from binsim_loop._version import __version__

#: Public name → the module that defines it (imported on first use, so that `binsim_loop.cli`
#: starts fast and importing the package costs nothing until a name is used).
_EXPORTS = {
    # from a scenario file
    "load_scenario": "binsim_loop.scenario",
    "run_scenario": "binsim_loop.simulation.scene",
    "shipped_hrir_path": "binsim_loop.shipped",
    "shipped_scenario": "binsim_loop.shipped",
    # a scene
    "Activity": "binsim_loop.audio.activity",
    "AudioScene": "binsim_loop.simulation.scenes",
    "FileSignal": "binsim_loop.audio.source",
    "Listener": "binsim_loop.cues.listener",
    "ModelScene": "binsim_loop.simulation.scenes",
    "NoiseSignal": "binsim_loop.audio.source",
    "Source": "binsim_loop.audio.source",
    "calibrate": "binsim_loop.cues.calibration",
    "load_hrir_set": "binsim_loop.audio.sofa_io",
    # beliefs
    "GaussianMixtureUKF": "binsim_loop.estimation.beliefs",
    "GridBelief": "binsim_loop.estimation.exact",
    "ListenPrior": "binsim_loop.estimation.beliefs",
    "ParticleBelief": "binsim_loop.estimation.exact",
    "SquareRootUKF": "binsim_loop.estimation.beliefs",
    # planning
    "Gaussian": "binsim_loop.gaussian",
    "ItdModel": "binsim_loop.cues.itd_model",
    "Planner": "binsim_loop.planning.planner",
    # strategies
    "NStep": "binsim_loop.simulation.strategies",
    "Random": "binsim_loop.simulation.strategies",
    "RotateToward": "binsim_loop.simulation.strategies",
    "Static": "binsim_loop.simulation.strategies",
    # running
    "Experiment": "binsim_loop.simulation.experiment",
    "RunRecord": "binsim_loop.simulation.records",
    "run_loop": "binsim_loop.simulation.loop",
    "run_seeds": "binsim_loop.simulation.experiment",
    # rendering
    "PoseTrack": "binsim_loop.audio.render",
    "Renderer": "binsim_loop.audio.render",
    "VirtualSource": "binsim_loop.audio.render",
    "write_binaural_wav": "binsim_loop.audio.wav",
    # errors
    "UserError": "binsim_loop.errors",
}

__all__ = ["__version__", *sorted(_EXPORTS)]

__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
