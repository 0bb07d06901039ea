"""Azimuth pseudo-likelihoods of a window of ear signals, on the 1° grid θ_i = -180°, …, 179°.

Both are ``p(y | θ) ∝ exp(κ S(θ))`` with ``S`` a score summed over the frames of a window and
κ a sharpness (calibrated in `binsim_loop.cues.calibration`):

- ``gcc``: ``S(θ) = Σ_frames r(ITD(θ))``, the phase-transformed correlation read at the
  calibrated lag.
- ``hrtf`` (Portello, Danès & Argentieri, IROS 2013): per bin and frame, the share of the
  energy of the binaural spectrum ``Y = [Y_L, Y_R]`` that lies along the interaural transfer
  vector ``v(θ) = [1, H_R(f, θ) / H_L(f, θ)]``, ``|v^H Y|² / (|v|² |Y|²)`` in [0, 1],
  averaged over the band's bins and summed over frames. It only needs three statistics per
  bin and window (see `hrtf_statistics`), so a window costs two small matrix products.

A front/back pair of directions has nearly the same ITD, hence two modes. A likelihood sharper
than the grid can show is flattened to a one-step-wide mode (`temper_to_resolution`). With the
HRIRs it was calibrated on, the HRTF criterion tells front from back by spectral detail and
nearly erases the mirror mode; it is therefore mixed with weight ε (0.1) with the ITD-only
likelihood, which keeps the cone of confusion alive (`hrtf_likelihood`).
"""

from __future__ import annotations

import numpy as np

from binsim_loop.constants import TINY
from binsim_loop.cues.itd import frame_spectra, phat_cross_spectra
from binsim_loop.cues.model import ITD_ONLY_WEIGHT as ITD_ONLY_WEIGHT
from binsim_loop.cues.model import CueModel

__all__ = [
    "gcc_likelihood",
    "gcc_likelihood_of_spectra",
    "gcc_likelihood_track",
    "gcc_scores",
    "hrtf_likelihood",
    "hrtf_likelihood_of_spectra",
    "hrtf_likelihood_track",
    "hrtf_scores",
    "hrtf_statistics",
    "likelihood_from_log",
    "temper_to_resolution",
    "window_frames",
]

#: Log-likelihood depth below the maximum within which a mode's curvature counts, nats.
TEMPER_DEPTH = 20.0


def gcc_scores(spectra: np.ndarray, model: CueModel) -> np.ndarray:
    """GCC-PHAT correlation read at the calibrated lags, summed over frames.

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
        From `frame_spectra`.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_grid,)
        ``Σ_frames r(ITD(θ_i))``; each frame contributes at most 1.
    """
    return (phat_cross_spectra(spectra).sum(axis=0) @ model.gcc_kernel).real


def hrtf_statistics(spectra: np.ndarray) -> np.ndarray:
    """Per-frame statistics of the HRTF criterion: the normalised binaural spectral matrix.

    For ``Y = [Y_L, Y_R]`` and ``P = |Y_L|² + |Y_R|²``: ``|Y_L|²/P``, ``|Y_R|²/P`` and
    ``Y_L conj(Y_R) / P``. The share of ``Y`` along a unit vector ``u = [H_L, H_R] / √D`` is
    ``|u^H Y|² / P = (|H_L|²|Y_L|² + |H_R|²|Y_R|² + 2 Re(conj(H_L) H_R Y_L conj(Y_R))) / (D P)``,
    linear in these statistics, so a window's score only needs their sums over frames.

    Parameters
    ----------
    spectra : ndarray, shape (..., 2, n_bins), complex

    Returns
    -------
    ndarray, shape (..., 3, n_bins), complex
        ``|Y_L|²/P``, ``|Y_R|²/P`` (real-valued) and ``Y_L conj(Y_R)/P``.
    """
    left, right = spectra[..., 0, :], spectra[..., 1, :]
    power = np.abs(left) ** 2 + np.abs(right) ** 2
    inv = 1.0 / np.maximum(power, TINY)
    stats = [np.abs(left) ** 2 * inv, np.abs(right) ** 2 * inv, left * np.conj(right) * inv]
    return np.stack(stats, axis=-2)


def _hrtf_score_from_statistics(stats: np.ndarray, model: CueModel) -> np.ndarray:
    """``Σ_frames mean_bins share(θ)`` from summed statistics: (..., 3, n_bins) → (..., n_grid)."""
    n_bins = stats.shape[-1]
    score = stats[..., 0, :].real @ model.hrtf_left_share.T
    score += stats[..., 1, :].real @ model.hrtf_right_share.T
    score += 2 * (stats[..., 2, :] @ model.hrtf_cross.T).real
    return score / n_bins


