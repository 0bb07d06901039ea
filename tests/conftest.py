"""Shared fixtures: the real KEMAR set and a tiny synthetic SOFA set built on the fly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from binsim_loop.audio.sofa_io import load_hrir_set

ROOT = Path(__file__).resolve().parents[1]
KEMAR_SOFA = ROOT / "hrir" / "mit_kemar_normal_pinna.sofa"

#: The synthetic set: a rigid-sphere-like head, sampled unlike KEMAR on every count.
SYNTH_FS = 48000
SYNTH_TAPS = 256
SYNTH_STEP_DEG = 10
SYNTH_RADIUS_M = 0.09
SYNTH_DISTANCE_M = 1.0


def synthetic_hrirs(
    fs=SYNTH_FS, n_taps=SYNTH_TAPS, step_deg=SYNTH_STEP_DEG, radius=SYNTH_RADIUS_M, c=343.0
):
    """Spherical-head HRIRs: band-limited impulses with a Woodworth ITD and a level difference.

    Returns
    -------
    sofa_azimuth_deg : ndarray, shape (n,), SOFA convention (counter-clockwise, 90 = left)
    hrirs : ndarray, shape (n, 2, n_taps), left ear first
    """
    az = np.arange(0, 360, step_deg, dtype=float)
    theta = -np.deg2rad(az)  # paper convention: positive to the right
    lateral = np.arcsin(np.sin(theta))
    itd = radius / c * (lateral + np.sin(lateral))  # > 0 when the right ear leads
    t = np.arange(n_taps)
    base = 40.0
    delays = np.stack([base + itd / 2 * fs, base - itd / 2 * fs], axis=1)  # left, right
    gains = np.stack([1 - 0.3 * np.sin(theta), 1 + 0.3 * np.sin(theta)], axis=1)
    x = t[None, None, :] - delays[..., None]
    window = np.clip(np.cos(np.pi * x / 48), 0, None) ** 2 * (np.abs(x) < 24)
    hrirs = gains[..., None] * np.sinc(0.8 * x) * 0.8 * window
    return az, hrirs


def write_synthetic_sofa(path: Path, fs=SYNTH_FS, swap_receivers=False, extra_ring=True) -> Path:
    """Write the synthetic set as a SimpleFreeFieldHRIR file (plus an elevation-30 ring)."""
    import sofar

    az, hrirs = synthetic_hrirs(fs=fs)
    positions = np.column_stack([az, np.zeros_like(az), np.full_like(az, SYNTH_DISTANCE_M)])
    if extra_ring:  # directions off the horizontal plane must be ignored
        positions = np.vstack([positions, positions * [1, 0, 1] + [0, 30, 0]])
        hrirs = np.concatenate([hrirs, 0.5 * hrirs])
    receivers = np.array([[0, 0.09, 0], [0, -0.09, 0]], dtype=float)
    if swap_receivers:
        hrirs = hrirs[:, ::-1]
        receivers = receivers[::-1]
    sofa = sofar.Sofa("SimpleFreeFieldHRIR")
    sofa.Data_IR = hrirs
    sofa.Data_SamplingRate = fs
    sofa.SourcePosition = positions
    sofa.ReceiverPosition = receivers
    sofar.write_sofa(str(path), sofa)
    return path


@pytest.fixture(scope="session")
def kemar_sofa() -> Path:
    """Path of the committed MIT KEMAR SOFA file."""
    return KEMAR_SOFA


@pytest.fixture(scope="session")
def kemar(kemar_sofa):
    """The MIT KEMAR horizontal plane at 44.1 kHz."""
    return load_hrir_set(kemar_sofa)


@pytest.fixture(scope="session")
def synthetic_sofa(tmp_path_factory) -> Path:
    """A tiny synthetic SOFA file: 48 kHz, 256 taps, 10-degree grid, 1 m, spherical head."""
    return write_synthetic_sofa(tmp_path_factory.mktemp("sofa") / "synthetic.sofa")


@pytest.fixture(scope="session")
def synthetic(synthetic_sofa):
    """The synthetic set loaded at its own rate (48 kHz)."""
    return load_hrir_set(synthetic_sofa)


def write_raw_sofa(path: Path, variables: dict, attributes: dict | None = None) -> Path:
    """Write a netCDF file laid out as the caller says, checks and all left to the reader.

    sofar refuses to write malformed or old-layout files; this writes any of them.

    Parameters
    ----------
    path : Path
    variables : dict
        ``{"Data.IR": (("M", "R", "N"), array), ...}``; dimensions are created from the first
        array that uses them. An attribute dict may follow the array:
        ``("M", "C"), array, {"Type": "spherical"}``.
    attributes : dict, optional
        Global attributes (``SOFAConventions`` …).
    """
    import netCDF4

    with netCDF4.Dataset(str(path), "w", format="NETCDF4") as dataset:
        for key, value in (attributes or {}).items():
            dataset.setncattr(key, value)
        for name, spec in variables.items():
            dims, array = spec[0], np.asarray(spec[1], dtype=float)
            for dim, size in zip(dims, array.shape, strict=True):
                if dim not in dataset.dimensions:
                    dataset.createDimension(dim, size)
            variable = dataset.createVariable(name, "f8", dims)
            variable[:] = array
            for key, value in (spec[2] if len(spec) > 2 else {}).items():
                variable.setncattr(key, value)
    return path


def kemar_ring_raw():
    """The shipped KEMAR file's horizontal ring as stored: SOFA azimuths (deg), (72, 2, 512).

    Read with netCDF4, not through the loader under test; receiver 0 is the left ear.
    """
    import netCDF4

    with netCDF4.Dataset(str(KEMAR_SOFA)) as dataset:
        positions = np.asarray(dataset["SourcePosition"][:])
        ir = np.asarray(dataset["Data.IR"][:])
    ring = np.abs(positions[:, 1]) < 0.5
    return positions[ring, 0], ir[ring]


def sofa_variables(
    azimuth_deg,
    ir,
    fs=44100.0,
    receivers=((0, 0.09, 0), (0, -0.09, 0)),
    receiver_dims=("R", "C"),
    delay=None,
    distance_m=1.4,
):
    """The variables of a minimal ``SimpleFreeFieldHRIR`` file for `write_raw_sofa`."""
    azimuth_deg = np.asarray(azimuth_deg, dtype=float)
    positions = np.column_stack(
        [azimuth_deg, np.zeros_like(azimuth_deg), np.full_like(azimuth_deg, distance_m)]
    )
    receivers = np.asarray(receivers, dtype=float)
    if len(receiver_dims) == 3:
        receivers = receivers[:, :, None]
    variables = {
        "SourcePosition": (
            ("M", "C"),
            positions,
            {"Type": "spherical", "Units": "degree, degree, metre"},
        ),
        "ReceiverPosition": (receiver_dims, receivers, {"Type": "cartesian", "Units": "metre"}),
        "Data.IR": (("M", "R", "N"), ir),
        "Data.SamplingRate": (("I",), [fs], {"Units": "hertz"}),
    }
    if delay is not None:
        delay = np.atleast_2d(delay)
        variables["Data.Delay"] = (("I" if delay.shape[0] == 1 else "M", "R"), delay)
    return variables


#: Global attributes of an HRIR file as SOFA 1.0 (AES69-2020) files carry them.
SOFA_1_0_ATTRIBUTES = {
    "Conventions": "SOFA",
    "Version": "2.1",
    "SOFAConventions": "SimpleFreeFieldHRIR",
    "SOFAConventionsVersion": "1.0",
    "DataType": "FIR",
    "RoomType": "free field",
    "APIName": "sofar SOFA API for Python (pyfar.org)",
}
#: ... and as old SOFA 0.4 files of the ARI SOFA API (<= 1.1.0) carry them.
SOFA_0_4_ATTRIBUTES = {
    "Conventions": "SOFA",
    "Version": "0.6",
    "SOFAConventions": "SimpleFreeFieldHRIR",
    "SOFAConventionsVersion": "0.4",
    "DataType": "FIR",
    "RoomType": "free field",
    "APIName": "ARI SOFA API for Matlab/Octave",
    "APIVersion": "0.4.0",
}
