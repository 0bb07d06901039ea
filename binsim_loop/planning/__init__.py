"""The N-step planner: the expected-entropy rewards and their projected-gradient optimum.

- `planner`: the `Planner` (``plan(belief, pose, warm, rng) -> Plan``), its
  `OptimiserSettings`, and `plan_controls` / `plan_controls_mixture` as functions;
- `rewards`: the rewards, J_N of eqs. (8)-(9) and the entropy the UKF will have, on dual numbers
  (`expected_entropy`, `value_and_gradient`); `kernel`: the same on floats, with the adjoint
  gradient; `sigma_layout`: the sigma-point trajectories both expand into;
- `admissible`: the admissible set of eq. (14) (`ControlLimits`), with walls (`FloorInFrame`)
  and a keep-out disc (`KeepOut`), and its projection;
- `optimiser`: the generic projected quasi-Newton descent the planner runs;
- `objective`: the cost it minimises (the weight-averaged reward plus the goal's);
- `goal`: the cost of ending a plan far from a `Goal`;
- `measurement`: h and R of eq. (2), the `MeasurementModel`.
"""

from binsim_loop.planning.admissible import (
    ControlLimits,
    FloorInFrame,
    KeepOut,
    admissible,
    project_controls,
    random_admissible_controls,
)
from binsim_loop.planning.goal import Goal, goal_cost
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.multi import plan_sources
from binsim_loop.planning.objective import Objective
from binsim_loop.planning.planner import (
    OptimiserSettings,
    Plan,
    Planner,
    plan_controls,
    plan_controls_mixture,
)
from binsim_loop.planning.rewards import (
    REWARDS,
    Reward,
    expected_entropy,
    filter_expected_entropy,
    paper_expected_entropy,
    reward_function,
    value_and_gradient,
)

__all__ = [
    "REWARDS",
    "ControlLimits",
    "FloorInFrame",
    "Goal",
    "KeepOut",
    "MeasurementModel",
    "Objective",
    "OptimiserSettings",
    "Plan",
    "Planner",
    "Reward",
    "admissible",
    "expected_entropy",
    "filter_expected_entropy",
    "goal_cost",
    "paper_expected_entropy",
    "plan_controls",
    "plan_controls_mixture",
    "plan_sources",
    "project_controls",
    "random_admissible_controls",
    "reward_function",
    "value_and_gradient",
]
