"""Read a SOFA ``SimpleFreeFieldHRIR`` file into a `HrirSet` (the I/O edge for HRIRs)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from binsim_loop.audio.hrir import HrirRings, HrirSet, resample_hrir_set
from binsim_loop.errors import HrirFileError
from binsim_loop.geometry import sofa_azimuth_to_theta

__all__ = ["load_hrir_rings", "load_hrir_set"]

#: Directions with |elevation| below this belong to the horizontal ring, deg.
ELEVATION_TOLERANCE_DEG = 0.5
#: The largest gap allowed between neighbouring directions of the ring, deg.
MAX_RING_GAP_DEG = 30.0


def _spherical_positions(sofa, path: Path) -> np.ndarray:
    """Source positions as (azimuth deg, elevation deg, distance m), shape (M, 3)."""
    positions = np.atleast_2d(np.asarray(sofa.SourcePosition, dtype=float))
    kind = str(getattr(sofa, "SourcePosition_Type", "spherical")).strip().lower()
    if kind == "cartesian":
        x, y, z = positions.T
        r = np.sqrt(x**2 + y**2 + z**2)
        azimuth = np.rad2deg(np.arctan2(y, x))
        elevation = np.rad2deg(np.arcsin(np.clip(z / np.where(r > 0, r, 1), -1, 1)))
        return np.stack([azimuth, elevation, r], axis=1)
    if kind != "spherical":
        raise HrirFileError(
            f"{path}: SourcePosition_Type {kind!r} is neither spherical nor cartesian"
        )
    units = str(getattr(sofa, "SourcePosition_Units", "degree, degree, metre")).lower()
    if "rad" in units:
        positions = positions.copy()
        positions[:, :2] = np.rad2deg(positions[:, :2])
    return positions


def _read_checked(path: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """Read and check a SOFA ``SimpleFreeFieldHRIR`` file.

    Returns
    -------
    ir : ndarray, shape (M, 2, N)
        Left ear first, whatever the file's receiver order.
    positions : ndarray, shape (M, 3)
        Azimuth (deg, SOFA convention), elevation (deg), distance (m).
    fs : float, Hz
    """
    import sofar  # the only module that needs sofar (and netCDF4)

    if not path.is_file():
        raise HrirFileError(f"{path}: no such SOFA file")
    if path.suffix.lower() != ".sofa":  # sofar would look for the name with .sofa instead
        raise HrirFileError(f"{path}: a SOFA file's name must end in .sofa")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sofa = sofar.read_sofa(str(path), verify=False, verbose=False)
    except Exception as error:  # sofar/netCDF4 raise many kinds
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise HrirFileError(f"{path}: not a readable SOFA file ({reason})") from None
    convention = str(getattr(sofa, "GLOBAL_SOFAConventions", ""))
    if convention != "SimpleFreeFieldHRIR":
        raise HrirFileError(f"{path}: convention {convention!r}, expected 'SimpleFreeFieldHRIR'")
    ir = np.asarray(sofa.Data_IR, dtype=float)
    if ir.ndim != 3 or ir.shape[1] != 2:
        raise HrirFileError(
            f"{path}: Data_IR has shape {ir.shape}, expected (M, 2, N): two receivers"
        )
    positions = _spherical_positions(sofa, path)
    if positions.shape != (ir.shape[0], 3):
        raise HrirFileError(
            f"{path}: SourcePosition has shape {positions.shape}, expected ({ir.shape[0]}, 3)"
        )
    if not (np.all(np.isfinite(ir)) and np.all(np.isfinite(positions))):
        raise HrirFileError(f"{path}: Data_IR or SourcePosition holds NaN or infinite values")
    receivers = np.asarray(sofa.ReceiverPosition, dtype=float).reshape(2, -1)
    if receivers[0, 1] < receivers[1, 1]:  # receiver 0 at -y: it is the right ear
        ir = ir[:, ::-1, :]
    samplerate = np.atleast_1d(np.asarray(sofa.Data_SamplingRate, dtype=float))
    if samplerate.size != 1 or not samplerate[0] > 0:
        raise HrirFileError(f"{path}: Data_SamplingRate must be one positive rate")
    return ir, positions, float(samplerate[0])


def _horizontal_ring(
    ir: np.ndarray, positions: np.ndarray, file_fs: float, path: Path, fs: float | None
) -> HrirSet:
    """The checked elevation-0 ring, sorted by θ, resampled to ``fs``."""
    ring = np.abs(positions[:, 1]) < ELEVATION_TOLERANCE_DEG
    if np.count_nonzero(ring) < 4:
        raise HrirFileError(f"{path}: fewer than 4 directions at elevation 0")
    theta = sofa_azimuth_to_theta(positions[ring, 0])
    theta, first = np.unique(np.round(theta, 9), return_index=True)
    gaps = np.diff(np.concatenate([theta, [theta[0] + 2 * np.pi]]))
    if np.rad2deg(gaps.max()) > MAX_RING_GAP_DEG:
        raise HrirFileError(
            f"{path}: the elevation-0 ring has a gap of {np.rad2deg(gaps.max()):.0f} deg "
            f"(at most {MAX_RING_GAP_DEG:.0f} deg)"
        )
    distance = float(np.median(positions[ring, 2]))
    if not distance > 0:
        raise HrirFileError(f"{path}: the measurement distance must be positive")
    hrir_set = HrirSet(
        fs=file_fs,
        azimuths=theta,
        hrirs=np.ascontiguousarray(ir[ring][first]),
        distance_m=distance,
        name=str(path),
    )
    if fs is not None and fs != hrir_set.fs:
        try:
            hrir_set = resample_hrir_set(hrir_set, fs)
        except ValueError as error:
            raise HrirFileError(f"{path}: {error}") from None
    return hrir_set


def load_hrir_set(path: str | Path, fs: float | None = None) -> HrirSet:
    """Load the horizontal-plane HRIRs of a SOFA ``SimpleFreeFieldHRIR`` file.

    Parameters
    ----------
    path : str or Path
        The SOFA file.
    fs : float, Hz, optional
        Resample to this rate when the file's differs.

    Returns
    -------
    HrirSet
        The elevation-0 ring, sorted by θ; left ear first whatever the file's receiver order.

    Raises
    ------
    HrirFileError
        One line naming the file and what is wrong with it.
    """
    path = Path(path)
    ir, positions, file_fs = _read_checked(path)
    return _horizontal_ring(ir, positions, file_fs, path, fs)


def load_hrir_rings(path: str | Path, fs: float | None = None) -> HrirRings:
    """Load every ring of constant elevation of a SOFA ``SimpleFreeFieldHRIR`` file.

    The elevation-0 ring is `load_hrir_set`'s (checked the same way). Every other elevation
    (rounded to 0.1°) with at least one direction becomes a ring sorted by θ (a ring of a
    single direction, such as the zenith, plays that response from every azimuth).

    Parameters
    ----------
    path : str or Path
        The SOFA file.
    fs : float, Hz, optional
        Resample to this rate when the file's differs.

    Returns
    -------
    HrirRings

    Raises
    ------
    HrirFileError
        As `load_hrir_set`.
    """
    path = Path(path)
    ir, positions, file_fs = _read_checked(path)
    horizontal = _horizontal_ring(ir, positions, file_fs, path, fs)
    elevations = np.round(positions[:, 1], 1)
    rings, angles = [], []
    for elevation in np.unique(elevations):
        if abs(elevation) < ELEVATION_TOLERANCE_DEG:
            rings.append(horizontal)
            angles.append(0.0)
            continue
        ring = elevations == elevation
        theta, first = np.unique(
            np.round(sofa_azimuth_to_theta(positions[ring, 0]), 9), return_index=True
        )
        ring_set = HrirSet(
            fs=file_fs,
            azimuths=np.atleast_1d(theta),
            hrirs=np.ascontiguousarray(ir[ring][first]),
            distance_m=horizontal.distance_m,
            name=f"{path} (elevation {elevation:g} deg)",
        )
        rings.append(resample_hrir_set(ring_set, horizontal.fs))
        angles.append(np.deg2rad(elevation))
    return HrirRings(np.array(angles), tuple(rings))
