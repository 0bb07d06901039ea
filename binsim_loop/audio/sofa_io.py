"""Read a SOFA HRIR file into a `HrirSet` (the I/O edge for HRIRs).

Two conventions are read: ``SimpleFreeFieldHRIR`` (impulse responses, ``Data.IR``), and
``SimpleFreeFieldHRTF`` whose frequencies ``N`` are the uniform grid 0, Δf, …, fs/2 (spectra,
``Data.Real`` and ``Data.Imag``, turned into impulse responses of 2(n - 1) taps at fs = 2·f_max).
The file is read with netCDF4 (the library under sofar) variable by variable, so that sizes are
checked before anything large is read, and under any file name.

What is checked, each failure one line naming the file (`HrirFileError`):

- the convention, the variables and their shapes (two receivers);
- samples finite and not all zero; no response of the horizontal ring all zero;
- the sample rate between `MIN_SAMPLE_RATE_HZ` and `MAX_SAMPLE_RATE_HZ`;
- responses at most `MAX_RESPONSE_S` long (after ``Data.Delay``), and at most
  `MAX_DATA_SAMPLES` samples in the whole data array;
- ``Data.Delay`` (shape I×R or M×R, samples at ``Data.SamplingRate``, ≥ 0): applied, i.e. put
  into the responses, so the renderer, the cue calibration and the ITD-model fit all hear it;
- the elevation-0 ring: at least 4 directions, no gap above `MAX_RING_GAP_DEG`.

**Ear order.** Which receiver is the left ear is read from the data: for the most lateral
directions the left ear is the louder and the earlier one for sources on the left
(`binsim_loop.audio.hrir.ear_evidence`). ``ReceiverPosition`` (left ear at +y) only breaks a tie,
for data that say nothing (a symmetric set). Where the positions contradict the data, as in files
written by old versions of the ARI SOFA API (receiver 0 at -y, data left first; libmysofa keeps
receiver 0 as the left ear for them too), the data are followed and a one-line note names the
file (`binsim_loop.notices.note`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binsim_loop.audio.hrir import (
    HrirRings,
    HrirSet,
    delayed_responses,
    ear_evidence,
    resample_hrir_set,
)
from binsim_loop.errors import HrirFileError
from binsim_loop.geometry import sofa_azimuth_to_theta
from binsim_loop.notices import note

__all__ = [
    "MAX_DATA_SAMPLES",
    "MAX_RESPONSE_S",
    "MAX_SAMPLE_RATE_HZ",
    "MIN_SAMPLE_RATE_HZ",
    "load_hrir_rings",
    "load_hrir_set",
]

#: Directions with |elevation| below this belong to the horizontal ring, deg.
ELEVATION_TOLERANCE_DEG = 0.5
#: The largest gap allowed between neighbouring directions of the ring, deg.
MAX_RING_GAP_DEG = 30.0
#: Lowest sample rate of a SOFA file, Hz (telephone band; below it there are no HRTF cues).
MIN_SAMPLE_RATE_HZ = 8000.0
#: Highest sample rate of a SOFA file, Hz.
MAX_SAMPLE_RATE_HZ = 384000.0
#: Longest response, with its ``Data.Delay``, s. Anechoic HRIRs last a few ms (the longest
#: common sets, 2048 taps at 44.1 kHz, 46 ms); 0.25 s bounds the renderer's FFTs and memory.
MAX_RESPONSE_S = 0.25
#: Most samples of a data array read at all (2^26 doubles, 512 MiB), checked before reading.
MAX_DATA_SAMPLES = 2**26
#: Magnitudes from this up are read as missing data (netCDF fills unwritten values with 9.97e36).
MISSING_ABOVE = 1e30
#: Peak magnitude at or below which a response counts as all zero.
SILENT_PEAK = 1e-30

CONVENTIONS = ("SimpleFreeFieldHRIR", "SimpleFreeFieldHRTF")


@dataclass(frozen=True)
class _Contents:
    """A checked file: responses left ear first, directions, rate."""

    ir: np.ndarray  # (M, 2, N)
    positions: np.ndarray  # (M, 3): azimuth deg (SOFA), elevation deg, distance m
    fs: float


def _read_variable(dataset, path: Path, name: str, required: bool = True):
    """A variable's values as a float array (``None`` when absent and not required)."""
    if name not in dataset.variables:
        if required:
            raise HrirFileError(f"{path}: the variable {name} is missing")
        return None
    variable = dataset.variables[name]
    if int(np.prod(variable.shape, dtype=np.int64)) > MAX_DATA_SAMPLES:
        raise HrirFileError(
            f"{path}: {name} has shape {tuple(variable.shape)}, more than the "
            f"{MAX_DATA_SAMPLES} samples accepted"
        )
    try:
        variable.set_auto_mask(False)  # a _FillValue that is a valid sample must not mask it
        values = variable[:]
    except Exception as error:  # a damaged file: netCDF4/HDF5 raise RuntimeError, OSError, …
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise HrirFileError(f"{path}: {name} cannot be read ({reason})") from None
    try:
        values = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise HrirFileError(f"{path}: {name} does not hold numbers") from None
    # never written: netCDF's default fill value (9.97e36) stands there; read it as missing
    values[np.abs(values) >= MISSING_ABOVE] = np.nan
    return values


