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
from dataclasses import dataclass
from typing import Any

import numpy as np

from binsim_loop import dual
from binsim_loop.dual import array_namespace
from binsim_loop.estimation.ukf import entropy as gaussian_entropy
from binsim_loop.geometry import motion
from binsim_loop.planning.goal import Goal, goal_cost
from binsim_loop.planning.planner import Plan, Planner

__all__ = ["Separation", "SummedObjective", "plan_sources", "separation_cost"]


@dataclass(frozen=True)
class Separation:
    """The cost of believed sources too close in their cones of confusion to be told apart.

    Two sources whose interaural time differences are close, i.e. whose ``sin θ`` are close
    (the same direction, or one near the other's front/back mirror ``π - θ``), are heard as
    one: the louder masks the quieter, their modes merge, and their measurements are
    confounded. The planner's rewards model each source as measured alone, so on their own they
    lead the head to where every source is in front of it or behind it, where the ITD changes
    fastest, and so on one cone. This cost,
    ``λ Σ_i Σ_{s<s'} ω_s ω_s' exp(-(sin θ_{s,i} - sin θ_{s',i})² / 2 sin²δ)``, over the N steps
    i and the pairs of sources (θ the azimuth of each mean after step i, eq. (3)), keeps them on
    different cones.

    Attributes
    ----------
    means : ndarray, shape (S, 2), m
        The sources' means, head frame F_k.
    weights : ndarray, shape (S,)
        ``ω_s``.
    width : float, rad
        δ: sources in front this much apart in azimuth are one standard deviation apart.
    weight : float, nats
        λ: the cost of two sources on one cone, per step.
    """

    means: np.ndarray
    weights: np.ndarray
    width: float
    weight: float


def separation_cost(controls: Any, separation: Separation) -> Any:
    """The `Separation` cost of control sequences, generic over dual numbers.

    Parameters
    ----------
    controls : ndarray or Dual, shape (..., N, 3)
        m, m, rad.
    separation : Separation

    Returns
    -------
    ndarray or Dual, shape (...), nats
    """
    xp = array_namespace(controls)
    w = np.asarray(separation.weights, dtype=float)
    scale = np.sin(separation.width)
    points = [np.asarray(m, dtype=float) for m in separation.means]
    total = 0.0
    for i in range(controls.shape[-2]):
        points = [motion(x, controls[..., i, :]) for x in points]  # eq. (3)
        # sin θ = -e_y / |e|: the lateral coordinate of each source's cone of confusion
        lateral = [
            -x[..., 0] / xp.sqrt(x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1]) for x in points
        ]
        for s in range(len(points)):
            for t in range(s + 1, len(points)):
                ratio = (lateral[s] - lateral[t]) / scale
                total = total + (w[s] * w[t]) * xp.exp(-0.5 * ratio * ratio)
    return separation.weight * total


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
    separation : Separation, optional
        Its cost is added too; None or λ = 0: none.

    Attributes
    ----------
    n_values, n_gradients : int
        Control sequences evaluated so far (value alone, value and gradient).
    """

    def __init__(
        self,
        parts: Sequence[Any],
        weights: Sequence[float],
        goal: Goal | None = None,
        separation: Separation | None = None,
    ) -> None:
        self.parts = list(parts)
        self.weights = [float(w) for w in weights]
        if len(self.parts) != len(self.weights) or not self.parts:
            raise ValueError("give one weight per source, and at least one source")
        self.goal = goal if goal is not None and goal.weight > 0 else None
        self.separation = separation if separation is not None and separation.weight > 0 else None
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
        if self.separation is not None:
            total = total + separation_cost(np.asarray(controls, dtype=float), self.separation)
        return np.asarray(total)

    def with_gradient(self, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The cost and its gradient (..., N, 3), nats per m and per rad."""
        self.n_gradients += math.prod(np.shape(controls)[:-2])
        j_total = g_total = 0.0
        for part, w in zip(self.parts, self.weights, strict=True):
            j, g = part.with_gradient(controls)
            j_total, g_total = j_total + w * np.asarray(j), g_total + w * np.asarray(g)
        controls = np.asarray(controls, dtype=float)
        for extra in self._extras():  # the same forward-mode duals as the rewards'
            cost = extra(dual.seed(controls, batch_ndim=controls.ndim - 2))
            j_total = j_total + cost.value
            g_total = g_total + cost.deriv.reshape(controls.shape)
        return np.asarray(j_total), np.asarray(g_total)

    def _extras(self) -> list:
        """The costs beside the rewards: the goal's, the separation's."""
        out = []
        if self.goal is not None:
            out.append(lambda c: goal_cost(c, self.goal))
        if self.separation is not None:
            out.append(lambda c: separation_cost(c, self.separation))
        return out

    def goal_part(self, controls: np.ndarray) -> float:
        """The share of the cost at one sequence that is no reward (goal, separation), nats."""
        controls = np.asarray(controls, dtype=float)
        return float(sum(extra(controls) for extra in self._extras()))


def plan_sources(
    planner: Planner,
    sources: Sequence[tuple[Any, float]],
    pose: np.ndarray | None = None,
    warm: np.ndarray | None = None,
    rng: np.random.Generator | int | None = None,
    separation: tuple[float, float] = (0.0, 0.0),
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
    separation : (float, float)
        λ (nats) and δ (rad) of the `Separation` cost of sources in line; λ = 0: none.

    Returns
    -------
    Plan
        ``expected_entropy`` is ``Σ_s ω_s J_s`` at the plan (without the separation's cost);
        ``entropy`` ``Σ_s ω_s H_s`` of the beliefs planned from.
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
    means = np.array([_aim(part) for part in parts])
    apart = None
    if separation[0] > 0 and len(parts) > 1:
        apart = Separation(means, weights, float(separation[1]), float(separation[0]))
    objective = SummedObjective(parts, weights, goal, apart)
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
