"""Localize on the way somewhere: the cost of ending a plan far from a goal.

The paper closes with the prospect of policies that trade localization against a conflicting
goal, such as reaching a position; Schymura et al. (ICASSP 2017) weigh the two with a factor λ.
Here the N-step cost is the reward (an expected entropy, nats) plus

    λ · d_ε(p_N, g),     d_ε(p, g) = sqrt(|p - g|² + ε²) - ε,

with ``p_N`` the head's position after the N controls and ``g`` the goal, both in the head frame
F_k where the plan starts, λ in nats per metre. ``d_ε`` is the distance smoothed within ε of the
goal (a pseudo-Huber function): the Euclidean distance has no gradient at the goal itself, where
a projected-gradient method would zig-zag; ``d_ε`` is within ε of it everywhere and has the
same gradient away from the goal. Both are generic over dual numbers (the planner's gradient).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from binsim_loop.dual import array_namespace
from binsim_loop.geometry import walk, world_to_head

__all__ = ["GOAL_SMOOTHING_M", "Goal", "goal_cost", "head_position_after", "head_positions"]

#: ε of the smoothed distance, m.
GOAL_SMOOTHING_M = 0.01


@dataclass(frozen=True)
class Goal:
    """A position to reach, in the head frame where a plan starts, and its weight.

    Attributes
    ----------
    position : ndarray, shape (2,), m
        ``(y, z)`` in F_k.
    weight : float, nats/m
        λ.
    """

    position: np.ndarray
    weight: float

    def seen_from(self, pose: np.ndarray) -> Goal:
        """The goal, given in the world frame F_0, seen from the head at ``pose``.

        Parameters
        ----------
        pose : ndarray, shape (3,)
            The head's pose in F_0: ``(y, z)`` in m, heading in rad.

        Returns
        -------
        Goal
            The same weight; the position in the head frame of ``pose``
            (`binsim_loop.geometry.world_to_head`).
        """
        return Goal(world_to_head(self.position, pose), self.weight)


def head_position_after(controls: Any) -> Any:
    """The head's position after a control sequence, in the frame of its first pose.

    Each control moves the head by ``T_i`` in its current frame, then turns it by ``φ_i``
    (eq. (3)): ``p_{i+1} = p_i + R(ψ_i) T_i``, ``ψ_{i+1} = ψ_i + φ_i``, ``p_0 = 0``, ``ψ_0 = 0``.

    Parameters
    ----------
    controls : ndarray or Dual, shape (..., N, 3)
        ``(T_y, T_z, φ)``, m, m, rad.

    Returns
    -------
    ndarray or Dual, shape (..., 2), m
    """
    xp = array_namespace(controls)
    y, z, _ = list(walk(controls))[-1]
    return xp.stack([y, z], axis=-1)


def head_positions(controls: np.ndarray) -> np.ndarray:
    """The head's position after each control: `head_position_after` of every prefix.

    Parameters
    ----------
    controls : ndarray, shape (..., N, 3)
        m, m, rad.

    Returns
    -------
    ndarray, shape (..., N, 2), m
        Row i: the position after controls 0 … i.
    """
    out = np.empty(controls.shape[:-1] + (2,))
    for i, (y, z, _) in enumerate(walk(controls)):
        out[..., i, 0], out[..., i, 1] = y, z
    return out


def goal_cost(controls: Any, goal: Goal, smoothing_m: float = GOAL_SMOOTHING_M) -> Any:
    """``λ · d_ε(p_N, g)``: the weight times the smoothed distance left to the goal, nats.

    Parameters
    ----------
    controls : ndarray or Dual, shape (..., N, 3)
    goal : Goal
    smoothing_m : float, m
        ε.

    Returns
    -------
    ndarray or Dual, shape (...), nats
    """
    xp = array_namespace(controls)
    d = head_position_after(controls) - np.asarray(goal.position, dtype=float)
    squared = xp.sum(d * d, axis=-1)
    eps2 = smoothing_m * smoothing_m
    return goal.weight * (xp.sqrt(squared + eps2) - smoothing_m)
