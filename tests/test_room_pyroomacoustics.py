"""A static head in a room against pyroomacoustics with the KEMAR SOFA file as directivity.

pyroomacoustics (the independent reference) builds the same shoebox, puts two microphones at
the centre of the head with the left and right HRIRs of the SOFA file as their directivities
(`MeasuredDirectivityFile`, nearest measured direction in 3D, turned to F_0's heading) and
computes the room impulse responses. Ours: an impulse through `render_room`.

Alignment: pyroomacoustics' response at sample k holds the path of length c·(k - 40)/fs (its
81-tap fractional delay is centred on tap 40); ours at sample n the path r₀ + c·n/fs.
"""

import warnings

import numpy as np
import pytest

from binsim_loop.audio.render import PoseTrack, Renderer
from binsim_loop.audio.room import image_sources, render_room, room_model, shoebox
from binsim_loop.audio.sofa_io import load_hrir_rings
from binsim_loop.scenario.schema import RoomConfig

C = 343.0
#: The issue's criterion for the first 20 ms after the direct sound, per ear. Measured: 0.987 to
#: 0.993 (ours interpolates the HRIRs in azimuth, pyroomacoustics takes the nearest of the 5°
#: grid); without the elevation rings (every image on the horizontal ring) it is 0.59-0.62.
EARLY_CORRELATION = 0.95
EARLY_S = 0.02
#: The tail's level against a high-order image-source model, 20 ms windows where that model is
#: still complete: measured within 1 dB (the tail is a statistical stand-in, one realisation).
TAIL_LEVEL_TOL_DB = 2.0
#: pyroomacoustics' fractional-delay filter is centred on this tap.
PRA_FRACTIONAL_DELAY = 40
PAD = 1000

ROOM_CFG = RoomConfig(
    dimensions_m=(5.0, 4.0, 3.0),
    origin_m=(2.0, 1.5),
    heading_deg=30.0,
    ear_height_m=1.2,
    source_height_m=1.2,
    rt60_s=0.4,
    materials=None,
    max_order=3,
    air_absorption=True,
    tail=True,
)
ROOM = ROOM_CFG.shoebox(C)
SOURCE = np.array([1.5, 1.5])


def sofar_reader(path, fs=None):
    """`MeasuredDirectivityFile` reader through sofar (pyroomacoustics' needs python-sofa)."""
    import sofar

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sofa = sofar.read_sofa(str(path), verify=False, verbose=False)
    positions = np.asarray(sofa.SourcePosition, dtype=float)
    directions = np.stack(
        [np.deg2rad(positions[:, 0]), np.deg2rad(90 - positions[:, 1]), positions[:, 2]]
    )
    receivers = np.asarray(sofa.ReceiverPosition, dtype=float).reshape(-1, 3).T
    assert receivers[1, 0] > receivers[1, 1]  # receiver 0 is the left ear (+y)
    rate = float(np.atleast_1d(np.asarray(sofa.Data_SamplingRate))[0])
    return np.asarray(sofa.Data_IR, dtype=float), rate, directions, receivers, None, None


def pyroomacoustics_rirs(kemar_sofa, fs, room_cfg, max_order):
    """(2, n) responses of pyroomacoustics, left ear first."""
    import pyroomacoustics as pra
    from pyroomacoustics.directivities import MeasuredDirectivityFile, Rotation3D

    room = shoebox(room_cfg, SOURCE, fs, C, max_order=max_order)
    hrtf = MeasuredDirectivityFile(kemar_sofa, fs=fs, file_reader_callback=sofar_reader)
    turn = Rotation3D([np.rad2deg(room_cfg.heading_rad)], "z", degrees=True)
    head = np.array([*room_cfg.origin_m, room_cfg.ear_height_m])
    room.add_microphone_array(
        np.c_[head, head],
        directivity=[hrtf.get_mic_directivity(0, turn), hrtf.get_mic_directivity(1, turn)],
    )
    room.compute_rir()
    n = max(len(room.rir[m][0]) for m in range(2))
    out = np.zeros((2, n + int(0.1 * fs)))
    for m in range(2):
        out[m, : len(room.rir[m][0])] = room.rir[m][0]
    assert pra.constants.get("frac_delay_length") == 2 * PRA_FRACTIONAL_DELAY + 1
    return out


@pytest.fixture(scope="module")
def rings(kemar_sofa):
    return load_hrir_rings(kemar_sofa)


def our_response(kemar, rings, room_cfg, duration_s=0.3):
    """Our ear signals for an impulse emitted at sample PAD."""
    model = room_model(room_cfg, SOURCE, kemar, C, np.random.default_rng(5), rings)
    x = np.zeros(PAD + int(duration_s * kemar.fs))
    x[PAD] = 1.0
    return render_room(Renderer(kemar), x, model, PoseTrack.static([0, 0, 0]))


def shift_samples(kemar):
    """pyroomacoustics' sample index minus ours, for the same path."""
    return int(round(kemar.distance_m / C * kemar.fs)) + PRA_FRACTIONAL_DELAY - PAD


@pytest.mark.parametrize("heading_deg", [30.0, 90.0])
def test_early_part_matches_pyroomacoustics(kemar, kemar_sofa, rings, heading_deg):
    room_cfg = RoomConfig(
        **{**ROOM_CFG.__dict__, "heading_deg": heading_deg, "tail": False}
    ).shoebox(C)
    fs = kemar.fs
    reference = pyroomacoustics_rirs(kemar_sofa, fs, room_cfg, room_cfg.max_order)
    ours = our_response(kemar, rings, room_cfg)
    direct = image_sources(room_cfg, SOURCE, fs, C).distances_m.min()
    k0 = int(np.floor(direct / C * fs)) + PRA_FRACTIONAL_DELAY
    n = int(EARLY_S * fs)
    shift = shift_samples(kemar)
    for ear in range(2):
        a = reference[ear, k0 : k0 + n]
        b = ours[ear, k0 - shift : k0 - shift + n]
        assert np.corrcoef(a, b)[0, 1] >= EARLY_CORRELATION


def test_tail_level_continues_the_image_sources(kemar, kemar_sofa, rings):
    """Order 3 + tail against an order-9 image-source model, where the latter is complete."""
    fs = kemar.fs
    order = 9
    reference = pyroomacoustics_rirs(kemar_sofa, fs, ROOM, order)
    ours = our_response(kemar, rings, ROOM)
    # the order-9 model is complete until its first missing (order-10) image arrives
    from binsim_loop.audio.room import image_lattice

    head = np.array([*ROOM.origin_m, ROOM.ear_height_m])
    positions, orders = image_lattice(
        ROOM.dimensions_m, shoebox(ROOM, SOURCE, fs, C).sources[0].position, 60.0
    )
    complete_s = np.linalg.norm(positions[orders > order] - head, axis=1).min() / C
    window = int(0.02 * fs)
    shift = shift_samples(kemar)
    start = int((ROOM.dimensions_m[2] * 2 / C) * fs) + PAD  # past the first reflections
    checked = 0
    for k in range(start, PAD + int(complete_s * fs) - window, window):
        ref = np.sum(reference[:, k + shift : k + shift + window] ** 2) * kemar.distance_m**2
        got = np.sum(ours[:, k : k + window] ** 2)
        assert abs(10 * np.log10(got / ref)) <= TAIL_LEVEL_TOL_DB
        checked += 1
    assert checked >= 2
