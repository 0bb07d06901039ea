"""Planning for several sources at once: the weighted sum of their expected entropies.

With several believed sources, each a Gaussian or a Gaussian mixture in the head frame, the
head plans one sequence of controls for all of them. Its cost is

    J(ū) = Σ_s ω_s J_s(ū) + λ d_ε(p_N, g),

each ``J_s`` the planner's own cost of source s alone (its reward, `binsim_loop.planning.rewards`,
weight-averaged over its mixture's components: `binsim_loop.planning.objective.Objective`),
the goal's cost counted once. The gradient is the same weighted sum of the sources' gradients,
by the same dual-number and adjoint code, and the search the planner's own
(`binsim_loop.planning.planner.Planner.plan_objective`). With one source of weight one,
`plan_sources` is `Planner.plan`, exactly.

Examples
--------
Two sources, 60° apart, planned for together:

>>> import numpy as np
>>> from binsim_loop import Gaussian, Planner
>>> from binsim_loop.planning.multi import plan_sources
>>> left = Gaussian([0.75, 1.3], [[0.02, 0.0], [0.0, 0.02]])
>>> right = Gaussian([-1.25, 2.17], [[0.05, 0.0], [0.0, 0.05]])
>>> plan = plan_sources(Planner(horizon=2), [(left, 1.0), (right, 1.0)], rng=1)
>>> plan.controls.shape
(2, 3)
>>> h = Planner(horizon=2).plan(left).entropy + Planner(horizon=2).plan(right).entropy
>>> bool(np.isclose(plan.entropy, h)), bool(plan.expected_entropy < plan.entropy)
(True, True)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from binsim_loop import dual
from binsim_loop.estimation.ukf import entropy as gaussian_entropy
from binsim_loop.planning.goal import Goal, goal_cost
from binsim_loop.planning.planner import Plan, Planner

__all__ = ["SummedObjective", "plan_sources"]


class SummedObjective:
    """``Σ_s ω_s J_s(ū)`` plus the goal's cost, counted as one objective.

    Parameters
    ----------
    parts : sequence of Objective
        Each source's cost (`binsim_loop.planning.objective.Objective`), without a goal.
    weights : sequence of float
        ``ω_s``.
    goal : Goal, optional
        Its cost is added once; None or λ = 0: none.

    Attributes
    ----------
    n_values, n_gradients : int
        Control sequences evaluated so far (value alone, value and gradient).
    """

    def __init__(
        self, parts: Sequence[Any], weights: Sequence[float], goal: Goal | None = None
    ) -> None:
        self.parts = list(parts)
        self.weights = [float(w) for w in weights]
        if len(self.parts) != len(self.weights) or not self.parts:
            raise ValueError("give one weight per source, and at least one source")
        self.goal = goal if goal is not None and goal.weight > 0 else None
        self.n_values = 0
        self.n_gradients = 0

    def __call__(self, controls: np.ndarray) -> np.ndarray:
        """The cost of control sequences (..., N, 3) (m, m, rad), shape (...), nats."""
        self.n_values += math.prod(np.shape(controls)[:-2])
        total = sum(
            w * np.asarray(part(controls)) for part, w in zip(self.parts, self.weights, strict=True)
        )
        if self.goal is not None:
            total = total + goal_cost(np.asarray(controls, dtype=float), self.goal)
        return np.asarray(total)

    def with_gradient(self, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The cost and its gradient (..., N, 3), nats per m and per rad."""
        self.n_gradients += math.prod(np.shape(controls)[:-2])
        j_total = g_total = 0.0
        for part, w in zip(self.parts, self.weights, strict=True):
            j, g = part.with_gradient(controls)
            j_total, g_total = j_total + w * np.asarray(j), g_total + w * np.asarray(g)
        if self.goal is not None:  # the same forward-mode duals as the rewards'
            controls = np.asarray(controls, dtype=float)
            cost = goal_cost(dual.seed(controls, batch_ndim=controls.ndim - 2), self.goal)
            j_total = j_total + cost.value
            g_total = g_total + cost.deriv.reshape(controls.shape)
        return np.asarray(j_total), np.asarray(g_total)

    def goal_part(self, controls: np.ndarray) -> float:
        """The goal's share of the cost at one sequence (0 without a goal), nats."""
        return 0.0 if self.goal is None else float(goal_cost(controls, self.goal))


def plan_sources(
    planner: Planner,
    sources: Sequence[tuple[Any, float]],
    pose: np.ndarray | None = None,
    warm: np.ndarray | None = None,
    rng: np.random.Generator | int | None = None,
) -> Plan:
    """The plan minimising the weighted sum of the sources' expected entropies.

    Parameters
    ----------
    planner : Planner
        Its reward, horizon, limits, measurement model, goal and settings, for every source.
    sources : sequence of (belief, float)
        Each source's Gaussian or mixture (as `Planner.plan` takes it), head frame F_k, and
        its weight ``ω_s`` (> 0).
    pose, warm, rng
        As in `Planner.plan`.

    Returns
    -------
    Plan
        ``expected_entropy`` is ``Σ_s ω_s J_s`` at the plan; ``entropy`` ``Σ_s ω_s H_s`` of
        the beliefs planned from.
    """
    sources = list(sources)
    if len(sources) == 1 and sources[0][1] == 1.0:
        return planner.plan(sources[0][0], pose=pose, warm=warm, rng=rng)
    goal = planner.goal
    if pose is not None and goal is not None:
        goal = goal.seen_from(np.asarray(pose, dtype=float))
    bare = dataclasses.replace(planner, goal=None)
    parts = [bare.objective(belief) for belief, _ in sources]
    weights = np.array([w for _, w in sources], dtype=float)
    objective = SummedObjective(parts, weights, goal)
    means = np.array([_aim(part) for part in parts])
    aim = weights @ means / weights.sum()
    entropy = float(sum(w * _entropy(part) for part, w in zip(parts, weights, strict=True)))
    return planner.plan_objective(objective, aim, entropy, pose=pose, warm=warm, rng=rng)


def _aim(objective) -> np.ndarray:
    """The weighted mean of an objective's components, shape (2,), m."""
    weights = np.array([w for w, _, _ in objective.parts])
    means = np.array([m for _, m, _ in objective.parts])
    return weights @ means


def _entropy(objective) -> float:
    """The weight-averaged entropy of an objective's components, eq. (4), nats."""
    weights = np.array([w for w, _, _ in objective.parts])
    sqrt_covs = np.array([s for _, _, s in objective.parts])
    return float(np.sum(weights * np.asarray(gaussian_entropy(sqrt_covs))))
