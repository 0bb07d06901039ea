"""The loop's planning keeps no state between runs, and its receding-horizon warm start is used."""

import numpy as np

from binsim_loop.scenario import load_scenario, shipped_scenario
from binsim_loop.simulation import loop
from binsim_loop.simulation.scene import run_scenario
from binsim_loop.simulation.strategies import NStep


def test_no_module_level_plan_cache():
    assert not hasattr(loop, "_FIRST_PLANS")


def test_the_same_run_twice_plans_afresh_and_identically():
    """Regression: a process-wide cache of first plans replayed the first run's planner_ms at
    k = 0 in every later run (issue 10). Now each run plans its own first step."""
    scenario = load_scenario(shipped_scenario("paper_fig3.toml"), ["planner.horizon=2", "seed=3"])
    first, second = run_scenario(scenario).record, run_scenario(scenario).record
    np.testing.assert_array_equal(first.control, second.control)
    np.testing.assert_array_equal(first.entropy, second.entropy)
    assert first.planner_ms[0] > 0 and second.planner_ms[0] > 0


def test_receding_horizon_warm_start_is_the_shifted_previous_plan(monkeypatch):
    scenario = load_scenario(shipped_scenario("paper_fig3.toml"), ["planner.horizon=3"])
    seen = []
    real = NStep.plan

    def spy(self, belief, pose, warm, rng):
        out = real(self, belief, pose, warm, rng)
        seen.append((None if warm is None else warm.copy(), out.controls.copy()))
        return out

    monkeypatch.setattr(NStep, "plan", spy)
    run_scenario(scenario)
    assert seen[0][0] is None
    for (_, plan), (warm, _) in zip(seen[:-1], seen[1:], strict=True):
        np.testing.assert_array_equal(warm[:-1], plan[1:])
        np.testing.assert_array_equal(warm[-1], np.zeros(3))


def test_a_memo_keeps_the_first_plan_and_changes_no_result():
    """The first plan through a caller's memo: a second run reuses it, and both runs equal
    the same seeds run without a memo; a changed planner input is a different key."""
    from binsim_loop.simulation.memo import Memo

    fig3 = shipped_scenario("paper_fig3.toml")
    memo = Memo()
    for horizon, receding in ((7, "false"), (2, "true")):
        over = [f"planner.horizon={horizon}", f"planner.receding={receding}"]
        alone = [run_scenario(load_scenario(fig3, [*over, f"seed={s}"])).record for s in (1, 2)]
        kept = [
            run_scenario(load_scenario(fig3, [*over, f"seed={s}"]), memo=memo).record
            for s in (1, 2)
        ]
        for a, b in zip(alone, kept, strict=True):
            np.testing.assert_array_equal(a.control, b.control)
            np.testing.assert_array_equal(a.entropy, b.entropy)
            np.testing.assert_array_equal(a.expected_entropy, b.expected_entropy)
    assert len(memo) == 2  # one first plan per configuration
    run_scenario(load_scenario(fig3, ["planner.horizon=2", "planner.reward=filter"]), memo=memo)
    assert len(memo) == 3
