"""What the head heard, step by step: the cue extractor's azimuth modes against the truth.

Runs one audio-mode scenario (as ``binsim-loop run``, nothing written) and prints, for every
step, the head's pose, the true azimuth of the source, the error of the estimate, and the
modes of the pseudo-likelihood the filter was updated with (mean ± spread, weight), with the
error of the mode nearest the truth. A biased extractor shows as a nearest mode off by more
than its spread, step after step (the wall scene of issue 16 is the example).

Usage: ``python tools/listen_diagnosis.py scenarios/room_office_wall.toml [--set key=value ...]``
"""

from __future__ import annotations

import argparse

import numpy as np

from binsim_loop.cues.mixture import mixture_summary
from binsim_loop.scenario import load_scenario
from binsim_loop.simulation.scene import run_scenario


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--modes", type=int, default=3, help="modes shown per step")
    args = parser.parse_args(argv)
    scenario = load_scenario(args.scenario, args.set)
    if scenario.run.measurement != "audio":
        parser.error("the diagnosis needs run.measurement = audio")
    record = run_scenario(scenario).record
    grid = record.likelihood_grid
    print(" k   head y, z (m)  heading  true az  error |  nearest mode off  | modes (deg ± deg, w)")
    for k in range(len(record.t_s)):
        p = record.likelihood[k]
        y, z, heading = record.pose[k]
        line = (
            f"{k:2d}  {y:6.2f} {z:6.2f}  {np.rad2deg(heading):7.1f}  "
            f"{np.rad2deg(record.true_azimuth[k]):7.1f}  {100 * record.error_m[k]:5.1f} cm |"
        )
        if not np.all(np.isfinite(p)):  # no listen yet (a Gaussian prior's step 0)
            print(line)
            continue
        modes = mixture_summary(grid, p)
        near, off = modes.nearest(record.true_azimuth[k])
        spread = np.sqrt(modes.variances)
        shown = ", ".join(
            f"{np.rad2deg(m):6.1f} ± {np.rad2deg(s):4.1f} ({w:.2f})"
            for m, s, w in list(zip(modes.means, spread, modes.weights, strict=True))[: args.modes]
        )
        print(f"{line} {np.rad2deg(off):+6.1f} ({np.abs(off) / spread[near]:4.1f} sd) | {shown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
