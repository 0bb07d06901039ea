"""Several sources: the association, the assignment and the summed planner against references.

- `binsim_loop.estimation.association.associate` against the brute-force enumeration of every
  joint event (each track takes one detection or none, no detection taken twice), with the
  event weights of JIPDA written out one by one;
- `binsim_loop.simulation.sources.SourcesRecord.matches` against the brute-force search of
  every injective assignment of believed to true sources;
- `binsim_loop.planning.multi.SummedObjective` of one source of weight one against the
  planner's own objective, and the plan searched on it against `Planner.plan`: identical;
- a bank of beliefs fed windows of two sources keeps one track per source; the `[[sources]]`
  scenario keys are checked;
- `binsim_loop.cues.segregation.neighbourhood_statistics` against the neighbourhood averages
  written out cell by cell, one for a plane wave, and of mean square ``1/n`` (the closed form of
  ``n`` independent complex Gaussian cells) for independent ears.

Every random case is seeded.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from binsim_loop import Gaussian, Planner
from binsim_loop.cues import AzimuthMixture
from binsim_loop.cues.presence import Listening
from binsim_loop.cues.segregation import (
    NEIGHBOURHOOD,
    cell_votes,
    coherent_cells,
    cone_groups,
    neighbourhood_statistics,
)
from binsim_loop.estimation.association import DetectionModel, associate, group_detections
from binsim_loop.estimation.bank import BankSettings, SourceBank
from binsim_loop.planning.multi import Separation, SummedObjective, plan_sources, separation_cost
from binsim_loop.simulation.sources import MATCH_DISTANCE_M, SourcesRecord


# --------------------------------------------------------------------------- association
def _events(n_tracks: int, n_det: int):
    """Every joint event: a tuple of each track's detection (or None), none taken twice."""
    choices = [None, *range(n_det)]
    for event in itertools.product(choices, repeat=n_tracks):
        taken = [d for d in event if d is not None]
        if len(taken) == len(set(taken)):
            yield event


def _brute_force(ell, r, weights, model):
    """The marginals of JIPDA's events, each weighed as in the module's formula."""
    n_tracks, n_det = ell.shape
    g = model.weight_ratio(weights)
    c = model.clutter_density
    total = 0.0
    assigned = np.zeros((n_tracks, n_det))
    missed_masked = np.zeros(n_tracks)
    missed_unmasked = 0.0
    existence = np.zeros(n_tracks)
    for event in _events(n_tracks, n_det):
        any_taken = any(d is not None for d in event)
        p_missed = model.p_masked if any_taken else model.p_detect
        w = 1.0
        for t, d in enumerate(event):
            if d is None:
                w *= 1 - r[t] * p_missed
            else:
                w *= r[t] * model.p_detect * ell[t, d] * g[d] / c
        total += w
        for t, d in enumerate(event):
            if d is None:
                existence[t] += w * r[t] * (1 - p_missed) / (1 - r[t] * p_missed)
                if any_taken:
                    missed_masked[t] += w
            else:
                assigned[t, d] += w
                existence[t] += w
        if not any_taken:
            missed_unmasked += w
    return assigned / total, missed_masked / total, missed_unmasked / total, existence / total


