"""Localization when the head that hears is not the listener's model of it (README, "HRIRs").

Runs ``binsim-loop run scenarios/source_behind.toml`` (a ``listen`` prior: no idea where the
source is) for six source positions that no setting was tuned on, twice each: the head hears
with the shipped KEMAR set and models itself with it too (matched), then hears with
``hrir/kemar_mismatched_head.sofa`` (`make_mismatched_kemar.py`) while still calibrating its
cues and fitting its ITD model on the shipped set (mismatched). Prints one row per run and the
count within ``--tolerance-m`` with front/back right.

Usage: ``python hrir/mismatch_localization.py --out /tmp/mismatch [--sources held-out|development|all]
[--jobs 2] [--hears OTHER.sofa]`` (about 1 min per six sources on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "source_behind.toml"
#: Sources (θ deg, positive to the right; range m), head at the origin facing +z. The floor on
#: the pseudo-likelihood's mode widths for a listener whose model is of another head
#: (`binsim_loop.cues.calibration.MIN_SIGMA_MODEL_DEG`, the default of `cues.min_sigma_deg`
#: then) was chosen on the first six ("development"); the other six ("held-out") were drawn
#: after.
SOURCES = {
    "development": [(-120.0, 1.5), (60.0, 2.5), (-30.0, 1.2), (170.0, 3.0), (100.0, 1.8),
                    (-150.0, 2.2)],
    "held-out": [(45.0, 2.0), (-80.0, 2.8), (135.0, 1.3), (-165.0, 1.8), (20.0, 3.5),
                 (-60.0, 1.0)],
}  # fmt: skip
HEARS = {
    "matched": "../hrir/mit_kemar_normal_pinna.sofa",
    "mismatched": "../hrir/kemar_mismatched_head.sofa",
}


def run(out: Path, hears: dict, condition: str, theta_deg: float, range_m: float) -> dict:
    theta = np.deg2rad(theta_deg)
    y, z = -range_m * np.sin(theta), range_m * np.cos(theta)
    folder = out / f"{condition}_{theta_deg:+.0f}_{range_m:g}"
    command = [
        sys.executable, "-c", "import sys; from binsim_loop.cli import main; sys.exit(main())",
        "run", str(SCENARIO), "--out", str(folder),
        "--quiet", "--set", f"source.position=[{y:.4f}, {z:.4f}]",
        "--set", f"audio.hrir={hears[condition]}",
        "--set", "cues.hrir=../hrir/mit_kemar_normal_pinna.sofa",
    ]  # fmt: skip
    subprocess.run(command, check=True)
    summary = json.loads((folder / "summary.json").read_text())
    return {"condition": condition, "theta_deg": theta_deg, "range_m": range_m, **summary}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--tolerance-m", type=float, default=0.15)
    parser.add_argument("--sources", choices=[*SOURCES, "all"], default="held-out")
    parser.add_argument(
        "--hears",
        help="SOFA file of the head that hears in the mismatched condition (default: "
        "hrir/kemar_mismatched_head.sofa), e.g. a real head of another person",
    )
    args = parser.parse_args(argv)
    out = Path(args.out)
    hears = dict(HEARS)
    if args.hears:
        hears["mismatched"] = str(Path(args.hears).resolve())
    chosen = [s for name, group in SOURCES.items() if args.sources in (name, "all") for s in group]
    jobs = [(c, t, r) for c in hears for t, r in chosen]
    with ThreadPoolExecutor(args.jobs) as pool:
        results = list(pool.map(lambda job: run(out, hears, *job), jobs))
    for condition in hears:
        rows = [r for r in results if r["condition"] == condition]
        good = 0
        for r in rows:
            ok = r["final_error_m"] <= args.tolerance_m and r["front_back_correct"]
            good += ok
            print(
                f"{condition:10s} theta {r['theta_deg']:+6.0f} deg, {r['range_m']:.1f} m: "
                f"error {r['final_error_m'] * 100:6.2f} cm, front/back "
                f"{'right' if r['front_back_correct'] else 'WRONG'}, entropy "
                f"{r['final_entropy_nats']:.2f} nats"
            )
        errors = np.array([r["final_error_m"] for r in rows])
        print(
            f"{condition}: {good} of {len(rows)} within {args.tolerance_m * 100:.0f} cm with "
            f"front/back right; median error {np.median(errors) * 100:.1f} cm"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
