"""The N-step-ahead planner: the admissible sequence minimising an expected entropy, eqs. (13)-(14).

A `Planner` holds what a plan depends on besides the belief: the reward
(`binsim_loop.planning.rewards`: the paper's J_N of eqs. (8)-(9), or the entropy the UKF will
have), the horizon N, the admissible set (`ControlLimits`, with walls and a keep-out disc), the
measurement model, the optimiser's settings, a goal and the sigma-point parameters.
`Planner.plan` minimises the reward over ``(T × R)^N``, ``T = {|T| ≤ r_max}``,
``R = {|φ| ≤ φ_max}``, from a Gaussian or a Gaussian mixture:

1. **Starts.** The previous plan (``warm``) if given, and the lowest of a screen of the zero
   sequence, towards the belief, ± full rotation and seeded random sequences, in one batched
   float pass (which for N ≤ `SCREEN_GRADIENT_MAX_N` also gives the starts' gradients;
   `binsim_loop.planning.optimiser.screen`).
2. **Descent.** Projected quasi-Newton descent from those starts in lockstep, in the scaled
   variables ``(T_y/r_max, T_z/r_max, φ/φ_max)`` where the admissible set is the unit disc ×
   [-1, 1] and the projection of eq. (14) is unchanged (`binsim_loop.planning.optimiser.minimise`).
   Values and gradients come from the float kernel with its reverse-mode gradient
   (`binsim_loop.planning.kernel`); the forward-mode dual numbers through the reward's own code
   (`binsim_loop.planning.rewards.value_and_gradient`) are the reference it is tested against,
   and what a callable reward runs on.
3. **Polish.** For N = 2, a derivative-free random search around the answer
   (`binsim_loop.planning.optimiser.polish`).

The returned plan is never worse than the zero sequence (checked explicitly). A mixture is
scored by the weight-averaged reward of its components (`binsim_loop.planning.objective`).

`plan_controls` and `plan_controls_mixture` are the same planner as functions of a mean and
covariance, or of a mixture, with the seed of the random starts given directly.
"""

from __future__ import annotations

import operator
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from binsim_loop.estimation.ukf import DEFAULT_PARAMS, UnscentedParams, entropy
from binsim_loop.gaussian import Gaussian
from binsim_loop.geometry import motion
from binsim_loop.planning.admissible import (
    ControlLimits,
    admissible,
    project_controls,
    random_admissible_controls,
)
from binsim_loop.planning.goal import Goal
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.objective import Objective
from binsim_loop.planning.optimiser import DescentSettings, ScreenResult, minimise, polish, screen
from binsim_loop.planning.rewards import (
    Reward,
    expected_entropy,
    reward_function,
)

__all__ = [
    "ControlLimits",
    "OptimiserSettings",
    "Plan",
    "Planner",
    "admissible",
    "expected_entropy",
    "plan_controls",
    "plan_controls_mixture",
    "project_controls",
    "random_admissible_controls",
]

#: The paper's admissible set on an unbounded plane: 0.1 m and 15° per step.
PLANE = ControlLimits()

#: Default iteration limits (`OptimiserSettings.max_iterations`).
MAX_ITERATIONS = 40
MAX_ITERATIONS_N2 = 2

#: Default stopping tolerances (`OptimiserSettings.ftol_nats`), nats, for N ≤ 2 and N ≥ 3.
FTOL_SHORT = 1e-4
FTOL_LONG = 1e-3

#: Multiples of the quasi-Newton and of the Barzilai-Borwein moves tried at each iteration,
#: for N = 2 and otherwise. A pass of the kernel costs nearly the same for 2 or 18 sequences
#: (its time is per operation, not per number), so six trial points per start are as cheap as
#: two and save iterations; for N = 2 the screen and the polish decide (and the lateral
#: regression priors of ``tests/test_planner_optimise.py`` want the plain pair).
TRIAL_SCALES_N2 = ((1.0,), (1.0,))
TRIAL_SCALES = ((0.5, 1.0, 2.0), (0.3, 1.0, 3.0))

#: The screen's pass also gives the starts' gradients (sparing the descent its first pass) up
#: to this horizon and this many random sequences: there a pass costs per operation, hardly
#: per sequence (measured in ``benchmarks/planner.py``; not for N = 2's `SCREEN_N2`).
SCREEN_GRADIENT_MAX_N = 3
SCREEN_GRADIENT_MAX = 64

