"""A still head: the renderer must reproduce plain convolution with the measured HRIRs."""

import numpy as np
import pytest
import scipy.signal as ssig
import sofar

from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource
from binsim_loop.audio.sofa_io import load_hrir_set

#: float32 spectra in the block convolution give ~1.5e-7; the issue asks for 1e-6.
REL_RMS_TOL = 1e-6


def source_at(theta, r):
    """World position of a source at azimuth theta (paper convention) and range r."""
    return np.array([-r * np.sin(theta), r * np.cos(theta)])


def rel_rms(a, b):
    return np.sqrt(np.mean((a - b) ** 2) / np.mean(b**2))


@pytest.mark.parametrize("index", [0, 9, 18, 30, 36, 53, 71])
def test_static_head_equals_fftconvolve(kemar, index):
    rng = np.random.default_rng(index)
    x = rng.standard_normal(20000)
    theta = kemar.azimuths[index]
    ears = Renderer(kemar).render(
        x, [VirtualSource(source_at(theta, kemar.distance_m))], PoseTrack.static([0, 0, 0])
    )
    reference = np.stack([ssig.fftconvolve(x, kemar.hrirs[index, e])[: len(x)] for e in (0, 1)])
    assert rel_rms(ears, reference) <= REL_RMS_TOL


def test_turned_and_moved_head_is_the_same_relative_geometry(kemar):
    """Head at (1, 2) turned 40 deg right, source 1.4 m at 25 deg to its right."""
    x = np.random.default_rng(3).standard_normal(8000)
    pose = np.array([1.0, 2.0, np.deg2rad(40)])
    theta = np.deg2rad(25)
    heading = pose[2] + theta  # world direction of the source, measured like a heading
    world = pose[:2] + kemar.distance_m * np.array([-np.sin(heading), np.cos(heading)])
    ears = Renderer(kemar).render(x, [VirtualSource(world)], PoseTrack.static(pose))
    index = int(np.argmin(np.abs(kemar.azimuths - theta)))
    reference = np.stack([ssig.fftconvolve(x, kemar.hrirs[index, e])[: len(x)] for e in (0, 1)])
    assert rel_rms(ears, reference) <= REL_RMS_TOL


def test_sofa_at_48k_renders_at_44k1(synthetic_sofa):
    """A 48 kHz file is resampled to the scenario's 44.1 kHz; compare with resample_poly."""
    raw = sofar.read_sofa(str(synthetic_sofa), verbose=False)
    hrir_set = load_hrir_set(synthetic_sofa, fs=44100)
    assert hrir_set.fs == 44100
    sofa_az = np.asarray(raw.SourcePosition)[:, 0]
    elevation = np.asarray(raw.SourcePosition)[:, 1]
    row = int(np.flatnonzero((sofa_az == 60) & (elevation == 0))[0])  # 60 deg left
    expected = ssig.resample_poly(np.asarray(raw.Data_IR)[row], 147, 160, axis=-1)
    x = np.random.default_rng(0).standard_normal(10000)
    ears = Renderer(hrir_set).render(
        x,
        [VirtualSource(source_at(np.deg2rad(-60), hrir_set.distance_m))],
        PoseTrack.static([0, 0, 0]),
    )
    reference = np.stack([ssig.fftconvolve(x, expected[e])[: len(x)] for e in (0, 1)])
    assert rel_rms(ears, reference) <= REL_RMS_TOL


def test_rendering_in_chunks_equals_rendering_at_once(kemar):
    """The block grid is absolute: chunks [0, a) + [a, n) give the same samples as [0, n)."""
    rng = np.random.default_rng(5)
    x = rng.standard_normal(30000)
    track = PoseTrack(np.array([0.0, 0.7]), np.array([[0, 0, 0], [0.2, 0.1, 1.0]]))
    sources = [VirtualSource(np.array([1.0, 1.5]))]
    renderer = Renderer(kemar)
    whole = renderer.render(x, sources, track)
    parts = [
        renderer.render(x, sources, track, a, b)
        for a, b in [(0, 7001), (7001, 19000), (19000, 30000)]
    ]
    # same blocks in the same passes (an absolute grid), same filters: the same samples
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
