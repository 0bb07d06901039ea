"""Speed of the cue extractor: ITD and 1° pseudo-likelihoods of 60 s of KEMAR-rendered audio.

Run: ``python benchmarks/cues.py [--seconds 60] [--repeats 3]`` (one core: it sets
OMP_NUM_THREADS=1 etc.).
Target: ≥ 50× real time for the frame ITDs plus both pseudo-likelihoods.
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from binsim_loop import cues  # noqa: E402
from binsim_loop.audio.sofa_io import load_hrir_set  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 60.0
WINDOW_S = 0.25


def best_of(function, repeats=3):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return min(times), result


def main(duration_s: float = DURATION_S, repeats: int = 3):
    hrir_set = load_hrir_set(ROOT / "hrir" / "mit_kemar_normal_pinna.sofa")
    start = time.perf_counter()
    model = cues.calibrate(hrir_set)
    calibration_s = time.perf_counter() - start
    rng = np.random.default_rng(0)
    ears = cues.simulate_window(hrir_set, np.deg2rad(30), int(duration_s * hrir_set.fs), 20.0, rng)
    n_window = int(WINDOW_S * model.fs)
    windows = [ears[:, i : i + n_window] for i in range(0, ears.shape[1] - n_window + 1, n_window)]

    def per_window(likelihood):
        return lambda: [cues.mixture_summary(model.grid, likelihood(w, model)) for w in windows]

    cases = {
        "frame ITD (GCC-PHAT, 20 ms frames)": lambda: cues.frame_itd(ears, model),
        "gcc likelihood, 0.25 s windows (closed-loop call)": lambda: [
            cues.gcc_likelihood(w, model) for w in windows
        ],
        "hrtf likelihood, 0.25 s windows (closed-loop call)": lambda: [
            cues.hrtf_likelihood(w, model) for w in windows
        ],
        "gcc likelihood + mixture summary per window": per_window(cues.gcc_likelihood),
        "hrtf likelihood + mixture summary per window": per_window(cues.hrtf_likelihood),
        "gcc likelihood track (window on every frame)": lambda: cues.gcc_likelihood_track(
            ears, model, WINDOW_S
        ),
        "hrtf likelihood track (window on every frame)": lambda: cues.hrtf_likelihood_track(
            ears, model, WINDOW_S
        ),
    }
    print(f"calibration (incl. Monte Carlo sharpness): {calibration_s:.2f} s")
    print(f"{duration_s:g} s of audio at {model.fs:g} Hz, {len(windows)} windows of {WINDOW_S} s")
    elapsed = {}
    for name, function in cases.items():
        seconds, _ = best_of(function, repeats)
        elapsed[name] = seconds
        print(f"  {name:52s} {seconds * 1e3:8.1f} ms  {duration_s / seconds:8.0f}× real time")
    total = (
        elapsed["frame ITD (GCC-PHAT, 20 ms frames)"]
        + elapsed["gcc likelihood + mixture summary per window"]
        + elapsed["hrtf likelihood + mixture summary per window"]
    )
    print(
        f"ITD + both likelihoods with mixture summaries: {total * 1e3:.1f} ms, "
        f"{duration_s / total:.0f}× real time (target ≥ 50×)"
    )
    one = windows[0]
    seconds, _ = best_of(
        lambda: cues.mixture_summary(model.grid, cues.hrtf_likelihood(one, model)), repeats=20
    )
    print(f"one closed-loop step (hrtf likelihood of 0.25 s + mixture): {seconds * 1e3:.2f} ms")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=DURATION_S, help="audio to analyse, s")
    parser.add_argument("--repeats", type=int, default=3, help="timed calls of each case")
    args = parser.parse_args()
    main(args.seconds, args.repeats)
