"""The disc the head keeps out of: the names of `binsim_loop.planning.admissible`.

The keep-out disc around the believed source is one part of each step's admissible set; its
projection lives with the rest of it, in `binsim_loop.planning.admissible`. This module
re-exports the disc's names for the callers that import them from here.
"""

from binsim_loop.planning.admissible import KeepOut, avoid_disc, stays_clear

__all__ = ["KeepOut", "avoid_disc", "stays_clear"]
