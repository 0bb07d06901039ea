"""The closed loop in model mode: determinism, strategies, open loop, and the entropy story."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from binsim_loop.estimation import ukf
from binsim_loop.estimation.gmukf import Mixture
from binsim_loop.geometry import Rectangle, motion, pose_after_control, world_to_head
from binsim_loop.scenario import load_scenario
from binsim_loop.simulation.build import (
    planner_from_scenario,
    prior_from_scenario,
    scene_from_scenario,
    strategy_from_scenario,
)
from binsim_loop.simulation.loop import run_loop
from binsim_loop.simulation.records import StepLog
from binsim_loop.simulation.scene import itd_model_for, run_scenario

ROOT = Path(__file__).resolve().parents[1]
FIG3 = ROOT / "scenarios" / "paper_fig3.toml"


def run(*overrides):
    return run_scenario(load_scenario(FIG3, list(overrides)))


def test_same_seed_same_numbers():
    a, b = run("seed=5").record, run("seed=5").record
    np.testing.assert_array_equal(a.estimate_world, b.estimate_world)
    np.testing.assert_array_equal(a.control, b.control)
    c = run("seed=6").record
    assert not np.array_equal(c.estimate_world[-1], a.estimate_world[-1])


def test_head_moves_by_the_applied_controls():
    record = run("planner.strategy=random", "seed=3").record
    p = load_scenario(FIG3).planner
    r_max, phi_max = p.r_max, np.deg2rad(p.phi_max_deg)
    pose = record.pose[0]
    for k in range(record.steps):
        u = record.control[k]
        assert np.hypot(u[0], u[1]) <= r_max + 1e-9 and abs(u[2]) <= phi_max + 1e-9
        pose = pose_after_control(pose, u)
        np.testing.assert_allclose(record.pose[k + 1], pose, atol=1e-12)


def test_planning_learns_more_than_standing_still():
    static = np.mean(
        [run("planner.strategy=static", f"seed={s}").record.final_entropy for s in range(4)]
    )
    nstep = np.mean([run("planner.horizon=1", f"seed={s}").record.final_entropy for s in range(4)])
    assert nstep < static - 0.5


def test_rotate_toward_turns_to_the_estimate():
    first = run("planner.strategy=rotate_toward").record.control[0]
    # the prior mean is 45 deg to the left: the head turns left by the full 15 deg
    assert first[2] == pytest.approx(-np.deg2rad(15))
    assert first[0] == first[1] == 0


def test_first_step_entropy_does_not_depend_on_the_draws():
    """At k = 1 the entropy is the same for every seed: the first control ignores z."""
    h1 = {round(run(f"seed={s}").record.entropy[1], 9) for s in range(3)}
    assert len(h1) == 1


def test_open_loop_plan_is_applied_as_planned():
    record = run("planner.horizon=7", "planner.receding=false").record
    controls = record.control[:-1]
    assert np.isfinite(controls).all() and len(controls) == 7
    assert len(set(record.expected_entropy[:-1])) == 1  # one plan, one J_7


def test_model_mode_filter_matches_a_hand_run_srukf():
    """Replay the loop's controls and noise draws through ukf.predict / ukf.update by hand."""
    scenario = load_scenario(FIG3, ["planner.strategy=random", "seed=11"])
    record = run_scenario(scenario).record
    model = itd_model_for(scenario)
    p, q = scenario.planner, scenario.filter.q_std_m
    params = ukf.UnscentedParams(p.ut_alpha, p.ut_beta, p.ut_kappa)
    noise_std = p.itd_noise_us * 1e-6
    _, noise_seq = np.random.SeedSequence(11).spawn(2)
    noise = np.random.default_rng(noise_seq)
    mean = np.array(scenario.prior.mean)
    sqrt_cov = np.linalg.cholesky(np.array(scenario.prior.cov))
    x = world_to_head(np.array(scenario.source.position), np.zeros(3))
    for control in record.control[:-1]:
        x = motion(x, control)
        mean, sqrt_cov = ukf.predict(mean, sqrt_cov, control, q * np.eye(2), params)
        z = model.of_position(x) + noise_std * noise.standard_normal()
        mean, sqrt_cov, _ = ukf.update(mean, sqrt_cov, z, model.of_position, noise_std**2, params)
    assert record.final_entropy == pytest.approx(float(ukf.entropy(sqrt_cov)), abs=1e-12)


