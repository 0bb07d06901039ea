"""Azimuth pseudo-likelihoods: the judged static checks on KEMAR and on a synthetic head."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from cues_fixtures import *  # noqa: F403  (session fixtures)
from cues_fixtures import render_static

from binsim_loop import cues
from binsim_loop.geometry import wrap_angle

#: Judged: a mode within 3° of the truth in ≥ 95 % of the static 20 dB renders.
NEAR_DEG_20DB, NEAR_SHARE_20DB = 3.0, 0.95
#: Judged: a mode within 10° in ≥ 90 % at 0 dB.
NEAR_DEG_0DB, NEAR_SHARE_0DB = 10.0, 0.90
#: The highest mode is the true one or its front/back counterpart, which on a real head sits
#: near, not at, π - θ (KEMAR: up to 4° off), deg.
TOP_DEG = 6.0
#: Lateral angles below which both front and back modes must show, deg.
BOTH_MODES_BELOW_DEG = 70.0
#: A counterpart mode counts when its mixture weight reaches this.
COUNTERPART_WEIGHT = 0.01
#: The sharpness matches the spread of actual errors: median (e/σ)² near the median of χ²₁
#: (0.455); accepted within a factor 3 either way. Measured: 0.19 (gcc), 0.24 (hrtf) at 0 dB:
#: the mixture variances of these non-Gaussian lumps run wider than the Laplace ones the
#: calibration matches, and κ from 64 trials varies by about ±30 % with the seed.
NEES_RANGE = (0.455 / 3, 0.455 * 3)

EXTRACTORS = {"gcc": cues.gcc_likelihood, "hrtf": cues.hrtf_likelihood}


def local_maxima(p):
    return np.flatnonzero((p > np.roll(p, 1)) & (p >= np.roll(p, -1)))


def mode_statistics(renders, model, extractor):
    """Per render: distance of the nearest mode, whether the top mode is θ or its mirror, and
    (for lateral angles below 70°) whether a counterpart mode shows."""
    likelihood = EXTRACTORS[extractor]
    near, top_ok, counterpart = [], [], []
    for theta, ears in zip(renders.theta, renders.ears, strict=True):
        p = likelihood(ears, model)
        peaks = local_maxima(p)
        d_true = np.abs(wrap_angle(model.grid[peaks] - theta))
        d_mirror = np.abs(wrap_angle(model.grid[peaks] - (np.pi - theta)))
        near.append(np.rad2deg(d_true.min()))
        top = int(np.argmax(p[peaks]))
        top_ok.append(np.rad2deg(min(d_true[top], d_mirror[top])) <= TOP_DEG)
        if np.rad2deg(abs(np.arcsin(np.sin(theta)))) < BOTH_MODES_BELOW_DEG:
            mixture = cues.mixture_summary(model.grid, p)
            d = np.rad2deg(np.abs(wrap_angle(mixture.means - (np.pi - theta))))
            counterpart.append(
                np.rad2deg(d_mirror.min()) <= TOP_DEG
                and mixture.weights[d <= TOP_DEG].sum() >= COUNTERPART_WEIGHT
            )
    return np.array(near), np.array(top_ok), np.array(counterpart)


@pytest.mark.parametrize("extractor", ["hrtf", "gcc"])
@pytest.mark.parametrize("head", ["kemar", "synthetic"])
def test_static_20db_modes(request, head, extractor):
    model = request.getfixturevalue(f"{head}_model")
    renders = request.getfixturevalue(f"{head}_renders_20db")
    near, top_ok, counterpart = mode_statistics(renders, model, extractor)
    assert np.mean(near <= NEAR_DEG_20DB) >= NEAR_SHARE_20DB
    assert np.all(top_ok)
    assert np.all(counterpart)


@pytest.mark.parametrize("extractor", ["hrtf", "gcc"])
def test_static_0db_modes(kemar_model, kemar_renders_0db, extractor):
    near, _, _ = mode_statistics(kemar_renders_0db, kemar_model, extractor)
    assert np.mean(near <= NEAR_DEG_0DB) >= NEAR_SHARE_0DB


@pytest.mark.parametrize("extractor", ["hrtf", "gcc"])
def test_likelihood_is_a_distribution_on_the_grid(kemar_model, kemar_renders_20db, extractor):
    p = EXTRACTORS[extractor](kemar_renders_20db.ears[0], kemar_model)
    assert p.shape == (360,)
    assert np.all(p >= 0) and p.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(np.rad2deg(kemar_model.grid[[0, -1]]), [-180.0, 179.0])


def test_front_back_is_exactly_ambiguous_for_a_mirrored_head_at_0(kemar_model, kemar):
    """At θ = 0 a left/right mirrored head has H_L = H_R both at 0 and at 180°."""
    ears = render_static(kemar, 0.0, 0.5, None, np.random.default_rng(4))
    p = cues.hrtf_likelihood(ears, kemar_model)
    assert p[180] == pytest.approx(p[0], rel=1e-6)  # grid[0] = -180°, grid[180] = 0°


@pytest.mark.parametrize("extractor", ["hrtf", "gcc"])
def test_track_equals_the_window_call(kemar_model, kemar_renders_20db, extractor):
    ears = kemar_renders_20db.ears[5]
    track = getattr(cues, f"{extractor}_likelihood_track")(ears, kemar_model, 0.1)
    n = cues.window_frames(kemar_model, 0.1)  # 5 frames, centred on frame 10
    window = ears[:, (10 - n // 2) * kemar_model.frame_len : (11 + n // 2) * kemar_model.frame_len]
    np.testing.assert_allclose(track[10], EXTRACTORS[extractor](window, kemar_model), atol=1e-12)


def test_tempering_keeps_modes_one_step_wide(kemar_model):
    step = np.deg2rad(1.0)
    sharp = -0.5 * (kemar_model.grid / np.deg2rad(0.2)) ** 2  # σ = 0.2°
    tempered = cues.temper_to_resolution(sharp, step, step)
    curvature = -(tempered[181] - 2 * tempered[180] + tempered[179]) / step**2
    assert curvature == pytest.approx(1 / step**2)
    wide = -0.5 * (kemar_model.grid / np.deg2rad(5.0)) ** 2
    np.testing.assert_array_equal(cues.temper_to_resolution(wide, step, step), wide)


@pytest.mark.slow
def test_sharpness_matches_error_spread_at_0db(kemar):
    """Independent check: fresh renderer windows, mixture variances (not the Laplace ones).

    κ alone is checked: the floor on mode widths is the grid step (`MIN_SIGMA_EXACT_DEG`)."""
    model = cues.calibrate(kemar, sharpness_snr_db=0.0, seed=3)
    model = dataclasses.replace(model, min_sigma_rad=float(np.deg2rad(1.0)))
    rng = np.random.default_rng(21)
    nees = []
    for theta in rng.uniform(-np.pi, np.pi, 92):
        ears = render_static(kemar, theta, 0.25, 0.0, rng)
        for likelihood in (cues.gcc_likelihood,):
            mixture = cues.mixture_summary(model.grid, likelihood(ears, model))
            error = wrap_angle(mixture.means - theta)
            j = int(np.argmin(np.abs(error)))
            nees.append(error[j] ** 2 / mixture.variances[j])
    assert NEES_RANGE[0] <= np.median(nees) <= NEES_RANGE[1]


def test_no_mode_narrower_than_the_models_accuracy(kemar, kemar_renders_20db):
    """At 20 dB the calibrated modes would be about 1° wide; a listener whose model is of
    another head (`MIN_SIGMA_MODEL_DEG`) makes none narrower than 2°."""
    from binsim_loop.cues.calibration import MIN_SIGMA_MODEL_DEG

    model = cues.calibrate(kemar, min_sigma_deg=MIN_SIGMA_MODEL_DEG)
    assert model.min_sigma_rad == pytest.approx(np.deg2rad(MIN_SIGMA_MODEL_DEG))
    for ears in kemar_renders_20db.ears[::9]:
        mixture = cues.mixture_summary(model.grid, cues.gcc_likelihood(ears, model))
        top = int(np.argmax(mixture.weights))
        # a Gaussian read on a 1° grid: its variance within a tenth of the floor's; a mode
        # within 10° of ±90° is cut by the lateral fold (its mirror image is itself), which
        # leaves it up to a quarter narrower whatever the noise draw (seeds 5 and 6 of the
        # fixture gave 1.6-1.7° there before the streamed noise too)
        lateral = abs(np.pi / 2 - abs(mixture.means[top])) < np.deg2rad(10.0)
        share = 0.75 if lateral else 0.9
        assert np.sqrt(mixture.variances[top]) >= share * np.deg2rad(MIN_SIGMA_MODEL_DEG)


def test_the_floor_follows_the_listeners_model(tmp_path):
    """``cues.min_sigma_deg`` left out: 1° when cues.hrir is the head that hears, 2° otherwise."""
    import shutil

    from binsim_loop.scenario import load_scenario
    from binsim_loop.simulation.build import calibration_inputs

    root = Path(__file__).resolve().parents[1]
    fig2 = root / "scenarios" / "paper_fig2.toml"
    copy = tmp_path / "same_head.sofa"
    shutil.copy(root / "hrir" / "mit_kemar_normal_pinna.sofa", copy)
    other = root / "hrir" / "kemar_mismatched_head.sofa"
    floors = [
        calibration_inputs(load_scenario(fig2, sets)).min_sigma_deg
        for sets in (
            [],
            [f"cues.hrir='{copy}'"],  # the same content under another name: still exact
            [f"cues.hrir='{other}'"],
            [f"cues.hrir='{other}'", "cues.min_sigma_deg=3"],
        )
    ]
    assert floors == [1.0, 1.0, 2.0, 3.0]