def _attribute(dataset, name: str, default: str = "") -> str:
    try:
        return str(dataset.getncattr(name)).strip()
    except (AttributeError, KeyError):
        return default


def _variable_attribute(dataset, variable: str, name: str, default: str) -> str:
    if variable not in dataset.variables:
        return default
    try:
        return str(dataset.variables[variable].getncattr(name)).strip()
    except (AttributeError, KeyError):
        return default


def _spherical(positions: np.ndarray, kind: str, units: str, path: Path, name: str):
    """Positions as (azimuth deg, elevation deg, distance m), SOFA's azimuth convention."""
    kind = kind.lower() or "spherical"
    if kind == "cartesian":
        x, y, z = positions.T
        r = np.sqrt(x**2 + y**2 + z**2)
        azimuth = np.rad2deg(np.arctan2(y, x))
        elevation = np.rad2deg(np.arcsin(np.clip(z / np.where(r > 0, r, 1), -1, 1)))
        return np.stack([azimuth, elevation, r], axis=1)
    if kind != "spherical":
        raise HrirFileError(f"{path}: {name}:Type {kind!r} is neither spherical nor cartesian")
    if "rad" in units.lower():
        positions = positions.copy()
        positions[:, :2] = np.rad2deg(positions[:, :2])
    return positions


def _receiver_left(dataset, path: Path) -> int | None:
    """The receiver that ``ReceiverPosition`` puts at +y (the left ear), if it says."""
    receivers = _read_variable(dataset, path, "ReceiverPosition", required=False)
    if receivers is None or receivers.ndim not in (2, 3) or receivers.shape[:2] != (2, 3):
        return None  # absent or laid out in a way no convention has: no opinion
    receivers = receivers.reshape(2, 3, -1).mean(axis=-1)
    if not np.all(np.isfinite(receivers)):
        return None
    kind = _variable_attribute(dataset, "ReceiverPosition", "Type", "cartesian").lower()
    if kind == "spherical":
        units = _variable_attribute(dataset, "ReceiverPosition", "Units", "degree").lower()
        angles = np.deg2rad(receivers[:, :2]) if "rad" not in units else receivers[:, :2]
        y = receivers[:, 2] * np.cos(angles[:, 1]) * np.sin(angles[:, 0])
    else:
        y = receivers[:, 1]
    if y[0] == y[1]:
        return None
    return 0 if y[0] > y[1] else 1