def hrtf_scores(spectra: np.ndarray, model: CueModel) -> np.ndarray:
    """Share of the binaural spectrum along the interaural transfer vector, summed over frames.

    Portello, Danès & Argentieri (IROS 2013): per bin and frame,
    ``|v^H Y|² / (|v|² |Y|²)`` with ``v(θ) = [1, H_R(f, θ) / H_L(f, θ)]``, in [0, 1]; averaged
    over the band's bins, summed over frames.

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
        From `frame_spectra`.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_grid,)
        Each frame contributes at most 1.
    """
    return _hrtf_score_from_statistics(hrtf_statistics(spectra).sum(axis=0), model)


def likelihood_from_log(log_likelihood: np.ndarray) -> np.ndarray:
    """Normalise log pseudo-likelihoods into probabilities over the grid.

    Parameters
    ----------
    log_likelihood : ndarray, shape (..., n_grid)

    Returns
    -------
    ndarray, shape (..., n_grid)
        Non-negative, each row summing to 1.
    """
    p = np.exp(log_likelihood - np.max(log_likelihood, axis=-1, keepdims=True))
    return p / p.sum(axis=-1, keepdims=True)


def temper_to_resolution(
    log_likelihood: np.ndarray, grid_step: float, min_sigma: float
) -> np.ndarray:
    """Flatten a log-likelihood just enough that no mode is narrower than ``min_sigma``.

    A mode narrower than the grid step cannot be represented on the grid (nor summarised by a
    Gaussian read on it), so when the sharpest mode within `TEMPER_DEPTH` nats of the maximum
    has a curvature ``c > 1 / min_sigma²`` (discrete second difference at its peak), the whole
    log-likelihood is multiplied by ``1 / (c min_sigma²)``. Wider likelihoods are unchanged.

    Parameters
    ----------
    log_likelihood : ndarray, shape (..., n_grid)
        On a uniform circular grid.
    grid_step : float, rad
    min_sigma : float, rad

    Returns
    -------
    ndarray, shape (..., n_grid)
    """
    log_likelihood = np.asarray(log_likelihood, dtype=float)
    up = np.roll(log_likelihood, -1, axis=-1)
    down = np.roll(log_likelihood, 1, axis=-1)
    curvature = -(up - 2 * log_likelihood + down) / grid_step**2
    top = np.max(log_likelihood, axis=-1, keepdims=True)
    peaks = (log_likelihood > down) & (log_likelihood >= up)
    peaks &= log_likelihood >= top - TEMPER_DEPTH
    sharpest = np.max(np.where(peaks, curvature, 0.0), axis=-1, keepdims=True)
    factor = 1.0 / np.maximum(sharpest * min_sigma**2, 1.0)
    return log_likelihood * factor


def _likelihood(score: np.ndarray, sharpness: float, model: CueModel) -> np.ndarray:
    """``exp(κ S)`` tempered to the model's resolution, normalised; shape (..., n_grid)."""
    step = 2 * np.pi / len(model.grid)
    return likelihood_from_log(temper_to_resolution(sharpness * score, step, model.min_sigma_rad))


def _mix_itd_only(hrtf_p: np.ndarray, gcc_p: np.ndarray, model: CueModel) -> np.ndarray:
    """``(1 - ε) p_hrtf + ε p_gcc``: the HRTF likelihood keeping the cone of confusion."""
    return (1 - model.itd_only_weight) * hrtf_p + model.itd_only_weight * gcc_p


def gcc_likelihood(ears: np.ndarray, model: CueModel) -> np.ndarray:
    """Azimuth pseudo-likelihood of a window from the GCC-PHAT correlation at ``ITD(θ)``.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        One window of ear signals (left first), at ``model.fs``; at least one frame long.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_grid,)
        ``p(y | θ_i) ∝ exp(κ Σ_frames r(ITD(θ_i)))`` on ``model.grid`` (tempered by
        `temper_to_resolution`), normalised to sum 1.
    """
    return gcc_likelihood_of_spectra(frame_spectra(ears, model), model)


def gcc_likelihood_of_spectra(spectra: np.ndarray, model: CueModel) -> np.ndarray:
    """`gcc_likelihood` of the frames whose band spectra are given (any subset of a window).

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
        From `frame_spectra`, at least one frame.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_grid,)
        Normalised to sum 1.
    """
    _require_frames(spectra)
    return _likelihood(gcc_scores(spectra, model), model.gcc_sharpness, model)


