"""SOFA loading: the horizontal ring, ear order, resampling, and one-line errors."""

from pathlib import Path

import numpy as np
import pytest
import sofar
from conftest import SYNTH_DISTANCE_M, SYNTH_STEP_DEG, write_synthetic_sofa

from binsim_loop.audio.hrir import interpolate_hrir, nearest_hrir, onset_delays
from binsim_loop.audio.sofa_io import load_hrir_set
from binsim_loop.errors import HrirFileError


def test_kemar_ring(kemar):
    assert kemar.hrirs.shape == (72, 2, 512)
    assert kemar.fs == 44100 and kemar.distance_m == pytest.approx(1.4)
    np.testing.assert_allclose(np.diff(np.rad2deg(kemar.azimuths)), 5.0, atol=1e-6)
    # theta = +90 deg is the right: the right ear leads and is louder
    right = nearest_hrir(kemar, np.pi / 2)
    assert np.max(np.abs(right[1])) > 2 * np.max(np.abs(right[0]))
    onset = onset_delays(right)
    assert onset[1] < onset[0]


def test_synthetic_ring_ignores_other_elevations(synthetic):
    assert synthetic.hrirs.shape == (360 // SYNTH_STEP_DEG, 2, 256)
    assert synthetic.distance_m == SYNTH_DISTANCE_M


def test_receiver_order_is_read_from_the_file(tmp_path, synthetic):
    swapped = load_hrir_set(write_synthetic_sofa(tmp_path / "swapped.sofa", swap_receivers=True))
    np.testing.assert_array_equal(swapped.hrirs, synthetic.hrirs)


def test_interpolation_is_exact_on_the_grid_and_continuous_between(kemar):
    for i in (3, 17, 40):
        pair = interpolate_hrir(kemar, kemar.azimuths[i])
        np.testing.assert_allclose(pair[:, : kemar.n_taps], kemar.hrirs[i], atol=1e-12)
    # between two measured directions the onsets move monotonically (no 5-degree steps)
    thetas = np.deg2rad(np.linspace(30, 35, 11))
    onsets = np.array([onset_delays(interpolate_hrir(kemar, t)) for t in thetas])
    itd = onsets[:, 0] - onsets[:, 1]
    assert np.all(np.diff(itd) >= -1 / 8) and itd[-1] > itd[0]
    assert len(np.unique(np.round(itd, 3))) > 3


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p, "no such SOFA file"),
        (lambda p: (p.write_text("not a sofa file"), p)[1], "not a readable SOFA file"),
    ],
)
def test_unreadable_files(tmp_path, make, message):
    path = make(tmp_path / "bad.sofa")
    with pytest.raises(HrirFileError, match=message):
        load_hrir_set(path)


def test_a_sofa_file_under_another_name_is_read(tmp_path, kemar_sofa, kemar):
    """sofar read only ``*.sofa`` (it swapped the suffix and reported a missing file); the
    reader opens the file by its own name."""
    renamed = tmp_path / "kemar.h5"
    renamed.write_bytes(Path(kemar_sofa).read_bytes())
    np.testing.assert_array_equal(load_hrir_set(renamed).hrirs, kemar.hrirs)


def test_wrong_convention(tmp_path):
    sofa = sofar.Sofa("GeneralFIR")
    sofa.Data_IR = np.ones((1, 2, 8))
    sofa.Data_Delay = np.zeros((1, 2))
    path = tmp_path / "general.sofa"
    sofar.write_sofa(str(path), sofa)
    with pytest.raises(HrirFileError, match="SimpleFreeFieldHRIR"):
        load_hrir_set(path)


def test_no_horizontal_ring(tmp_path):
    sofa = sofar.Sofa("SimpleFreeFieldHRIR")
    sofa.Data_IR = np.ones((3, 2, 8))
    sofa.SourcePosition = np.array([[0, 40, 1], [90, 40, 1], [180, 40, 1]])
    path = tmp_path / "elevated.sofa"
    sofar.write_sofa(str(path), sofa)
    with pytest.raises(HrirFileError, match="elevation 0"):
        load_hrir_set(path)


def test_rate_that_cannot_be_resampled(synthetic_sofa):
    with pytest.raises(HrirFileError, match="cannot resample"):
        load_hrir_set(synthetic_sofa, fs=44100.123)


def test_a_fill_value_that_is_a_sample_does_not_mask_it(tmp_path, synthetic):
    """Some writers declare ``_FillValue = 0``: the zeros of the responses are samples."""
    import netCDF4
    from conftest import SOFA_1_0_ATTRIBUTES, SYNTH_FS, synthetic_hrirs

    azimuth, ir = synthetic_hrirs()
    path = tmp_path / "fill0.sofa"
    with netCDF4.Dataset(str(path), "w") as dataset:
        for key, value in SOFA_1_0_ATTRIBUTES.items():
            dataset.setncattr(key, value)
        for dim, size in {"M": len(azimuth), "R": 2, "N": ir.shape[-1], "C": 3, "I": 1}.items():
            dataset.createDimension(dim, size)
        dataset.createVariable("Data.IR", "f8", ("M", "R", "N"), fill_value=0.0)[:] = ir
        dataset.createVariable("Data.SamplingRate", "f8", ("I",))[:] = [SYNTH_FS]
        positions = np.column_stack([azimuth, np.zeros_like(azimuth), np.full_like(azimuth, 1.0)])
        dataset.createVariable("SourcePosition", "f8", ("M", "C"))[:] = positions
    np.testing.assert_array_equal(load_hrir_set(path).hrirs, synthetic.hrirs)
