"""A memo of pure computations, keyed by everything they read.

Some steps of a simulation cost far more than a run (the cue calibration in a room: about
10 s) and give the same answer for every run of a batch. A `Memo` keeps their results for the
next run, under a key that holds **every input the computation reads**: the content digest of
the files, the scenario values it uses, the seeds. So whatever a process has computed before, a
run's numbers are those of the same run computed alone (`tests/test_batch_identity.py` checks
it on a reused local worker and on a reused Dask worker).

Keys are tuples of plain values and frozen dataclasses. The memo holds a few entries at a time,
least recently used first out.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["Memo"]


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

    def get(self, key: Hashable, compute: Callable[[], Any]) -> Any:
        """``compute()``, or what it returned before for the same ``key``."""
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        value = compute()
        self._items[key] = value
        while len(self._items) > self.capacity:
            self._items.popitem(last=False)
        return value

    def __len__(self) -> int:
        return len(self._items)
