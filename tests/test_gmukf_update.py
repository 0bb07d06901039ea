"""The Gaussian-mixture srUKF against Bayes' rule computed on a grid, and its bookkeeping."""

import numpy as np
import pytest

from binsim_loop.cues import AzimuthMixture
from binsim_loop.estimation import gmukf
from binsim_loop.estimation.gmukf import Mixture, MixtureSettings
from binsim_loop.estimation.ukf import DEFAULT_PARAMS

#: A far, compact prior makes θ(x) nearly linear over it, so the UKF's Gaussian-sum posterior
#: should match the grid posterior's moments to a few percent of the prior spread (0.3 m):
#: the grid keeps the banana shape of the posterior that one Gaussian per mode cannot.
MEAN_TOL_M = 0.015
COV_REL_TOL = 0.08
WEIGHT_TOL = 0.02


def grid_posterior(prior_mean, prior_cov, modes, half_width=1.5, n=801):
    """p(x | y) ∝ N(x; m, P) Σ_j π_j N(θ(x); μ_j, σ_j²) on a grid: mean, cov, and mass per mode."""
    y = np.linspace(prior_mean[0] - half_width, prior_mean[0] + half_width, n)
    z = np.linspace(prior_mean[1] - half_width, prior_mean[1] + half_width, n)
    Y, Z = np.meshgrid(y, z, indexing="ij")
    X = np.stack([Y, Z], axis=-1)
    d = X - prior_mean
    prior = np.exp(-0.5 * np.einsum("...i,ij,...j->...", d, np.linalg.inv(prior_cov), d))
    theta = -np.arctan2(Y, Z)
    parts = []
    for mu, var, pi in zip(modes.means, modes.variances, modes.weights, strict=True):
        nu = np.angle(np.exp(1j * (theta - mu)))
        parts.append(pi * np.exp(-0.5 * nu**2 / var) / np.sqrt(2 * np.pi * var))
    post = prior * sum(parts)
    post /= post.sum()
    mean = np.einsum("ij,ijk->k", post, X)
    dd = X - mean
    cov = np.einsum("ij,ijk,ijl->kl", post, dd, dd)
    mass = np.array([np.sum(prior * p) for p in parts])
    return mean, cov, mass / mass.sum()


def test_two_mode_update_matches_grid_bayes():
    prior_mean = np.array([-1.2, 2.5])  # front-right, 2.8 m
    prior_cov = np.array([[0.09, 0.02], [0.02, 0.06]])
    theta0 = -np.arctan2(prior_mean[0], prior_mean[1])
    modes = AzimuthMixture(
        means=np.array([theta0 + 0.05, theta0 - 0.08]),
        variances=np.array([0.03, 0.02]) ** 2,
        weights=np.array([0.6, 0.4]),
    )
    settings = MixtureSettings(prune_below=0.0, merge_distance=0.0, max_components=10)
    post = gmukf.update(gmukf.mixture_from_gaussian(prior_mean, prior_cov), modes, settings)
    mean, cov = gmukf.moment_match(post)
    g_mean, g_cov, g_mass = grid_posterior(prior_mean, prior_cov, modes)
    np.testing.assert_allclose(mean, g_mean, atol=MEAN_TOL_M)
    np.testing.assert_allclose(cov, g_cov, atol=COV_REL_TOL * np.abs(g_cov).max())
    # the component updated with mode j carries the grid's mass of mode j
    order = np.argsort(np.argsort(-g_mass))
    np.testing.assert_allclose(np.sort(post.weights)[::-1][order], g_mass, atol=WEIGHT_TOL)


def test_listen_favours_the_hypothesis_on_the_heard_side():
    front = np.array([0.0, 2.0])
    back = np.array([0.0, -2.0])
    cov = np.diag([0.05, 0.05])
    prior = Mixture(
        np.array([0.5, 0.5]),
        np.stack([front + [0.3, 0], back + [0.3, 0]]),
        np.linalg.cholesky(np.stack([cov, cov])),
    )
    theta_front = -np.arctan2(0.3, 2.0)
    modes = AzimuthMixture(np.array([theta_front]), np.array([0.02**2]), np.array([1.0]))
    post = gmukf.update(prior, modes, MixtureSettings())
    top = post.means[np.argmax(post.weights)]
    assert top[1] > 0 and post.weights.max() > 0.99


