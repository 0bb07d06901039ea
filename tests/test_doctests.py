"""Every Examples section of the package runs as a doctest and shows what it claims."""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil

import pytest

import binsim_loop


def _modules_with_examples() -> list[str]:
    names = ["binsim_loop"]
    for info in pkgutil.walk_packages(binsim_loop.__path__, "binsim_loop."):
        if info.name.startswith(("binsim_loop._", "binsim_loop.cli")):
            continue
        module = importlib.import_module(info.name)
        if ">>>" in inspect.getsource(module):
            names.append(info.name)
    return names


MODULES = _modules_with_examples()


def test_the_main_entry_points_have_examples():
    for name in (
        "binsim_loop",
        "binsim_loop.simulation.loop",
        "binsim_loop.simulation.experiment",
        "binsim_loop.simulation.strategies",
        "binsim_loop.simulation.scene",
        "binsim_loop.estimation.beliefs",
        "binsim_loop.planning.planner",
        "binsim_loop.cues.listener",
    ):
        assert name in MODULES


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
