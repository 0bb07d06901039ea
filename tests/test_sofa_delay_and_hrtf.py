"""``Data.Delay`` applied (I×R and M×R), and ``SimpleFreeFieldHRTF`` read as impulse responses.

The reference is the shipped KEMAR ring stored the usual way (the ITD inside the responses).
The same responses are stored again with their onsets moved into ``Data.Delay``; the ITDs of
the calibration (hence of the ITD-model fit) and of the renderer's output must agree.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.fft as sfft
from conftest import SOFA_1_0_ATTRIBUTES, kemar_ring_raw, sofa_variables, write_raw_sofa

from binsim_loop import cues
from binsim_loop.audio.hrir import delayed_responses, onset_delays
from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource
from binsim_loop.audio.signals import bandpass_noise
from binsim_loop.audio.sofa_io import load_hrir_set
from binsim_loop.errors import HrirFileError

#: The issue's bar: the same HRIRs with the ITD in Data.Delay or inside the responses, s.
DELAY_ITD_TOL_S = 20e-6
#: Responses rebuilt from whole-sample delays equal the stored ones where nothing was cut.
WHOLE_DELAY_ATOL = 1e-12
#: Spectra on the uniform grid 0 … fs/2 give back the responses (rfft/irfft rounding).
HRTF_ATOL = 1e-12
#: Still head, source at these θ (deg) for the rendered comparison.
RENDER_AZIMUTHS_DEG = (-90.0, -45.0, 0.0, 30.0, 45.0, 90.0, 135.0)


def advanced(ir, delays):
    """``ir`` advanced by ``delays`` samples (whole and fractional), the same length."""
    n = ir.shape[-1]
    n_fft = sfft.next_fast_len(2 * n)
    k = np.arange(n_fft // 2 + 1)
    ramp = np.exp(2j * np.pi * np.asarray(delays)[..., None] * k / n_fft)
    return sfft.irfft(sfft.rfft(ir, n_fft, axis=-1) * ramp, n_fft, axis=-1)[..., :n]


def stored_with_delays(tmp_path, name, fractional=False, per_receiver=False):
    """The KEMAR ring with (most of) each onset moved into Data.Delay."""
    azimuth, ir = kemar_ring_raw()
    whole = np.floor(onset_delays(ir)) - 4  # keep a few samples before the onset
    delays = whole + (0.37 if fractional else 0.0)
    if per_receiver:  # I×R: one delay per ear, the smallest over directions
        delays = delays.min(axis=0, keepdims=True)
    variables = sofa_variables(
        azimuth, advanced(ir, np.broadcast_to(delays, ir.shape[:2])), delay=delays
    )
    return write_raw_sofa(tmp_path / name, variables, SOFA_1_0_ATTRIBUTES), delays


@pytest.fixture(scope="module")
def reference_model(kemar):
    return cues.calibrate(kemar, sharpness_snr_db=None)


def render_itds(hrir_set):
    """GCC-PHAT ITD of 0.3 s still-head renders at `RENDER_AZIMUTHS_DEG` (seeded), s."""
    model = cues.calibrate(hrir_set, sharpness_snr_db=None)
    renderer = Renderer(hrir_set)
    signal = bandpass_noise(int(0.3 * hrir_set.fs), hrir_set.fs, np.random.default_rng(4))
    r = hrir_set.distance_m
    out = []
    for theta in np.deg2rad(RENDER_AZIMUTHS_DEG):
        source = VirtualSource(np.array([-r * np.sin(theta), r * np.cos(theta)]))
        ears = renderer.render(signal, [source], PoseTrack.static(np.zeros(3)))
        out.append(cues.window_itd(ears, model))
    return np.array(out)


@pytest.mark.parametrize(
    ("name", "fractional", "per_receiver"),
    [
        ("delay_MxR.sofa", False, False),
        ("delay_MxR_fractional.sofa", True, False),
        ("delay_IxR.sofa", False, True),
    ],
)
def test_itd_in_data_delay_equals_itd_inside(
    tmp_path, kemar, reference_model, name, fractional, per_receiver
):
    path, delays = stored_with_delays(tmp_path, name, fractional, per_receiver)
    loaded = load_hrir_set(path)
    assert loaded.n_taps == kemar.n_taps + int(np.ceil(delays.max()))
    if not fractional:  # whole samples: the stored responses come back from each delay on
        azimuth, ir = kemar_ring_raw()
        shifts = np.broadcast_to(delays, ir.shape[:2]).astype(int)
        for i, theta in enumerate(loaded.azimuths):
            raw = int(np.argmin(np.abs((azimuth + np.rad2deg(theta) + 180) % 360 - 180)))
            for e in range(2):
                d = shifts[raw, e]
                np.testing.assert_allclose(
                    loaded.hrirs[i, e, d : ir.shape[-1]], ir[raw, e, d:], atol=WHOLE_DELAY_ATOL
                )
    model = cues.calibrate(loaded, sharpness_snr_db=None)
    assert np.max(np.abs(model.measured_itd_s - reference_model.measured_itd_s)) < DELAY_ITD_TOL_S
    assert abs(model.woodworth_radius_m - reference_model.woodworth_radius_m) < 0.002
    assert np.max(np.abs(render_itds(loaded) - render_itds(kemar))) < DELAY_ITD_TOL_S


def test_delayed_responses_against_a_direct_shift():
    rng = np.random.default_rng(0)
    ir = rng.standard_normal((3, 2, 16))
    delays = np.array([[0, 1], [2, 3], [5, 0]])
    out = delayed_responses(ir, delays)
    assert out.shape == (3, 2, 21)
    for i in range(3):
        for e in range(2):
            d = delays[i, e]
            np.testing.assert_array_equal(out[i, e, d : d + 16], ir[i, e])
            assert not np.any(out[i, e, :d]) and not np.any(out[i, e, d + 16 :])


def hrtf_variables(freqs, spectra, azimuth_deg):
    positions = np.column_stack(
        [azimuth_deg, np.zeros_like(azimuth_deg), np.full_like(azimuth_deg, 1.4)]
    )
    return {
        "N": (("N",), freqs, {"Units": "hertz"}),
        "SourcePosition": (
            ("M", "C"),
            positions,
            {"Type": "spherical", "Units": "degree, degree, metre"},
        ),
        "ReceiverPosition": (("R", "C"), [[0, 0.09, 0], [0, -0.09, 0]]),
        "Data.Real": (("M", "R", "N"), spectra.real),
        "Data.Imag": (("M", "R", "N"), spectra.imag),
    }


HRTF_ATTRIBUTES = {
    **SOFA_1_0_ATTRIBUTES,
    "SOFAConventions": "SimpleFreeFieldHRTF",
    "DataType": "TF",
}


def test_simple_free_field_hrtf_on_the_uniform_grid(tmp_path, kemar):
    azimuth, ir = kemar_ring_raw()
    freqs = np.fft.rfftfreq(512, 1 / 44100.0)
    path = write_raw_sofa(
        tmp_path / "hrtf.sofa",
        hrtf_variables(freqs, np.fft.rfft(ir, axis=-1), azimuth),
        HRTF_ATTRIBUTES,
    )
    loaded = load_hrir_set(path)
    assert loaded.fs == 44100.0
    np.testing.assert_allclose(loaded.hrirs, kemar.hrirs, atol=HRTF_ATOL)


@pytest.mark.parametrize(
    ("freqs", "message"),
    [
        (np.geomspace(20, 22050, 257), "not a uniform grid"),
        (np.linspace(86.1328125, 22050, 256), "start at 86.1328 Hz, not 0 Hz"),
    ],
)
def test_simple_free_field_hrtf_elsewhere_is_refused(tmp_path, freqs, message):
    azimuth, ir = kemar_ring_raw()
    spectra = np.fft.rfft(ir, axis=-1)[..., : len(freqs)]
    path = write_raw_sofa(
        tmp_path / "grid.sofa", hrtf_variables(freqs, spectra, azimuth), HRTF_ATTRIBUTES
    )
    with pytest.raises(HrirFileError, match=message):
        load_hrir_set(path)
