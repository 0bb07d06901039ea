"""Malformed SOFA files: exit 0, or exit 2 with one line naming the file; never a traceback.

Each case mutates a small valid file (the synthetic spherical head of conftest.py) and runs
``binsim-loop cues WAV --hrir CASE.sofa``. A case that fails must fail with a `UserError`
(which the command line turns into exit 2 and one line); any other exception fails the test.
The message is checked to name the file and, where the case has one, its reason.
"""

from __future__ import annotations

import numpy as np
import pytest
import soundfile
from conftest import SOFA_1_0_ATTRIBUTES, sofa_variables, synthetic_hrirs, write_raw_sofa

from binsim_loop.cli import main

FS = 48000.0


def base():
    azimuth, ir = synthetic_hrirs()
    return sofa_variables(azimuth, ir, fs=FS, distance_m=1.0)


def mutate(change):
    def build():
        variables = base()
        change(variables)
        return variables, dict(SOFA_1_0_ATTRIBUTES)

    return build


def set_var(name, dims, value, attrs=None):
    def change(v):
        v[name] = (dims, value) if attrs is None else (dims, value, attrs)

    return mutate(change)


def scale_ir(f):
    def change(v):
        dims, ir = v["Data.IR"][:2]
        v["Data.IR"] = (dims, f(np.array(ir)))

    return mutate(change)


def attributes(**changes):
    def build():
        attrs = {**SOFA_1_0_ATTRIBUTES, **changes}
        return base(), {k: v for k, v in attrs.items() if v is not None}

    return build


def drop(name):
    return mutate(lambda v: v.pop(name))


def ring(step_deg, n_taps=256):
    def build():
        azimuth = np.arange(0, 360, step_deg, dtype=float)[:360]
        _, ir = synthetic_hrirs(step_deg=step_deg)
        return sofa_variables(azimuth, ir[:, :, :n_taps], fs=FS, distance_m=1.0), dict(
            SOFA_1_0_ATTRIBUTES
        )

    return build


def first_response_zero(ir):
    ir[0, 1] = 0
    return ir


def identical_everywhere(ir):  # a "Pulse.sofa": the same impulse at every direction and ear
    out = np.zeros_like(ir)
    out[..., 10] = 1.0
    return out


def long_responses():
    azimuth, ir = synthetic_hrirs(step_deg=30)
    long = np.zeros(ir.shape[:2] + (int(0.3 * FS),))
    long[..., :256] = ir
    return sofa_variables(azimuth, long, fs=FS, distance_m=1.0), dict(SOFA_1_0_ATTRIBUTES)


#: name → (build() -> (variables, attributes) or raw bytes, expected message or None for exit 0)
CASES = {
    "text file": (b"this is not a SOFA file\n", "not a readable SOFA file"),
    "empty file": (b"", "not a readable SOFA file"),
    "random bytes": (np.random.default_rng(0).bytes(4096), "not a readable SOFA file"),
    "HDF5 signature then junk": (b"\x89HDF\r\n\x1a\n" + b"\0" * 600, "not a readable SOFA file"),
    "no convention attribute": (attributes(SOFAConventions=None), "convention ''"),
    "wrong convention": (attributes(SOFAConventions="GeneralFIR"), "convention 'GeneralFIR'"),
    "HRTF convention without spectra": (
        attributes(SOFAConventions="SimpleFreeFieldHRTF"),
        "the variable N is missing",
    ),
    "missing Data.IR": (drop("Data.IR"), "Data.IR is missing"),
    "missing Data.SamplingRate": (drop("Data.SamplingRate"), "Data.SamplingRate is missing"),
    "missing SourcePosition": (drop("SourcePosition"), "SourcePosition is missing"),
    "missing ReceiverPosition": (drop("ReceiverPosition"), None),
    "Data.IR 2-D": (set_var("Data.IR", ("M", "N2"), np.ones((36, 256))), "Data.IR has shape"),
    "Data.IR 3 receivers": (
        set_var("Data.IR", ("M", "R3", "N"), np.ones((36, 3, 256))),
        "3 receiver(s), expected 2",
    ),
    "Data.IR no samples": (
        set_var("Data.IR", ("M", "R", "N0"), np.ones((36, 2, 0))),
        "no responses",
    ),
    "SourcePosition (M, 2)": (
        set_var("SourcePosition", ("M", "C2"), np.zeros((36, 2))),
        "SourcePosition has shape",
    ),
    "SourcePosition too few rows": (
        set_var("SourcePosition", ("M5", "C"), np.zeros((5, 3))),
        "SourcePosition has shape",
    ),
    "one SourcePosition for all": (
        set_var("SourcePosition", ("I", "C"), [[0, 0, 1.0]]),
        "one direction for 36",
    ),
    "SourcePosition odd type": (
        set_var("SourcePosition", ("M", "C"), base()["SourcePosition"][1], {"Type": "polar"}),
        "neither spherical nor cartesian",
    ),
    "SourcePosition cartesian": (
        set_var(
            "SourcePosition",
            ("M", "C"),
            np.column_stack(
                [
                    np.cos(np.deg2rad(np.arange(0, 360, 10))),
                    np.sin(np.deg2rad(np.arange(0, 360, 10))),
                    np.zeros(36),
                ]
            ),
            {"Type": "cartesian", "Units": "metre"},
        ),
        None,
    ),
    "NaN in Data.IR": (scale_ir(lambda ir: np.where(ir == ir.max(), np.nan, ir)), "NaN"),
    "inf in Data.IR": (
        scale_ir(lambda ir: np.where(ir == ir.max(), np.inf, ir)),
        "NaN, infinite or missing",
    ),
    "unwritten Data.IR (fill values)": (
        scale_ir(lambda ir: np.full_like(ir, 9.969209968386869e36)),
        "missing values",
    ),
    "NaN in SourcePosition": (
        set_var("SourcePosition", ("M", "C"), np.full((36, 3), np.nan)),
        "SourcePosition holds NaN",
    ),
    "all-zero responses": (scale_ir(np.zeros_like), "every response is zero"),
    "one zero response in the ring": (scale_ir(first_response_zero), "is all zero"),
    "1e-300 responses": (scale_ir(lambda ir: ir * 1e-300), "every response is zero"),
    "same response everywhere (Pulse.sofa)": (
        scale_ir(identical_everywhere),
        "no direction cues in the source band 500-1500 Hz",
    ),
    "a 1-direction ring": (ring(360), "fewer than 4"),
    "a 3-direction ring": (ring(120), "fewer than 4"),
    "a ring with a 45 deg gap": (ring(45), "gap of 45 deg"),
    "absurdly long responses": (long_responses, "longer than the 0.25 s"),
    "rate 1 Hz": (set_var("Data.SamplingRate", ("I",), [1.0]), "sample rate 1 Hz"),
    "rate 0 Hz": (set_var("Data.SamplingRate", ("I",), [0.0]), "sample rate 0 Hz"),
    "rate negative": (set_var("Data.SamplingRate", ("I",), [-48000.0]), "implausible"),
    "rate NaN": (set_var("Data.SamplingRate", ("I",), [np.nan]), "Data.SamplingRate holds NaN"),
    "rate 1e12 Hz": (set_var("Data.SamplingRate", ("I",), [1e12]), "implausible"),
    "two rates": (set_var("Data.SamplingRate", ("M",), np.linspace(44100, 48000, 36)), "one rate"),
    "rate that cannot be resampled": (
        set_var("Data.SamplingRate", ("I",), [44100.123]),
        "cannot resample",
    ),
    "Data.Delay (3, 2)": (
        set_var("Data.Delay", ("M3", "R"), np.zeros((3, 2))),
        "Data.Delay has shape",
    ),
    "Data.Delay negative": (set_var("Data.Delay", ("I", "R"), [[-3.0, 0.0]]), "negative delays"),
    "Data.Delay NaN": (set_var("Data.Delay", ("I", "R"), [[np.nan, 0.0]]), "Data.Delay holds NaN"),
    "Data.Delay 1e9 samples": (set_var("Data.Delay", ("I", "R"), [[1e9, 0.0]]), "longer than"),
    "Data.Delay M x R": (set_var("Data.Delay", ("M", "R"), np.full((36, 2), 3.0)), None),
    "zero distance": (
        set_var(
            "SourcePosition",
            ("M", "C"),
            np.column_stack([np.arange(0, 360, 10), np.zeros(36), np.zeros(36)]),
            {"Type": "spherical", "Units": "degree, degree, metre"},
        ),
        "distance must be positive",
    ),
    "ReceiverPosition garbage": (set_var("ReceiverPosition", ("R", "C4"), np.ones((2, 4))), None),
}


