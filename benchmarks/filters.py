"""Filter timings: ``python benchmarks/filters.py [--repeat 2000] [--runs 20]``.

One square-root UKF step (predict with Q, then an ITD update), and one Gaussian-mixture srUKF
step (predict every component, Gaussian-sum update with the azimuth modes of a listen, prune,
merge, cap) at the component counts a `listen` prior starts with and settles to; medians.

The beliefs that keep all the information (`binsim_loop.estimation.exact`): every predict and
update of ``--runs`` runs of Fig. 3's N = 7 plan from its prior (the source drawn from it),
with the grid (``filter.grid_points``) and with 4000 particles; their median and mean, since
an update that lays the grid again costs more than one that does not.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, like the other benchmarks
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from binsim_loop.cues import AzimuthMixture  # noqa: E402
from binsim_loop.cues.itd_model import ItdModel  # noqa: E402
from binsim_loop.estimation import (  # noqa: E402
    GridBelief,
    ItdMeasurement,
    ParticleBelief,
    gmukf,  # noqa: E402
)
from binsim_loop.estimation.gmukf import MixtureSettings  # noqa: E402
from binsim_loop.estimation.ukf import DEFAULT_PARAMS, predict, update  # noqa: E402
from binsim_loop.geometry import pose_after_control, world_to_head  # noqa: E402


def median_us(fn, repeat=2000):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(times))


def bench_srukf(repeat=2000):
    model = ItdModel.woodworth()
    mean = np.array([1.06, 1.06])
    sqrt_cov = np.linalg.cholesky(np.array([[0.126, 0.124], [0.124, 0.126]]))
    sqrt_q = 0.005 * np.eye(2)
    u = np.array([0.05, 0.03, 0.1])
    r = (30e-6) ** 2

    def step():
        m, s = predict(mean, sqrt_cov, u, sqrt_q)
        return update(m, s, -3e-4, model.of_position, r)

    t_step = median_us(step, repeat)
    t_pred = median_us(lambda: predict(mean, sqrt_cov, u, sqrt_q), repeat)
    t_upd = median_us(lambda: update(mean, sqrt_cov, -3e-4, model.of_position, r), repeat)
    print(
        f"srUKF predict+update: {t_step:.1f} µs  (predict {t_pred:.1f} µs, update {t_upd:.1f} µs)"
    )


def bench_gaussian_mixture(repeat=500):
    settings = MixtureSettings()
    sqrt_q = 0.005 * np.eye(2)
    u = np.array([0.0, 0.0, np.deg2rad(15)])
    # a first listen of a source at 150 deg: front and back modes
    modes = AzimuthMixture(
        np.deg2rad([150.0, 30.0]), np.deg2rad([2.0, 2.0]) ** 2, np.array([0.9, 0.1])
    )
    start = gmukf.initial_mixture(modes, (0.5, 5.0), 6, settings)
    later = AzimuthMixture(
        np.deg2rad([135.0, 45.0, 140.0]),
        np.deg2rad([2.0, 2.0, 3.0]) ** 2,
        np.array([0.8, 0.1, 0.1]),
    )
    settled = start
    for _ in range(5):
        settled = gmukf.update(gmukf.predict(settled, u, sqrt_q, DEFAULT_PARAMS), later, settings)
    for name, mixture in (("first listen", start), ("settled", settled)):
        t = median_us(
            lambda m=mixture: gmukf.update(
                gmukf.predict(m, u, sqrt_q, DEFAULT_PARAMS), later, settings
            ),
            repeat=repeat,
        )
        print(
            f"GMsrUKF step, {len(mixture)} components x {len(later.means)} modes ({name}): "
            f"{t:.0f} µs"
        )


def bench_exact(runs=20):
    from binsim_loop import Gaussian, load_scenario, shipped_scenario
    from binsim_loop.simulation.build import planner_from_scenario

    scenario = load_scenario(shipped_scenario("paper_fig3.toml"), ["planner.horizon=7"])
    prior = Gaussian(scenario.prior.mean, scenario.prior.cov)
    controls = planner_from_scenario(scenario).plan(prior, rng=1).controls
    model = ItdModel.woodworth(scenario.planner.head_radius_m, scenario.planner.sound_speed)
    r = (scenario.planner.itd_noise_us * 1e-6) ** 2
    q = 0.005  # the audio scenes' dynamic noise, so that the prediction has work to do
    makers = {
        f"grid {scenario.filter.grid_points}²": lambda seed: GridBelief.from_gaussian(
            prior.mean, prior.cov, q_std_m=q
        ),
        "4000 particles": lambda seed: ParticleBelief.from_gaussian(
            prior.mean, prior.cov, seed, q_std_m=q
        ),
    }
    for name, make in makers.items():
        times = {"predict": [], "update": []}
        for seed in range(runs):
            rng = np.random.default_rng(seed)
            source = rng.multivariate_normal(prior.mean, prior.cov)
            belief, pose = make(seed), np.zeros(3)
            for u in controls:
                pose = pose_after_control(pose, u)
                itd = float(model.of_position(world_to_head(source, pose)))
                z = itd + np.sqrt(r) * rng.standard_normal()
                t0 = time.perf_counter()
                belief = belief.predict(u)
                t1 = time.perf_counter()
                belief = belief.update(ItdMeasurement(z, model.of_position, r))
                t2 = time.perf_counter()
                times["predict"].append(t1 - t0)
                times["update"].append(t2 - t1)
        parts = [
            f"{k} median {1e3 * np.median(v):.2f} ms, mean {1e3 * np.mean(v):.2f} ms"
            for k, v in times.items()
        ]
        print(f"{name} step (Fig. 3 plan, {runs} runs): " + "; ".join(parts))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2000, help="timed calls of each srUKF step")
    parser.add_argument("--runs", type=int, default=20, help="runs of the exact beliefs")
    args = parser.parse_args()
    bench_srukf(args.repeat)
    bench_gaussian_mixture(max(1, args.repeat // 4))
    bench_exact(args.runs)
