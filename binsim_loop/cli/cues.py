"""``binsim-loop cues WAV [--hrir SOFA] --out DIR``: the binaural cues of a recording, to see.

Without ``--hrir`` the cues are calibrated on the MIT KEMAR set shipped with binsim-loop.

Writes into DIR:

- ``cues.csv``: **one row per frame** (``--frame-s``): ``t_s`` (frame centre), ``itd_us`` (the
  frame's GCC-PHAT ITD, µs, positive when the right ear leads), ``best_azimuth_deg`` and
  ``mirror_azimuth_deg`` (θ in degrees, positive to the right: the global maximum of the
  pseudo-likelihood of the ``--window-s`` window centred on the frame, and the highest local
  maximum on the other side of the interaural axis, empty when there is none),
  ``confidence`` (the normalised correlation of the ears at the frame's ITD, 0-1), and with a
  ``render.json``: ``true_azimuth_deg``, ``true_itd_us`` (the calibrated ITD of the true
  azimuth) and ``itd_error_us`` (``itd_us - true_itd_us``), empty without one: what
  ``itd.png`` draws; and ``heard`` (1 when the frame hears a source: its band energy above
  the sensor noise's 1 % false-alarm point and within 20 dB of the loudest frame of the second
  before, the test the closed loop makes, `binsim_loop.cues.presence`; else 0);
- ``itd.png``: the frame ITDs over time (hollow grey where the frame heard no source), with
  their confidence;
- ``likelihood.png``: the pseudo-likelihood as an image, time × azimuth.

When a ``render.json`` (written by ``binsim-loop render`` and ``binsim-loop run``) sits beside
the WAV, the true azimuth and its front/back mirror are overlaid, and the calibrated ITD of the
true azimuth is drawn. Of it only ``source_position`` (world ``[y, z]``, m) and ``poses`` (the
head's keyframes: ``{"t_s", "y", "z", "heading_deg"}`` lists, or rows ``[t_s, y, z,
heading_deg]``) are read; keyframes at a repeated time keep the last pose (a jump), and other
keys are ignored. The sensor noise the frames are tested against is ``--noise-rms`` (in the
WAV's units), else ``noise_rms × gain`` of the ``render.json`` (60 dB below the recording when
it had no sensor noise), else estimated from the quietest 5 % of the frames (with a note). Each
file is written under a temporary name and renamed into place.
"""

from __future__ import annotations

import argparse
import io
import json
from pathlib import Path

import numpy as np

