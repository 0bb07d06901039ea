"""Files shipped with binsim-loop: the KEMAR HRIR set and the scenarios.

In a checkout they are read where they are (``hrir/``, ``scenarios/``); in an installed package
from its data (``binsim_loop._hrir_data``, ``binsim_loop._scenarios``).

Examples
--------
>>> from binsim_loop.shipped import shipped_hrir_path, shipped_scenario
>>> shipped_hrir_path().name
'mit_kemar_normal_pinna.sofa'
>>> shipped_scenario("paper_fig2.toml").is_file()
True
"""

from __future__ import annotations

import functools
from pathlib import Path

__all__ = ["HRIR_FILE", "shipped_hrir_path", "shipped_scenario"]

#: The shipped KEMAR set: the MIT KEMAR "normal pinna" horizontal plane (Gardner & Martin).
HRIR_FILE = "mit_kemar_normal_pinna.sofa"


@functools.lru_cache(maxsize=None)
def _shipped(folder: str, package: str, name: str) -> Path:
    """A file shipped with binsim-loop: in the checkout's ``folder``, else in the package."""
    checkout = Path(__file__).resolve().parents[1] / folder / name
    if checkout.is_file():
        return checkout
    from importlib.resources import files

    return Path(str(files(package) / name))


def shipped_hrir_path() -> Path:
    """The MIT KEMAR SOFA file shipped with the package (or beside it in a checkout)."""
    return _shipped("hrir", "binsim_loop._hrir_data", HRIR_FILE)


def shipped_scenario(name: str) -> Path:
    """A scenario shipped with binsim-loop, e.g. ``shipped_scenario("paper_fig2.toml")``."""
    return _shipped("scenarios", "binsim_loop._scenarios", name)
