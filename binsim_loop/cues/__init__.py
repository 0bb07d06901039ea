"""Binaural cues: the stage from ear signals to an azimuth belief for the filter.

- `itd`: GCC-PHAT ITD of frames, restricted to the source band;
- `likelihood`: the azimuth pseudo-likelihoods (``gcc`` and Portello et al.'s ``hrtf``);
- `mixture`: their Gaussian-mixture summary on the circle, the `AzimuthMixture`;
- `presence`: which frames hear the source at all, tested against the sensor noise;
- `listener`: the `Listener`, a step's ears → what its window heard (`Listening`);
- `scene_calibration`: the calibration for a scene's band, noise and room;
- `model`: the `CueModel` the extractors read, and its frame layout (`analysis_layout`);
- `calibration`: the `CueModel` of an HRIR set and a band (calibrated ITD(θ), sharpness);
- `itd_model`: the measurement functions h̄(θ) of eq. (2) (Woodworth, sine series).
"""

from binsim_loop.cues.calibration import (
    calibrate,
    calibrate_sharpness,
    hrtf_on_bins,
    simulate_window,
)
from binsim_loop.cues.itd import (
    frame_itd,
    frame_spectra,
    frame_times,
    itd_from_cross_spectra,
    phat_cross_spectra,
    window_itd,
)
from binsim_loop.cues.likelihood import (
    gcc_likelihood,
    gcc_likelihood_of_spectra,
    gcc_likelihood_track,
    gcc_scores,
    hrtf_likelihood,
    hrtf_likelihood_of_spectra,
    hrtf_likelihood_track,
    hrtf_scores,
    hrtf_statistics,
    likelihood_from_log,
    temper_to_resolution,
    window_frames,
)
from binsim_loop.cues.listener import Listener
from binsim_loop.cues.mixture import AzimuthMixture, azimuth_grid, front_back_peaks, mixture_summary
from binsim_loop.cues.model import CueModel, analysis_layout
from binsim_loop.cues.presence import Listening, heard_frames, noise_energy_quantile
from binsim_loop.cues.segregation import SegregatingListener, segregate

__all__ = [
    "AzimuthMixture",
    "CueModel",
    "Listener",
    "Listening",
    "SegregatingListener",
    "analysis_layout",
    "azimuth_grid",
    "calibrate",
    "calibrate_sharpness",
    "frame_itd",
    "frame_spectra",
    "frame_times",
    "front_back_peaks",
    "gcc_likelihood",
    "gcc_likelihood_of_spectra",
    "gcc_likelihood_track",
    "gcc_scores",
    "heard_frames",
    "hrtf_likelihood",
    "hrtf_likelihood_of_spectra",
    "hrtf_likelihood_track",
    "hrtf_on_bins",
    "hrtf_scores",
    "hrtf_statistics",
    "itd_from_cross_spectra",
    "likelihood_from_log",
    "mixture_summary",
    "noise_energy_quantile",
    "phat_cross_spectra",
    "segregate",
    "simulate_window",
    "temper_to_resolution",
    "window_frames",
    "window_itd",
]
