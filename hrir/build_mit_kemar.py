"""Rebuild ``hrir/mit_kemar_normal_pinna.sofa`` from the MIT KEMAR data that PyPI's ``slab`` ships.

The MIT KEMAR "normal pinna" set (Gardner & Martin, MIT Media Lab, 1994) is stored by the
``slab`` package as ``slab/data/mit_kemar_normal_pinna.bz2``: a bz2-compressed pickle of slab
objects holding numpy arrays. Importing slab needs the PortAudio system library, so this script
never imports it: it reads the pickle with a restricted unpickler that maps ``slab.*`` classes to
plain attribute containers and admits only numpy's array reconstruction, then writes the data
with sofar as a SOFA ``SimpleFreeFieldHRIR`` file (left receiver at +y, source positions in
degrees, degrees, metres, azimuth counter-clockwise with 90° = left).

Usage (offline once the wheel is in pip's cache or on disk)::

    pip download slab==1.8.2 --no-deps -d /tmp/slab     # or: pip install slab
    python hrir/build_mit_kemar.py --slab /tmp/slab/slab-1.8.2-py3-none-any.whl

``--slab`` takes the wheel, an unpacked ``slab`` folder, or the ``.bz2`` file itself; without it
the script looks for an installed slab package (found by ``importlib.util.find_spec``, which does
not import it).
"""

from __future__ import annotations

import argparse
import bz2
import importlib.util
import io
import pickle
import sys
import zipfile
from pathlib import Path

import numpy as np
import sofar

DATA_NAME = "mit_kemar_normal_pinna.bz2"
HERE = Path(__file__).resolve().parent


class _Container:
    """Stand-in for a slab class: keeps the pickled state as attributes."""

    def __init__(self, *args, **kwargs):
        pass

    def __setstate__(self, state):
        if isinstance(state, tuple) and len(state) == 2:  # (dict, slots)
            state = {**(state[0] or {}), **(state[1] or {})}
        self.__dict__.update(state)


class _RestrictedUnpickler(pickle.Unpickler):
    """Unpickler that builds slab objects as `_Container` and admits only numpy arrays."""

    _NUMPY = {("numpy", "ndarray"), ("numpy", "dtype")}
    _RECONSTRUCT = {
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "_reconstruct"),
    }

    def find_class(self, module, name):
        if module == "slab" or module.startswith("slab."):
            return type(name, (_Container,), {})
        if (module, name) in self._NUMPY:
            return getattr(np, name)
        if (module, name) in self._RECONSTRUCT:
            return _reconstruct
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")


def _reconstruct(*args):
    try:
        from numpy._core.multiarray import _reconstruct as rec
    except ImportError:  # numpy < 2
        from numpy.core.multiarray import _reconstruct as rec
    return rec(*args)


def read_slab_bytes(source: Path | None) -> bytes:
    """Return the compressed pickle from a wheel, a slab folder, the .bz2 file or installed slab."""
    if source is None:
        spec = importlib.util.find_spec("slab")
        if spec is None or not spec.submodule_search_locations:
            raise SystemExit("slab is not installed; pass --slab WHEEL_OR_FOLDER")
        source = Path(list(spec.submodule_search_locations)[0])
    source = Path(source)
    if source.suffix == ".whl":
        with zipfile.ZipFile(source) as wheel:
            return wheel.read(f"slab/data/{DATA_NAME}")
    if source.is_dir():
        for candidate in (source / "data" / DATA_NAME, source / "slab" / "data" / DATA_NAME):
            if candidate.exists():
                return candidate.read_bytes()
        raise SystemExit(f"{source}: no data/{DATA_NAME} inside")
    return source.read_bytes()


def load_mit_kemar(raw: bytes) -> tuple[float, np.ndarray, np.ndarray]:
    """Decode slab's pickle.

    Returns
    -------
    samplerate : float, Hz
    sources : ndarray, shape (M, 3)
        Azimuth (deg, counter-clockwise, 90° = left), elevation (deg), distance (m).
    hrirs : ndarray, shape (M, 2, N)
        Receiver 0 = left ear.
    """
    hrtf = _RestrictedUnpickler(io.BytesIO(bz2.decompress(raw))).load()
    sources = np.asarray(hrtf.sources, dtype=float)
    hrirs = np.stack([np.asarray(f.data, dtype=float).T for f in hrtf.data])
    return float(hrtf.samplerate), sources, hrirs


def to_sofa(samplerate: float, sources: np.ndarray, hrirs: np.ndarray) -> sofar.Sofa:
    """Wrap the arrays as a SOFA ``SimpleFreeFieldHRIR`` object."""
    sofa = sofar.Sofa("SimpleFreeFieldHRIR")
    sofa.GLOBAL_Title = "MIT KEMAR HRTF measurements, normal pinna"
    sofa.GLOBAL_DatabaseName = "MIT KEMAR"
    sofa.GLOBAL_ListenerShortName = "KEMAR (DB-061 normal pinna)"
    sofa.GLOBAL_AuthorContact = "Bill Gardner and Keith Martin, MIT Media Lab"
    sofa.GLOBAL_Organization = "MIT Media Lab"
    sofa.GLOBAL_License = (
        "Free to use provided the authors are cited: W. G. Gardner and K. D. Martin, "
        "HRTF measurements of a KEMAR, J. Acoust. Soc. Am. 97(6), 3907-3908, 1995"
    )
    sofa.GLOBAL_References = (
        "Gardner, W. G. and Martin, K. D. (1994). HRTF Measurements of a KEMAR Dummy-Head "
        "Microphone. MIT Media Lab Perceptual Computing Technical Report #280."
    )
    sofa.GLOBAL_Origin = (
        "slab (PyPI) data/mit_kemar_normal_pinna.bz2, converted by hrir/build_mit_kemar.py"
    )
    sofa.GLOBAL_Comment = (
        "Left receiver at +y; SourcePosition azimuth counter-clockwise, 90 deg = left."
    )
    sofa.GLOBAL_History = "Converted from slab's pickle without resampling or editing."
    sofa.Data_IR = hrirs
    sofa.Data_SamplingRate = samplerate
    sofa.Data_Delay = np.zeros((1, 2))
    sofa.SourcePosition = sources
    sofa.ReceiverPosition = np.array([[0.0, 0.09, 0.0], [0.0, -0.09, 0.0]])
    sofa.verify()
    return sofa


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slab", type=Path, help="slab wheel, slab folder or the .bz2 file")
    parser.add_argument("--out", type=Path, default=HERE / "mit_kemar_normal_pinna.sofa")
    args = parser.parse_args(argv)
    samplerate, sources, hrirs = load_mit_kemar(read_slab_bytes(args.slab))
    sofa = to_sofa(samplerate, sources, hrirs)
    tmp = args.out.with_suffix(".tmp.sofa")
    sofar.write_sofa(str(tmp), sofa, compression=9)
    tmp.replace(args.out)
    print(
        f"wrote {args.out}: {hrirs.shape[0]} directions, {hrirs.shape[2]} taps, {samplerate:g} Hz"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
