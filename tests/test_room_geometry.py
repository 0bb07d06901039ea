"""Room geometry: frames, order-1 image sources by hand, wall filters, and bad [room] keys."""

import numpy as np
import pytest

from binsim_loop.audio.room import (
    WALL_CLEARANCE_M,
    band_fir,
    image_sources,
    room_floor,
    room_to_world,
    room_virtual_sources,
    world_to_room,
)
from binsim_loop.errors import ScenarioError
from binsim_loop.scenario import load_scenario
from binsim_loop.scenario.loading import check_waypoints_in_room
from binsim_loop.scenario.schema import RoomConfig

FS = 44100
C = 343.0
#: Image positions and path lengths are float32 inside pyroomacoustics: 1e-5 m is its rounding.
POSITION_TOL_M = 1e-5
#: Reflection gains sqrt(1 - α) computed in float64 by both sides, up to float32 inputs.
GAIN_TOL = 1e-6
#: The minimum-phase FIR's magnitude at the band centres: 128 taps resolve 345 Hz, so the
#: 125-500 Hz bands are smeared; above 1 kHz the magnitude is within 0.5 dB of the target.
BAND_FIR_TOL_DB = 0.5

OFFICE_CFG = RoomConfig(
    dimensions_m=(5.0, 4.0, 3.0),
    origin_m=(2.0, 1.5),
    heading_deg=30.0,
    ear_height_m=1.2,
    source_height_m=1.5,
    rt60_s=0.4,
    materials=None,
    max_order=1,
    air_absorption=False,
    tail=False,
)
OFFICE = OFFICE_CFG.shoebox(C)


def test_frames_put_the_left_axis_to_the_left_of_the_front():
    """F_0's front at heading h, its left (y) at h + 90 deg; the maps invert each other."""
    front = world_to_room([0.0, 1.0], OFFICE) - OFFICE.origin_m
    left = world_to_room([1.0, 0.0], OFFICE) - OFFICE.origin_m
    h = np.deg2rad(30.0)
    np.testing.assert_allclose(front, [np.cos(h), np.sin(h)], atol=1e-12)
    np.testing.assert_allclose(left, [np.cos(h + np.pi / 2), np.sin(h + np.pi / 2)], atol=1e-12)
    points = np.random.default_rng(0).uniform(-2, 2, (10, 2))
    np.testing.assert_allclose(
        room_to_world(world_to_room(points, OFFICE), OFFICE), points, atol=1e-12
    )


def test_order_one_images_match_a_hand_computation():
    """Six mirrored images plus the direct path; lengths and gains sqrt(1 - α) by hand."""
    source_world = np.array([1.5, 1.5])
    images = image_sources(OFFICE, source_world, FS, C)
    sx, sy = world_to_room(source_world, OFFICE)
    sz = OFFICE.source_height_m
    lx, ly, lz = OFFICE.dimensions_m
    expected = np.array(
        [
            [sx, sy, sz],
            [-sx, sy, sz],
            [2 * lx - sx, sy, sz],
            [sx, -sy, sz],
            [sx, 2 * ly - sy, sz],
            [sx, sy, -sz],
            [sx, sy, 2 * lz - sz],
        ]
    )
    got = images.positions
    assert got.shape == (7, 3)
    # match each hand image to its nearest computed one, one to one
    order = [int(np.argmin(np.linalg.norm(got - e, axis=1))) for e in expected]
    assert sorted(order) == list(range(7))
    np.testing.assert_allclose(got[order], expected, atol=POSITION_TOL_M)
    np.testing.assert_array_equal(images.orders[order], [0, 1, 1, 1, 1, 1, 1])
    head = np.array([*OFFICE.origin_m, OFFICE.ear_height_m])
    np.testing.assert_allclose(
        images.distances_m[order], np.linalg.norm(expected - head, axis=1), atol=POSITION_TOL_M
    )
    # Sabine absorption of the target RT60 (inverse_sabine, by hand), reflection factor
    volume, surface = lx * ly * lz, 2 * (lx * ly + lx * lz + ly * lz)
    alpha = 24 * np.log(10) * volume / (C * surface * 0.4)
    gains = images.band_gains[:, order]
    np.testing.assert_allclose(gains[:, 0], 1.0, atol=GAIN_TOL)
    np.testing.assert_allclose(gains[:, 1:], np.sqrt(1 - alpha), atol=GAIN_TOL)

    # as renderer sources: world positions, heights relative to the ears, broadband gains
    sources = room_virtual_sources(OFFICE, source_world, FS, C)
    assert len(sources) == 7 and sources[0].gain == pytest.approx(1.0)
    np.testing.assert_allclose(sources[0].position, source_world, atol=POSITION_TOL_M)
    heights = sorted(round(s.height, 4) for s in sources)
    assert heights == sorted(round(h, 4) for h in expected[:, 2] - OFFICE.ear_height_m)
    assert all(s.fir is None for s in sources)  # flat walls, no air absorption: no filter
    assert sorted(s.gain for s in sources)[:6] == pytest.approx([np.sqrt(1 - alpha)] * 6)


