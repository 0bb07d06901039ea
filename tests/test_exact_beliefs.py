"""The grid and particle beliefs against exact answers: the Kalman filter, a fixed-grid Bayes."""

import csv
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from binsim_loop import load_scenario, run_scenario, shipped_scenario
from binsim_loop.cli import main
from binsim_loop.cues.presence import Listening
from binsim_loop.estimation import GridBelief, ItdMeasurement, ParticleBelief
from binsim_loop.estimation.exact import Frame, log_likelihood
from binsim_loop.gaussian import Gaussian
from binsim_loop.geometry import azimuth, pose_after_control, rotation, world_to_head
from binsim_loop.planning import Planner


def load_check():
    """``tools/exact_bayes_check.py`` as a module."""
    path = Path(__file__).resolve().parents[1] / "tools" / "exact_bayes_check.py"
    spec = importlib.util.spec_from_file_location("exact_bayes_check", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


CHECK = load_check()
M0 = np.array([1.0, 1.5])
P0 = np.array([[0.3, 0.1], [0.1, 0.2]])
Q_STD = 0.02
R_STD = 0.1


def kalman_entropy(p):
    return 0.5 * np.log(np.linalg.det(2 * np.pi * np.e * p))


def linear_run(seed, make):
    """10 steps of a linear-Gaussian problem: the belief's entropy and mean, and the KF's."""
    rng = np.random.default_rng(seed)
    belief = make(seed)
    m, p = M0.copy(), P0.copy()
    x = rng.multivariate_normal(M0, P0)
    for k in range(10):
        u = np.array([0.05, -0.02, 0.3 * (-1) ** k])
        rot = rotation(u[2]).T
        m, p, x = rot @ (m - u[:2]), rot @ p @ rot.T + Q_STD**2 * np.eye(2), rot @ (x - u[:2])
        c = np.array([np.cos(0.7 * k), np.sin(0.7 * k)])
        z = c @ x + R_STD * rng.standard_normal()
        s = c @ p @ c + R_STD**2
        gain = p @ c / s
        m, p = m + gain * (z - c @ m), p - np.outer(gain, gain) * s
        belief = belief.predict(u).update(ItdMeasurement(z, lambda pts, c=c: pts @ c, R_STD**2))
    return belief, m, p


@pytest.mark.parametrize("seed", range(5))
def test_grid_is_the_kalman_filter_in_a_linear_gaussian_case(seed):
    belief, m, p = linear_run(seed, lambda s: GridBelief.from_gaussian(M0, P0, q_std_m=Q_STD))
    assert abs(belief.entropy - kalman_entropy(p)) < 0.01
    np.testing.assert_allclose(belief.mean, m, atol=2e-3)
    np.testing.assert_allclose(belief.cov, p, rtol=0.02, atol=1e-5)


def test_particles_are_the_kalman_filter_in_a_linear_gaussian_case():
    def make(seed):
        return ParticleBelief.from_gaussian(M0, P0, seed, q_std_m=Q_STD)

    errors = []
    for seed in range(20):
        belief, m, p = linear_run(seed, make)
        errors.append(belief.entropy - kalman_entropy(p))
        d = belief.mean - m
        assert np.sqrt(d @ np.linalg.solve(p, d)) < 0.5  # Monte Carlo error, in posterior σ
    assert abs(np.mean(errors)) < 0.05
    assert np.max(np.abs(errors)) < 0.2  # one run: Monte Carlo error of 4000 particles


def test_particle_entropy_estimate_against_a_known_density():
    rng = np.random.default_rng(0)
    cov = np.array([[0.3, 0.1], [0.1, 0.2]])
    exact = kalman_entropy(cov)
    points = rng.multivariate_normal([1.0, -1.0], cov, 4000)
    equal = ParticleBelief(points, np.full(4000, 1 / 4000), np.random.SeedSequence(1))
    assert abs(equal.entropy - exact) < 0.03
    # the same density by importance weights from a wider one
    wide = rng.multivariate_normal([1.0, -1.0], 2 * cov, 4000)
    d = wide - [1.0, -1.0]
    inv = np.linalg.inv(cov) - np.linalg.inv(2 * cov)
    log_w = -0.5 * np.einsum("ni,ij,nj->n", d, inv, d)
    w = np.exp(log_w - log_w.max())
    weighted = ParticleBelief(wide, w / w.sum(), np.random.SeedSequence(1))
    assert abs(weighted.entropy - exact) < 0.05


def test_grid_prediction_is_the_rigid_motion_and_the_blur_of_q():
    mean, cov = np.array([0.4, 1.8]), np.array([[0.05, 0.01], [0.01, 0.02]])
    belief = GridBelief.from_gaussian(mean, cov, q_std_m=0.03)
    u = np.array([0.1, -0.05, 0.4])
    moved = belief.predict(u)
    rot = rotation(u[2]).T
    np.testing.assert_allclose(moved.mean, rot @ (mean - u[:2]), atol=1e-9)
    # the grid's covariance holds each cell's own spread (side²/12) besides the Gaussian's
    np.testing.assert_allclose(belief.cov, cov, rtol=5e-3)
    grown = rot @ belief.cov @ rot.T + 0.03**2 * np.eye(2)
    np.testing.assert_allclose(moved.cov, grown, rtol=2e-3)


def test_frame_maps_like_the_poses_of_the_head():
    pose, frame = np.zeros(3), Frame()
    points = np.array([[0.3, 2.0], [-1.0, 0.5]])
    for u in ([0.1, 0.0, 0.2], [0.0, 0.1, -0.5], [0.05, 0.05, 0.1]):
        pose, frame = pose_after_control(pose, np.array(u)), frame.moved(np.array(u))
    np.testing.assert_allclose(frame.to_head(points), world_to_head(points, pose), atol=1e-12)
    np.testing.assert_allclose(frame.to_start(frame.to_head(points)), points, atol=1e-12)


def test_audio_likelihood_is_the_pseudo_likelihood_at_each_azimuth():
    grid = np.deg2rad(np.arange(-180.0, 180.0, 1.0))
    p = np.exp(-0.5 * ((grid - 0.6) / 0.1) ** 2) + 1e-3
    p /= p.sum()
    listening = Listening(np.ones(5, bool), np.arange(5) * 0.02, object(), p, grid)
    r = np.array([0.7, 2.0, 3.1])
    theta = grid[[10, 200, 359]]
    points = np.column_stack([-r * np.sin(theta), r * np.cos(theta)])  # θ = -atan2(y, z)
    np.testing.assert_allclose(log_likelihood(listening, points), np.log(p[[10, 200, 359]]))
    between = np.array(
        [[-np.sin(grid[359] + 0.5 * np.deg2rad(1)), np.cos(grid[359] + 0.5 * np.deg2rad(1))]]
    )
    assert np.isclose(np.exp(log_likelihood(listening, between))[0], 0.5 * (p[359] + p[0]))


def test_a_grid_listen_prior_locates_a_source_from_azimuths_seen_from_two_places():
    grid = np.deg2rad(np.arange(-180.0, 180.0, 1.0))
    source = np.array([-1.0, 2.0])  # F_0, to the right-front: θ ≈ 26.6°
    belief = GridBelief.listen_prior((0.5, 5.0))
    pose = np.zeros(3)
    for u in (None, [0.4, 0.0, 0.0], [0.4, 0.0, 0.0], [0.0, 0.4, 0.0]):
        if u is not None:
            pose, belief = pose_after_control(pose, np.array(u)), belief.predict(np.array(u))
        x = world_to_head(source, pose)
        theta = azimuth(x[0], x[1])
        lik = np.exp(-0.5 * (np.angle(np.exp(1j * (grid - theta))) / np.deg2rad(2)) ** 2)
        listening = Listening(
            np.ones(5, bool), np.arange(5) * 0.02, object(), lik / lik.sum(), grid
        )
        belief = belief.update(listening)
    truth_head = world_to_head(source, pose)
    assert np.hypot(*(belief.gaussian().mean - truth_head)) < 0.15
    assert belief.entropy < GridBelief.listen_prior((0.5, 5.0)).entropy - 5


# -- model mode, Fig. 3: the grid against an independent fixed grid ------------------------------


@pytest.mark.slow
def test_grid_reaches_the_exact_entropy_of_fig3s_seven_step_plan():
    """The grid belief against an independent fixed-grid Bayes (`tools/exact_bayes_check.py`)
    over the paper's N = 7 plan from Fig. 3's prior, the source drawn from it."""
    ours, exact = CHECK.fig3_entropies(60)
    diff = ours - exact
    assert abs(diff.mean()) < 0.05
    assert np.median(np.abs(diff)) < 0.01  # most runs agree closely; a source near the head
    # collapses the posterior to millimetres, where the two grids differ most


# -- through the loop ----------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["grid", "particle"])
def test_a_scenario_runs_with_each_exact_belief_and_says_so(kind, tmp_path):
    overrides = [f"filter.kind={kind}", "run.steps=4"]
    scenario = load_scenario(shipped_scenario("paper_fig3.toml"), overrides)
    record = run_scenario(scenario).record
    assert record.belief == kind
    assert "belief_entropy_nats" in record.step_columns
    summary = record.summary()
    assert summary["belief"] == kind
    assert summary["final_belief_entropy_nats"] == record.belief_entropy[-1]
    # the Gaussian with the whole covariance bounds the belief's own entropy from above
    slack = 0.0 if kind == "grid" else 0.05  # the particles' entropy is an estimate
    assert np.all(record.belief_entropy <= record.mixture_entropy + slack)
    assert record.belief_entropy[-1] < record.belief_entropy[0] - 0.5
    again = run_scenario(scenario).record
    np.testing.assert_array_equal(again.belief_entropy, record.belief_entropy)


def test_a_gaussian_belief_reports_no_extra_column():
    scenario = load_scenario(shipped_scenario("paper_fig3.toml"), ["run.steps=2"])
    record = run_scenario(scenario).record
    assert record.belief == "gmukf"
    assert "belief_entropy_nats" not in record.step_columns
    np.testing.assert_array_equal(record.belief_entropy, record.entropy)


def test_run_writes_the_belief_in_its_outputs(tmp_path):
    out = tmp_path / "out"
    path = str(shipped_scenario("paper_fig3.toml"))
    assert (
        main(["run", path, "--out", str(out), "--set", "filter.kind=grid", "--set", "run.steps=2"])
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["belief"] == "grid"
    with open(out / "steps.csv") as f:
        header = next(csv.reader(f))
    assert header[-1] == "belief_entropy_nats"


def test_several_sources_need_the_gaussian_mixture(capsys, tmp_path):
    path = str(shipped_scenario("two_talkers.toml"))
    argv = ["run", path, "--out", str(tmp_path / "out"), "--set", "filter.kind=grid"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "filter.kind" in err and "[[sources]]" in err


def test_planner_plans_from_the_grid_hand_off():
    belief = GridBelief.from_gaussian([1.06, 1.06], [[0.126, 0.124], [0.124, 0.126]])
    plan = Planner(horizon=2).plan(belief.gaussian(), rng=0)
    assert plan.controls.shape == (2, 3)
    assert np.isfinite(plan.expected_entropy)


# -- credible regions: is the truth inside the 95 % region? --------------------------------------


def test_gaussian_credible_level_is_the_share_of_draws_inside_its_ellipse():
    rng = np.random.default_rng(5)
    g = Gaussian([1.0, -0.5], [[0.3, 0.1], [0.1, 0.2]])
    draws = rng.multivariate_normal(g.mean, g.cov, 200_000)
    inv = np.linalg.inv(g.cov)
    d2 = np.einsum("ni,ij,nj->n", draws - g.mean, inv, draws - g.mean)
    point = np.array([1.6, -0.1])
    share = np.mean(d2 < (point - g.mean) @ inv @ (point - g.mean))
    assert abs(g.credible_level(point) - share) < 0.005


@pytest.mark.parametrize("kind", ["grid", "particle"])
def test_exact_credible_level_of_a_gaussian_is_its_ellipses(kind):
    mean, cov = np.array([0.5, 2.0]), np.array([[0.05, 0.02], [0.02, 0.04]])
    if kind == "grid":
        belief = GridBelief.from_gaussian(mean, cov, q_std_m=0.0)
        tolerance = 0.01  # cells on the region's edge count whole
    else:
        belief = ParticleBelief.from_gaussian(mean, cov, 3, q_std_m=0.0)
        tolerance = 0.03
    u = np.array([0.1, 0.0, 0.3])
    belief = belief.predict(u)
    rot = rotation(u[2]).T
    moved = Gaussian(rot @ (mean - u[:2]), rot @ cov @ rot.T)
    levels = []
    for offset in ([0.25, 0.0], [0.0, -0.4], [0.35, 0.35], [-0.5, 0.2]):
        point = moved.mean + np.array(offset)
        levels.append(moved.credible_level(point))
        assert abs(belief.credible_level(point) - levels[-1]) < tolerance
    assert min(levels) < 0.7 and max(levels) > 0.95  # the levels that matter
    assert belief.credible_level(moved.mean + [30.0, 0.0]) == 1.0


@pytest.mark.parametrize("kind", ["grid", "particle"])
def test_an_exact_belief_run_in_a_batch_equals_it_alone(kind, tmp_path):
    """The particles draw from the run's seed, the grid keeps no state between runs: a reused
    worker's runs equal each run alone, bit for bit."""
    from binsim_loop.simulation.batch import BatchJob, local_executor, run_batch

    path = str(shipped_scenario("paper_fig3.toml"))
    sets = (f"filter.kind={kind}", "run.steps=3")
    with local_executor(1) as pool:
        jobs = [BatchJob(path, sets, seed, "b") for seed in (1, 2)]
        batch = run_batch(jobs, tmp_path, pool).records
    for record in batch:
        alone = run_scenario(load_scenario(path, [*sets, f"seed={record.seed}"])).record
        for name in ("estimate_world", "cov_world", "belief_entropy", "truth_level", "control"):
            np.testing.assert_array_equal(getattr(record, name), getattr(alone, name))
    assert not np.array_equal(batch[0].belief_entropy, batch[1].belief_entropy)


def test_the_readmes_grid_example_runs_as_written():
    import re

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    code = re.search(r"## Exact Bayes.*?```python\n(.*?)```", readme, re.S).group(1)
    scope = {}
    exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - the project's own README
    record = scope["record"]
    assert record.belief == "grid" and record.belief_entropy[-1] < record.belief_entropy[0] - 0.5
