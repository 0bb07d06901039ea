"""binsim-loop: active binaural localization in simulation (Bustamante & Danès, IROS 2017).

The public names, importable from ``binsim_loop`` directly::

    from binsim_loop import load_scenario, run_scenario, plan_controls

The pipeline, one module each: `sofa_io`/`hrir` (HRIRs), `render` (moving-head renderer),
`room` (reverberant rooms), `cues` (ITD, pseudo-likelihoods, mixtures), `ukf`/`gmukf`
(filters), `dual`/`planner` (the N-step planner), `loop`/`scene` (the closed loop), `batch`,
`stats` and `figures` (Monte Carlo and the paper's figures).
"""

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
from binsim_loop.simulation.scene import render_scenario, run_scenario

__version__ = "0.1.0"

__all__ = [
    "AudioFileError",
    "AzimuthMixture",
    "ControlLimits",
    "CueModel",
    "HrirFileError",
    "HrirSet",
    "ItdModel",
    "MeasurementModel",
    "Mixture",
    "MixtureSettings",
    "OptimiserSettings",
    "Plan",
    "PoseTrack",
    "Renderer",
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
    "run_scenario",
    "sine_series_itd",
    "woodworth_itd",
    "world_to_head",
]
