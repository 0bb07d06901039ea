"""Constants that several layers share: the head and air defaults, names, a numerical guard.

One home for each, on the ground floor, so that the ITD models, the renderer, the planner's
kernel and the pictures read the same numbers.
"""

from __future__ import annotations

__all__ = ["DEFAULT_HEAD_RADIUS_M", "DEFAULT_SOUND_SPEED", "REWARD_NAMES", "STRATEGY_NAMES", "TINY"]

#: Head radius a of the Woodworth-Schlosberg ITD model (KEMAR's, DESIGN.md), m.
DEFAULT_HEAD_RADIUS_M = 0.0875
#: Speed of sound c, m/s.
DEFAULT_SOUND_SPEED = 343.0
#: Guard against dividing by zero (an empty frequency bin, a zero weight): the smallest
#: denominator used, far below any value that carries information.
TINY = 1e-300
#: The planner's rewards, by the names scenario files and the command line use
#: (`binsim_loop.planning.rewards.REWARDS` holds one function per name).
REWARD_NAMES = ("paper", "filter", "bayes")
#: The strategies a scenario may name (`binsim_loop.simulation.build.STRATEGY_BUILDERS` makes
#: each).
STRATEGY_NAMES = ("nstep", "static", "random", "rotate_toward")