def test_band_dependent_walls_get_a_minimum_phase_filter():
    """A named material and air absorption: per-band magnitudes, energy up front."""
    cfg = RoomConfig(
        **{
            **OFFICE_CFG.__dict__,
            "rt60_s": None,
            "materials": "carpet_cotton",
            "air_absorption": True,
        }
    ).shoebox(C)
    images = image_sources(cfg, [1.5, 1.5], FS, C)
    sources = room_virtual_sources(cfg, [1.5, 1.5], FS, C)
    reflected = [s for s in sources if s.fir is not None]
    assert len(reflected) >= 6
    i = int(np.argmax(images.orders))
    bands = images.band_gains[:, i]
    fir = band_fir(bands, images.band_centres_hz, FS)
    f = np.fft.rfftfreq(8192, 1 / FS)
    response = np.abs(np.fft.rfft(fir, 8192))
    for centre, gain in zip(images.band_centres_hz, bands, strict=True):
        if 1000 <= centre < FS / 2:
            level = 20 * np.log10(response[np.argmin(np.abs(f - centre))] / gain)
            assert abs(level) <= BAND_FIR_TOL_DB
    energy = np.cumsum(fir**2) / np.sum(fir**2)
    assert energy[8] > 0.9  # minimum phase: no delay to speak of


def office_file(tmp_path, room: str, source=(1.0, 1.0), head: str = "", origin=(2.0, 1.5)):
    """A scenario file of the office with extra ``[room]`` lines and ``[head]`` lines."""
    path = tmp_path / "office.toml"
    path.write_text(
        f"[source]\nposition = {list(source)}\n[head]\n{head}\n"
        f"[room]\ndimensions_m = [5.0, 4.0, 3.0]\norigin_m = {list(origin)}\n"
        f"heading_deg = 30.0\n{room}\n"
    )
    return str(path)


@pytest.mark.parametrize(
    ("room", "source", "key"),
    [
        ("rt60_s = 0.4", (0.0, 1.0), "head.position"),  # the start: origin_m = [5.5, 1.0]
        ("rt60_s = 0.4", (0.0, 4.0), "source.position"),
        ("rt60_s = 0.4\near_height_m = 3.5", (1.0, 1.0), "room.ear_height_m"),
        ("rt60_s = 0.4\nsource_height_m = 0.02", (1.0, 1.0), "room.source_height_m"),
        ("rt60_s = 0.05", (1.0, 1.0), "room.rt60_s"),
        ("", (1.0, 1.0), "room.rt60_s"),
        ('materials = "brickwrok"', (1.0, 1.0), "room.materials"),
        ('rt60_s = 0.4\nmaterials = "brickwork"', (1.0, 1.0), "room.materials"),
    ],
)
def test_bad_rooms_name_the_key(tmp_path, room, source, key):
    """The checks that name keys live in the scenario (the room numerics know none)."""
    origin = (5.5, 1.0) if key == "head.position" else (2.0, 1.5)
    path = office_file(tmp_path, room, source, origin=origin)
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario(path)


def test_head_waypoints_outside_the_room_are_named(tmp_path):
    head = "waypoints = [[0.0, 0.0, 0.0, 0.0], [2.0, 0.0, 3.5, 0.0]]"
    scenario = load_scenario(office_file(tmp_path, "rt60_s = 0.4", head=head))
    with pytest.raises(ScenarioError, match=r"head\.waypoints"):
        check_waypoints_in_room(scenario)


def test_room_floor_is_the_floor_plan_short_of_the_walls():
    """Points of a rotated room: on the floor exactly when `WALL_CLEARANCE_M` from every wall."""
    floor = room_floor(OFFICE)  # heading 30 deg: F_0 is rotated against the room
    length, width, _ = OFFICE.dimensions_m
    xy = np.random.default_rng(0).uniform([-0.5, -0.5], [length + 0.5, width + 0.5], (4000, 2))
    lo = WALL_CLEARANCE_M
    inside = (
        (xy[:, 0] >= lo) & (xy[:, 0] <= length - lo) & (xy[:, 1] >= lo) & (xy[:, 1] <= width - lo)
    )
    np.testing.assert_array_equal(floor.contains(room_to_world(xy, OFFICE)), inside)


def test_floor_reach_is_where_the_segment_leaves():
    """`Rectangle.reach` against a fine walk along the segment."""
    floor = room_floor(OFFICE)
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1.0, 20001)
    for _ in range(200):
        start = room_to_world(rng.uniform([0.2, 0.2], [4.8, 3.8]), OFFICE)
        end = start + rng.normal(0.0, 1.5, 2)
        on = floor.contains(start + t[:, None] * (end - start))
        walked = t[np.argmin(on)] if not on.all() else 1.0  # the first t off the floor
        assert floor.reach(start, end) == pytest.approx(walked, abs=1e-4)
