"""The cost the planner minimises: the weight-averaged reward of a set of Gaussians, plus a goal.

``J(ū) = Σ_c w_c J_reward(ū; x̂_c, P_c) + λ d_ε(p_N, g)``: the components' rewards
(`binsim_loop.planning.rewards`; one component for a Gaussian belief) and the goal's cost
(`binsim_loop.planning.goal`, none without a goal or with λ = 0), batched over control sequences,
with its gradient, and counted (how many sequences were evaluated, with or without gradients).
"""

from __future__ import annotations

import math

import numpy as np

from binsim_loop import dual
from binsim_loop.estimation.ukf import UnscentedParams
from binsim_loop.planning import kernel
from binsim_loop.planning.goal import Goal, goal_cost
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.rewards import Reward, reward_function, value_and_gradient

__all__ = ["Objective"]


def _accumulate(total: np.ndarray | None, weight: float, term: np.ndarray) -> np.ndarray:
    """``total + weight · term`` (``total`` None: the first term; a weight of one: no product)."""
    term = term if weight == 1.0 else weight * term
    return term if total is None else total + term


class Objective:
    """The weight-averaged reward of a set of Gaussians plus the goal's cost, counted.

    The named rewards run on the float kernel with its adjoint gradient
    (`binsim_loop.planning.kernel`) unless ``fast`` is false; a callable reward, or
    ``fast=False``, runs on the dual-number reference (`binsim_loop.planning.rewards`).

    Parameters
    ----------
    weights : array_like, shape (c,)
        The components' weights (summing to one).
    means : array_like, shape (c, 2), m
        Their means, head frame.
    sqrt_covs : array_like, shape (c, 2, 2), m
        Lower Cholesky factors of their covariances.
    measurement : MeasurementModel
        h and R of eq. (2).
    params : UnscentedParams
        Sigma points of every unscented transform inside the reward.
    reward : {"paper", "filter"} or callable
        The reward of each component (`binsim_loop.planning.rewards.expected_entropy`).
    goal : Goal, optional
        Adds ``λ d_ε(p_N, g)`` (`binsim_loop.planning.goal.goal_cost`); None or λ = 0: nothing.
    fast : bool
        Whether the named rewards run on the float kernel.

    Attributes
    ----------
    n_values : int
        Control sequences whose value alone was computed so far.
    n_gradients : int
        Control sequences whose value and gradient were computed so far.
    """

    def __init__(
        self,
        weights: np.ndarray,
        means: np.ndarray,
        sqrt_covs: np.ndarray,
        measurement: MeasurementModel,
        params: UnscentedParams,
        reward: str | Reward,
        goal: Goal | None = None,
        fast: bool = True,
    ) -> None:
        self.parts = list(zip(weights, means, sqrt_covs, strict=True))
        self.measurement, self.params = measurement, params
        self.reward = reward_function(reward)
        self.kernel = kernel.supports(reward) if fast else None
        if self.kernel is not None:  # each Gaussian's controls-free part, computed once
            self.beliefs = [kernel.Belief(m, s, measurement, params) for _, m, s in self.parts]
        self.goal = goal if goal is not None and goal.weight > 0 else None
        self.n_values = 0
        self.n_gradients = 0

    def __call__(self, controls: np.ndarray) -> np.ndarray:
        """The cost of control sequences.

        Parameters
        ----------
        controls : ndarray, shape (..., N, 3)
            m, m, rad.

        Returns
        -------
        ndarray, shape (...), nats
        """
        self.n_values += math.prod(np.shape(controls)[:-2])
        total = None
        for i, (w, m, s) in enumerate(self.parts):
            if self.kernel is not None:
                j = self.beliefs[i].value(controls, self.kernel)
            else:
                j = np.asarray(self.reward(controls, m, s, self.measurement, self.params))
            total = _accumulate(total, w, j)
        if self.goal is not None:
            total = total + goal_cost(np.asarray(controls, dtype=float), self.goal)
        return np.asarray(total)

    def with_gradient(self, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The cost of control sequences and its gradient.

        Parameters
        ----------
        controls : ndarray, shape (..., N, 3)
            m, m, rad.

        Returns
        -------
        value : ndarray, shape (...), nats
        gradient : ndarray, shape (..., N, 3)
            nats per m (translations) and per rad (rotations).
        """
        self.n_gradients += math.prod(np.shape(controls)[:-2])
        j_total = g_total = None
        for i, (w, m, s) in enumerate(self.parts):
            if self.kernel is not None:
                j, g = self.beliefs[i].value_and_gradient(controls, self.kernel)
            else:
                j, g = value_and_gradient(
                    controls, m, s, self.measurement, self.params, self.reward
                )
            j_total, g_total = _accumulate(j_total, w, j), _accumulate(g_total, w, g)
        if self.goal is not None:  # the same forward-mode duals as the reward's
            controls = np.asarray(controls, dtype=float)
            cost = goal_cost(dual.seed(controls, batch_ndim=controls.ndim - 2), self.goal)
            j_total = j_total + cost.value
            g_total = g_total + cost.deriv.reshape(controls.shape)
        return np.asarray(j_total), np.asarray(g_total)

    def goal_part(self, controls: np.ndarray) -> float:
        """The goal's share of the cost at one sequence (0 without a goal), nats."""
        return 0.0 if self.goal is None else float(goal_cost(controls, self.goal))