def test_the_head_stays_on_the_floor():
    """A floor 0.25 m around the start: steps towards the source are cut at its edge."""
    scenario = load_scenario(FIG3, ["planner.horizon=3", "run.steps=15", "seed=2"])
    square = Rectangle(np.array([-0.25, -0.25]), np.eye(2), np.array([0.5, 0.5]))
    free = scene_from_scenario(scenario)
    prior = prior_from_scenario(scenario)
    planner = planner_from_scenario(scenario)

    def poses(scene, knows_floor=False):
        strategy = strategy_from_scenario(scenario)
        if knows_floor:
            limits = replace(planner.limits, floor=scene.floor)
            strategy = replace(strategy, planner=replace(planner, limits=limits))
        record = run_loop(scene, strategy, prior, scenario.run.steps, seed=2)
        return record, record.pose

    _, wandering = poses(free)
    assert not square.contains(wandering[:, :2]).all()  # without a floor the head leaves it
    record, kept = poses(replace(free, floor=square))
    assert square.contains(kept[:, :2], tol=1e-12).all()
    local = kept[:, :2] - square.corner
    assert np.any(np.isclose(local, 0.0, atol=1e-12) | np.isclose(local, 0.5, atol=1e-12))
    assert record.steps_cut > 0 and not record.step_cut[-1]  # a planner blind to the floor
    planned, inside = poses(replace(free, floor=square), knows_floor=True)  # no step cut
    assert square.contains(inside[:, :2], tol=1e-9).all() and planned.steps_cut == 0
    # the recorded controls are the motions that happened (the filter was told those)
    for k in range(record.steps):
        np.testing.assert_allclose(
            record.pose[k + 1], pose_after_control(record.pose[k], record.control[k]), atol=1e-12
        )


def test_mixture_entropy_is_the_moment_matched_gaussians():
    """Two equal Gaussians at ±d along z: the whole belief's covariance is σ²I + diag(0, d²)."""
    sigma, d = 0.05, 0.8
    mixture = Mixture(
        np.array([0.5, 0.5]),
        np.array([[0.0, 1.0 + d], [0.0, 1.0 - d]]),
        np.tile(sigma * np.eye(2), (2, 1, 1)),
    )
    cov = sigma**2 * np.eye(2)
    log = StepLog(np.zeros(2))
    log.add(0.0, np.zeros(3), mixture.means[0], cov, np.zeros(3), 0, 0, mixture=mixture)
    log.add(1.0, np.zeros(3), np.zeros(2), cov)
    rec = log.build(0.0)
    expected = 1 + np.log(2 * np.pi) + 0.5 * np.log(sigma**2 * (sigma**2 + d**2))  # eq. (4)
    assert rec.mixture_entropy[0] == pytest.approx(expected, abs=1e-12)
    assert rec.entropy[0] == pytest.approx(float(ukf.gaussian_entropy(cov)), abs=1e-12)
    assert rec.components[0] == 2
    assert rec.mixture_entropy[1] == rec.entropy[1] and rec.components[1] == 1


class _Returns:
    """A strategy of one's own that returns what it is given."""

    def __init__(self, out):
        self.out = out

    def controls(self, belief, pose, rng):
        return self.out


@pytest.mark.parametrize(
    "out, says",
    [
        (np.zeros((1, 2)), r"_Returns.controls returned shape \(1, 2\)"),
        (np.zeros((0, 3)), r"shape \(0, 3\)"),
        ([[0.0, np.nan, 0.0]], "not finite"),
    ],
)
def test_a_strategy_of_ones_own_that_returns_no_controls_is_named(out, says):
    scenario = load_scenario(FIG3, ["run.steps=2"])
    scene, prior = scene_from_scenario(scenario), prior_from_scenario(scenario)
    with pytest.raises(ValueError, match=says):
        run_loop(scene, _Returns(out), prior, steps=2, seed=1)


def test_a_strategy_of_ones_own_is_applied_as_given():
    """One control of shape (3,) is one step; the loop applies it unclipped (step 0.5 m)."""
    scenario = load_scenario(FIG3, ["run.steps=2"])
    scene, prior = scene_from_scenario(scenario), prior_from_scenario(scenario)
    record = run_loop(scene, _Returns(np.array([0.0, 0.5, 0.0])), prior, steps=2, seed=1)
    np.testing.assert_allclose(record.control[:2], [[0.0, 0.5, 0.0]] * 2)
    np.testing.assert_allclose(
        record.pose[2], pose_after_control(record.pose[1], record.control[1])
    )