def test_motion_moves_every_component_by_eq_3():
    mixture = gmukf.initial_mixture(
        AzimuthMixture(np.array([0.4, np.pi - 0.4]), np.array([0.05**2] * 2), np.array([0.5, 0.5])),
        (0.5, 5.0),
        6,
        MixtureSettings(merge_distance=0.0),
    )
    u = np.array([0.05, 0.08, np.deg2rad(10)])
    moved = gmukf.predict(mixture, u, None, DEFAULT_PARAMS)
    c, s = np.cos(u[2]), np.sin(u[2])
    R = np.array([[c, -s], [s, c]])
    np.testing.assert_allclose(moved.means, (mixture.means - u[:2]) @ R, atol=1e-12)
    np.testing.assert_allclose(moved.covs, R.T @ mixture.covs @ R, atol=1e-12)
    np.testing.assert_array_equal(moved.weights, mixture.weights)


def test_initial_mixture_lies_along_the_modes():
    modes = AzimuthMixture(
        np.array([0.3, np.pi - 0.3]), np.array([0.04**2, 0.04**2]), np.array([0.7, 0.3])
    )
    mixture = gmukf.initial_mixture(modes, (0.5, 5.0), 6, MixtureSettings(merge_distance=0.0))
    assert len(mixture) == 12
    theta = -np.arctan2(mixture.means[:, 0], mixture.means[:, 1])
    ranges = np.hypot(*mixture.means.T)
    front = np.abs(theta - 0.3) < 1e-9
    assert front.sum() == 6 and np.isclose(mixture.weights[front].sum(), 0.7)
    np.testing.assert_allclose(np.sort(ranges[front]), np.geomspace(0.5, 5.0, 6))
    # tangential spread r σ_θ: the variance across the bearing of each component
    for mean, cov in zip(mixture.means, mixture.covs, strict=True):
        r = np.hypot(*mean)
        across = np.array([-mean[1], mean[0]]) / r
        assert across @ cov @ across == pytest.approx((r * 0.04) ** 2)


def test_reduce_merges_prunes_and_caps():
    cov = np.eye(2) * 0.01
    means = np.array([[0.0, 1.0], [0.0, 1.0001], [1.0, 0.0], [5.0, 5.0]])
    weights = np.array([0.4, 0.4, 0.1999, 0.0001])
    mixture = Mixture(weights, means, np.linalg.cholesky(np.stack([cov] * 4)))
    reduced = gmukf.reduce(
        mixture, MixtureSettings(prune_below=1e-3, merge_distance=0.5, max_components=16)
    )
    assert len(reduced) == 2
    np.testing.assert_allclose(reduced.weights, [0.8, 0.2], atol=1e-3)
    capped = gmukf.reduce(
        mixture, MixtureSettings(prune_below=0.0, merge_distance=0.0, max_components=2)
    )
    assert len(capped) == 2 and np.isclose(capped.weights.sum(), 1)


def test_moment_match_against_sampling():
    rng = np.random.default_rng(0)
    covs = np.array([[[0.05, 0.01], [0.01, 0.02]], [[0.03, -0.01], [-0.01, 0.04]]])
    mixture = Mixture(
        np.array([0.3, 0.7]), np.array([[1.0, 2.0], [-0.5, 1.0]]), np.linalg.cholesky(covs)
    )
    which = rng.random(400_000) < 0.3
    samples = np.where(
        which[:, None],
        rng.multivariate_normal(mixture.means[0], covs[0], 400_000),
        rng.multivariate_normal(mixture.means[1], covs[1], 400_000),
    )
    mean, cov = gmukf.moment_match(mixture)
    np.testing.assert_allclose(mean, samples.mean(axis=0), atol=5e-3)
    np.testing.assert_allclose(cov, np.cov(samples.T), atol=5e-3)


def test_handoff_kinds():
    cov = np.eye(2) * 0.01
    mixture = Mixture(
        np.array([0.7, 0.3]),
        np.array([[0.0, 1.0], [0.0, -1.0]]),
        np.linalg.cholesky(np.stack([cov, cov])),
    )
    mean, _ = gmukf.handoff(mixture, "max_weight")
    np.testing.assert_array_equal(mean, [0.0, 1.0])
    mean, cov_mm = gmukf.handoff(mixture, "moment_matched")
    np.testing.assert_allclose(mean, [0.0, 0.4])
    assert cov_mm[1, 1] > 0.8
