"""The floor the planner keeps the head on: the names of `binsim_loop.planning.admissible`.

The walls are one part of each step's admissible set; their projection lives with the rest of
it, in `binsim_loop.planning.admissible`. This module re-exports the floor's names for the
callers that import them from here.
"""

from binsim_loop.planning.admissible import (
    FloorInFrame,
    project_box_disc,
    project_on_floor,
    stays_admissible,
    stays_on_floor,
)

__all__ = [
    "FloorInFrame",
    "project_box_disc",
    "project_on_floor",
    "stays_admissible",
    "stays_on_floor",
]
