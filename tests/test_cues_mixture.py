"""Gaussian-mixture summary of the pseudo-likelihood: wrap-aware modes, mass, fidelity."""

from __future__ import annotations

import numpy as np
import pytest
from cues_fixtures import *  # noqa: F403  (session fixtures)

from binsim_loop import cues
from binsim_loop.cues.mixture import MIXTURE_TOLERANCE
from binsim_loop.geometry import wrap_angle

#: Judged: total variation between the mixture and the normalised pseudo-likelihood.
MAX_TOTAL_VARIATION = 0.1
#: A mixture of well-separated wrapped Gaussians sampled on the grid is recovered to these
#: (moments of a sampled Gaussian with σ ≥ 3° are exact to far below this; tails cut at the
#: basin boundaries cost the rest).
MEAN_TOL_RAD = np.deg2rad(0.05)
VARIANCE_RTOL = 0.01
WEIGHT_TOL = 0.002

GRID = cues.azimuth_grid()
STEP = np.deg2rad(1.0)


def sampled_mixture(means_deg, sigmas_deg, weights):
    m = cues.AzimuthMixture(
        np.deg2rad(np.asarray(means_deg, dtype=float)),
        np.deg2rad(np.asarray(sigmas_deg, dtype=float)) ** 2,
        np.asarray(weights, dtype=float),
    )
    p = m.density(GRID)
    return m, p / p.sum()


def total_variations(mixture, p):
    sampled = mixture.density(GRID) * STEP
    return 0.5 * np.abs(sampled - p).sum(), 0.5 * np.abs(mixture.cell_masses(GRID) - p).sum()


def test_recovers_a_known_front_back_mixture():
    truth, p = sampled_mixture([40.0, 137.0, -100.0], [3.0, 4.0, 6.0], [0.6, 0.3, 0.1])
    m = cues.mixture_summary(GRID, p)
    assert len(m) == 3
    np.testing.assert_allclose(m.means, truth.means, atol=MEAN_TOL_RAD)
    np.testing.assert_allclose(m.variances, truth.variances, rtol=VARIANCE_RTOL)
    np.testing.assert_allclose(m.weights, truth.weights, atol=WEIGHT_TOL)
    assert m.weights.sum() == pytest.approx(1.0)


def test_mode_across_the_wrap_is_one_component():
    truth, p = sampled_mixture([179.5], [5.0], [1.0])
    m = cues.mixture_summary(GRID, p)
    assert len(m) == 1
    assert abs(wrap_angle(m.means[0] - truth.means[0])) < MEAN_TOL_RAD
    assert m.variances[0] == pytest.approx(truth.variances[0], rel=VARIANCE_RTOL)


def test_light_modes_are_merged_into_a_neighbour():
    _, p = sampled_mixture([0.0, 90.0], [3.0, 3.0], [0.5, 0.5])
    p = p + 1e-6 * (1 + np.cos(40 * GRID))  # ripples with tiny maxima everywhere
    m = cues.mixture_summary(GRID, p / p.sum())
    assert len(m) == 2
    np.testing.assert_allclose(np.sort(np.rad2deg(m.means)), [0.0, 90.0], atol=0.1)


def test_flat_topped_mode_is_split_until_it_fits():
    p = np.exp(-(((np.rad2deg(GRID) - 90.0) / 12.0) ** 4))  # platykurtic lump, like ±90°
    p /= p.sum()
    m = cues.mixture_summary(GRID, p)
    assert len(m) >= 2
    assert max(total_variations(m, p)) <= MIXTURE_TOLERANCE + 0.01


def test_uniform_likelihood():
    m = cues.mixture_summary(GRID, np.ones_like(GRID))
    assert len(m) == 1 and m.variances[0] == pytest.approx(np.pi**2 / 3)


def test_refuses_bad_input():
    with pytest.raises(ValueError, match="non-negative"):
        cues.mixture_summary(GRID, np.zeros_like(GRID))
    with pytest.raises(ValueError, match="one value per angle"):
        cues.mixture_summary(GRID, np.ones(10))


@pytest.mark.parametrize("extractor", ["hrtf", "gcc"])
@pytest.mark.parametrize("snr", ["20db", "0db"])
def test_total_variation_on_kemar_renders(request, kemar_model, extractor, snr):
    renders = request.getfixturevalue(f"kemar_renders_{snr}")
    likelihood = getattr(cues, f"{extractor}_likelihood")
    worst = 0.0
    for ears in renders.ears:
        p = likelihood(ears, kemar_model)
        m = cues.mixture_summary(kemar_model.grid, p)
        assert m.weights.sum() == pytest.approx(1.0)
        assert np.all(np.diff(m.weights) <= 0)
        worst = max(worst, *total_variations(m, p))
    assert worst <= MAX_TOTAL_VARIATION


def test_front_back_peaks(kemar_model):
    _, p = sampled_mixture([30.3, 148.0, -60.0], [2.0, 2.0, 2.0], [0.6, 0.3, 0.1])
    best, mirror = cues.front_back_peaks(GRID, p)
    assert np.rad2deg(best) == pytest.approx(30.3, abs=0.05)
    assert np.rad2deg(mirror) == pytest.approx(148.0, abs=0.05)
    _, front_only = sampled_mixture([30.0], [2.0], [1.0])
    assert np.isnan(cues.front_back_peaks(GRID, front_only)[1])


def test_nearest_component_is_found_across_the_wrap():
    """170° is 15° from -175° the short way round; -90° is 85° away."""
    modes = cues.AzimuthMixture(np.deg2rad([-90.0, 170.0]), np.full(2, 0.01), np.array([0.6, 0.4]))
    index, offset = modes.nearest(np.deg2rad(-175.0))
    assert index == 1
    assert np.isclose(np.rad2deg(offset), -15.0)
