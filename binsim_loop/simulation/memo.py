"""A memo of pure computations, keyed by everything they read.

Some steps of a simulation cost far more than a run (the cue calibration, above all in a
room) and give the same answer for every run of a batch. A `Memo` keeps their results for the
next run, under a key that holds **every input the computation reads**: the content digest of
the files, the scenario values it uses, the seeds. So whatever a process has computed before, a
run's numbers are those of the same run computed alone (`tests/test_batch_identity.py` checks
it on a reused local worker and on a reused Dask worker).

Keys are tuples of plain values and frozen dataclasses. The memo holds a few entries at a time,
least recently used first out. `CALIBRATIONS` is the process's own memo of cue calibrations,
used where a caller passes none: a second run of the same scene in one process (a notebook, a
script's loop, a test session) calibrates once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable, Mapping
from typing import Any

import numpy as np

__all__ = ["CALIBRATIONS", "Memo", "fingerprint"]


class Memo:
    """Results of pure computations by their full keys.

    Parameters
    ----------
    capacity : int
        Entries kept; the least recently used goes first.
    """

    def __init__(self, capacity: int = 8):
        self.capacity = capacity
        self._items: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()  # threads of one process may share a memo

    def get(self, key: Hashable, compute: Callable[[], Any]) -> Any:
        """``compute()``, or what it returned before for the same ``key``."""
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        value = compute()  # outside the lock: two threads may both compute, to the same value
        with self._lock:
            self._items[key] = value
            while len(self._items) > self.capacity:
                self._items.popitem(last=False)
        return value

    def __getstate__(self):
        return {"capacity": self.capacity, "_items": self._items}

    def __setstate__(self, state):
        self.__init__(state["capacity"])
        self._items.update(state["_items"])

    def __len__(self) -> int:
        return len(self._items)


#: The process's cue calibrations, kept where a caller gives no memo of its own.
CALIBRATIONS = Memo(capacity=4)


def fingerprint(value: Any) -> str:
    """SHA-256 of every input in ``value``: the memo key of a computation on it.

    Walks frozen dataclasses field by field (all of them, so a field added later is in the
    key without anyone listing it), arrays by dtype, shape and bytes, mappings by sorted key,
    sequences in order, functions by qualified name, numbers exactly (``repr``).

    Parameters
    ----------
    value
        Dataclasses, arrays, mappings, sequences, functions, numbers, strings, None.

    Returns
    -------
    str
        Hex digest; equal inputs give equal digests.

    Raises
    ------
    TypeError
        A value of a kind it cannot describe (so a key never leaves an input out).
    """
    digest = hashlib.sha256()
    _feed(digest, value)
    return digest.hexdigest()


def _feed(digest, value: Any) -> None:
    def put(tag: str, text: str | bytes = b"") -> None:
        data = text.encode() if isinstance(text, str) else text
        digest.update(f"{tag}:{len(data)}:".encode())
        digest.update(data)

    if value is None or isinstance(value, bool | int | float | complex | str):
        put(type(value).__name__, repr(value))
    elif isinstance(value, np.ndarray | np.generic):
        array = np.ascontiguousarray(value)
        put("array", f"{array.dtype.str}{array.shape}")
        put("bytes", array.tobytes())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        put("dataclass", f"{type(value).__module__}.{type(value).__qualname__}")
        for f in dataclasses.fields(value):
            put("field", f.name)
            _feed(digest, getattr(value, f.name))
    elif isinstance(value, Mapping):
        put("mapping", str(len(value)))
        for key in sorted(value, key=repr):
            _feed(digest, key)
            _feed(digest, value[key])
    elif isinstance(value, list | tuple):
        put(type(value).__name__, str(len(value)))
        for item in value:
            _feed(digest, item)
    elif callable(value) and hasattr(value, "__qualname__"):
        put("function", f"{value.__module__}.{value.__qualname__}")
    else:
        raise TypeError(f"cannot fingerprint a {type(value).__name__}")
