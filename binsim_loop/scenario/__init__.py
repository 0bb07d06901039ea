"""Scenario files (TOML): every key, its default, unit and check, in one place.

A scenario is a TOML file with top-level ``name`` and ``seed`` and the sections below. Every key
is optional; what is not given takes the default written here. `load_scenario` reads a file,
applies ``--set key=value`` overrides, checks every value and returns a frozen `Scenario`.
Relative paths are relative to the scenario file. `reference_markdown` prints this table for the
README.

A mistake (unknown or misspelt key, wrong type, out-of-range value) raises `ScenarioError` with
one line naming the key: ``paper.toml: planner.horizon: must be an integer >= 1, got 0``.

The package is split along its jobs: `validators` (the checks and the bounds), `schema` (the
sections, one frozen dataclass per table), `loading` (files and overrides into a `Scenario`)
and `reference` (the key reference). The names exported here are the public ones; the
rest of binsim-loop imports the others from their modules.
"""

from binsim_loop.scenario.loading import (
    check_value,
    load_scenario,
    named_sources,
    parse_override,
    scenario_from_dict,
)
from binsim_loop.scenario.reference import reference_markdown
from binsim_loop.scenario.schema import Scenario, default_hrir_path
from binsim_loop.scenario.validators import ITD_MODELS, MAX_HORIZON
from binsim_loop.shipped import HRIR_FILE, shipped_hrir_path, shipped_scenario

__all__ = [
    "HRIR_FILE",
    "ITD_MODELS",
    "MAX_HORIZON",
    "Scenario",
    "check_value",
    "default_hrir_path",
    "shipped_hrir_path",
    "shipped_scenario",
    "load_scenario",
    "named_sources",
    "parse_override",
    "reference_markdown",
    "scenario_from_dict",
]
