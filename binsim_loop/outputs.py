"""Writing results: atomic files, so an interrupted run never leaves one that looks whole."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from binsim_loop.audio.render import PoseTrack
from binsim_loop.errors import UserError

__all__ = ["output_dir", "pose_track_json", "write_json_atomic", "write_text_atomic"]


def output_dir(path: str | Path) -> Path:
    """Create the output folder (and its parents) or fail with one line."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"--out {path}: cannot create the folder ({error.strerror})") from None
    return path


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write text under a temporary name, then rename it into place."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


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
