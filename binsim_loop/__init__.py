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
from binsim_loop.audio.hrir import HrirSet, interpolate_hrir, nearest_hrir
from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource
from binsim_loop.audio.signals import bandpass_noise
from binsim_loop.audio.sofa_io import load_hrir_set
from binsim_loop.cues import (
    AzimuthMixture,
    CueModel,
    calibrate,
    frame_itd,
    gcc_likelihood,
    hrtf_likelihood,
    mixture_summary,
)
from binsim_loop.cues.itd_model import ItdModel, sine_series_itd, woodworth_itd
from binsim_loop.errors import AudioFileError, HrirFileError, ScenarioError, UserError
from binsim_loop.estimation.gmukf import Mixture, MixtureSettings
from binsim_loop.estimation.ukf import SquareRootUKF, UnscentedParams
from binsim_loop.geometry import azimuth, head_to_world, motion, pose_after_control, world_to_head
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.planner import (
    ControlLimits,
    OptimiserSettings,
    Plan,
    expected_entropy,
    expected_entropy_and_gradient,
    plan_controls,
    plan_controls_mixture,
)
from binsim_loop.scenario import Scenario, load_scenario
from binsim_loop.simulation.memo import Memo
from binsim_loop.simulation.records import RunIdentity, RunRecord
from binsim_loop.simulation.scene import render_scenario, run_identity, run_scenario

__all__ = [
    "__version__",
    "AudioFileError",
    "AzimuthMixture",
    "ControlLimits",
    "CueModel",
    "HrirFileError",
    "HrirSet",
    "ItdModel",
    "MeasurementModel",
    "Memo",
    "Mixture",
    "MixtureSettings",
    "OptimiserSettings",
    "Plan",
    "PoseTrack",
    "Renderer",
    "RunIdentity",
    "RunRecord",
    "Scenario",
    "ScenarioError",
    "SquareRootUKF",
    "UnscentedParams",
    "UserError",
    "VirtualSource",
    "azimuth",
    "bandpass_noise",
    "calibrate",
    "expected_entropy",
    "expected_entropy_and_gradient",
    "frame_itd",
    "gcc_likelihood",
    "head_to_world",
    "hrtf_likelihood",
    "interpolate_hrir",
    "load_hrir_set",
    "load_scenario",
    "mixture_summary",
    "motion",
    "nearest_hrir",
    "plan_controls",
    "plan_controls_mixture",
    "pose_after_control",
    "render_scenario",
    "run_identity",
    "run_scenario",
    "sine_series_itd",
    "woodworth_itd",
    "world_to_head",
]