def hrtf_likelihood(ears: np.ndarray, model: CueModel) -> np.ndarray:
    """Azimuth pseudo-likelihood of a window from the HRTF criterion of Portello et al. (2013).

    ``p = (1 - ε) p_share + ε p_gcc``, ``p_share ∝ exp(κ Σ_frames share(θ))`` (tempered by
    `temper_to_resolution`) and ``p_gcc`` the `gcc_likelihood`, ``ε = model.itd_only_weight``.
    With the very HRIRs it was calibrated on, the share criterion tells front from back by
    spectral detail alone and would all but erase the mirror mode; that detail is the part of
    an HRTF least likely to hold for the head actually listening, so the ITD-only likelihood
    (whose front and back modes are equally high) keeps the front/back ambiguity alive with
    probability ε, for the filter and head motion to resolve.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        One window of ear signals (left first), at ``model.fs``; at least one frame long.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_grid,)
        On ``model.grid``, normalised to sum 1.
    """
    return hrtf_likelihood_of_spectra(frame_spectra(ears, model), model)


def hrtf_likelihood_of_spectra(spectra: np.ndarray, model: CueModel) -> np.ndarray:
    """`hrtf_likelihood` of the frames whose band spectra are given (any subset of a window).

    Parameters
    ----------
    spectra : ndarray, shape (n_frames, 2, n_bins), complex
        From `frame_spectra`, at least one frame.
    model : CueModel

    Returns
    -------
    ndarray, shape (n_grid,)
        Normalised to sum 1.
    """
    _require_frames(spectra)
    share = _likelihood(hrtf_scores(spectra, model), model.hrtf_sharpness, model)
    gcc = _likelihood(gcc_scores(spectra, model), model.gcc_sharpness, model)
    return _mix_itd_only(share, gcc, model)


def _require_frames(spectra: np.ndarray) -> None:
    if len(spectra) == 0:
        raise ValueError("the window is shorter than one frame")


def _centred_window_sums(per_frame: np.ndarray, half_width: int) -> np.ndarray:
    """Sums over frames ``f - half_width … f + half_width`` (truncated at the ends), axis 0."""
    n = len(per_frame)
    csum = np.concatenate([np.zeros_like(per_frame[:1]), np.cumsum(per_frame, axis=0)])
    f = np.arange(n)
    hi = np.minimum(f + half_width + 1, n)
    lo = np.maximum(f - half_width, 0)
    return csum[hi] - csum[lo]


def window_frames(model: CueModel, window_s: float) -> int:
    """Frames per window of the likelihood tracks: 2h + 1, h = round(window_s / frame_s) // 2.

    Parameters
    ----------
    model : CueModel
    window_s : float, s

    Returns
    -------
    int
        Odd, at least 1.
    """
    return 2 * (max(int(round(window_s / model.frame_s)), 1) // 2) + 1


def _track_gcc_scores(spectra: np.ndarray, model: CueModel, window_s: float) -> np.ndarray:
    per_frame = phat_cross_spectra(spectra)
    summed = _centred_window_sums(per_frame, window_frames(model, window_s) // 2)
    return (summed @ model.gcc_kernel).real


def gcc_likelihood_track(ears: np.ndarray, model: CueModel, window_s: float) -> np.ndarray:
    """`gcc_likelihood` of the window centred on every frame.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        Left ear first, at ``model.fs``.
    model : CueModel
    window_s : float, s
        Each window holds the `window_frames` frames centred on its frame, truncated at the
        ends of the signal.

    Returns
    -------
    ndarray, shape (n_frames, n_grid)
        Each row normalised to sum 1; frame centres at `frame_times`.
    """
    spectra = frame_spectra(ears, model)
    return _likelihood(_track_gcc_scores(spectra, model, window_s), model.gcc_sharpness, model)


def hrtf_likelihood_track(ears: np.ndarray, model: CueModel, window_s: float) -> np.ndarray:
    """`hrtf_likelihood` of the window centred on every frame.

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        Left ear first, at ``model.fs``.
    model : CueModel
    window_s : float, s
        As in `gcc_likelihood_track`.

    Returns
    -------
    ndarray, shape (n_frames, n_grid)
        Each row normalised to sum 1; frame centres at `frame_times`.
    """
    spectra = frame_spectra(ears, model)
    stats = _centred_window_sums(hrtf_statistics(spectra), window_frames(model, window_s) // 2)
    share = _likelihood(_hrtf_score_from_statistics(stats, model), model.hrtf_sharpness, model)
    gcc = _likelihood(_track_gcc_scores(spectra, model, window_s), model.gcc_sharpness, model)
    return _mix_itd_only(share, gcc, model)
