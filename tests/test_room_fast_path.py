"""The shared-FFT path for many static sources against the exact path and a direct convolution.

`Renderer.render_many_sources` delays a shared transformed segment by a phase ramp instead of
delaying each source's signal sample by sample (see `binsim_loop.audio.render`).
"""

import numpy as np
import scipy.signal as ssig

from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource

FS = 44100
C = 343.0
#: Static head: the exact path's 16-tap windowed-sinc fractional delay is not ideal near
#: Nyquist, the phase ramp is: broadband noise differs by 0.8 % (measured).
STATIC_REL_TOL = 0.015
#: Turning in place (constant delays): the HRTF of each block is taken where its segment plays,
#: up to the rounding of delays to 1/64 sample: 1.6 % measured.
TURN_REL_TOL = 0.03
#: Walking: the delay is constant within a block instead of per sample (approximate Doppler):
#: 5.5 % measured, correlation 0.998.
WALK_REL_TOL = 0.08
WALK_CORRELATION = 0.995
#: Integer delays at a measured azimuth: only complex64 arithmetic separates the two.
DIRECT_REL_TOL = 1e-4


def sources(rings):
    fir = np.array([0.5, 0.3, 0.2])
    return [
        VirtualSource(np.array([1.5, 1.5])),
        VirtualSource(np.array([-3.0, 2.0]), gain=0.8, height=2.0, hrirs=rings.nearest(0.6)),
        VirtualSource(np.array([4.0, -6.0]), gain=0.5, fir=fir, height=-1.0),
        VirtualSource(np.array([0.3, -0.8]), gain=0.7),
    ]


def relative_error(a, b):
    core = slice(2000, -2000)
    return np.linalg.norm(a[:, core] - b[:, core]) / np.linalg.norm(a[:, core])


def test_shared_fft_path_matches_the_exact_path(kemar, kemar_sofa):
    from binsim_loop.audio.sofa_io import load_hrir_rings

    srcs = sources(load_hrir_rings(kemar_sofa))
    x = np.random.default_rng(0).standard_normal(2 * FS)
    renderer = Renderer(kemar)
    tracks = {
        "static": (PoseTrack.static([0, 0, 0]), STATIC_REL_TOL),
        "turn": (
            PoseTrack(np.array([0, 2.0]), np.array([[0, 0, 0], [0, 0, np.deg2rad(180)]])),
            TURN_REL_TOL,
        ),
        "walk": (
            PoseTrack(np.array([0, 2.0]), np.array([[0, 0, 0], [0.4, 0.7, 1.0]])),
            WALK_REL_TOL,
        ),
    }
    for name, (track, tol) in tracks.items():
        exact = renderer.render(x, srcs, track)
        fast = renderer.render_many_sources(x, srcs, track)
        assert relative_error(exact, fast) <= tol, name
        for ear in range(2):
            assert np.corrcoef(exact[ear], fast[ear])[0, 1] >= WALK_CORRELATION, name


def test_shared_fft_path_is_a_convolution_for_integer_delays(kemar):
    """At a measured azimuth and a whole-sample delay: x delayed, times r₀/r, through the HRIR."""
    i = int(np.argmin(np.abs(kemar.azimuths - np.deg2rad(-45))))
    theta = kemar.azimuths[i]
    delay = 100
    r = kemar.distance_m + delay * C / FS
    position = r * np.array([-np.sin(theta), np.cos(theta)])
    x = np.random.default_rng(1).standard_normal(FS // 2)
    fast = Renderer(kemar).render_many_sources(
        x, [VirtualSource(position)], PoseTrack.static([0, 0, 0])
    )
    reference = np.zeros_like(fast)
    for ear in range(2):
        y = ssig.fftconvolve(x, kemar.hrirs[i, ear])[: len(x) - delay]
        reference[ear, delay:] = kemar.distance_m / r * y
    assert relative_error(reference, fast) <= DIRECT_REL_TOL


def test_shared_fft_path_renders_exactly_in_chunks(kemar):
    x = np.random.default_rng(2).standard_normal(FS)
    srcs = [VirtualSource(np.array([1.0, 2.0])), VirtualSource(np.array([-5.0, -3.0]), gain=0.5)]
    track = PoseTrack(np.array([0, 1.0]), np.array([[0, 0, 0], [0.3, 0.3, 1.5]]))
    renderer = Renderer(kemar)
    whole = renderer.render_many_sources(x, srcs, track)
    cuts = [0, 777, 778, 30000, FS]
    pieces = [
        renderer.render_many_sources(x, srcs, track, a, b)
        for a, b in zip(cuts[:-1], cuts[1:], strict=True)
    ]
    np.testing.assert_array_equal(np.concatenate(pieces, axis=1), whole)
