"""The Examples sections of the docstrings run, as a user would type them."""

import doctest
import importlib

import pytest

MODULES = [
    "binsim_loop.cues.model",
    "binsim_loop.gaussian",
    "binsim_loop.planning.admissible",
    "binsim_loop.planning.optimiser",
    "binsim_loop.planning.planner",
]


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no example"
    assert result.failed == 0


def test_planner_and_its_plan_method_carry_examples():
    from binsim_loop.planning.planner import Planner

    for obj in (Planner, Planner.plan):
        assert "Examples\n" in obj.__doc__ and ">>> " in obj.__doc__