@pytest.fixture(scope="module")
def wav(tmp_path_factory):
    """0.3 s of band-passed noise, 48 kHz, two channels (the cues of it do not matter)."""
    path = tmp_path_factory.mktemp("wav") / "x.wav"
    rng = np.random.default_rng(0)
    soundfile.write(str(path), 0.1 * rng.standard_normal((int(0.3 * FS), 2)), int(FS))
    return path


@pytest.mark.parametrize("name", list(CASES))
def test_malformed_sofa_is_one_line_or_works(tmp_path, wav, name, capsys):
    build, expected = CASES[name]
    path = tmp_path / "case.sofa"
    if isinstance(build, bytes):
        path.write_bytes(build)
    else:
        variables, attrs = build()
        write_raw_sofa(path, variables, attrs)
    status = main(["cues", str(wav), "--hrir", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    if expected is None:
        assert status == 0, err
        return
    assert status == 2
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0] and expected in lines[0], lines[0]
    assert not (tmp_path / "out" / "cues.csv").exists()


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p.mkdir() or p, "a folder, not a SOFA file"),
        (lambda p: p.with_name("x\nnewline.sofa"), "control characters"),
        (lambda p: p.with_name("x" * 5000 + ".sofa"), "not a usable path"),
        (lambda p: (p.symlink_to(p), p)[1], "a link that leads nowhere"),
    ],
)
def test_odd_paths(tmp_path, wav, make, message, capsys):
    path = make(tmp_path / "odd.sofa")
    assert main(["cues", str(wav), "--hrir", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


def test_too_much_data_is_refused_before_reading(tmp_path, wav, capsys):
    """A compressed file whose Data.IR would need 640 MiB: refused from its shape alone."""
    import netCDF4

    path = tmp_path / "huge.sofa"
    variables = base()
    with netCDF4.Dataset(str(path), "w") as dataset:
        for key, value in SOFA_1_0_ATTRIBUTES.items():
            dataset.setncattr(key, value)
        for dim, size in {"M": 10000, "R": 2, "N": 4000, "C": 3, "I": 1}.items():
            dataset.createDimension(dim, size)
        dataset.createVariable("Data.IR", "f8", ("M", "R", "N"), zlib=True)  # never written
        rate = dataset.createVariable("Data.SamplingRate", "f8", ("I",))
        rate[:] = [FS]
        dataset.createVariable("SourcePosition", "f8", ("M", "C"))
        receivers = dataset.createVariable("ReceiverPosition", "f8", ("R", "C"))
        receivers[:] = variables["ReceiverPosition"][1]
    assert path.stat().st_size < 1e6
    assert main(["cues", str(wav), "--hrir", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "more than the 67108864 samples accepted" in capsys.readouterr().err
