"""The closed loop in model mode: determinism, strategies, open loop, and the entropy story."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from binsim_loop.estimation import ukf
from binsim_loop.estimation.gmukf import Mixture
from binsim_loop.geometry import Rectangle, motion, pose_after_control, world_to_head
from binsim_loop.scenario import load_scenario
from binsim_loop.simulation.loop import _record, run_model_loop
from binsim_loop.simulation.scene import itd_model_for, loop_settings, run_scenario

ROOT = Path(__file__).resolve().parents[1]
FIG3 = ROOT / "scenarios" / "paper_fig3.toml"


def run(*overrides):
    return run_scenario(load_scenario(FIG3, list(overrides)))


def test_same_seed_same_numbers():
    a, b = run("seed=5"), run("seed=5")
    for ra, rb in zip(a.records, b.records, strict=True):
        np.testing.assert_array_equal(ra.estimate_world, rb.estimate_world)
        np.testing.assert_array_equal(ra.control, rb.control)
    c = run("seed=6")
    assert not np.array_equal(c.final.estimate_world, a.final.estimate_world)


def test_head_moves_by_the_applied_controls():
    result = run("planner.strategy=random", "seed=3")
    s = loop_settings(load_scenario(FIG3))
    pose = result.records[0].pose
    for prev, rec in zip(result.records, result.records[1:], strict=False):
        u = prev.control
        assert np.hypot(u[0], u[1]) <= s.r_max + 1e-9 and abs(u[2]) <= s.phi_max + 1e-9
        pose = pose_after_control(pose, u)
        np.testing.assert_allclose(rec.pose, pose, atol=1e-12)


def test_planning_learns_more_than_standing_still():
    static = np.mean([run("planner.strategy=static", f"seed={s}").final.entropy for s in range(4)])
    nstep = np.mean([run("planner.horizon=1", f"seed={s}").final.entropy for s in range(4)])
    assert nstep < static - 0.5


def test_rotate_toward_turns_to_the_estimate():
    first = run("planner.strategy=rotate_toward").records[0]
    # the prior mean is 45 deg to the left: the head turns left by the full 15 deg
    assert first.control[2] == pytest.approx(-np.deg2rad(15))
    assert first.control[0] == first.control[1] == 0


def test_first_step_entropy_does_not_depend_on_the_draws():
    """At k = 1 the entropy is the same for every seed: the first control ignores z."""
    h1 = {round(run(f"seed={s}").records[1].entropy, 9) for s in range(3)}
    assert len(h1) == 1


def test_open_loop_plan_is_applied_as_planned():
    result = run("planner.horizon=7", "planner.receding=false")
    controls = np.array([r.control for r in result.records[:-1]])
    assert np.isfinite(controls).all() and len(controls) == 7
    assert len({r.expected_entropy for r in result.records[:-1]}) == 1  # one plan, one J_7


def test_model_mode_filter_matches_a_hand_run_srukf():
    """Replay the loop's controls and noise draws through ukf.predict / ukf.update by hand."""
    scenario = load_scenario(FIG3, ["planner.strategy=random", "seed=11"])
    result = run_scenario(scenario)
    s = loop_settings(scenario)
    model = itd_model_for(scenario)
    _, noise_seq = np.random.SeedSequence(11).spawn(2)
    noise = np.random.default_rng(noise_seq)
    mean = np.array(scenario.prior.mean)
    sqrt_cov = np.linalg.cholesky(np.array(scenario.prior.cov))
    x = world_to_head(s.source_world, s.initial_pose)
    for rec in result.records[:-1]:
        x = motion(x, rec.control)
        mean, sqrt_cov = ukf.predict(mean, sqrt_cov, rec.control, s.sqrt_q, s.params)
        z = model.of_position(x) + s.itd_noise_s * noise.standard_normal()
        mean, sqrt_cov, _ = ukf.update(
            mean, sqrt_cov, z, model.of_position, s.itd_noise_s**2, s.params
        )
    assert result.final.entropy == pytest.approx(float(ukf.entropy(sqrt_cov)), abs=1e-12)


def test_the_head_stays_on_the_floor():
    """A floor 0.25 m around the start: steps towards the source are cut at its edge."""
    scenario = load_scenario(FIG3, ["planner.horizon=3", "run.steps=15", "seed=2"])
    square = Rectangle(np.array([-0.25, -0.25]), np.eye(2), np.array([0.5, 0.5]))
    free = loop_settings(scenario)
    prior = (np.array(scenario.prior.mean), np.array(scenario.prior.cov))
    model = itd_model_for(scenario)

    def poses(settings):
        result = run_model_loop(settings, model, *prior, seed=2)
        return result, np.array([r.pose for r in result.records])

    _, wandering = poses(free)
    assert not square.contains(wandering[:, :2]).all()  # without a floor the head leaves it
    result, kept = poses(replace(free, floor=square))
    assert square.contains(kept[:, :2], tol=1e-12).all()
    local = kept[:, :2] - square.corner
    assert np.any(np.isclose(local, 0.0, atol=1e-12) | np.isclose(local, 0.5, atol=1e-12))
    # the recorded controls are the motions that happened (the filter was told those)
    for prev, rec in zip(result.records, result.records[1:], strict=False):
        np.testing.assert_allclose(
            rec.pose, pose_after_control(prev.pose, prev.control), atol=1e-12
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
    rec = _record(
        0, 0.0, np.zeros(3), mixture.means[0], cov, np.zeros(2), np.zeros(3), 0, 0, mixture
    )
    expected = 1 + np.log(2 * np.pi) + 0.5 * np.log(sigma**2 * (sigma**2 + d**2))  # eq. (4)
    assert rec.mixture_entropy == pytest.approx(expected, abs=1e-12)
    assert rec.entropy == pytest.approx(float(ukf.gaussian_entropy(cov)), abs=1e-12)
    assert rec.components == 2
    single = _record(0, 0.0, np.zeros(3), np.zeros(2), cov, np.zeros(2), np.zeros(3), 0, 0)
    assert single.mixture_entropy == single.entropy and single.components == 1
