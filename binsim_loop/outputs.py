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

from binsim_loop.audio.render import PoseTrack
from binsim_loop.errors import UserError

__all__ = [
    "output_dir",
    "pose_track_json",
    "replacing",
    "write_csv_atomic",
    "write_json_atomic",
    "write_text_atomic",
]


def output_dir(path: str | Path) -> Path:
    """Create the output folder (and its parents) or fail with one line."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"--out {path}: cannot create the folder ({error.strerror})") from None
    return path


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


def pose_track_json(track: PoseTrack) -> dict:
    """Head keyframes as ``{"t_s": [...], "y": [...], "z": [...], "heading_deg": [...]}``."""
    return {
        "t_s": track.times_s.tolist(),
        "y": track.poses[:, 0].tolist(),
        "z": track.poses[:, 1].tolist(),
        "heading_deg": np.rad2deg(track.poses[:, 2]).tolist(),
    }


#: Columns of ``steps.csv`` (DESIGN.md), then the number of mixture components and the entropy
#: of the Gaussian moment-matched to the whole mixture.
STEP_COLUMNS = [
    "k",
    "t_s",
    "head_y",
    "head_z",
    "head_heading_deg",
    "u_ty",
    "u_tz",
    "u_phi_deg",
    "est_y",
    "est_z",
    "entropy_nats",
    "expected_entropy_nats",
    "true_azimuth_deg",
    "error_m",
    "components",
    "mixture_entropy_nats",
]


def step_rows(records) -> list[list]:
    """The rows of ``steps.csv`` for a list of `binsim_loop.simulation.loop.StepRecord`."""
    rows = []
    for r in records:
        rows.append(
            [
                r.k,
                r.t_s,
                r.pose[0],
                r.pose[1],
                float(np.rad2deg(r.pose[2])),
                r.control[0],
                r.control[1],
                float(np.rad2deg(r.control[2])),
                r.estimate_world[0],
                r.estimate_world[1],
                r.entropy,
                r.expected_entropy,
                float(np.rad2deg(r.true_azimuth)),
                r.error_m,
                r.components,
                r.mixture_entropy,
            ]
        )
    return rows


def write_csv_atomic(path: str | Path, columns: list[str], rows: list[list]) -> None:
    """Write a CSV (full float precision, ``nan`` for missing) atomically."""

    def cell(v):
        if isinstance(v, float | np.floating):
            return repr(float(v))
        return str(v)

    lines = [",".join(columns)] + [",".join(cell(v) for v in row) for row in rows]
    write_text_atomic(path, "\n".join(lines) + "\n")