@pytest.mark.parametrize("seed", range(12))
def test_association_equals_the_enumeration_of_every_event(seed):
    rng = np.random.default_rng(seed)
    n_tracks, n_det = int(rng.integers(1, 5)), int(rng.integers(0, 5))
    ell = rng.uniform(0.0, 3.0, (n_tracks, n_det)) * (rng.uniform(size=(n_tracks, n_det)) > 0.2)
    r = rng.uniform(0.05, 1.0, n_tracks)
    weights = rng.dirichlet(np.ones(n_det)) if n_det else np.zeros(0)
    model = DetectionModel(
        p_detect=float(rng.uniform(0.5, 0.99)),
        p_masked=float(rng.uniform(0.05, 0.6)),
        clutter_rate=float(rng.uniform(0.05, 3.0)),
        clutter_weight=float(rng.uniform(0.02, 0.5)),
    )
    result = associate(ell, r, weights, model)
    assigned, masked, unmasked, existence = _brute_force(ell, r, weights, model)
    np.testing.assert_allclose(result.assigned, assigned, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(result.missed_masked, masked, rtol=1e-9, atol=1e-12)
    assert result.missed_unmasked == pytest.approx(unmasked, rel=1e-10, abs=1e-13)
    np.testing.assert_allclose(result.existence(r, model), existence, rtol=1e-9, atol=1e-12)


def test_a_certain_track_that_explains_a_heavy_detection_takes_it():
    model = DetectionModel()
    result = associate(np.array([[5.0, 0.01]]), np.array([1.0]), np.array([0.9, 0.1]), model)
    assert result.assigned[0, 0] > 0.99
    assert result.existence(np.array([1.0]), model)[0] == pytest.approx(1.0)


def test_modes_on_one_cone_of_confusion_are_one_detection():
    theta = np.deg2rad([30.0, 150.0, -40.0, -44.0, 100.0])
    assert cone_groups(theta, np.deg2rad(10.0)).tolist() == [0, 0, 2, 2, 4]
    modes = AzimuthMixture(theta, np.full(5, 1e-3), np.array([0.4, 0.1, 0.3, 0.05, 0.15]))
    detections = group_detections(modes, np.deg2rad(10.0))
    assert [round(d.weight, 6) for d in detections] == [0.5, 0.35, 0.15]
    assert sorted(i for d in detections for i in d.indices) == [0, 1, 2, 3, 4]


# --------------------------------------------------------------------------- coherence
def _complex_noise(rng, shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


def test_neighbourhood_statistics_are_the_averages_written_out():
    rng = np.random.default_rng(7)
    spectra = _complex_noise(rng, (6, 2, 12))
    coherence, stats = neighbourhood_statistics(spectra)
    half_f, half_b = NEIGHBOURHOOD[0] // 2, NEIGHBOURHOOD[1] // 2
    padded = np.pad(spectra, ((half_f, half_f), (0, 0), (half_b, half_b)), mode="edge")
    for f in range(spectra.shape[0]):
        for b in range(spectra.shape[2]):
            block = padded[f : f + NEIGHBOURHOOD[0], :, b : b + NEIGHBOURHOOD[1]]
            left, right = block[:, 0].ravel(), block[:, 1].ravel()
            pl, pr = np.mean(np.abs(left) ** 2), np.mean(np.abs(right) ** 2)
            cross = np.mean(left * np.conj(right))
            assert coherence[f, b] == pytest.approx(abs(cross) / np.sqrt(pl * pr), rel=1e-9)
            expected = np.array([pl, pr, cross]) / (pl + pr)
            np.testing.assert_allclose(stats[f, :, b], expected, rtol=1e-9, atol=1e-12)


def test_one_plane_wave_is_coherent_and_independent_ears_are_not():
    rng = np.random.default_rng(8)
    source = _complex_noise(rng, (40, 64))
    gain = 0.6 * np.exp(-0.3j)  # one interaural transfer over the band
    coherence, _ = neighbourhood_statistics(np.stack([source, gain * source], axis=1))
    np.testing.assert_allclose(coherence, 1.0, atol=1e-9)
    coherence, _ = neighbourhood_statistics(_complex_noise(rng, (400, 2, 64)))
    n = NEIGHBOURHOOD[0] * NEIGHBOURHOOD[1]
    inner = coherence[2:-2, 4:-4] ** 2  # away from the repeated edges
    assert np.mean(inner) == pytest.approx(1.0 / n, rel=0.1)


def test_the_coherent_share_of_the_cells_votes():
    coherence = np.linspace(0.0, 0.9, 1000).reshape(20, 50)
    assert np.count_nonzero(coherent_cells(coherence, 0.4)) == 400
    assert coherent_cells(coherence, 0.4)[coherence >= np.quantile(coherence, 0.6)].all()
    coherence[0, :] = 0.97  # above ALWAYS_COHERENT, kept whatever the share
    assert coherent_cells(coherence, 0.01)[0].all()


def test_soft_votes_are_each_cells_normalised_exponential_summed():
    rng = np.random.default_rng(9)
    grid = np.linspace(-np.pi, np.pi, 72, endpoint=False)
    share = rng.uniform(0.2, 0.9, (5, 7, len(grid)))
    voting = rng.uniform(size=(5, 7)) < 0.6
    votes, histogram = cell_votes(share, grid, voting, sharpness=20.0)
    expected = np.zeros(len(grid))
    for f, b in zip(*np.nonzero(voting), strict=True):
        weights = np.exp(20.0 * share[f, b])
        expected += weights / weights.sum()
    np.testing.assert_allclose(histogram, expected / voting.sum(), rtol=1e-12)
    np.testing.assert_array_equal(votes, np.argmax(share, axis=-1))
    # sharp enough, each cell's vote is all at its best azimuth: the counts of hard votes
    _, sharp = cell_votes(share, grid, voting, sharpness=1e5)
    counts = np.bincount(votes[voting], minlength=len(grid)) / voting.sum()
    np.testing.assert_allclose(sharp, counts, atol=1e-9)
    # a flat share spreads the vote evenly
    _, flat = cell_votes(np.full((1, 1, len(grid)), 0.5), grid, sharpness=20.0)
    np.testing.assert_allclose(flat, 1.0 / len(grid), rtol=1e-12)


# --------------------------------------------------------------------------- assignment
def _record(positions, estimates):
    n = len(estimates)
    return SourcesRecord(
        names=tuple(f"s{i}" for i in range(len(positions))),
        positions=np.asarray(positions),
        labels=tuple(range(1, n + 1)),
        estimate_world=np.asarray(estimates)[None],
        cov_world=np.tile(np.eye(2) * 1e-4, (1, n, 1, 1)),
        entropy=np.zeros((1, n)),
        existence=np.ones((1, n)),
        believed=np.ones((1, n), bool),
        entropy_sum=np.zeros(1),
    )


@pytest.mark.parametrize("seed", range(20))
def test_assignment_is_the_least_summed_distance_of_all(seed):
    rng = np.random.default_rng(100 + seed)
    n_true, n_tracks = int(rng.integers(1, 5)), int(rng.integers(1, 6))
    positions = rng.uniform(-2.0, 2.0, (n_true, 2))
    # some tracks near a true source, some anywhere
    near = positions[rng.integers(0, n_true, n_tracks)] + rng.normal(0, 0.2, (n_tracks, 2))
    anywhere = rng.uniform(-2.0, 2.0, (n_tracks, 2))
    estimates = np.where(rng.uniform(size=(n_tracks, 1)) < 0.7, near, anywhere)
    d = np.linalg.norm(positions[:, None] - estimates[None], axis=-1)
    best, best_pairs = np.inf, None
    k = min(n_true, n_tracks)
    for rows in itertools.combinations(range(n_true), k):
        for cols in itertools.permutations(range(n_tracks), k):
            cost = sum(d[i, j] for i, j in zip(rows, cols, strict=True))
            if cost < best:
                best, best_pairs = cost, dict(zip(rows, cols, strict=True))
    matches = _record(positions, estimates).matches()
    for i, m in enumerate(matches):
        j = best_pairs.get(i)
        if j is None or d[i, j] > MATCH_DISTANCE_M:
            assert m.label is None
        else:
            assert m.label == j + 1
            assert m.error_m == pytest.approx(d[i, j])
    counts = _record(positions, estimates).counts()
    matched = sum(m.label is not None for m in matches)
    assert counts == {
        "believed_sources": n_tracks,
        "missed_sources": n_true - matched,
        "false_sources": n_tracks - matched,
    }


# --------------------------------------------------------------------------- planning
def _belief(rng):
    mean = np.array([rng.uniform(-1.5, 1.5), rng.uniform(0.8, 2.5)])
    a = rng.normal(0, 0.2, (2, 2))
    return Gaussian(mean, a @ a.T + 0.01 * np.eye(2))


@pytest.mark.parametrize("reward", ["paper", "filter"])
@pytest.mark.parametrize("seed", range(3))
def test_the_sum_of_one_source_is_todays_planner_exactly(reward, seed):
    rng = np.random.default_rng(200 + seed)
    belief = _belief(rng)
    planner = Planner(horizon=2, reward=reward)
    part = planner.objective(belief)
    summed = SummedObjective([planner.objective(belief)], [1.0])
    controls = rng.uniform(-0.1, 0.1, (7, 2, 3))
    assert np.array_equal(summed(controls), part(controls))
    value, gradient = summed.with_gradient(controls)
    value0, gradient0 = part.with_gradient(controls)
    assert np.array_equal(value, value0) and np.array_equal(gradient, gradient0)
    # the whole search on the summed objective: the planner's plan, bit for bit
    mean = np.asarray(belief.mean)
    entropy = planner.plan(belief, rng=seed).entropy
    via_sum = planner.plan_objective(summed, mean, entropy, rng=seed)
    plan = planner.plan(belief, rng=seed)
    assert np.array_equal(via_sum.controls, plan.controls)
    assert via_sum.expected_entropy == plan.expected_entropy
    one = plan_sources(planner, [(belief, 1.0)], rng=seed)
    assert np.array_equal(one.controls, plan.controls)


def test_the_sum_is_the_weighted_sum_of_the_sources_costs_and_gradients():
    rng = np.random.default_rng(7)
    beliefs = [_belief(rng) for _ in range(3)]
    weights = [1.0, 0.4, 2.5]
    planner = Planner(horizon=3)
    parts = [planner.objective(b) for b in beliefs]
    summed = SummedObjective([planner.objective(b) for b in beliefs], weights)
    controls = rng.uniform(-0.1, 0.1, (5, 3, 3))
    value, gradient = summed.with_gradient(controls)
    pieces = [p.with_gradient(controls) for p in parts]
    np.testing.assert_allclose(
        value, sum(w * j for w, (j, _) in zip(weights, pieces, strict=True)), 1e-12
    )
    np.testing.assert_allclose(
        gradient, sum(w * g for w, (_, g) in zip(weights, pieces, strict=True)), 1e-12
    )
    np.testing.assert_allclose(summed(controls), value, rtol=1e-12)


def test_the_separation_gradient_is_the_finite_difference():
    rng = np.random.default_rng(11)
    separation = Separation(
        np.array([[0.5, 1.5], [-0.6, 2.0]]), np.array([1.0, 0.7]), np.deg2rad(20.0), 1.0
    )
    beliefs = [Gaussian(m, 0.05 * np.eye(2)) for m in separation.means]
    planner = Planner(horizon=2)
    summed = SummedObjective(
        [planner.objective(b) for b in beliefs], separation.weights, separation=separation
    )
    controls = rng.uniform(-0.08, 0.08, (2, 3))
    _, gradient = summed.with_gradient(controls)
    h = 1e-6
    numeric = np.zeros_like(controls)
    for index in np.ndindex(controls.shape):
        up, down = controls.copy(), controls.copy()
        up[index] += h
        down[index] -= h
        numeric[index] = (summed(up) - summed(down)) / (2 * h)
    np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-7)
    # sources on one cone cost more than sources apart
    same = Separation(np.array([[0.5, 1.5], [0.5, -1.5]]), np.ones(2), np.deg2rad(20.0), 1.0)
    assert float(separation_cost(np.zeros((2, 3)), same)) > float(
        separation_cost(np.zeros((2, 3)), separation)
    )


# --------------------------------------------------------------------------- the bank
def _window(thetas_deg, shares):
    theta = np.deg2rad(np.asarray(thetas_deg, dtype=float))
    mirror = np.sign(theta) * np.pi - theta
    means = np.concatenate([theta, mirror])
    weights = np.concatenate([0.95 * np.asarray(shares), 0.05 * np.asarray(shares)])
    modes = AzimuthMixture(means, np.full(len(means), 2e-4), weights / weights.sum())
    return Listening(np.ones(25, bool), np.arange(25) * 0.02, modes)


@pytest.mark.parametrize("count", [2, None])
def test_a_bank_keeps_one_track_per_source(count):
    rng = np.random.default_rng(5)
    bank = SourceBank(settings=BankSettings(count=count))
    for _ in range(25):
        playing = rng.uniform(size=2) < 0.7
        if not playing.any():
            continue
        thetas = np.array([-30.0, 40.0])[playing] + rng.normal(0, 1.0, playing.sum())
        bank = bank.predict(np.zeros(3)).update(_window(thetas, np.ones(playing.sum())))
    azimuths = sorted(round(float(np.rad2deg(t.azimuth))) for t in bank.believed())
    assert len(azimuths) == 2
    assert abs(azimuths[0] + 30) <= 3 and abs(azimuths[1] - 40) <= 3


def test_a_bank_of_one_track_plans_as_its_belief():
    bank = SourceBank(settings=BankSettings(count=1))
    for _ in range(3):
        bank = bank.predict(np.zeros(3)).update(_window([20.0], [1.0]))
    (belief, weight), *rest = bank.to_plan()
    assert not rest and weight == 1.0 and belief is bank.tracks[0].belief


# --------------------------------------------------------------------------- scenario keys
def _scenario_text(count_line: str = "") -> str:
    return f"""
name = "two"
[[sources]]
name = "a"
position = [0.5, 1.5]
[[sources]]
name = "b"
position = [-0.5, 2.0]
level_db = -6.0
[tracking]
{count_line}
[prior]
kind = "listen"
"""


def test_sources_tables_and_their_count(tmp_path):
    from binsim_loop.errors import UserError
    from binsim_loop.scenario import load_scenario

    path = tmp_path / "two.toml"
    path.write_text(_scenario_text("count = 2"))
    scenario = load_scenario(path)
    assert [s.name for s in scenario.sources] == ["a", "b"]
    assert scenario.tracking.count == 2
    path.write_text(_scenario_text('count = "estimated"'))
    assert load_scenario(path).tracking.count is None
    path.write_text(_scenario_text("count = 3"))
    with pytest.raises(UserError, match="count"):
        load_scenario(path)