def _impulse_responses_from_spectra(dataset, path: Path) -> tuple[np.ndarray, float]:
    """``SimpleFreeFieldHRTF``: spectra on the uniform grid 0 … fs/2 → (M, R, 2(n - 1)) taps."""
    freqs = np.atleast_1d(_read_variable(dataset, path, "N"))
    real = _read_variable(dataset, path, "Data.Real")
    imag = _read_variable(dataset, path, "Data.Imag")
    if real.shape != imag.shape:
        raise HrirFileError(f"{path}: Data.Real has shape {real.shape} but Data.Imag {imag.shape}")
    if real.ndim != 3 or real.shape[-1] != freqs.size:
        raise HrirFileError(
            f"{path}: Data.Real has shape {real.shape}, expected (M, 2, {freqs.size}): "
            f"one value per frequency of N"
        )
    if freqs.size < 3 or not np.all(np.isfinite(freqs)):
        raise HrirFileError(f"{path}: N must hold at least 3 finite frequencies")
    step = (freqs[-1] - freqs[0]) / (freqs.size - 1)
    if not (step > 0 and np.allclose(np.diff(freqs), step, rtol=1e-6, atol=1e-9 * freqs[-1])):
        raise HrirFileError(
            f"{path}: the frequencies N are not a uniform grid ({freqs[0]:g} to {freqs[-1]:g} "
            "Hz, uneven steps): only spectra on 0, df, ..., fs/2 can become impulse responses"
        )
    if abs(freqs[0]) > 1e-6 * step:
        raise HrirFileError(
            f"{path}: the frequencies N start at {freqs[0]:g} Hz, not 0 Hz: only spectra on "
            "the uniform grid 0, df, ..., fs/2 can become impulse responses"
        )
    if not (np.all(np.isfinite(real)) and np.all(np.isfinite(imag))):
        raise HrirFileError(f"{path}: Data.Real or Data.Imag holds NaN, infinite or missing values")
    fs = 2.0 * float(freqs[-1])
    _check_rate(fs, path, f"(twice the highest frequency of N, {freqs[-1]:g} Hz)")
    n_taps = 2 * (freqs.size - 1)
    _check_length(n_taps, fs, path)
    return np.fft.irfft(real + 1j * imag, n_taps, axis=-1), fs


def _check_rate(fs: float, path: Path, what: str = "") -> None:
    if not (MIN_SAMPLE_RATE_HZ <= fs <= MAX_SAMPLE_RATE_HZ):
        raise HrirFileError(
            f"{path}: sample rate {fs:g} Hz {what}{' ' if what else ''}is implausible for HRIRs "
            f"(accepted: {MIN_SAMPLE_RATE_HZ:g} to {MAX_SAMPLE_RATE_HZ:g} Hz)"
        )


def _check_length(n_taps: int, fs: float, path: Path, what: str = "responses") -> None:
    if n_taps > MAX_RESPONSE_S * fs:
        raise HrirFileError(
            f"{path}: {what} of {n_taps} samples ({n_taps / fs:.3g} s) are longer than the "
            f"{MAX_RESPONSE_S:g} s accepted for anechoic HRIRs"
        )


def _delays(dataset, path: Path, n_directions: int) -> np.ndarray | None:
    """``Data.Delay`` as (1 or M, 2) samples, or None when absent or all zero."""
    delays = _read_variable(dataset, path, "Data.Delay", required=False)
    if delays is None:
        return None
    delays = np.atleast_1d(delays)
    if delays.ndim == 1 and delays.size == 2:
        delays = delays[None, :]
    if delays.ndim != 2 or delays.shape[1] != 2 or delays.shape[0] not in (1, n_directions):
        raise HrirFileError(
            f"{path}: Data.Delay has shape {delays.shape}, expected (1, 2) or ({n_directions}, 2)"
        )
    if not np.all(np.isfinite(delays)):
        raise HrirFileError(f"{path}: Data.Delay holds NaN, infinite or missing values")
    if np.any(delays < 0):
        raise HrirFileError(f"{path}: Data.Delay holds negative delays ({delays.min():g} samples)")
    return delays if np.any(delays) else None


