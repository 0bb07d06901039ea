"""A source that pauses: the results table of docs/results.md, measured from scratch.

For each scene, ``binsim-loop montecarlo`` over 20 seeds (saved runs are reused on a rerun into
the same folder), then from the saved run records:

- the share of the listening windows where the source is silent (no direct sound reaches the
  head in any of its frames: ``playing_share = 0``) that updated the belief;
- the share of the windows where it plays throughout (``playing_share = 1``) that updated it;
- the median final error, and the share of runs with the truth inside the final 95 % ellipse
  (Mahalanobis distance² ≤ χ²₂(0.95) = 5.99) and with front/back right.

Usage: ``python tools/pausing_source.py [--runs 20] [--jobs 2] [--out DIR] [--only NAME ...]``
(about 25 min on 2 cores for every scene); prints the Markdown table.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
#: χ²₂ at 0.95: the 95 % ellipse.
CHI2_2_95 = 5.991464547107979


def _on_off_wav(path: Path, on_s: float = 2.0, off_s: float = 2.0) -> Path:
    """Band-passed noise (0.5-2.5 kHz) that plays ``on_s`` and pauses ``off_s``, 4 s looped."""
    import scipy.signal as ssig
    import soundfile

    fs = 44100
    rng = np.random.default_rng(2017)
    n = int((on_s + off_s) * fs)
    taps = ssig.firwin(2001, [500, 2500], pass_zero=False, fs=fs)
    x = ssig.fftconvolve(rng.standard_normal(n + len(taps) - 1), taps, "valid")
    x[int(on_s * fs) :] = 0.0
    soundfile.write(str(path), 0.5 * x / np.max(np.abs(x)), fs, subtype="PCM_24")
    return path


def scenes(work: Path) -> dict[str, tuple[Path, list[str]]]:
    """Name → (scenario, overrides) of every row of the table."""
    intermittent = SCENARIOS / "intermittent.toml"
    speech = SCENARIOS / "speech_source.toml"
    office = SCENARIOS / "room_office.toml"
    periodic = [[0.0, 2.0], [4.0, 6.0], [8.3, 10.3], [12.3, 14.3], [16.6, 18.6], [20.6, 22.6]]
    short = [[0.3, 1.3], [4.3, 5.3], [8.3, 9.3], [12.3, 13.3], [16.3, 17.3], [20.3, 21.3]]
    long = [[0.0, 3.0], [4.0, 7.0], [8.5, 11.5], [12.5, 15.5], [16.5, 19.5], [20.5, 23.5]]
    wav = _on_off_wav(work / "on2_off2.wav")
    steady = _on_off_wav(work / "on2_off0.wav", off_s=0.0)
    office_keys = ["prior.kind=listen", "run.steps=20", "planner.horizon=2", "audio.snr_db=40"]
    return {
        "intermittent (on 2 s, off 2 s)": (intermittent, []),
        "intermittent, always on": (intermittent, ["source.activity=always"]),
        "on 1 s, off 3 s": (intermittent, [f"source.activity={short}"]),
        "on 3 s, off 1 s": (intermittent, [f"source.activity={long}"]),
        "WAV on 2 s / off 2 s (the issue's)": (
            speech,
            [f"source.file={wav}", "source.activity=signal"],
        ),
        "the same WAV without its pauses": (
            speech,
            [f"source.file={steady}", "source.activity=signal"],
        ),
        "speech-like WAV, its own pauses": (speech, ["source.activity=signal"]),
        "office, on 2 s, off 2 s": (office, [*office_keys, f"source.activity={periodic}"]),
        "office, always on": (office, office_keys),
    }


def judge(folder: Path) -> dict:
    """The table's figures from a montecarlo folder's saved runs."""
    from binsim_loop.simulation.records import load_saved

    silent, playing, errors, inside, front_back = [], [], [], [], []
    for path in sorted((folder / "runs").glob("*.json")):
        r = load_saved(path)
        share, updated = r.playing_share[1:], r.updated[1:]
        silent += list(updated[share == 0])
        playing += list(updated[share == 1])
        errors.append(r.final_error_m)
        d = r.estimate_world[-1] - r.source_world
        inside.append(float(d @ np.linalg.solve(r.cov_world[-1], d)) <= CHI2_2_95)
        front_back.append(r.front_back_correct)
    return {
        "runs": len(errors),
        "silent": (len(silent), float(np.mean(silent)) if silent else float("nan")),
        "playing": (len(playing), float(np.mean(playing)) if playing else float("nan")),
        "median_error_cm": 100 * float(np.median(errors)),
        "inside_95": float(np.mean(inside)),
        "front_back": float(np.mean(front_back)),
    }


def table(results: dict[str, dict]) -> str:
    """The Markdown table."""
    lines = [
        "| scene | runs | silent windows that updated | windows playing throughout that "
        "updated | median final error | truth in the 95 % ellipse | front/back right |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        n_s, s = r["silent"]
        n_p, p = r["playing"]
        silent = "—" if n_s == 0 else f"{100 * s:.1f} % of {n_s}"
        playing = "—" if n_p == 0 else f"{100 * p:.1f} % of {n_p}"
        lines.append(
            f"| {name} | {r['runs']} | {silent} | {playing} | "
            f"{r['median_error_cm']:.2f} cm | {100 * r['inside_95']:.0f} % | "
            f"{100 * r['front_back']:.0f} % |"
        )
    return "\n".join(lines)


def main() -> int:
    """Run the scenes and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None, help="keep the runs here")
    parser.add_argument("--only", nargs="*", default=None, help="rows whose name holds these")
    args = parser.parse_args()
    work = args.out or Path(tempfile.mkdtemp(prefix="pausing_"))
    work.mkdir(parents=True, exist_ok=True)
    results = {}
    for i, (name, (scenario, overrides)) in enumerate(scenes(work).items()):
        if args.only and not any(word in name for word in args.only):
            continue
        folder = work / f"scene{i}"
        command = [sys.executable, "-m", "binsim_loop", "montecarlo", str(scenario)]
        command += [f"--set={o}" for o in overrides]
        command += ["--runs", str(args.runs), "--jobs", str(args.jobs), "--out", str(folder)]
        subprocess.run([*command, "--quiet"], check=True)
        results[name] = judge(folder)
        print(f"{name}: {results[name]}", file=sys.stderr)
    print(table(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
