"""Scenario files: defaults, overrides, and one-line errors that name the key."""

from pathlib import Path

import pytest

from binsim_loop.errors import ScenarioError
from binsim_loop.scenario import load_scenario, parse_override, reference_markdown

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def test_defaults_are_the_papers(tmp_path):
    s = load_scenario(write(tmp_path, ""))
    assert s.source.position == (1.5, 1.5)
    assert (s.source.center_hz, s.source.bandwidth_hz) == (1000.0, 1000.0)
    assert (s.planner.r_max, s.planner.phi_max_deg) == (0.1, 15.0)
    assert s.hrir_path.is_file()


def test_overrides_in_toml_syntax(tmp_path):
    s = load_scenario(
        write(tmp_path, "[planner]\nhorizon = 3\n"),
        ["planner.horizon=5", "seed=7", "source.position=[2.0,-1.0]", "prior.kind=listen"],
    )
    assert (s.planner.horizon, s.seed, s.source.position, s.prior.kind) == (
        5,
        7,
        (2.0, -1.0),
        "listen",
    )
    assert parse_override("a.b = [1, 2]") == (["a", "b"], [1, 2])


def test_paths_are_relative_to_the_scenario(tmp_path):
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "s.toml"
    path.write_text('[audio]\nhrir = "../x.sofa"\n')
    (tmp_path / "x.sofa").write_bytes(b"")  # the key names an existing file
    assert load_scenario(path).hrir_path == tmp_path / "x.sofa"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[planner]\nhorizn = 3",
            r"unknown key planner\.horizn \(did you mean planner\.horizon\?\)",
        ),
        ("[plannr]\nhorizon = 3", r"unknown key plannr"),
        ("[planner]\nhorizon = 0", r"planner\.horizon: must be an integer >= 1"),
        ("[planner]\nhorizon = 2.5", r"planner\.horizon: must be an integer"),
        ('[audio]\nfs = "fast"', r"audio\.fs: must be an integer"),
        ("[planner]\nr_max = -1", r"planner\.r_max: must be a number > 0"),
        ("[source]\nposition = [1]", r"source\.position: must be a list of 2 numbers"),
        ("[source]\nposition = [0.0, 0.05]", r"source\.position: the source is inside the head"),
        ('[source]\nsignal = "speech"', r"source\.signal: must be one of"),
        ('[source]\nsignal = "file"', r"source\.file: must name a WAV"),
        ("[prior]\ncov = [[1, 2], [2, 1]]", r"prior\.cov: must be positive definite"),
        ("[head]\nwaypoints = [[1, 0, 0, 0], [0, 0, 0, 0]]", r"head\.waypoints: times must"),
        ("seed = -1", r"seed: must be an integer >= 0"),
        ("planner = 3", r"planner: must be a section"),
        ("[planner\n", r"not valid TOML"),
    ],
)
def test_bad_keys_name_the_key(tmp_path, text, message):
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(write(tmp_path, text))
    assert "\n" not in str(info.value)
    assert "s.toml: " in str(info.value)


def test_shipped_scenarios_load_within_the_bounds():
    paths = sorted((ROOT / "scenarios").glob("*.toml"))
    assert {"paper_fig2.toml", "paper_fig3.toml", "room_office.toml"} <= {p.name for p in paths}
    for path in paths:
        load_scenario(path)


def test_reference_lists_every_key():
    table = reference_markdown()
    for key in ("planner.horizon", "audio.snr_db", "prior.cov", "cues.extractor", "filter.handoff"):
        assert f"`{key}`" in table


def test_key_reference_is_up_to_date():
    """docs/scenario-keys.md carries reference_markdown() verbatim; regenerate it when a key
    changes (``python tools/update_readme_reference.py``)."""
    assert reference_markdown() in (ROOT / "docs" / "scenario-keys.md").read_text()


def test_every_strategy_name_builds_its_strategy():
    from binsim_loop.constants import STRATEGY_NAMES
    from binsim_loop.simulation.build import STRATEGY_BUILDERS, strategy_from_scenario

    assert set(STRATEGY_NAMES) == set(STRATEGY_BUILDERS)
    fig3 = ROOT / "scenarios" / "paper_fig3.toml"
    for name in STRATEGY_NAMES:
        strategy = strategy_from_scenario(load_scenario(fig3, [f"planner.strategy={name}"]))
        assert type(strategy).__name__.lower().replace("_", "") == name.replace("_", "")


def test_every_reward_name_has_its_reward():
    from binsim_loop.constants import REWARD_NAMES
    from binsim_loop.planning.rewards import REWARDS

    assert tuple(REWARDS) == REWARD_NAMES
