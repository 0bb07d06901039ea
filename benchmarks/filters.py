"""Filter timings: ``python benchmarks/filters.py``.

One square-root UKF step (predict with Q, then an ITD update), median over many calls.
`bench_gaussian_mixture` is the place to add the Gaussian-mixture filter when it exists.
"""

from __future__ import annotations

import time

import numpy as np

from binsim_loop.itd_model import ItdModel
from binsim_loop.ukf import predict, update


def median_us(fn, repeat=2000):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(times))


def bench_srukf():
    model = ItdModel.woodworth()
    mean = np.array([1.06, 1.06])
    sqrt_cov = np.linalg.cholesky(np.array([[0.126, 0.124], [0.124, 0.126]]))
    sqrt_q = 0.005 * np.eye(2)
    u = np.array([0.05, 0.03, 0.1])
    r = (30e-6) ** 2

    def step():
        m, s = predict(mean, sqrt_cov, u, sqrt_q)
        return update(m, s, -3e-4, model.of_position, r)

    t_step = median_us(step)
    t_pred = median_us(lambda: predict(mean, sqrt_cov, u, sqrt_q))
    t_upd = median_us(lambda: update(mean, sqrt_cov, -3e-4, model.of_position, r))
    print(f"srUKF predict+update: {t_step:.1f} µs  (predict {t_pred:.1f} µs, "
          f"update {t_upd:.1f} µs)")


def bench_gaussian_mixture():
    """Placeholder: time one Gaussian-mixture srUKF step once `binsim_loop` has one."""
    print("Gaussian-mixture srUKF: not implemented yet")


if __name__ == "__main__":
    bench_srukf()
    bench_gaussian_mixture()
