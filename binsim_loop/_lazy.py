"""Public names imported on first use: a package's ``__getattr__`` and ``__dir__``.

So that importing a package (and starting the command line) costs nothing until a name is
used, and the names stay listed in ``__all__`` for ``from package import *`` and ``dir()``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, namespace: dict, exports: dict[str, str]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` that import each public name from its module when used.

    Parameters
    ----------
    package : str
        The package's ``__name__`` (for the error message).
    namespace : dict
        Its ``globals()``: an imported name is kept there, so it is looked up once.
    exports : dict
        Public name → the module that defines it.

    Returns
    -------
    __getattr__, __dir__ : callable
    """
    names = sorted(namespace.get("__all__", exports))

    def __getattr__(name: str):
        if name in exports:
            value = getattr(importlib.import_module(exports[name]), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return names

    return __getattr__, __dir__