#: Random sequences screened for N = 2 (the lateral beliefs of the regression test need it).
SCREEN_N2 = 1024
#: Samples per round of the derivative-free polish, used by default for N = 2.
POLISH_SAMPLES = 64


@dataclass(frozen=True)
class OptimiserSettings:
    """How the planner searches (defaults measured in ``benchmarks/planner.py``).

    Attributes
    ----------
    n_starts : int
        Starts of the local descent besides the warm start (always one if given): the lowest
        of a screen of the zero sequence, towards the belief, ± full rotation and ``n_screen``
        seeded random admissible sequences, in one batched float pass (with the gradients the
        descent starts from, for N ≤ `SCREEN_GRADIENT_MAX_N` and ``n_screen`` ≤
        `SCREEN_GRADIENT_MAX`).
    n_screen : int or None
        Random sequences screened; None: `SCREEN_N2` for N = 2, else
        ``min(64, max(32, 4096 // N³))`` (the reward is rugged where sigma points cross the
        Woodworth kink, so a cheap global screen matters most for short horizons).
    max_iterations : int or None
        Projected-gradient iterations at most; None: `MAX_ITERATIONS_N2` for N = 2 (the
        polish that follows finds the bottom of the crease, measured in
        ``benchmarks/planner.py``), else `MAX_ITERATIONS`.
    ftol_nats : float or None, nats
        Stopping rule: stop when the best value over all starts improved by less than
        ``ftol_nats`` over the last ``n_stall`` iterations (a start also stops when its steps
        become negligible). None: `FTOL_SHORT` for N ≤ 2 (where the polish needs the descent
        converged), `FTOL_LONG` otherwise (with six trial moves per iteration the looser rule
        ends lower on average, measured in ``benchmarks/planner.py``).
    n_stall : int or None
        Window of the stopping rule, iterations; None: 2 for N = 1 (three variables: the
        quasi-Newton steps have converged by then), else 3. The run also stops when the last
        iteration gained less than ``ftol_nats`` and the quasi-Newton model of the leading
        start, ``½ g_fᵀ H g_f``, promises less than ``ftol_nats`` more.
    n_backtracks : int
        Shorter steps (halving) tried on each arc when no trial move is acceptable.
    armijo : float
        Sufficient-decrease constant σ of the Armijo rule.
    n_memory : int
        Length of the non-monotone Armijo reference (max of the last values); 1 makes the line
        search monotone.
    keep_after : int
        After this many iterations only the best start goes on (the cost of an iteration
        grows with the number of starts).
    n_polish : int or None
        Samples per round of a derivative-free polish of the answer
        (`binsim_loop.planning.optimiser.polish`); None: `POLISH_SAMPLES` for N = 2 (lateral
        beliefs put the minimum on creases of the reward, where the gradient steps zig-zag)
        and none otherwise.
    fast_kernel : bool
        Evaluate the named rewards on the float kernel with its reverse-mode gradient
        (`binsim_loop.planning.kernel`); False: on the dual-number reference (the same numbers
        to rounding, several times slower).
    """

    n_starts: int = 3
    n_screen: int | None = None
    max_iterations: int | None = None
    ftol_nats: float | None = None
    n_stall: int | None = None
    n_backtracks: int = 6
    armijo: float = 1e-4
    n_memory: int = 5
    keep_after: int = 3
    n_polish: int | None = None
    fast_kernel: bool = True

    def descent(self, horizon: int) -> DescentSettings:
        """The descent's settings for a horizon N, the defaults (None) resolved."""
        n_stall = (2 if horizon == 1 else 3) if self.n_stall is None else self.n_stall
        ftol = self.ftol_nats
        if ftol is None:
            ftol = FTOL_SHORT if horizon <= 2 else FTOL_LONG
        max_iterations = self.max_iterations
        if max_iterations is None:
            max_iterations = MAX_ITERATIONS_N2 if horizon == 2 else MAX_ITERATIONS
        newton_scales, gradient_scales = TRIAL_SCALES_N2 if horizon == 2 else TRIAL_SCALES
        return DescentSettings(
            max_iterations=max_iterations,
            ftol=ftol,
            n_stall=n_stall,
            n_backtracks=self.n_backtracks,
            armijo=self.armijo,
            n_memory=self.n_memory,
            keep_after=self.keep_after,
            newton_scales=newton_scales,
            gradient_scales=gradient_scales,
        )

    def screen_size(self, horizon: int) -> int:
        """The random sequences screened for a horizon N (``n_screen`` resolved)."""
        if self.n_screen is not None:
            return self.n_screen
        # N = 2 is cheap to evaluate in bulk and, on lateral beliefs, creased enough that a
        # small screen misses the best basin; see `polish_samples`
        return SCREEN_N2 if horizon == 2 else min(64, max(32, 4096 // horizon**3))

    def polish_samples(self, horizon: int) -> int:
        """Samples per round of the polish for a horizon N (``n_polish`` resolved; 0: none)."""
        if self.n_polish is not None:
            return self.n_polish
        return POLISH_SAMPLES if horizon == 2 else 0


@dataclass(frozen=True)
class Plan:
    """Result of one planning call.

    Attributes
    ----------
    controls : ndarray, shape (N, 3)
        Optimal sequence ``(T_y, T_z, φ)`` per step, m, m, rad; admissible.
    expected_entropy : float, nats
        The reward's value at the returned sequence: the expected entropy after N steps.
    entropy : float, nats
        Entropy of the belief planned from, eq. (4) (for a mixture: the weight-averaged
        entropy of its components).
    iterations : int
        Projected-gradient iterations (of the start that won).
    ms : float
        Wall-clock time of the call, milliseconds.
    gradient : ndarray, shape (N, 3)
        Gradient of the reward at the returned controls (nats per m, per m, per rad).
    reward : str
        Name of the reward (``"paper"``, ``"filter"``, or a callable's name).
    value_evaluations : int
        Control sequences whose value alone was computed (screen, line searches, polish).
    gradient_evaluations : int
        Control sequences whose value and gradient were computed.
    goal_cost : float, nats
        The goal's share of the cost minimised (0 without a goal); ``expected_entropy`` is the
        reward alone.
    """

    controls: np.ndarray
    expected_entropy: float
    entropy: float
    iterations: int
    ms: float
    gradient: np.ndarray
    reward: str = "paper"
    value_evaluations: int = 0
    gradient_evaluations: int = 0
    goal_cost: float = 0.0


@dataclass(frozen=True, kw_only=True)
class Planner:
    """The N-step-ahead planner of eqs. (13)-(14): what a plan depends on besides the belief.

    Parameters
    ----------
    reward : {"paper", "filter"} or callable
        `binsim_loop.planning.rewards.paper_expected_entropy` (J_N of eqs. (8)-(9)),
        `binsim_loop.planning.rewards.filter_expected_entropy` (the entropy the UKF will have),
        or a callable with their signature (`binsim_loop.planning.rewards.Reward`).
    horizon : int
        N ≥ 1, the number of controls planned.
    limits : ControlLimits
        The admissible set of eq. (14) per step, with the floor and a keep-out disc if any.
    measurement : MeasurementModel
        h and R of eq. (2); default `MeasurementModel.default` (Woodworth, 30 µs).
    optimiser : OptimiserSettings
        How the minimum is searched for.
    goal : Goal, optional
        A position to reach and its weight λ: the cost minimised becomes the reward plus
        ``λ d_ε(p_N, g)`` (`binsim_loop.planning.goal`). None, or λ = 0: the reward alone,
        exactly.
    params : UnscentedParams
        Sigma points of every unscented transform inside the reward.

    Notes
    -----
    **Frames.** The belief and the warm start are in the head frame F_k where the plan starts.
    ``limits.floor`` and ``goal`` are in the frame of the ``pose`` given to `plan`: the world
    frame F_0 with a pose, F_k itself without one. ``limits.keep_out``, a disc around the
    believed source, is in F_k like the belief.

    Examples
    --------
    >>> import numpy as np
    >>> from binsim_loop import Gaussian, Planner
    >>> planner = Planner(horizon=3)
    >>> belief = Gaussian([1.06, 1.06], [[0.126, 0.124], [0.124, 0.126]])
    >>> plan = planner.plan(belief)
    >>> plan.controls.shape  # (T_y m, T_z m, phi rad) for each of the N steps
    (3, 3)
    >>> print(f"{plan.entropy:.3f} nats now, {plan.expected_entropy:.3f} expected after 3 steps")
    -0.963 nats now, -2.110 expected after 3 steps
    """

    reward: str | Reward = "paper"
    horizon: int = 3
    limits: ControlLimits = PLANE
    measurement: MeasurementModel = field(default_factory=MeasurementModel.default)
    optimiser: OptimiserSettings = OptimiserSettings()
    goal: Goal | None = None
    params: UnscentedParams = DEFAULT_PARAMS

    def __post_init__(self) -> None:
        horizon = operator.index(self.horizon)
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        object.__setattr__(self, "horizon", horizon)
        reward_function(self.reward)  # an unknown name fails here, not at the first plan

    def plan(
        self,
        belief: Any,
        pose: np.ndarray | None = None,
        warm: np.ndarray | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> Plan:
        """The admissible sequence of N controls minimising the expected entropy from ``belief``.

        Parameters
        ----------
        belief : Gaussian or mixture
            A Gaussian (`binsim_loop.gaussian.Gaussian`, or any object with ``mean`` (2,) m and
            ``cov`` (2, 2) m²), or a Gaussian mixture: any object with ``weights`` (c,),
            ``means`` (c, 2) m and ``sqrt_covs`` (c, 2, 2) m (lower Cholesky factors), as
            `binsim_loop.estimation.gmukf.Mixture` has. Head frame F_k. A mixture is scored by
            the weight-averaged reward of its components; one of a single component plans as
            its Gaussian does.
        pose : ndarray, shape (3,), optional
            The head's pose ``(y, z, heading)`` (m, m, rad) in the world frame F_0 in which
            ``limits.floor`` and ``goal`` are given; they are seen from it. None: they are in
            F_k already.
        warm : ndarray, shape (N, 3), optional
            A warm start (e.g. the previous plan shifted by one step), m, m, rad; projected
            onto the admissible set and always one of the starts, so the plan is never worse.
        rng : numpy.random.Generator or int, optional
            The randomness of the random starts (and of the polish). A generator gives one
            draw, the seed ``int(rng.integers(2**31))``, as the closed loop draws it; an int
            is that seed; None is the seed 0. The same seed gives the same plan.

        Returns
        -------
        Plan
            Never worse than the zero sequence (doing nothing).

        Examples
        --------
        >>> import numpy as np
        >>> from binsim_loop import Gaussian, Planner
        >>> belief = Gaussian([1.0, 1.2], [[0.1, 0.02], [0.02, 0.1]])
        >>> plan = Planner(horizon=2, reward="filter").plan(belief, rng=np.random.default_rng(1))
        >>> print(f"{plan.entropy:.3f} nats now, {plan.expected_entropy:.3f} expected after 2 steps")
        0.515 nats now, -1.064 expected after 2 steps
        >>> np.hypot(plan.controls[:, 0], plan.controls[:, 1]).round(6)  # |T| per step, m
        array([0.1, 0.1])
        >>> np.rad2deg(plan.controls[:, 2]).round(6)  # φ per step, deg: to the left, at the limit
        array([-15., -15.])
        """
        limits, goal = self._seen_from(pose)
        weights, means, sqrt_covs = _components(belief)
        return self._search(weights, means, sqrt_covs, limits, goal, warm, _starts_rng(rng))

    def plan_objective(
        self,
        objective: Any,
        aim: np.ndarray,
        entropy: float,
        pose: np.ndarray | None = None,
        warm: np.ndarray | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> Plan:
        """The admissible sequence of N controls minimising any objective, as `plan` searches.

        What `plan` does after building its `Objective` from a belief: the same starts,
        descent and polish, over this planner's limits (seen from ``pose``). For objectives
        of one's own, e.g. the sum over several sources of `binsim_loop.planning.multi`.

        Parameters
        ----------
        objective : object
            As `Objective`: called on controls (..., N, 3) (m, m, rad) it gives their cost
            (nats); ``with_gradient`` also the gradient; ``goal_part`` the goal's share of the
            cost at one sequence; ``n_values`` and ``n_gradients`` count the sequences.
        aim : ndarray, shape (2,), m
            Where the "towards the belief" start heads (head frame F_k).
        entropy : float, nats
            The entropy of what is planned from (the `Plan`'s ``entropy``).
        pose, warm, rng
            As in `plan`.

        Returns
        -------
        Plan
        """
        limits, _ = self._seen_from(pose)
        return self._minimise(objective, aim, entropy, limits, warm, _starts_rng(rng))

    def _seen_from(self, pose: np.ndarray | None) -> tuple[ControlLimits, Goal | None]:
        """The limits and the goal in the head frame of ``pose`` (as given without one)."""
        limits, goal = self.limits, self.goal
        if pose is not None:
            pose = np.asarray(pose, dtype=float)
            limits = limits.seen_from(pose)
            goal = None if goal is None else goal.seen_from(pose)
        return limits, goal

    def objective(self, belief: Any, pose: np.ndarray | None = None) -> Objective:
        """The cost `plan` minimises for ``belief`` (and ``pose``), on control sequences.

        Parameters
        ----------
        belief, pose
            As in `plan`.

        Returns
        -------
        Objective
            Its call gives the cost of sequences (..., N, 3) (m, m, rad) in nats; its
            ``with_gradient`` also the gradient.
        """
        goal = self.goal
        if pose is not None and goal is not None:
            goal = goal.seen_from(np.asarray(pose, dtype=float))
        return self._objective(*_components(belief), goal)

    def _objective(self, weights, means, sqrt_covs, goal) -> Objective:
        return Objective(
            weights,
            means,
            sqrt_covs,
            self.measurement,
            self.params,
            self.reward,
            goal,
            self.optimiser.fast_kernel,
        )

    def _search(
        self,
        weights: np.ndarray,
        means: np.ndarray,
        sqrt_covs: np.ndarray,
        limits: ControlLimits,
        goal: Goal | None,
        warm: np.ndarray | None,
        rng: np.random.Generator,
    ) -> Plan:
        """Screen, descend, polish: the plan from a set of Gaussians, limits and goal in F_k."""
        objective = self._objective(weights, means, sqrt_covs, goal)
        aim = np.einsum("c,ci->i", weights, means)
        prior_entropy = float(np.sum(weights * np.asarray(entropy(sqrt_covs))))
        return self._minimise(objective, aim, prior_entropy, limits, warm, rng)

    def _minimise(
        self,
        objective: Any,
        aim: np.ndarray,
        prior_entropy: float,
        limits: ControlLimits,
        warm: np.ndarray | None,
        rng: np.random.Generator,
    ) -> Plan:
        """Screen, descend, polish: the plan minimising ``objective``, limits in F_k."""
        t0 = time.perf_counter()
        horizon, settings = self.horizon, self.optimiser
        extra = None
        if warm is not None:
            extra = limits.project(np.asarray(warm, float).reshape(horizon, 3))
        n_screen = settings.screen_size(horizon)
        pool = _starting_pool(aim, horizon, limits, n_screen, rng)
        fused = horizon <= SCREEN_GRADIENT_MAX_N and n_screen <= SCREEN_GRADIENT_MAX
        with_gradient = objective.with_gradient if fused else None
        chosen = screen(pool, settings.n_starts, objective, with_gradient, extra)
        controls, j_best, g_best, it_best = _descend(
            objective, chosen, limits, settings.descent(horizon)
        )
        n_polish = settings.polish_samples(horizon)
        if n_polish:
            controls, j_best, g_best = _polished(
                objective, limits, rng, n_polish, controls, j_best, g_best
            )
        if j_best > float(chosen.pool_values[0]):
            # never worse than doing nothing (the zero sequence, first of the pool, is screened
            # but may not be a start)
            controls = np.zeros((horizon, 3))
            j0, g0 = objective.with_gradient(controls)
            j_best, g_best, it_best = float(j0), g0, 0
        goal_part = objective.goal_part(controls)
        return Plan(
            controls=controls,
            expected_entropy=j_best - goal_part,
            entropy=prior_entropy,
            iterations=it_best,
            ms=1e3 * (time.perf_counter() - t0),
            gradient=g_best,
            reward=_reward_name(self.reward),
            value_evaluations=objective.n_values,
            gradient_evaluations=objective.n_gradients,
            goal_cost=goal_part,
        )


def _components(belief: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights (c,), means (c, 2) and lower Cholesky factors (c, 2, 2) of a belief."""
    if hasattr(belief, "sqrt_covs"):  # a mixture
        weights = np.asarray(belief.weights, dtype=float)
        means = np.asarray(belief.means, float)
        return weights / weights.sum(), means, np.asarray(belief.sqrt_covs, float)
    if not (hasattr(belief, "mean") and hasattr(belief, "cov")):
        raise TypeError(
            "belief must be a Gaussian (mean, cov) or a mixture (weights, means, sqrt_covs), "
            f"got {type(belief).__name__}"
        )
    mean = np.asarray(belief.mean, dtype=float)
    sqrt_cov = np.linalg.cholesky(np.asarray(belief.cov, dtype=float))
    return np.ones(1), mean[None], sqrt_cov[None]


def _starts_rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    """The generator of the random starts: see `Planner.plan`."""
    if rng is None:
        return np.random.default_rng(0)
    if isinstance(rng, np.random.Generator):
        return np.random.default_rng(int(rng.integers(2**31)))
    return np.random.default_rng(operator.index(rng))


def _towards_belief(mean: np.ndarray, horizon: int, r_max: float, phi_max: float) -> np.ndarray:
    # translate by r_max towards the estimate and turn towards its azimuth, step after step
    x = np.asarray(mean, dtype=float)
    out = np.zeros((horizon, 3))
    for step in range(horizon):
        dist = float(np.hypot(*x))
        t = x * min(r_max, 0.5 * dist) / max(dist, 1e-12)
        rest = x - t
        phi = float(np.clip(-np.arctan2(rest[0], rest[1]), -phi_max, phi_max))
        out[step] = (t[0], t[1], phi)
        x = motion(x, out[step])
    return out


def _starting_pool(
    aim: np.ndarray,
    horizon: int,
    limits: ControlLimits,
    n_screen: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """The screen's sequences, shape (4 + n_screen, N, 3), m, m, rad; the zero sequence first.

    The zero sequence, towards ``aim`` (the belief's mean), ± full rotation at every step and
    ``n_screen`` seeded random admissible sequences, kept on the floor and out of the keep-out
    disc by ``limits``.
    """
    r_max, phi_max = limits.r_max, limits.phi_max
    pool = np.concatenate(
        [
            np.zeros((1, horizon, 3)),
            _towards_belief(aim, horizon, r_max, phi_max)[None],
            np.tile([0.0, 0.0, phi_max], (1, horizon, 1)),
            np.tile([0.0, 0.0, -phi_max], (1, horizon, 1)),
            random_admissible_controls(rng, (n_screen, horizon), r_max, phi_max),
        ]
    )
    if limits.bounded:
        pool = limits.project(pool)
    return pool


def _descend(
    objective: Objective, chosen: ScreenResult, limits: ControlLimits, settings: DescentSettings
) -> tuple[np.ndarray, float, np.ndarray, int]:
    """The descent from the screen's starts, in the variables scaled by the limits.

    Returns
    -------
    controls : ndarray, shape (N, 3)
        The best point, m, m, rad (admissible).
    value : float, nats
    gradient : ndarray, shape (N, 3)
        nats per m, per m, per rad.
    iterations : int
    """
    scale = limits.scale

    def value(v):
        return objective(v * scale)

    def value_and_gradient(v):
        j, g = objective.with_gradient(v * scale)
        return j, g * scale

    initial = None
    if chosen.at_starts is not None:
        initial = (chosen.at_starts[0], chosen.at_starts[1] * scale)
    found = minimise(
        value,
        value_and_gradient,
        chosen.starts / scale,
        settings,
        project=limits.project_scaled,
        initial=initial,
    )
    best = int(np.argmin(found.values))
    controls = limits.project(found.points[best] * scale)
    gradient = found.gradients[best] / scale
    return controls, float(found.values[best]), gradient, int(found.iterations[best])


def _polished(
    objective: Objective,
    limits: ControlLimits,
    rng: np.random.Generator,
    n_polish: int,
    controls: np.ndarray,
    value: float,
    gradient: np.ndarray,
) -> tuple[np.ndarray, float, np.ndarray]:
    """The descent's answer polished by a random search, with its value and gradient.

    Lateral beliefs put the minimum on creases of the reward (sigma points crossing the
    Woodworth kink), where the gradient steps zig-zag short of it.
    """
    polished, j_polished = polish(
        controls, value, objective, limits.project, rng, n_polish, limits.scale
    )
    if j_polished < value:
        j_new, g_new = objective.with_gradient(polished)
        return polished, float(j_new), g_new
    return controls, value, gradient


def _reward_name(reward: str | Reward) -> str:
    return reward if isinstance(reward, str) else getattr(reward, "__name__", repr(reward))


def _seeded(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def plan_controls(
    mean: np.ndarray,
    cov: np.ndarray,
    horizon: int,
    measurement: MeasurementModel | None = None,
    limits: ControlLimits = PLANE,
    params: UnscentedParams = DEFAULT_PARAMS,
    *,
    reward: str | Reward = "paper",
    settings: OptimiserSettings = OptimiserSettings(),
    seed: int | np.random.Generator | None = 0,
    initial_controls: np.ndarray | None = None,
    goal: Goal | None = None,
) -> Plan:
    """`Planner.plan` from one Gaussian ``N(mean, cov)``, as a function.

    Parameters
    ----------
    mean : array_like, shape (2,), m
        Belief mean x̂_k in the head frame.
    cov : array_like, shape (2, 2), m²
        Belief covariance P_k.
    horizon : int
        N ≥ 1.
    measurement : MeasurementModel, optional
        h and R of eq. (2); default `MeasurementModel.default` (Woodworth, 30 µs).
    limits : ControlLimits
        The admissible set of eq. (14), its floor and keep-out disc in the head frame.
    params : UnscentedParams
        Sigma points of every unscented transform inside the reward.
    reward : {"paper", "filter"} or callable
        As `Planner.reward`.
    settings : OptimiserSettings
    seed : int, Generator or None
        Randomness of the random starts: a generator is used as it is, anything else seeds
        `numpy.random.default_rng` (None: fresh entropy).
    initial_controls : ndarray, shape (N, 3), optional
        A warm start, m, m, rad (`Planner.plan`'s ``warm``).
    goal : Goal, optional
        A position to reach, head frame, and its weight λ (`Planner.goal`).

    Returns
    -------
    Plan
        Never worse than the zero sequence (doing nothing).
    """
    weights, means, sqrt_covs = _components(Gaussian(mean, cov))
    planner = _planner(horizon, measurement, limits, params, reward, settings, goal)
    return planner._search(weights, means, sqrt_covs, limits, goal, initial_controls, _seeded(seed))


def plan_controls_mixture(
    mixture: Any,
    horizon: int,
    measurement: MeasurementModel | None = None,
    limits: ControlLimits = PLANE,
    params: UnscentedParams = DEFAULT_PARAMS,
    *,
    reward: str | Reward = "paper",
    settings: OptimiserSettings = OptimiserSettings(),
    seed: int | np.random.Generator | None = 0,
    initial_controls: np.ndarray | None = None,
    goal: Goal | None = None,
) -> Plan:
    """`Planner.plan` from a Gaussian mixture: minimise ``Σ_c w_c J(ū; x̂_c, P_c)``.

    Each component's reward is that of `plan_controls` (``reward``), the weights those of the
    mixture (normalised); the starts aim at the mixture's mean. Parameters as in
    `plan_controls`, with

    Parameters
    ----------
    mixture : Mixture
        Any object with ``weights`` (c,), ``means`` (c, 2) (m) and ``sqrt_covs`` (c, 2, 2)
        (m, lower Cholesky factors), head frame (`binsim_loop.estimation.gmukf.Mixture`).

    Returns
    -------
    Plan
    """
    weights, means, sqrt_covs = _components(mixture)
    planner = _planner(horizon, measurement, limits, params, reward, settings, goal)
    return planner._search(weights, means, sqrt_covs, limits, goal, initial_controls, _seeded(seed))


def _planner(horizon, measurement, limits, params, reward, settings, goal) -> Planner:
    return Planner(
        reward=reward,
        horizon=horizon,
        limits=limits,
        measurement=MeasurementModel.default() if measurement is None else measurement,
        optimiser=settings,
        goal=goal,
        params=params,
    )
