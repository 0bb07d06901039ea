"""Speed of the moving-head renderer: 60 s at 44.1 kHz, against a static oaconvolve.

Usage: ``python benchmarks/render.py [--seconds 60] [--repeats 5]``. Prints the real-time
factor (seconds of audio per second of computing, one core) of three head motions, and the
ratio of their time to ``scipy.signal.oaconvolve`` of the same signal with one static HRIR
pair. Targets (issue 2): >= 100x real time, ratio <= 3.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.signal as ssig  # noqa: E402

from binsim_loop.render import PoseTrack, Renderer, VirtualSource  # noqa: E402
from binsim_loop.scenario import default_hrir_path  # noqa: E402
from binsim_loop.sofa_io import load_hrir_set  # noqa: E402


def best_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    hrir_set = load_hrir_set(default_hrir_path())
    fs = hrir_set.fs
    n = int(args.seconds * fs)
    x = np.random.default_rng(0).standard_normal(n)
    renderer = Renderer(hrir_set)
    source = [VirtualSource(np.array([1.5, 1.5]))]
    d = args.seconds
    motions = {
        "turning 30 deg/s in place": PoseTrack(np.array([0, d]), np.array([[0, 0, 0], [0, 0, np.deg2rad(30 * d)]])),
        "walking 0.05 m/s + turning": PoseTrack(
            np.array([0, d]), np.array([[0, 0, 0], [0.05 * d, -0.02 * d, np.deg2rad(10 * d)]])
        ),
        "static head": PoseTrack.static([0, 0, 0]),
    }
    pair = hrir_set.hrirs[0]
    oa_best, oa_median = best_time(lambda: ssig.oaconvolve(x[None, :], pair, axes=1), args.repeats)
    print(f"static oaconvolve, 2 ears, {d:g} s: best {oa_best * 1e3:.0f} ms, median {oa_median * 1e3:.0f} ms")
    print(f"{'motion':32s} {'best ms':>8s} {'median ms':>10s} {'x real time':>12s} {'/ oaconvolve':>13s}")
    for name, track in motions.items():
        best, median = best_time(lambda track=track: renderer.render(x, source, track), args.repeats)
        print(f"{name:32s} {best * 1e3:8.0f} {median * 1e3:10.0f} {d / best:12.0f} {best / oa_best:13.2f}")


if __name__ == "__main__":
    main()
