"""The planner knows the walls: a head starting 0.3 m from a wall, facing it, is never cut short,
and localizes as well as the loop that cuts its steps."""

from pathlib import Path

import numpy as np
import pytest

from binsim_loop.scenario import load_scenario
from binsim_loop.simulation.scene import run_scenario, scene_from_scenario

ROOT = Path(__file__).resolve().parents[1]
OFFICE = ROOT / "scenarios" / "room_office.toml"
#: The head 0.3 m from the office's far wall (x = 5 m), facing it; the source 1.5 m to its left;
#: model mode (eq. (2)), so the room only bounds the floor.
NEAR_WALL = [
    "run.measurement=model",
    "room.origin_m=[4.7,1.0]",
    "source.position=[1.5,0.0]",
    "prior.mean=[1.06,0.0]",
    "prior.cov=[[0.25,0.0],[0.0,0.0018]]",
    "run.steps=15",
]


def run(*extra, seed=1):
    return run_scenario(load_scenario(OFFICE, [*NEAR_WALL, *extra, f"seed={seed}"])).record


@pytest.mark.slow
def test_planned_steps_never_need_cutting_near_a_wall():
    floor = scene_from_scenario(load_scenario(OFFICE, NEAR_WALL), listener=False).floor
    cut_without, errors = 0, {"walls": [], "cut": []}
    for seed in range(1, 6):
        planned = run(seed=seed)
        assert planned.steps_cut == 0
        assert floor.contains(planned.pose[:, :2], tol=1e-9).all()
        blind = run("planner.walls=false", seed=seed)
        cut_without += blind.steps_cut
        errors["walls"].append(planned.final_error_m)
        errors["cut"].append(blind.final_error_m)
    assert cut_without > 0  # the situation is real: a planner blind to the walls runs into one
    assert np.median(errors["walls"]) <= np.median(errors["cut"]) + 0.01


def test_far_from_the_walls_plans_are_those_of_the_plane():
    office = ["run.measurement=model", "run.steps=6"]
    with_walls = run_scenario(load_scenario(OFFICE, office)).record
    without = run_scenario(load_scenario(OFFICE, [*office, "planner.walls=false"])).record
    assert np.array_equal(
        np.array(with_walls.step_rows()), np.array(without.step_rows()), equal_nan=True
    )


@pytest.mark.parametrize("weight", [0.0, 2.0])
def test_a_goal_pulls_the_head_and_zero_weight_changes_nothing(weight):
    fig3 = ROOT / "scenarios" / "paper_fig3.toml"
    base = load_scenario(fig3, ["run.steps=8"])
    plain = run_scenario(base).record
    goal = run_scenario(
        load_scenario(
            fig3, ["run.steps=8", "planner.goal=[-1.0,0.5]", f"planner.goal_weight={weight}"]
        )
    ).record
    if weight == 0:
        assert np.array_equal(
            np.array(plain.step_rows()), np.array(goal.step_rows())[:, :-1], equal_nan=True
        )
    else:
        np.testing.assert_array_equal(goal.goal_world, [-1.0, 0.5])
        # the plain run has no goal: its distance to the same point, from its own path
        plain_distance = np.hypot(*(plain.pose[-1, :2] - goal.goal_world))
        assert goal.goal_distance_m[-1] < plain_distance
        assert goal.goal_distance_m[-1] < np.hypot(-1.0, 0.5) - 0.3


def test_cues_calibrate_in_a_room_for_a_head_close_to_a_wall():
    """The room's listening windows come from inside the room even 0.3 m from a wall (they
    used to end in an error about a source position the user never gave)."""
    from binsim_loop.simulation.scene import cue_model

    wall = ROOT / "scenarios" / "room_office_wall.toml"
    scenario = load_scenario(wall, ["room.max_order=1", "room.tail=false"])
    model = cue_model(scenario)
    assert np.isfinite(model.gcc_sharpness) and model.gcc_sharpness > 0