def _read_file(path: Path) -> tuple[np.ndarray, np.ndarray, float, int | None]:
    """Responses in the file's receiver order, positions, rate, the positions' left receiver."""
    import netCDF4  # the only module that reads netCDF

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dataset = netCDF4.Dataset(str(path), "r")
    except Exception as error:  # netCDF4/HDF5 raise OSError and others
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise HrirFileError(f"{path}: not a readable SOFA file ({reason})") from None
    with dataset:
        convention = _attribute(dataset, "SOFAConventions")
        if convention not in CONVENTIONS:
            raise HrirFileError(
                f"{path}: convention {convention!r}, expected 'SimpleFreeFieldHRIR' or "
                "'SimpleFreeFieldHRTF'"
            )
        if convention == "SimpleFreeFieldHRTF":
            ir, fs = _impulse_responses_from_spectra(dataset, path)
            delays = None
        else:
            rates = np.atleast_1d(_read_variable(dataset, path, "Data.SamplingRate"))
            if not np.all(np.isfinite(rates)):
                raise HrirFileError(
                    f"{path}: Data.SamplingRate holds NaN, infinite or missing values"
                )
            if rates.size == 0 or not np.all(rates == rates.flat[0]):
                raise HrirFileError(f"{path}: Data.SamplingRate must be one rate")
            fs = float(rates.flat[0])
            _check_rate(fs, path)
            if "Data.IR" in dataset.variables:  # the length is checked before reading
                shape = tuple(dataset.variables["Data.IR"].shape)
                if len(shape) != 3:
                    raise HrirFileError(f"{path}: Data.IR has shape {shape}, expected (M, 2, N)")
                _check_length(shape[-1], fs, path)
            ir = _read_variable(dataset, path, "Data.IR")
            delays = _delays(dataset, path, ir.shape[0])
        if ir.shape[1] != 2:
            raise HrirFileError(
                f"{path}: the data have {ir.shape[1]} receiver(s), expected 2 (two ears)"
            )
        if ir.shape[0] == 0 or ir.shape[-1] == 0:
            raise HrirFileError(f"{path}: the data hold no responses ({ir.shape})")
        raw = np.atleast_2d(_read_variable(dataset, path, "SourcePosition"))
        if raw.shape == (1, 3) and ir.shape[0] > 1:
            raise HrirFileError(
                f"{path}: SourcePosition gives one direction for {ir.shape[0]} measurements"
            )
        if raw.shape != (ir.shape[0], 3):
            raise HrirFileError(
                f"{path}: SourcePosition has shape {raw.shape}, expected ({ir.shape[0]}, 3)"
            )
        positions = _spherical(
            raw,
            _variable_attribute(dataset, "SourcePosition", "Type", "spherical"),
            _variable_attribute(dataset, "SourcePosition", "Units", "degree, degree, metre"),
            path,
            "SourcePosition",
        )
        position_left = _receiver_left(dataset, path)
    if not np.all(np.isfinite(ir)):
        raise HrirFileError(f"{path}: the responses hold NaN, infinite or missing values")
    if not np.all(np.isfinite(positions)):
        raise HrirFileError(f"{path}: SourcePosition holds NaN, infinite or missing values")
    if np.max(np.abs(ir)) <= SILENT_PEAK:
        raise HrirFileError(f"{path}: every response is zero")
    if delays is not None:
        n_taps = ir.shape[-1] + int(np.ceil(delays.max()))
        _check_length(n_taps, fs, path, "responses with their Data.Delay")
        ir = delayed_responses(ir, delays)
    return ir, positions, fs, position_left


def _read_checked(path: Path) -> _Contents:
    """Read and check a SOFA file; the left ear first, decided from the data."""
    if not str(path).isprintable():  # a newline would break the one-line message
        raise HrirFileError(f"{str(path)!r}: a SOFA file's name must not hold control characters")
    try:
        if path.is_dir():
            raise HrirFileError(f"{path}: a folder, not a SOFA file")
        if path.is_symlink() and not path.exists():
            raise HrirFileError(f"{path}: a link that leads nowhere (a loop or a missing target)")
        if not path.is_file():
            raise HrirFileError(f"{path}: no such SOFA file")
    except OSError as error:  # a name too long, a loop of links, …
        raise HrirFileError(f"{path}: not a usable path ({error.strerror})") from None
    ir, positions, fs, position_left = _read_file(path)
    azimuth, elevation = np.deg2rad(positions[:, 0]), np.deg2rad(positions[:, 1])
    evidence = ear_evidence(ir, np.cos(elevation) * np.sin(azimuth), fs)
    left = evidence.left
    if left is None:  # the data do not say: the positions break the tie (default: receiver 0)
        left = 0 if position_left is None else position_left
    elif position_left is not None and position_left != left:
        note(
            f"{path}: ReceiverPosition puts the left ear (+y) at receiver {position_left}, but "
            f"receiver {left} is louder ({abs(evidence.level_db):.0f} dB) and earlier "
            f"({abs(evidence.onset_s) * 1e6:.0f} us) for sources on the left: following the "
            f"data, receiver {left} is the left ear"
        )
    if left == 1:
        ir = ir[:, ::-1, :]
    return _Contents(np.ascontiguousarray(ir), positions, fs)