from binsim_loop.cli.options import out_folder
from binsim_loop.errors import AudioFileError, UserError

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``cues``."""
    parser = subparsers.add_parser(
        "cues",
        help="ITD and azimuth pseudo-likelihood of a binaural WAV, as CSV and plots",
        description="Extract the binaural cues of WAV (2 channels, left first): frame-wise ITD "
        "and the azimuth pseudo-likelihood over time; write DIR/cues.csv (one row per frame), "
        "DIR/itd.png and DIR/likelihood.png. A render.json beside the WAV adds the truth.",
    )
    parser.add_argument("wav", help="binaural WAV file, channel 0 = left ear")
    parser.add_argument(
        "--hrir",
        default=None,
        help="SOFA SimpleFreeFieldHRIR (or HRTF) file to calibrate on (default: the shipped "
        "MIT KEMAR set)",
    )
    parser.add_argument("--out", required=True, type=out_folder, help="output folder (created)")
    parser.add_argument(
        "--extractor",
        choices=("hrtf", "gcc"),
        default="hrtf",
        help="pseudo-likelihood: HRTF criterion (Portello et al. 2013) or GCC-PHAT at ITD(θ) (default %(default)s)",
    )
    parser.add_argument(
        "--frame-s", type=float, default=0.02, help="frame length, s (default %(default)s)"
    )
    parser.add_argument(
        "--window-s",
        type=float,
        default=0.25,
        help="pseudo-likelihood window, s (default %(default)s)",
    )
    parser.add_argument(
        "--center-hz",
        type=float,
        default=1000.0,
        help="source band centre, Hz (default %(default)s)",
    )
    parser.add_argument(
        "--bandwidth-hz",
        type=float,
        default=1000.0,
        help="source band width, Hz (default %(default)s)",
    )
    parser.add_argument(
        "--noise-rms",
        type=float,
        default=None,
        help="the sensor noise's RMS per ear, in the WAV's units (full scale 1), that frames "
        "are tested against (default: from render.json, else from the quietest frames)",
    )
    parser.set_defaults(func=run)
    return parser


#: A frame hears the source within this of the loudest frame of the last `GATE_MEMORY_S`, dB.
GATE_DB = 20.0
#: ... the memory of that gate, s (a closed-loop step).
GATE_MEMORY_S = 1.0


def _noise_rms(args, render_json: Path, ears: np.ndarray, spectra, model) -> float:
    """The sensor noise's RMS in the WAV's units: the option, render.json, or the quietest."""
    from binsim_loop.cues.presence import NOISELESS_FLOOR_DB, noise_rms_from_quietest
    from binsim_loop.notices import note

    if args.noise_rms is not None:
        if not (np.isfinite(args.noise_rms) and args.noise_rms >= 0):
            raise UserError(f"--noise-rms {args.noise_rms:g}: must be a number >= 0")
        return float(args.noise_rms)
    known = _render_noise(render_json) if render_json.is_file() else None
    if known is not None:
        noise, gain = known
        if noise > 0:
            return noise * gain
        return float(np.sqrt(np.mean(ears**2))) * 10 ** (-NOISELESS_FLOOR_DB / 20)
    estimate = noise_rms_from_quietest(spectra, model.window, model.n_fft, model.bins)
    if estimate is None:
        note(
            "the sensor noise is taken 60 dB below the WAV: it has no quiet frames to measure it "
            "on and no noise_rms in a render.json beside it (give --noise-rms to set it)"
        )
        return float(np.sqrt(np.mean(ears**2))) * 10 ** (-NOISELESS_FLOOR_DB / 20)
    note(
        "the sensor noise is estimated from the WAV's quietest 5 % of frames (no noise_rms "
        "in a render.json beside it; give --noise-rms to set it)"
    )
    return estimate


def _render_noise(path: Path) -> tuple[float, float] | None:
    """``(noise_rms, gain)`` of a render.json, or None when it does not hold them both."""
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        noise, gain = float(info["noise_rms"]), float(info["gain"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not (np.isfinite(noise) and np.isfinite(gain) and noise >= 0 and gain > 0):
        return None
    return noise, gain


def read_binaural_wav(path: str | Path) -> tuple[np.ndarray, float]:
    """Read a 2-channel WAV.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    ears : ndarray, shape (2, n)
        Left ear first.
    fs : float, Hz

    Raises
    ------
    AudioFileError
        Missing, unreadable, not two channels, empty, not finite, or a channel all zero.
    """
    import soundfile

    from binsim_loop.scenario.validators import file_problem, path_text

    path = Path(path)
    _, problem = file_problem(path, "audio ")
    if problem:  # missing, a folder, unreadable
        raise AudioFileError(f"{path_text(path)}: {problem}")
    try:
        data, fs = soundfile.read(str(path), dtype="float64", always_2d=True)
    except Exception as error:  # libsndfile's errors
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise AudioFileError(f"{path}: not a readable audio file ({reason})") from None
    if data.shape[1] != 2:
        raise AudioFileError(f"{path}: {data.shape[1]} channel(s), expected 2 (left, right)")
    if data.shape[0] == 0:
        raise AudioFileError(f"{path}: the file holds no samples")
    if not np.all(np.isfinite(data)):
        raise AudioFileError(f"{path}: the samples hold NaN or infinite values")
    silent = [
        ear for ear, channel in zip(("left", "right"), data.T, strict=True) if not channel.any()
    ]
    if silent:
        raise AudioFileError(f"{path}: the {' and '.join(silent)} channel(s) are silent (all zero)")
    return np.ascontiguousarray(data.T), float(fs)


def _keyframes(poses) -> np.ndarray:
    """``poses`` of a render.json as rows ``(t_s, y, z, heading_deg)``, shape (K, 4)."""
    if isinstance(poses, dict):
        columns = [np.atleast_1d(np.asarray(poses[k], dtype=float)) for k in _POSE_KEYS]
        if len({len(c) for c in columns}) != 1:
            raise ValueError("poses: t_s, y, z and heading_deg differ in length")
        rows = np.column_stack(columns)
    else:
        rows = np.atleast_2d(np.asarray(poses, dtype=float))
        if rows.ndim != 2 or rows.shape[1] != 4:
            raise ValueError(f"poses: rows of [t_s, y, z, heading_deg] expected, got {rows.shape}")
    if len(rows) == 0 or not np.all(np.isfinite(rows)):
        raise ValueError("poses: empty, or not finite numbers")
    rows = rows[np.argsort(rows[:, 0], kind="stable")]
    keep = np.append(np.diff(rows[:, 0]) > 0, True)  # of equal times, the last pose
    return rows[keep]


_POSE_KEYS = ("t_s", "y", "z", "heading_deg")


def read_render_truth(path: Path):
    """Source position and head track of a ``render.json``.

    Parameters
    ----------
    path : Path
        The ``render.json`` written by ``binsim-loop render`` or ``run``.

    Returns
    -------
    source_position : ndarray, shape (2,), m
        ``(y, z)`` in the world frame.
    track : PoseTrack
        The head keyframes, linearly interpolated.

    Raises
    ------
    UserError
        The file is not valid JSON or lacks a usable ``source_position`` / ``poses``.
    """
    from binsim_loop.audio.render import PoseTrack

    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(info, dict):
            raise ValueError("not a JSON object")
        source = np.asarray(info["source_position"], dtype=float).reshape(2)
        if not np.all(np.isfinite(source)):
            raise ValueError("source_position: not finite numbers")
        rows = _keyframes(info["poses"])
        track = PoseTrack(rows[:, 0], np.column_stack([rows[:, 1:3], np.deg2rad(rows[:, 3])]))
    except (OSError, ValueError, KeyError, TypeError, IndexError) as error:
        reason = " ".join(str(error).split())
        raise UserError(
            f"{path}: not a usable render.json ({type(error).__name__}: {reason})"
        ) from None
    return source, track


def true_azimuth(source_position: np.ndarray, track, times_s: np.ndarray) -> np.ndarray:
    """``azimuth(*world_to_head(source_position, pose(t)))`` at ``times_s`` (s), rad."""
    from binsim_loop.geometry import azimuth, world_to_head

    head = world_to_head(source_position, track.at(times_s))
    return azimuth(head[:, 0], head[:, 1])


#: Longest pseudo-likelihood window, s (as run.listen_s).
MAX_WINDOW_S = 60.0


def _check_options(args: argparse.Namespace, fs: float) -> None:
    """One line per bad option, before any work is done."""
    from binsim_loop.errors import ScenarioError
    from binsim_loop.scenario import check_value

    if not (np.isfinite(args.frame_s) and 0.004 <= args.frame_s <= 1.0):
        raise UserError(
            f"--frame-s {args.frame_s:g}: must be from 0.004 s (4 × the 1 ms lag) to 1 s"
        )
    if not (np.isfinite(args.window_s) and args.frame_s <= args.window_s <= MAX_WINDOW_S):
        raise UserError(
            f"--window-s {args.window_s:g}: must be from --frame-s ({args.frame_s:g} s) to "
            f"{MAX_WINDOW_S:g} s"
        )
    try:  # as the scenario keys of the source's band
        check_value("source.center_hz", args.center_hz, "--center-hz")
        check_value("source.bandwidth_hz", args.bandwidth_hz, "--bandwidth-hz")
    except ScenarioError as error:
        raise UserError(str(error)) from None
    low = args.center_hz - args.bandwidth_hz / 2
    high = args.center_hz + args.bandwidth_hz / 2
    if not (args.bandwidth_hz > 0 and low > 0 and high < fs / 2):
        raise UserError(
            f"--center-hz {args.center_hz:g} --bandwidth-hz {args.bandwidth_hz:g}: the band "
            f"{low:g}-{high:g} Hz must lie inside 0-{fs / 2:g} Hz (half the WAV's rate)"
        )


#: The columns of cues.csv: everything itd.png and likelihood.png draw, frame by frame.
CSV_COLUMNS = (
    "t_s",
    "itd_us",
    "best_azimuth_deg",
    "mirror_azimuth_deg",
    "confidence",
    "true_azimuth_deg",
    "true_itd_us",
    "itd_error_us",
    "heard",
)


def _csv_text(times_s, itd_s, best, mirror, confidence, heard, truth=None, true_itd_s=None) -> str:
    """The ``cues.csv`` document: one row per frame (`CSV_COLUMNS`; empty cells: none).

    Parameters
    ----------
    times_s, itd_s, best, mirror, confidence : ndarray, shape (n_frames,)
        s, s, rad, rad (NaN: no mirror mode), 0-1.
    heard : ndarray of bool, shape (n_frames,)
        Which frames heard a source.
    truth, true_itd_s : ndarray, shape (n_frames,), optional
        The true azimuth (rad) from render.json and its calibrated ITD (s).
    """
    out = io.StringIO()
    out.write(",".join(CSV_COLUMNS) + "\n")
    n = len(times_s)
    truth = np.full(n, np.nan) if truth is None else np.asarray(truth, dtype=float)
    true_itd = np.full(n, np.nan) if true_itd_s is None else np.asarray(true_itd_s, dtype=float)

    def cell(value: float, digits: int) -> str:
        return "" if np.isnan(value) else f"{value:.{digits}f}"

    for t, itd, b, m, c, a, ti, h in zip(
        times_s,
        itd_s * 1e6,
        np.rad2deg(best),
        np.rad2deg(mirror),
        confidence,
        np.rad2deg(truth),
        true_itd * 1e6,
        heard,
        strict=True,
    ):
        out.write(
            f"{t:.4f},{itd:.2f},{b:.2f},{cell(m, 2)},{c:.4f},{cell(a, 2)},{cell(ti, 2)},"
            f"{cell(itd - ti, 2)},{int(h)}\n"
        )
    return out.getvalue()


def run(args: argparse.Namespace) -> int:
    """Extract the cues and write the CSV and the plots."""
    from binsim_loop import cues
    from binsim_loop.audio.sofa_io import load_hrir_set
    from binsim_loop.cues.presence import heard_frames_track
    from binsim_loop.outputs import results_folder, write_text_atomic
    from binsim_loop.plotting.base import save_figure, title_text
    from binsim_loop.plotting.cues import plot_itd, plot_likelihood
    from binsim_loop.scenario import default_hrir_path
    from binsim_loop.simulation.memo import CALIBRATIONS
    from binsim_loop.simulation.records import file_sha256

    wav = Path(args.wav)
    ears, fs = read_binaural_wav(wav)
    _check_options(args, fs)
    frame_len = int(round(args.frame_s * fs))
    if ears.shape[1] < frame_len:
        raise AudioFileError(
            f"{wav}: {ears.shape[1]} samples, shorter than one frame ({frame_len} samples)"
        )
    render_json = wav.with_name("render.json")
    truth_source = read_render_truth(render_json) if render_json.is_file() else None
    hrir_path = default_hrir_path() if args.hrir is None else Path(args.hrir)
    hrir_set = load_hrir_set(hrir_path, fs=fs)  # resampled to the WAV's rate
    band = (args.center_hz, args.bandwidth_hz, args.frame_s)
    try:
        model = CALIBRATIONS.get(
            ("cues", file_sha256(hrir_path), fs, band),
            lambda: cues.calibrate(
                hrir_set, center_hz=band[0], bandwidth_hz=band[1], frame_s=band[2]
            ),
        )
    except ValueError as error:
        raise UserError(f"--frame-s/--center-hz/--bandwidth-hz: {error}") from None

    itd_s, confidence = cues.frame_itd(ears, model)
    times = cues.frame_times(model, len(itd_s))
    track = cues.hrtf_likelihood_track if args.extractor == "hrtf" else cues.gcc_likelihood_track
    likelihood = track(ears, model, args.window_s)
    best, mirror = cues.front_back_peaks(model.grid, likelihood)
    truth = None if truth_source is None else true_azimuth(*truth_source, times)
    spectra = cues.frame_spectra(ears, model)
    noise_rms = _noise_rms(args, render_json, ears, spectra, model)
    memory = int(round(GATE_MEMORY_S / model.frame_s))
    heard = heard_frames_track(
        spectra, noise_rms, model.presence_threshold, 10 ** (-GATE_DB / 10), memory
    )

    true_itd_s = None if truth is None else model.itd(truth)
    with results_folder(args.out, "cues") as out:
        text = _csv_text(times, itd_s, best, mirror, confidence, heard, truth, true_itd_s)
        write_text_atomic(out / "cues.csv", text)
        ax = plot_itd(times, itd_s, confidence, true_itd_s, heard=heard)
        ax.set_title(f"{title_text(wav.name)}: GCC-PHAT ITD per {args.frame_s * 1e3:g} ms frame")
        save_figure(ax, out / "itd.png", dpi=120)
        ax = plot_likelihood(times, model.grid, likelihood, truth)
        ax.set_title(
            f"{title_text(wav.name)}: {args.extractor} pseudo-likelihood, {args.window_s:g} s windows"
        )
        save_figure(ax, out / "likelihood.png", dpi=120)
    print(
        f"wrote {out.path / 'cues.csv'} ({len(times)} frames, {int(np.sum(heard))} hearing a "
        "source), itd.png and likelihood.png"
        + (" (true azimuth from render.json)" if truth is not None else "")
    )
    return 0
