"""A head turning in a room: no clicks against the static room rendering; chunks agree."""

import numpy as np
import pytest
import scipy.signal as ssig

from binsim_loop.audio.render import PoseTrack, Renderer
from binsim_loop.audio.room import render_room, room_model
from binsim_loop.audio.sofa_io import load_hrir_rings
from binsim_loop.scenario import load_scenario, shipped_scenario

FS = 44100
C = 343.0
#: The issue's click criterion (as in free field, test_render_motion.py): the share of energy
#: above 4 kHz of a 90 deg/s turn at most 3 dB above that of the static rendering.
CLICK_TOL_DB = 3.0

#: The shipped office (5 x 4 x 3 m, RT60 0.4 s, order 3).
OFFICE = load_scenario(shipped_scenario("room_office.toml")).room.shoebox()


@pytest.fixture(scope="module")
def office(kemar, kemar_sofa):
    rings = load_hrir_rings(kemar_sofa)
    return room_model(OFFICE, np.array([1.5, 1.5]), kemar, C, np.random.default_rng(3), rings)


def kaiser_bandpass_noise(n, rng, low=500.0, high=1500.0, numtaps=4001):
    """Noise through a long Kaiser-window FIR band-pass: nothing above 3 kHz to speak of."""
    taps = ssig.firwin(numtaps, [low, high], pass_zero=False, fs=FS, window=("kaiser", 12.0))
    return ssig.fftconvolve(rng.standard_normal(n + numtaps), taps)[numtaps : numtaps + n]


def hf_share(ears, cutoff_hz=4000.0):
    f, psd = ssig.welch(ears, FS, nperseg=4096, axis=-1)
    psd = psd.sum(axis=0)
    return psd[f >= cutoff_hz].sum() / psd.sum()


def test_fast_turn_in_a_room_does_not_click(kemar, office):
    rng = np.random.default_rng(11)
    duration = 4.0
    x = kaiser_bandpass_noise(int(duration * FS), rng)
    renderer = Renderer(kemar)
    static = render_room(renderer, x, office, PoseTrack.static([0, 0, 0]))
    turn = PoseTrack(
        np.array([0.0, duration]), np.array([[0, 0, 0], [0, 0, np.deg2rad(90 * duration)]])
    )
    moving = render_room(renderer, x, office, turn)
    core = slice(FS // 2, -FS // 4)
    excess_db = 10 * np.log10(hf_share(moving[:, core]) / hf_share(static[:, core]))
    assert excess_db <= CLICK_TOL_DB


def test_chunks_give_the_whole_rendering(kemar, office):
    """A closed loop renders [start, stop) pieces: together they are the whole, tail included."""
    rng = np.random.default_rng(12)
    n = FS
    x = rng.standard_normal(n)
    track = PoseTrack(np.array([0.0, 1.0]), np.array([[0, 0, 0], [0.1, 0.2, 0.5]]))
    renderer = Renderer(kemar)
    whole = render_room(renderer, x, office, track)
    cuts = [0, 1000, 1001, 20000, 33333, n]
    pieces = [
        render_room(renderer, x, office, track, a, b)
        for a, b in zip(cuts[:-1], cuts[1:], strict=True)
    ]
    # the image sources' passes and the tail's overlap-save are on absolute grids: bit for bit
    np.testing.assert_array_equal(np.concatenate(pieces, axis=1), whole)