def _check_no_silent_response(hrirs: np.ndarray, theta: np.ndarray, path: Path) -> None:
    silent = np.max(np.abs(hrirs), axis=-1) <= SILENT_PEAK
    if np.any(silent):
        i, ear = np.argwhere(silent)[0]
        raise HrirFileError(
            f"{path}: the {('left', 'right')[ear]} ear's response at azimuth "
            f"{np.mod(np.rad2deg(-theta[i]), 360) + 0.0:g} deg (SOFA) is all zero"
        )


def _horizontal_ring(contents: _Contents, path: Path, fs: float | None) -> HrirSet:
    """The checked elevation-0 ring, sorted by θ, resampled to ``fs``."""
    positions = contents.positions
    ring = np.abs(positions[:, 1]) < ELEVATION_TOLERANCE_DEG
    if np.count_nonzero(ring) < 4:
        raise HrirFileError(f"{path}: fewer than 4 directions at elevation 0")
    theta = sofa_azimuth_to_theta(positions[ring, 0])
    theta, first = np.unique(np.round(theta, 9), return_index=True)
    if len(theta) < 4:
        raise HrirFileError(f"{path}: fewer than 4 distinct azimuths at elevation 0")
    gaps = np.diff(np.concatenate([theta, [theta[0] + 2 * np.pi]]))
    if np.rad2deg(gaps.max()) > MAX_RING_GAP_DEG:
        raise HrirFileError(
            f"{path}: the elevation-0 ring has a gap of {np.rad2deg(gaps.max()):.0f} deg "
            f"(at most {MAX_RING_GAP_DEG:.0f} deg)"
        )
    distance = float(np.median(positions[ring, 2]))
    if not distance > 0:
        raise HrirFileError(f"{path}: the measurement distance must be positive")
    hrirs = contents.ir[ring][first]
    _check_no_silent_response(hrirs, theta, path)
    hrir_set = HrirSet(
        fs=contents.fs,
        azimuths=theta,
        hrirs=np.ascontiguousarray(hrirs),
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
    """Load the horizontal-plane HRIRs of a SOFA ``SimpleFreeFieldHRIR`` (or ``…HRTF``) file.

    Parameters
    ----------
    path : str or Path
        The SOFA file.
    fs : float, Hz, optional
        Resample to this rate when the file's differs.

    Returns
    -------
    HrirSet
        The elevation-0 ring, sorted by θ; left ear first (decided from the data, see the
        module docstring); ``Data.Delay`` applied.

    Raises
    ------
    HrirFileError
        One line naming the file and what is wrong with it.
    """
    path = Path(path)
    return _horizontal_ring(_read_checked(path), path, fs)


def load_hrir_rings(path: str | Path, fs: float | None = None) -> HrirRings:
    """Load every ring of constant elevation of a SOFA HRIR file.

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
    contents = _read_checked(path)
    horizontal = _horizontal_ring(contents, path, fs)
    positions = contents.positions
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
            fs=contents.fs,
            azimuths=np.atleast_1d(theta),
            hrirs=np.ascontiguousarray(contents.ir[ring][first]),
            distance_m=horizontal.distance_m,
            name=f"{path} (elevation {elevation:g} deg)",
        )
        rings.append(resample_hrir_set(ring_set, horizontal.fs))
        angles.append(np.deg2rad(elevation))
    return HrirRings(np.array(angles), tuple(rings))
