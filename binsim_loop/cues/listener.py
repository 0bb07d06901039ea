"""The listener: the ear signals of one step → what its listening window heard.

A `Listener` holds the calibrated cue extractor (`CueModel`) and the presence test's settings.
Called on a step's ears, it tests each frame of the listening window for the source
(`binsim_loop.cues.presence`), and, when enough frames heard it, returns the azimuth
pseudo-likelihood of those frames and its Gaussian-mixture summary, as a
`binsim_loop.cues.presence.Listening`.

Examples
--------
>>> import numpy as np
>>> from binsim_loop.audio.sofa_io import load_hrir_set
>>> from binsim_loop.cues import Listener, calibrate
>>> from binsim_loop.scenario import shipped_hrir_path
>>> hrirs = load_hrir_set(shipped_hrir_path())
>>> listener = Listener(calibrate(hrirs, sharpness_snr_db=None))
>>> silence = np.random.default_rng(0).standard_normal((2, 22050)) * 1e-3
>>> heard = listener(silence, 22050, noise_rms=1e-3)  # sensor noise alone
>>> heard.updates, bool(heard.heard_share < 0.1)
(False, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binsim_loop.cues.itd import frame_spectra, frame_times
from binsim_loop.cues.likelihood import gcc_likelihood_of_spectra, hrtf_likelihood_of_spectra
from binsim_loop.cues.mixture import AzimuthMixture, mixture_summary
from binsim_loop.cues.presence import Listening, frame_energy, heard_frames, min_heard_frames

__all__ = ["DEFAULT_MIN_HEARD_SHARE", "DEFAULT_TAIL_GATE_DB", "Listener"]

#: Share of a window's frames that must hear the source for it to update the belief.
DEFAULT_MIN_HEARD_SHARE = 0.5
#: A frame hears the source only within this of the step's loudest frame so far, dB.
DEFAULT_TAIL_GATE_DB = 20.0


@dataclass(frozen=True, eq=False)
class Listener:
    """Ear signals of one step → `Listening`, for a calibrated cue model.

    Parameters
    ----------
    cues : CueModel
        The calibrated extractor (`binsim_loop.cues.calibrate`).
    extractor : {"hrtf", "gcc"}
        The pseudo-likelihood: Portello et al.'s HRTF criterion, or GCC-PHAT at ITD(θ).
    min_heard_share : float
        In [0, 1]: the share of the window's frames that must hear the source
        (`binsim_loop.cues.presence.min_heard_frames`).
    tail_gate_db : float, dB
        A frame hears the source only within this of the step's loudest frame so far
        (`binsim_loop.cues.presence.heard_frames`).
    """

    cues: object
    extractor: str = "hrtf"
    min_heard_share: float = DEFAULT_MIN_HEARD_SHARE
    tail_gate_db: float = DEFAULT_TAIL_GATE_DB

    def __post_init__(self):
        if self.extractor not in ("hrtf", "gcc"):
            raise ValueError(f"extractor must be 'hrtf' or 'gcc', not {self.extractor!r}")

    @property
    def grid(self) -> np.ndarray:
        """The azimuths θ of the pseudo-likelihood, shape (n_grid,), rad."""
        return self.cues.grid

    def __call__(self, ears: np.ndarray, n_window: int, noise_rms: float) -> Listening:
        """What the last ``n_window`` samples of ``ears`` heard.

        Parameters
        ----------
        ears : ndarray, shape (2, m)
            A step's ear signals, left first; the samples before the window (the head moving)
            are its history, for the tail gate.
        n_window : int, samples
            The listening window, at the end.
        noise_rms : float
            The sensor noise's RMS per ear (the presence test's σ), in the ears' units.

        Returns
        -------
        Listening
        """
        cues = self.cues
        split = ears.shape[1] - min(n_window, ears.shape[1])
        window, before = ears[:, split:], ears[:, :split]
        spectra = frame_spectra(window, cues)
        n_before = split // cues.frame_len  # whole frames, ending where the window starts
        history = frame_energy(frame_spectra(before[:, split - n_before * cues.frame_len :], cues))
        gate = 10 ** (-self.tail_gate_db / 10)
        heard = heard_frames(spectra, noise_rms, cues.presence_threshold, history, gate)
        times = frame_times(cues, len(spectra))
        fewest = min_heard_frames(len(heard), cues.false_alarm_rate, self.min_heard_share)
        if np.count_nonzero(heard) < fewest:
            return Listening(heard, times)
        modes, p = self.summary(spectra if heard.all() else spectra[heard])
        return Listening(heard, times, modes, p, cues.grid)

    def summary(self, spectra: np.ndarray) -> tuple[AzimuthMixture, np.ndarray]:
        """The pseudo-likelihood of the heard frames and its mixture summary.

        Parameters
        ----------
        spectra : ndarray, shape (n_frames, 2, n_bins), complex
            The heard frames' band spectra, at least one.

        Returns
        -------
        modes : AzimuthMixture
        likelihood : ndarray, shape (n_grid,)
            Sums to one.
        """
        likelihood = (
            hrtf_likelihood_of_spectra if self.extractor == "hrtf" else gcc_likelihood_of_spectra
        )
        p = likelihood(spectra, self.cues)
        return mixture_summary(self.cues.grid, p), p
