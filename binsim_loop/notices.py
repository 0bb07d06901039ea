"""Notes to the user that are not errors: one line each on standard error, said once.

The numerics and the file readers call `note` when they do something the user should know
about but did not ask for (a stereo WAV mixed down, a file resampled, SOFA receivers whose
positions contradict their data). The command line prints each distinct note once, as
``binsim-loop COMMAND: note: …``; a library user sees them through the standard `logging`
logger ``"binsim_loop"`` (Python's default shows warnings on standard error).
"""

from __future__ import annotations

import logging

__all__ = ["LOGGER", "note"]

LOGGER = logging.getLogger("binsim_loop")


def note(message: str) -> None:
    """Tell the user ``message`` (one line, naming the key or file concerned)."""
    LOGGER.warning(" ".join(str(message).split()))
