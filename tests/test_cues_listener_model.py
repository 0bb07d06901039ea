"""``cues.hrir``: the listener's model of its own head, which may differ from the head that hears."""

from __future__ import annotations

import pytest
from conftest import SYNTH_RADIUS_M

from binsim_loop.scenario import load_scenario, shipped_scenario
from binsim_loop.simulation.scene import load_cue_hrirs, load_scenario_hrirs, run_scenario


def test_defaults_to_the_head_that_hears(tmp_path):
    scenario = load_scenario(shipped_scenario("paper_fig2.toml"))
    assert scenario.cues.hrir is None
    assert scenario.cue_hrir_path == scenario.hrir_path
    assert scenario.to_dict()["cues"]["hrir"] == str(scenario.hrir_path)


def test_a_relative_path_is_relative_to_the_scenario(tmp_path):
    (tmp_path / "heads").mkdir()
    path = tmp_path / "s.toml"
    path.write_text('[cues]\nhrir = "heads/model.sofa"\n')
    (tmp_path / "heads" / "model.sofa").write_bytes(b"")  # the key names an existing file
    scenario = load_scenario(path)
    assert scenario.cue_hrir_path == tmp_path / "heads" / "model.sofa"
    assert scenario.hrir_path != scenario.cue_hrir_path


def test_the_cues_are_calibrated_on_the_model_and_the_ears_hear_audio_hrir(synthetic_sofa):
    """KEMAR hears, the listener models itself as the synthetic 9 cm sphere: the fitted radius
    (and the calibration) are the model's."""
    overrides = [
        f"cues.hrir={str(synthetic_sofa)!r}",
        "run.steps=1",
        "planner.itd_model=fitted_woodworth",
    ]
    scenario = load_scenario(shipped_scenario("paper_fig2.toml"), overrides)
    assert load_cue_hrirs(scenario).name == str(synthetic_sofa)
    assert load_scenario_hrirs(scenario).name == str(scenario.hrir_path)
    result = run_scenario(scenario)
    assert result.record.extra["cue_model"]["woodworth_radius_m"] == pytest.approx(
        SYNTH_RADIUS_M, rel=1e-3
    )


def test_a_missing_model_file_is_named(tmp_path):
    from binsim_loop.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"cues\.hrir: .*nowhere\.sofa: no such SOFA file"):
        load_scenario(shipped_scenario("paper_fig2.toml"), ["cues.hrir=nowhere.sofa"])
