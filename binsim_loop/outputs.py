"""Writing results: atomic files, so an interrupted run never leaves one that looks whole.

Every output file is written under a unique temporary name in its own folder
(`replacing`), then renamed into place; if the writing fails, the temporary file is removed
and the old file, if any, is left as it was.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from binsim_loop.errors import UserError

__all__ = [
    "KNOWN_OUTPUTS",
    "clear_outputs",
    "folder_lock",
    "output_dir",
    "pose_track_json",
    "render_truth",
    "replacing",
    "write_csv_atomic",
    "write_json_atomic",
    "write_text_atomic",
]


def output_dir(path: str | Path) -> Path:
    """Create the output folder (and its parents) and check that it can be written.

    Raises
    ------
    UserError
        One line, before any work: the folder cannot be created or written (read-only, full).
    """
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with replacing(path / ".write-test") as probe:
            probe.write_bytes(b"binsim-loop\n")
        (path / ".write-test").unlink()
    except OSError as error:
        raise UserError(
            f"--out {path}: cannot write into the folder ({error.strerror or error})"
        ) from None
    return path


#: Every file a command of binsim-loop writes into its --out folder.
KNOWN_OUTPUTS = (
    "summary.json",
    "render.json",
    "binaural.wav",
    "steps.csv",
    "trajectory.png",
    "entropy.png",
    "run.mp4",
)


def clear_outputs(folder: Path, rewritten: set[str]) -> None:
    """Remove the outputs of an earlier command that this one will not rewrite.

    ``summary.json`` and ``render.json`` mark a whole run: they go first (and are written
    last), so a folder never shows an old summary beside new results. Only binsim-loop's own
    file names (`KNOWN_OUTPUTS`) are touched.

    Parameters
    ----------
    folder : Path
    rewritten : set of str
        The names this command writes (they are replaced atomically when written).
    """
    for name in KNOWN_OUTPUTS:
        if name in ("summary.json", "render.json") or name not in rewritten:
            (folder / name).unlink(missing_ok=True)


@contextmanager
def folder_lock(folder: Path) -> Iterator[None]:
    """Hold ``folder/.lock`` for the block: a second command into the folder stops at once.

    The lock is an advisory ``flock``; the system releases it when the process ends, however
    it ends, so a killed command never leaves the folder locked.

    Raises
    ------
    UserError
        Another process holds the folder.
    """
    import fcntl

    handle = open(folder / ".lock", "a+")  # noqa: SIM115 - held for the block
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise UserError(
                f"--out {folder}: another binsim-loop command ({holder}) is writing into this "
                "folder; wait for it to finish or choose another folder"
            ) from None
        handle.truncate(0)
        handle.write(f"pid {os.getpid()}")
        handle.flush()
        yield
    finally:
        handle.close()


def _umask() -> int:
    """The process's file-creation mask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A unique temporary path beside ``path``, renamed to ``path`` when the block succeeds.

    Parameters
    ----------
    path : str or Path
        The file to (re)place.

    Yields
    ------
    Path
        ``.NAME.XXXXXXXX.tmp`` in the same folder (unique, so two processes writing the same
        file never share a temporary file); the caller writes it. If the block raises, the
        temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    fd, name = tempfile.mkstemp(
        prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent
    )
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write text under a temporary name, then rename it into place."""
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def write_json_atomic(path: str | Path, data: dict) -> None:
    """Write a JSON document atomically (numpy values converted)."""
    write_text_atomic(path, json.dumps(data, indent=2, default=_default) + "\n")


def pose_track_json(track) -> dict:
    """Head keyframes as ``{"t_s": [...], "y": [...], "z": [...], "heading_deg": [...]}``.

    Parameters
    ----------
    track : binsim_loop.audio.render.PoseTrack
        Read through its ``times_s`` and ``poses`` only, so that this module (below ``audio``
        in the layers) imports nothing of the layers above it.
    """
    return {
        "t_s": track.times_s.tolist(),
        "y": track.poses[:, 0].tolist(),
        "z": track.poses[:, 1].tolist(),
        "heading_deg": np.rad2deg(track.poses[:, 2]).tolist(),
    }


def render_truth(
    scenario, fs: float, gain: float, n_samples: int, noise_rms: float, track, activity=None
):
    """``render.json``: what was rendered, for the ``cues`` command's truth overlay.

    Parameters
    ----------
    scenario : binsim_loop.scenario.Scenario
    fs : float, Hz
    gain : float
        The WAV's scale factor (file = gain × ears).
    n_samples : int
    noise_rms : float
        Sensor noise RMS before scaling (0: none).
    track : binsim_loop.audio.render.PoseTrack
        The head's keyframes.
    activity : binsim_loop.audio.activity.Activity or tuple of them, optional
        When the source played (on its own clock); default always. A scene of several
        sources gives one per source: ``source_position`` and ``source_activity`` are then
        the first's, and ``sources`` lists every one's name, position and activity.

    Returns
    -------
    dict
    """
    several = isinstance(activity, tuple)
    first = activity[0] if several else activity
    truth = {
        "fs": fs,
        "hrir": str(scenario.hrir_path),
        "gain": gain,
        "seed": scenario.seed,
        "source_position": list(scenario.source.position),
        "duration_s": n_samples / fs,
        "noise_rms": noise_rms,
        "poses": pose_track_json(track),
        "source_activity": "always" if first is None else first.to_json(),
        "scenario": scenario.to_dict(),
    }
    if several:
        truth["sources"] = [
            {"name": src.name, "position": list(src.position), "activity": a.to_json()}
            for src, a in zip(scenario.sources, activity, strict=True)
        ]
    return truth


def write_csv_atomic(path: str | Path, columns: list[str], rows: list[list]) -> None:
    """Write a CSV (full float precision, ``nan`` for missing) atomically."""

    def cell(v):
        if isinstance(v, float | np.floating):
            return repr(float(v))
        return str(v)

    lines = [",".join(columns)] + [",".join(cell(v) for v in row) for row in rows]
    write_text_atomic(path, "\n".join(lines) + "\n")
