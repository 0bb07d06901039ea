"""Planner timings and quality: ``python benchmarks/planner.py [--quick]``.

Prints, per horizon N = 1..7: the median wall time of one planning call over 20 seeded priors
(and its median CPU time, which other processes on the machine disturb less),
the time of one J_N evaluation and of one J_N + gradient (forward-mode duals), and, for N ≤ 2,
the gap between the plan's J_N and the best of a dense random search (20 000 sequences).
Targets (one core): planning call N=1 ≤ 5 ms, N=3 ≤ 30 ms, N=5 ≤ 100 ms, N=7 ≤ 300 ms.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # the targets are for one core
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from binsim_loop.cues.itd_model import ItdModel  # noqa: E402
from binsim_loop.planning.planner import (  # noqa: E402
    expected_entropy,
    expected_entropy_and_gradient,
    plan_controls,
    random_admissible_controls,
)

R_MAX, PHI_MAX, ITD_NOISE_S = 0.1, np.deg2rad(15.0), 30e-6


def seeded_priors(n, seed=0):
    rng = np.random.default_rng(seed)
    priors = []
    for _ in range(n):
        rho = rng.uniform(1.0, 3.0)
        bearing = rng.uniform(-np.pi, np.pi)
        mean = rho * np.array([-np.sin(bearing), np.cos(bearing)])
        along, across = rng.uniform(0.1, 0.4), rng.uniform(0.02, 0.08)
        d = np.array([-np.sin(bearing), np.cos(bearing)])
        n_ = np.array([d[1], -d[0]])
        cov = along**2 * np.outer(d, d) + across**2 * np.outer(n_, n_)
        priors.append((mean, cov))
    return priors


def timed(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main(quick=False):
    model = ItdModel.woodworth()
    r = ITD_NOISE_S**2
    priors = seeded_priors(5 if quick else 20)
    print(
        f"{'N':>2} {'plan ms':>9} {'cpu ms':>8} {'iters':>6} {'J ms':>7} {'J+grad ms':>10} "
        f"{'gap vs random (nats)':>22}"
    )
    for horizon in range(1, 8):
        plan_ms, cpu_ms, iters, plans, gaps = [], [], [], [], []
        plan_controls(*priors[0], horizon, model, ITD_NOISE_S, R_MAX, PHI_MAX)  # warm-up
        for k, (mean, cov) in enumerate(priors):
            t0 = time.process_time()
            plan = plan_controls(mean, cov, horizon, model, ITD_NOISE_S, R_MAX, PHI_MAX, seed=k)
            cpu_ms.append(1e3 * (time.process_time() - t0))
            plan_ms.append(plan.ms)
            iters.append(plan.iterations)
            plans.append(plan)
        # the random-search reference, after the timing (its large batches would evict the
        # caches between the timed calls)
        for k, (mean, cov) in enumerate(priors[: (2 if quick else 5)] if horizon <= 2 else []):
            rng = np.random.default_rng(1000 + k)
            cand = random_admissible_controls(rng, (20_000, horizon), R_MAX, PHI_MAX)
            best = float(np.min(expected_entropy(cand, mean, np.linalg.cholesky(cov), model, r)))
            gaps.append(plans[k].expected_entropy - best)
        mean, cov = priors[0]
        sqrt_cov = np.linalg.cholesky(cov)
        u = random_admissible_controls(np.random.default_rng(5), (horizon,), R_MAX, PHI_MAX)
        args = (u, mean, sqrt_cov, model, r)
        j_ms = timed(lambda args=args: expected_entropy(*args), 50)
        g_ms = timed(lambda args=args: expected_entropy_and_gradient(*args), 50)
        gap = f"{max(gaps):+.4f} (worst of {len(gaps)})" if gaps else ""
        print(
            f"{horizon:>2} {np.median(plan_ms):>9.1f} {np.median(cpu_ms):>8.1f} "
            f"{np.median(iters):>6.0f} {j_ms:>7.2f} "
            f"{g_ms:>10.2f} {gap:>22}"
        )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="5 priors instead of 20")
    main(parser.parse_args().quick)
