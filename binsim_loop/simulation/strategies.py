"""Strategies: how the head chooses its next motion, as objects.

A **strategy** is any object with

``controls(belief, pose, rng) -> ndarray (n, 3) or Decision``

given the belief (`binsim_loop.estimation.beliefs`), the head's pose ``(y, z, heading)`` in the
world frame F_0 (m, m, rad) and a `numpy.random.Generator` (the run's own stream): the controls
``(T_y, T_z, φ)`` (m, m, rad, head frame) of which the loop applies the first. It may return a
`Decision` to report what it expects (the planner's J_N). A strategy that keeps state over a
run (a plan being followed open loop, a warm start) defines ``start(memo)`` returning a fresh
per-run object with the same ``controls`` method; the strategy itself stays unchanged, so one
object serves every run of a batch and pickles to its workers.

Shipped: `NStep` (the paper's N-step planner, receding or open loop), `Static`, `Random`,
`RotateToward`.

Examples
--------
A strategy of one's own: always turn left by 10°.

>>> import numpy as np
>>> class TurnLeft:
...     def controls(self, belief, pose, rng):
...         return np.array([[0.0, 0.0, -np.deg2rad(10.0)]])
>>> from binsim_loop.simulation.strategies import decide
>>> decide(TurnLeft(), None, np.zeros(3), None).controls.shape
(1, 3)
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from binsim_loop.gaussian import Gaussian
from binsim_loop.geometry import azimuth
from binsim_loop.planning.admissible import KeepOut, random_admissible_controls
from binsim_loop.planning.multi import plan_sources
from binsim_loop.planning.planner import Planner
from binsim_loop.simulation.memo import Memo, fingerprint

__all__ = ["Decision", "NStep", "Random", "RotateToward", "Static", "decide", "start"]


@dataclass(frozen=True)
class Decision:
    """What a strategy decided at a step.

    Attributes
    ----------
    controls : ndarray, shape (n, 3)
        ``(T_y, T_z, φ)`` rows (m, m, rad), head frame; the first is applied.
    expected_entropy : float, nats
        What the strategy expects the entropy to be after its plan (NaN: it does not say).
    """

    controls: np.ndarray
    expected_entropy: float = float("nan")


def decide(strategy: Any, belief: Any, pose: np.ndarray, rng) -> Decision:
    """``strategy.controls(belief, pose, rng)`` as a `Decision` (controls of shape (n, 3))."""
    out = strategy.controls(belief, pose, rng)
    decision = out if isinstance(out, Decision) else Decision(out)
    controls = np.atleast_2d(np.asarray(decision.controls, dtype=float))
    if controls.ndim != 2 or controls.shape[0] == 0 or controls.shape[1] != 3:
        raise ValueError(
            f"{type(strategy).__name__}.controls returned shape {np.shape(decision.controls)}: "
            "the controls (T_y, T_z, phi) are of shape (n, 3), n >= 1"
        )
    if not np.all(np.isfinite(controls[0])):
        raise ValueError(f"{type(strategy).__name__}.controls returned {controls[0]}: not finite")
    return dataclasses.replace(decision, controls=controls)


def start(strategy: Any, memo: Memo | None = None) -> Any:
    """The per-run object of ``strategy``: ``strategy.start(memo)`` if it has one, else itself."""
    begin = getattr(strategy, "start", None)
    return strategy if begin is None else begin(memo)


@dataclass(frozen=True)
class Static:
    """Do not move."""

    def controls(self, belief, pose, rng) -> np.ndarray:
        """``(0, 0, 0)``."""
        return np.zeros((1, 3))


@dataclass(frozen=True)
class Random:
    """A control drawn uniformly from the admissible set of eq. (14), every step.

    Attributes
    ----------
    r_max : float, m
    phi_max : float, rad
    """

    r_max: float = 0.1
    phi_max: float = float(np.deg2rad(15.0))

    def controls(self, belief, pose, rng: np.random.Generator) -> np.ndarray:
        """One draw from ``rng``."""
        return random_admissible_controls(rng, (1,), self.r_max, self.phi_max)


@dataclass(frozen=True)
class RotateToward:
    """Turn towards the belief's mean, at most ``phi_max`` a step; no translation.

    Attributes
    ----------
    phi_max : float, rad
    """

    phi_max: float = float(np.deg2rad(15.0))

    def controls(self, belief, pose, rng) -> np.ndarray:
        """``(0, 0, clip(θ(mean)))``."""
        mean = belief.gaussian().mean
        theta = azimuth(mean[0], mean[1])
        return np.array([[0.0, 0.0, float(np.clip(theta, -self.phi_max, self.phi_max))]])


@dataclass(frozen=True, eq=False)
class NStep:
    """The paper's N-step-ahead planner: receding horizon, or one plan applied open loop.

    Attributes
    ----------
    planner : Planner
        Its limits' floor and its goal in the world frame F_0 (seen from the head's pose).
    receding : bool
        Re-plan every step, the previous plan shifted by one step (and a zero last control)
        as a warm start; False: plan once, apply the N controls, plan again.
    plan_on : {"mixture", "handoff"}
        Plan on the whole belief (its components' rewards weight-averaged) or on its hand-off
        Gaussian. A belief of one Gaussian plans on it either way.
    keep_out_m : float, m
        Keep the planned head this far from the belief's mean (0: no limit).
    separation : (float, float)
        With several sources: λ (nats) and δ (rad) of the cost of sources in line
        (`binsim_loop.planning.multi.Separation`); λ = 0: none.

    A belief of several sources (one with ``to_plan()``, as
    `binsim_loop.estimation.bank.SourceBank`) is planned for as the weighted sum of its
    sources' expected entropies (`binsim_loop.planning.multi.plan_sources`), each source
    planned on as a belief of its own would be; the head keeps out of a disc around the
    nearest of them.

    Notes
    -----
    The random starts of the plan at a run's step k are seeded by k alone
    (``default_rng(k)``), so runs that differ only in their measurements plan the same first
    control (the paper's Fig. 3 has no spread at k = 1). A ``memo`` given to `start` may keep
    the first plan for the next run, under a key holding every input of the plan
    (`binsim_loop.simulation.memo.fingerprint`); a run decides the same with or without it.
    """

    planner: Planner
    receding: bool = True
    plan_on: str = "mixture"
    keep_out_m: float = 0.0
    separation: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        if self.plan_on not in ("mixture", "handoff"):
            raise ValueError(f"plan_on must be 'mixture' or 'handoff', not {self.plan_on!r}")

    def start(self, memo: Memo | None = None) -> _NStepRun:
        """The per-run planner state (step count, plan being followed, warm start)."""
        return _NStepRun(self, memo)

    def controls(self, belief, pose, rng) -> Decision:
        """One plan from ``belief`` (the seed of its random starts drawn from ``rng``)."""
        return self.plan(belief, pose, None, rng)

    def plan(self, belief, pose, warm, rng) -> Decision:
        """The planner's N controls and J_N from ``belief`` at ``pose``, from ``warm``."""
        target, planner = self._setup(belief)
        if isinstance(target, tuple):  # several sources: (target, weight) each
            plan = plan_sources(planner, target, pose, warm, rng, self.separation)
        else:
            plan = planner.plan(target, pose=pose, warm=warm, rng=rng)
        return Decision(plan.controls, float(plan.expected_entropy))

    def _setup(self, belief) -> tuple[Any, Planner]:
        """What is planned on (the mixture or a Gaussian) and the planner with its keep-out.

        A belief of several sources gives a tuple of ``(target, weight)``.
        """
        to_plan = getattr(belief, "to_plan", None)
        if to_plan is not None:
            sources = to_plan()
            targets = tuple((self._target(b), w) for b, w in sources)
            means = np.array([b.gaussian().mean for b, _ in sources], dtype=float)
            nearest = means[int(np.argmin(np.hypot(means[:, 0], means[:, 1])))]
            return targets, self._kept_out(nearest)
        handoff = belief.gaussian()
        return self._target(belief), self._kept_out(np.array(handoff.mean, dtype=float))

    def _target(self, belief) -> Any:
        """A belief's mixture, or its hand-off Gaussian (see ``plan_on``)."""
        mixture = belief.mixture
        if self.plan_on == "mixture" and mixture is not None and len(mixture) > 1:
            return mixture
        return belief.gaussian()

    def _kept_out(self, center: np.ndarray) -> Planner:
        """The planner, its head kept ``keep_out_m`` from ``center`` (head frame F_k, m)."""
        planner = self.planner
        if self.keep_out_m > 0:
            keep_out = KeepOut(center, self.keep_out_m)
            limits = dataclasses.replace(planner.limits, keep_out=keep_out)
            planner = dataclasses.replace(planner, limits=limits)
        return planner


class _NStepRun:
    """`NStep` over one run: counts the steps, follows an open-loop plan, warm-starts."""

    def __init__(self, strategy: NStep, memo: Memo | None):
        self.strategy, self.memo = strategy, memo
        self.queue: np.ndarray | None = None
        self.expected = float("nan")
        self.k = 0

    def controls(self, belief, pose, rng) -> Decision:
        s = self.strategy
        self.k += 1
        if not s.receding and self.queue is not None and len(self.queue):
            u, self.queue = self.queue[0], self.queue[1:]
            return Decision(u[None, :], self.expected)
        warm = None
        if s.receding and self.queue is not None and s.planner.horizon > 1:
            warm = np.vstack([self.queue, np.zeros((1, 3))])
        step_rng = np.random.default_rng(self.k)

        def plan() -> Decision:
            decision = s.plan(belief, pose, warm, step_rng)
            decision.controls.flags.writeable = False  # shared through the memo: never written
            return decision

        if self.memo is not None and self.k == 1:
            seed = int(np.random.default_rng(self.k).integers(2**31))  # as plan() draws it
            target, planner = s._setup(belief)
            key = ("first_plan", fingerprint((planner, _belief_key(target), warm, seed, pose)))
            decision = self.memo.get(key, plan)
        else:
            decision = plan()
        controls = decision.controls.copy()
        self.queue, self.expected = controls[1:], decision.expected_entropy
        return Decision(controls, decision.expected_entropy)


def _belief_key(target) -> tuple:
    """The arrays a plan reads of what it plans on (a Gaussian, a mixture, or several)."""
    if isinstance(target, tuple):
        return ("sources", tuple((_belief_key(t), w) for t, w in target))
    if isinstance(target, Gaussian):
        return ("gaussian", target.mean, target.cov)
    return ("mixture", target.weights, target.means, target.sqrt_covs)


def timed(per_run: Any, belief, pose, rng) -> tuple[Decision, float]:
    """`decide` and the time it took, ms."""
    t0 = time.perf_counter()
    decision = decide(per_run, belief, pose, rng)
    return decision, (time.perf_counter() - t0) * 1e3
