"""The grid belief against an independent exact Bayes over Fig. 3's N = 7 plan.

``python tools/exact_bayes_check.py [--runs 1000]``: the paper-reward N = 7 plan from Fig. 3's
prior (planned once, as `figures` does), applied to sources drawn from the prior with noisy
ITDs of eq. (2). For each run the grid belief (`binsim_loop.estimation.GridBelief`, the default
101² grid that follows the posterior) and a fixed 401 × 601 grid over the prior's principal
axes (no re-laying, the dynamic noise by the FFT, the head frames from the poses) compute the
posterior after 7 steps; the script prints both mean entropies and their paired difference
with its 95 % interval. ``tests/test_exact_beliefs.py`` runs it on 60 sources.
"""

from __future__ import annotations

import argparse

import numpy as np

from binsim_loop import Gaussian, load_scenario, shipped_scenario
from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.estimation import GridBelief, ItdMeasurement
from binsim_loop.geometry import pose_after_control, world_to_head
from binsim_loop.simulation.build import planner_from_scenario
from binsim_loop.simulation.figures import Z95


def fixed_grid_bayes(prior, poses, zs, model, r, q):
    """The posterior's entropy on a fixed grid over the prior's axes, Q by the FFT."""
    var, axes = np.linalg.eigh(prior.cov)
    n = (401, 601)
    half = 6.5 * np.sqrt(var)
    a = np.linspace(-half[0], half[0], n[0])
    b = np.linspace(-half[1], half[1], n[1])
    local = np.stack(np.meshgrid(a, b, indexing="ij"), axis=-1)
    points = prior.mean + local @ axes.T
    cell = (a[1] - a[0]) * (b[1] - b[0])
    log_p = -0.5 * np.sum(local**2 / var, axis=-1)
    pad = [(m, m) for m in (n[0] // 2, n[1] // 2)]
    wa = 2 * np.pi * np.fft.fftfreq(2 * (n[0] // 2) + n[0], a[1] - a[0])
    wb = 2 * np.pi * np.fft.fftfreq(2 * (n[1] // 2) + n[1], b[1] - b[0])
    transfer = np.exp(-0.5 * q**2 * (wa[:, None] ** 2 + wb[None, :] ** 2))
    for pose, z in zip(poses, zs, strict=True):
        p = np.exp(log_p - log_p.max())
        p = np.real(np.fft.ifft2(np.fft.fft2(np.pad(p, pad)) * transfer))
        p = np.maximum(p[pad[0][0] : -pad[0][1], pad[1][0] : -pad[1][1]], 1e-300)
        h = model.of_position(world_to_head(points, pose))
        log_p = np.log(p) - 0.5 * (z - h) ** 2 / r
    p = np.exp(log_p - log_p.max())
    p /= p.sum()
    p = p[p > 0]
    return float(-np.sum(p * np.log(p)) + np.log(cell))


def fig3_entropies(runs: int) -> tuple[np.ndarray, np.ndarray]:
    """The grid belief's and the fixed grid's entropies after the N = 7 plan, per run (nats)."""
    scenario = load_scenario(shipped_scenario("paper_fig3.toml"), ["planner.horizon=7"])
    prior = Gaussian(scenario.prior.mean, scenario.prior.cov)
    controls = planner_from_scenario(scenario).plan(prior, rng=1).controls
    model = ItdModel.woodworth(scenario.planner.head_radius_m, scenario.planner.sound_speed)
    r = (scenario.planner.itd_noise_us * 1e-6) ** 2
    q = scenario.filter.q_std_m
    ours, exact = [], []
    for seed in range(runs):
        rng = np.random.default_rng(seed)
        source = rng.multivariate_normal(prior.mean, prior.cov)  # F_0
        belief = GridBelief.from_gaussian(prior.mean, prior.cov, q_std_m=q)
        pose, poses, zs = np.zeros(3), [], []
        for u in controls:
            pose = pose_after_control(pose, u)
            source = source + q * rng.standard_normal(2)  # eq. (1): the state's own noise
            itd = float(model.of_position(world_to_head(source, pose)))
            z = itd + np.sqrt(r) * rng.standard_normal()
            belief = belief.predict(u).update(ItdMeasurement(z, model.of_position, r))
            poses.append(pose)
            zs.append(z)
        ours.append(belief.entropy)
        exact.append(fixed_grid_bayes(prior, poses, zs, model, r, q))
    return np.array(ours), np.array(exact)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    args = parser.parse_args(argv)
    ours, exact = fig3_entropies(args.runs)
    d = ours - exact
    half = Z95 * d.std(ddof=1) / np.sqrt(len(d))
    print(
        f"{args.runs} runs of Fig. 3's N = 7 plan: grid belief {ours.mean():.4f} nats, fixed grid "
        f"{exact.mean():.4f} nats; paired difference {d.mean():+.4f} ± {half:.4f} (95 %), "
        f"median |difference| {np.median(np.abs(d)):.4f}, largest {np.max(np.abs(d)):.3f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
