"""Planner timings and quality: ``python benchmarks/planner.py [--quick] [--reward paper|filter]``.

``--bayes``: the timings of the "bayes" reward instead (`binsim_loop.planning.bayes`, the
exact posterior's expected entropy): per horizon, one value-and-gradient call on a batch of 32
sequences and one planning call from Fig. 3's prior, medians over ``--bayes-repeats``.

For each reward and each horizon N = 1..7, over 20 seeded priors, one core:

- ``plan ms``: median wall time of one planning call (`plan_controls`), ``cpu ms`` its median
  CPU time (less disturbed by other processes on the machine), ``iters`` the median
  iterations of the winning start;
- ``J ms`` / ``J+g ms``: one value evaluation and one value-and-gradient evaluation of a
  single sequence on the float kernel with its adjoint gradient (`binsim_loop.planning.kernel`,
  what the planner uses), and ``ref J+g``: the same on the forward dual numbers of
  `binsim_loop.planning.rewards` (the tested reference);
- ``vals`` / ``grads``: control sequences whose value alone, and value and gradient, one
  planning call computed (medians; for N ≤ 3 the screen's sequences count as gradients: its
  pass also gives the starts' gradients), and ``plan/J+g``: the call's time in units of one
  kernel value-and-gradient evaluation;
- ``naive ms`` and ``plan/naive``: a plain loop-by-loop evaluation of the reward without
  gradient (covariance-form UKF, one trajectory and one sigma point at a time, written here
  from the definitions), measured in the same run, and the planning call in units of it;
- ``gap``: for N ≤ 2, the worst (over 5 priors) difference between the plan's value and the
  best of a dense random search (20 000 sequences); negative: the plan is better.

Targets (issue 14, medians, one core): N=1 ≤ 2 ms, N=2 ≤ 8 ms, N=3 ≤ 8 ms, N=7 ≤ 60 ms;
at most 35 naive evaluations per call at N = 3 and 7; N ≤ 2 within 0.005 nats of the search.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # the targets are for one core
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from binsim_loop.estimation.ukf import DEFAULT_PARAMS  # noqa: E402
from binsim_loop.planning.kernel import kernel_value, kernel_value_and_gradient  # noqa: E402
from binsim_loop.planning.measurement import MeasurementModel  # noqa: E402
from binsim_loop.planning.planner import (  # noqa: E402
    plan_controls,
    random_admissible_controls,
)
from binsim_loop.planning.rewards import expected_entropy, value_and_gradient  # noqa: E402

R_MAX, PHI_MAX, ITD_NOISE_S = 0.1, np.deg2rad(15.0), 30e-6
A, C_SOUND = 0.0875, 343.0


def seeded_priors(n, seed=0):
    """``n`` Gaussian beliefs 1-3 m away in any direction, 10-40 cm along, 2-8 cm across."""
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


# ------------------------------------------------------------------------------------------------
# the naive loop-by-loop rewards (no batching, no gradient)
# ------------------------------------------------------------------------------------------------
def _h(x):
    theta = -np.arctan2(x[0], x[1])
    lateral = np.arcsin(np.sin(theta))
    return A / C_SOUND * (lateral + np.sin(lateral))


def _move(x, u):
    c, s = np.cos(u[2]), np.sin(u[2])
    return np.array([c * (x[0] - u[0]) + s * (x[1] - u[1]), c * (x[1] - u[1]) - s * (x[0] - u[0])])


def _weights(n):
    wm = [0.0] + [0.5 / n] * (2 * n)  # α = 1, β = 2, κ = 0: λ = 0
    wc = [2.0] + wm[1:]
    return wm, wc, np.sqrt(n)


def _sigma(m, p, scale):
    low = np.linalg.cholesky(p)
    cols = [scale * low[:, i] for i in range(len(m))]
    return [m] + [m + c for c in cols] + [m - c for c in cols]


def _ukf_step(m, p, u, z, r):
    wm, wc, scale = _weights(2)
    pts = [_move(x, u) for x in _sigma(m, p, scale)]
    m = sum(w * y for w, y in zip(wm, pts, strict=True))
    p = sum(w * np.outer(y - m, y - m) for w, y in zip(wc, pts, strict=True))
    pts = _sigma(m, p, scale)
    zs = [_h(x) for x in pts]
    zm = sum(w * q for w, q in zip(wm, zs, strict=True))
    s = sum(w * (q - zm) ** 2 for w, q in zip(wc, zs, strict=True)) + r
    if z is None:
        return m, p, s
    pxz = sum(w * (x - m) * (q - zm) for w, x, q in zip(wc, pts, zs, strict=True))
    k = pxz / s
    return m + k * (z - zm), p - np.outer(k, k) * s, s


def _future(controls, mean, cov, d, r):
    wm, wc, scale = _weights(2)
    zs = []
    for x in _sigma(mean, cov, scale):
        traj = []
        for u in controls[:d]:
            x = _move(x, u)
            traj.append(_h(x))
        zs.append(np.array(traj))
    zhat = sum(w * z for w, z in zip(wm, zs, strict=True))
    cz = sum(w * np.outer(z - zhat, z - zhat) for w, z in zip(wc, zs, strict=True))
    return zhat, cz + r * np.eye(d)


def naive_paper(controls, mean, cov, r):
    """J_N of eqs. (8)-(9), loop by loop."""
    n_steps = len(controls)
    j = 0.5 * np.log((2 * np.pi * np.e) ** 2 * np.linalg.det(cov))
    j += 0.5 * n_steps * np.log(2 * np.pi * np.e * r)
    j -= 0.5 * np.log(2 * np.pi * np.e * _ukf_step(mean, cov, controls[0], None, r)[2])
    for i in range(2, n_steps + 1):
        d = i - 1
        zhat, cz = _future(controls, mean, cov, d, r)
        wd, _, scale_d = _weights(d)
        for w_j, z_j in zip(wd, _sigma(zhat, cz, scale_d), strict=True):
            if w_j == 0.0:
                continue
            m, p = mean, cov
            for step in range(d):
                m, p, _ = _ukf_step(m, p, controls[step], z_j[step], r)
            j -= w_j * 0.5 * np.log(2 * np.pi * np.e * _ukf_step(m, p, controls[d], None, r)[2])
    return j


def naive_filter(controls, mean, cov, r):
    """The filter-consistent reward, loop by loop."""
    n = len(controls)
    zhat, cz = _future(controls, mean, cov, n, r)
    wn, _, scale_n = _weights(n)
    total = 0.0
    for w_j, z_j in zip(wn, _sigma(zhat, cz, scale_n), strict=True):
        if w_j == 0.0:
            continue
        m, p = mean, cov
        for u, z in zip(controls, z_j, strict=True):
            m, p, _ = _ukf_step(m, p, u, z, r)
        total += w_j * 0.5 * np.log((2 * np.pi * np.e) ** 2 * np.linalg.det(p))
    return total


NAIVE = {"paper": naive_paper, "filter": naive_filter}


def timed(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main(quick=False, rewards=("paper", "filter"), horizons=range(1, 8)):
    model = MeasurementModel.from_noise_std(_woodworth(), ITD_NOISE_S)
    r = model.noise_variance_s2
    priors = seeded_priors(5 if quick else 20)
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    print(
        f"{'reward':>6} {'N':>2} {'plan ms':>8} {'cpu ms':>7} {'iters':>5} {'J ms':>6} "
        f"{'J+g ms':>7} {'ref J+g':>7} {'vals':>5} {'grads':>5} {'plan/J+g':>8} {'naive ms':>8} "
        f"{'plan/naive':>10} {'gap (nats)':>11}"
    )
    for reward in rewards:
        for horizon in horizons:
            plan_ms, cpu_ms, iters, plans, vals, grads, gaps = [], [], [], [], [], [], []
            plan_controls(*priors[0], horizon, model, reward=reward)  # warm-up
            for k, (mean, cov) in enumerate(priors):
                t0 = time.process_time()
                plan = plan_controls(mean, cov, horizon, model, reward=reward, seed=k)
                cpu_ms.append(1e3 * (time.process_time() - t0))
                plan_ms.append(plan.ms)
                iters.append(plan.iterations)
                vals.append(plan.value_evaluations)
                grads.append(plan.gradient_evaluations)
                plans.append(plan)
            mean, cov = priors[0]
            sqrt_cov = np.linalg.cholesky(cov)
            u = random_admissible_controls(np.random.default_rng(5), (horizon,), R_MAX, PHI_MAX)
            args = (u, mean, sqrt_cov, model)
            kargs = args + (DEFAULT_PARAMS, reward)
            j_ms = timed(lambda a=kargs: kernel_value(*a), 30)
            g_ms = timed(lambda a=kargs: kernel_value_and_gradient(*a), 30)
            ref_ms = timed(lambda a=args, w=reward: value_and_gradient(*a, reward=w), 30)
            naive = (u, mean, cov, r)
            naive_ms = timed(lambda a=naive, f=NAIVE[reward]: f(*a), 5 if horizon > 4 else 20)
            # the random-search reference, after the timing (its large batches would evict the
            # caches between the timed calls)
            for k, (m_k, c_k) in enumerate(priors[: (2 if quick else 5)] if horizon <= 2 else []):
                rng = np.random.default_rng(1000 + k)
                cand = random_admissible_controls(rng, (20_000, horizon), R_MAX, PHI_MAX)
                best = float(
                    np.min(
                        expected_entropy(cand, m_k, np.linalg.cholesky(c_k), model, reward=reward)
                    )
                )
                gaps.append(plans[k].expected_entropy - best)
            med = float(np.median(plan_ms))
            gap = f"{max(gaps):+.4f}" if gaps else ""
            print(
                f"{reward:>6} {horizon:>2} {med:>8.1f} {np.median(cpu_ms):>7.1f} "
                f"{np.median(iters):>5.0f} {j_ms:>6.2f} {g_ms:>7.2f} {ref_ms:>7.2f} "
                f"{np.median(vals):>5.0f} "
                f"{np.median(grads):>5.0f} {med / g_ms:>8.1f} {naive_ms:>8.2f} "
                f"{med / naive_ms:>10.1f} {gap:>11}"
            )
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


def _woodworth():
    from binsim_loop.cues.itd_model import ItdModel

    return ItdModel.woodworth(A, C_SOUND)


def bayes_timings(horizons, repeats=3):
    """The "bayes" reward's cost: a batch's value and gradient, and a whole plan (ms)."""
    from binsim_loop import Gaussian
    from binsim_loop.planning import MeasurementModel, Planner
    from binsim_loop.planning.bayes import BAYES_DRAWS, grid_points

    measurement = MeasurementModel.from_noise_std(_woodworth(), 30e-6)
    mean = np.array([1.06, 1.06])
    cov = np.array([[0.126, 0.124], [0.124, 0.126]])
    sqrt_cov = np.linalg.cholesky(cov)
    rng = np.random.default_rng(0)
    print(f"bayes reward: {BAYES_DRAWS} draws; one core")
    for horizon in horizons:
        batch = np.concatenate(
            [
                rng.uniform(-0.07, 0.07, (32, horizon, 2)),
                rng.uniform(-0.25, 0.25, (32, horizon, 1)),
            ],
            axis=-1,
        )
        vg = timed(
            lambda b=batch: value_and_gradient(b, mean, sqrt_cov, measurement, reward="bayes"),
            repeats,
        )
        planner = Planner(horizon=horizon, reward="bayes", measurement=measurement)
        plan = timed(lambda p=planner: p.plan(Gaussian(mean, cov), rng=1), repeats)
        n = grid_points(horizon)
        print(
            f"  N = {horizon}: grid {n}², value and gradient of 32 sequences "
            f"{vg:.0f} ms, a plan {plan:.0f} ms"
        )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="5 priors instead of 20")
    parser.add_argument("--reward", choices=["paper", "filter"], action="append")
    parser.add_argument("--horizons", type=int, nargs="+", default=list(range(1, 8)))
    parser.add_argument("--bayes", action="store_true", help='time the "bayes" reward instead')
    parser.add_argument("--bayes-repeats", type=int, default=3)
    args = parser.parse_args()
    if args.bayes:
        bayes_timings(args.horizons, args.bayes_repeats)
    else:
        main(args.quick, tuple(args.reward or ("paper", "filter")), args.horizons)
