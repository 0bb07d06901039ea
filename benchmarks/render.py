"""Speed of the moving-head renderer: 60 s at 44.1 kHz, in free field and in a room.

Usage: ``python benchmarks/render.py [--seconds 60] [--repeats 5] [--skip-free-field]
[--long 3600]``; ``--seconds 0.5 --repeats 1 --long 1`` is the tests' tiny size.

Streamed (issue 12): ``scenarios/render_circle.toml`` rendered as ``binsim-loop render`` does
it, block by block into a WAV (`render_stream` + `write_binaural_stream`), for ``--long``
seconds (default 600; 3600 for the one-hour check): the real-time factor and the process's peak
resident memory, which must not grow with the duration (target: < 1 GiB for an hour). It runs
first, so the peak is the streamed render's own.

Free field: the real-time factor (seconds of audio per second of computing, one core) of three
head motions, and the ratio of their time to ``scipy.signal.oaconvolve`` of the same signal with
one static HRIR pair. Targets (issue 2): >= 100x real time, ratio <= 3.

Room (issue 7): the office of ``scenarios/room_office.toml`` (5 x 4 x 3 m, RT60 0.4 s, image
sources up to order 3 on the SOFA file's elevation rings, air absorption, late tail), head
turning at 30 deg/s: building the room model once, then `render_room` (the image sources by the
shared-FFT path, the tail by a static convolution), and the image sources by the exact path for
comparison. Target: >= 5x real time.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.signal as ssig  # noqa: E402

from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource  # noqa: E402
from binsim_loop.audio.room import render_room, room_model  # noqa: E402
from binsim_loop.audio.sofa_io import load_hrir_rings, load_hrir_set  # noqa: E402
from binsim_loop.audio.wav import write_binaural_stream  # noqa: E402
from binsim_loop.scenario import default_hrir_path, load_scenario, shipped_scenario  # noqa: E402
from binsim_loop.simulation.streaming import render_stream  # noqa: E402

#: The shipped office (5 x 4 x 3 m, RT60 0.4 s, order 3).
OFFICE = load_scenario(shipped_scenario("room_office.toml")).room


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
    parser.add_argument("--skip-free-field", action="store_true")
    parser.add_argument("--long", type=float, default=600.0, help="streamed render length, s")
    parser.add_argument("--only-long", action="store_true", help="only the streamed render")
    args = parser.parse_args()
    streamed(args.long)
    if args.only_long:
        return
    hrir_set = load_hrir_set(default_hrir_path())
    fs = hrir_set.fs
    n = int(args.seconds * fs)
    x = np.random.default_rng(0).standard_normal(n)
    renderer = Renderer(hrir_set)
    source = [VirtualSource(np.array([1.5, 1.5]))]
    d = args.seconds
    motions = {
        "turning 30 deg/s in place": PoseTrack(
            np.array([0, d]), np.array([[0, 0, 0], [0, 0, np.deg2rad(30 * d)]])
        ),
        "walking 0.05 m/s + turning": PoseTrack(
            np.array([0, d]), np.array([[0, 0, 0], [0.05 * d, -0.02 * d, np.deg2rad(10 * d)]])
        ),
        "static head": PoseTrack.static([0, 0, 0]),
    }
    if not args.skip_free_field:
        free_field(renderer, x, source, motions, hrir_set.hrirs[0], d, args.repeats)
    room(renderer, x, d, args.repeats)


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far, MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def streamed(seconds: float) -> None:
    """``render_circle.toml`` for ``seconds``, streamed into a WAV as the command line does."""
    scenario = load_scenario(
        shipped_scenario("render_circle.toml"), [f"head.duration_s={seconds:g}"]
    )
    before = peak_rss_mib()
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    stream = render_stream(scenario)
    with tempfile.TemporaryDirectory() as folder:
        stats = write_binaural_stream(
            Path(folder) / "binaural.wav", stream.blocks(), stream.fs, stream.gain
        )
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    print(
        f"streamed render_circle, {seconds:g} s to a WAV: {wall:.1f} s wall, {cpu:.1f} s CPU, "
        f"{seconds / wall:.0f}x real time ({seconds / cpu:.0f}x per CPU second); peak RSS "
        f"{peak_rss_mib():.0f} MiB (after imports {before:.0f} MiB); {stats.clipped} clipped\n"
    )


def free_field(renderer, x, source, motions, pair, d, repeats) -> None:
    """The free-field table."""
    oa_best, oa_median = best_time(lambda: ssig.oaconvolve(x[None, :], pair, axes=1), repeats)
    print(
        f"static oaconvolve, 2 ears, {d:g} s: best {oa_best * 1e3:.0f} ms, median {oa_median * 1e3:.0f} ms"
    )
    print(
        f"{'motion':32s} {'best ms':>8s} {'median ms':>10s} {'x real time':>12s} {'/ oaconvolve':>13s}"
    )
    for name, track in motions.items():
        best, median = best_time(lambda track=track: renderer.render(x, source, track), repeats)
        print(
            f"{name:32s} {best * 1e3:8.0f} {median * 1e3:10.0f} {d / best:12.0f} {best / oa_best:13.2f}"
        )


def room(renderer, x, d, repeats) -> None:
    """The office at order 3, head turning at 30 deg/s."""
    hrir_set = renderer.hrir_set
    rings = load_hrir_rings(default_hrir_path())
    t0 = time.perf_counter()
    model = room_model(
        OFFICE.shoebox(renderer.sound_speed),  # the room numerics take a plain SI Shoebox
        np.array([1.5, 1.5]),
        hrir_set,
        renderer.sound_speed,
        np.random.default_rng(0),
        rings,
    )
    build = time.perf_counter() - t0
    track = PoseTrack(np.array([0, d]), np.array([[0, 0, 0], [0, 0, np.deg2rad(30 * d)]]))
    renderer.render_many_sources(x[:4096], model.sources, track, 0, 4096)  # build the tables
    print(
        f"\noffice room, order 3: {len(model.sources)} image sources, tail "
        f"{model.tail.filters.shape[1] / hrir_set.fs:.2f} s; model built in {build * 1e3:.0f} ms"
    )
    print(
        f"{'turning 30 deg/s in the office':42s} {'best ms':>8s} {'median ms':>10s} {'x real time':>12s}"
    )
    runs = {
        "render_room (shared FFT + tail)": lambda: render_room(renderer, x, model, track),
        "image sources, shared-FFT path": lambda: renderer.render_many_sources(
            x, model.sources, track
        ),
    }
    for name, fn in runs.items():
        best, median = best_time(fn, repeats)
        print(f"{name:42s} {best * 1e3:8.0f} {median * 1e3:10.0f} {d / best:12.1f}")
    n_exact = int(min(d, 10.0) * hrir_set.fs)  # the exact path is slow: time 10 s of it
    label = f"image sources, exact path ({n_exact / hrir_set.fs:g} s)"
    best, median = best_time(lambda: renderer.render(x[:n_exact], model.sources, track), 1)
    print(
        f"{label:42s} {best * 1e3:8.0f} {median * 1e3:10.0f} {n_exact / hrir_set.fs / best:12.1f}"
    )


if __name__ == "__main__":
    main()
