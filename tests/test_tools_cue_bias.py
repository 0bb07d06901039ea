"""`tools/cue_bias.py`: a still head's nearest mode against the scene's geometry."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from binsim_loop.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
_SPEC = importlib.util.spec_from_file_location("cue_bias", ROOT / "tools" / "cue_bias.py")
cue_bias = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(cue_bias)


def test_free_field_cues_point_at_the_source():
    """Free field, the listener's own HRIRs: the true azimuth is the scene's geometry (the
    source at (-1, -1.732): 150° from the start, behind right; from (0.5, 0.2) turned 30° right
    it lies 180° - atan(1.5 / 1.932) = 142.2° right of the world's front, so 112.2° right of the
    head's; from (-1, 0) turned 90° right it is straight behind in the world, 90° right of the
    head), and the nearest mode sits on it."""
    scenario = load_scenario(ROOT / "scenarios" / "source_behind.toml")
    poses = np.array([[0.0, 0.0, 0.0], [0.5, 0.2, np.deg2rad(30.0)], [-1.0, 0.0, np.pi / 2]])
    found = cue_bias.cue_bias(scenario, poses, windows=2)
    expected = [150.0, 180.0 - np.rad2deg(np.arctan(1.5 / 1.932)) - 30.0, 90.0]
    for f, truth in zip(found, expected, strict=True):
        assert np.isclose(np.rad2deg(f["true_azimuth"]), truth, atol=1e-9)
        assert np.all(np.abs(np.rad2deg(f["offsets"])) < 1.0)


@pytest.mark.slow
def test_the_office_wall_biases_a_narrow_band_not_a_broad_one():
    """README, "Walls": by the far wall (0.57, 0.2, 91°) the 0.5-1.5 kHz band's nearest mode is
    more than its spread off in every window; the office's 0.5-7.5 kHz noise is within 3°."""
    wall = ROOT / "scenarios" / "room_office_wall.toml"
    pose = np.array([[0.57, 0.2, np.deg2rad(91.0)]])
    narrow = load_scenario(wall, ["source.center_hz=1000", "source.bandwidth_hz=1000"])
    (found,) = cue_bias.cue_bias(narrow, pose, windows=3)
    assert np.all(np.abs(found["offsets"]) > found["spreads"])
    assert np.rad2deg(np.abs(found["offsets"]).min()) > 5.0
    (found,) = cue_bias.cue_bias(load_scenario(wall), pose, windows=3)
    assert np.rad2deg(np.abs(found["offsets"]).max()) < 3.0
