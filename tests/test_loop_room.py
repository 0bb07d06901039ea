"""The loop in a room: it runs through image sources and tail, and still localizes."""

from pathlib import Path

import numpy as np
import pytest

from binsim_loop.scenario import load_scenario
from binsim_loop.simulation.scene import run_scenario, scene_from_scenario
from binsim_loop.simulation.streaming import render_scenario

ROOT = Path(__file__).resolve().parents[1]
OFFICE = ROOT / "scenarios" / "room_office.toml"


@pytest.mark.slow
def test_office_loop_closes_in_on_the_source():
    scenario = load_scenario(OFFICE, ["run.steps=8", "planner.horizon=2"])
    result = run_scenario(scenario)
    assert result.ears is not None and result.ears.shape[0] == 2
    record = result.record
    assert record.entropy[-1] < record.entropy[0] - 1.0
    assert record.final_error_m < record.error_m[0]
    assert record.front_back_correct


def test_room_false_is_free_field():
    still = ["head.duration_s=1.0"]
    room = render_scenario(load_scenario(OFFICE, still)).ears
    free = render_scenario(load_scenario(OFFICE, [*still, "room=false"])).ears
    n = min(room.shape[1], free.shape[1])
    # the reflections add energy and make the two renderings differ
    assert np.mean(room[:, :n] ** 2) > 1.1 * np.mean(free[:, :n] ** 2)


@pytest.mark.slow
def test_cues_are_calibrated_for_the_room():
    """Reflections make the azimuth errors larger: the room's pseudo-likelihood is broader."""
    from binsim_loop.simulation.scene import cue_model

    anechoic = load_scenario(OFFICE, ["room=false"])
    room = load_scenario(OFFICE)
    free = cue_model(anechoic)
    inside = cue_model(room)
    assert inside.gcc_sharpness < 0.2 * free.gcc_sharpness
    assert inside.hrtf_sharpness < 0.2 * free.hrtf_sharpness


def test_in_a_room_the_head_is_kept_on_the_floor():
    floor = scene_from_scenario(load_scenario(OFFICE), listener=False).floor
    assert floor is not None and floor.contains(np.zeros(2))
    # the office is 5 m long with the head at x = 2 m, facing +x: 2.9 m ahead is 0.1 m from the wall
    assert floor.reach(np.zeros(2), np.array([0.0, 4.0])) == pytest.approx(2.9 / 4.0)
    assert scene_from_scenario(load_scenario(OFFICE, ["room=false"]), listener=False).floor is None
