"""Several sources: the judged figures of two_talkers.toml and its variants, measured from scratch.

For each configuration, ``binsim-loop montecarlo`` over 20 seeds (saved runs are reused on a
rerun into the same folder), then from the saved run records (their `SourcesRecord`, the
optimal assignment of believed to true sources at the last step):

- the runs where every true source has a believed one within 10 cm with front/back right, and
  within 20 cm;
- the runs that end with the right number of believed sources (none missed, none false);
- the mean of the summed final entropy (the believed sources' entropies summed, a source not
  heard yet at the unheard belief's entropy when the count is known) and its 95 % CI
  (1.96 standard errors); for the static and random heads, the difference of their mean from
  the planned head's on the same scene and its 95 % CI (Welch).

The held-out scenes (other placements, levels and activity patterns) were not used to choose
any key.

Usage: ``python tools/several_sources.py [--runs 20] [--jobs 1] [--out DIR] [--only NAME ...]``
(about 20 min on 2 cores for all of them); prints the judged lines and the Markdown
table.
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
#: 95 % two-sided normal quantile.
Z95 = 1.959963984540054

#: Held out: the broadband source 2.0 m at 50° to the left, the voice 1.8 m at 15° to the right.
PLACED = [
    "sources.broadband.position=[1.532, 1.286]",
    "sources.speech.position=[-0.466, 1.739]",
]
#: Held out: the broadband source 6 dB quieter, on its own rhythm; the voice never pausing.
LEVELS = [
    "sources.broadband.level_db=-29.0",
    "sources.broadband.activity=[[0.0, 2.0], [3.5, 7.5], [9.0, 12.0], [14.0, 19.0], "
    "[21.0, 24.0], [26.0, 31.0], [33.0, 37.0], [39.0, 43.0]]",
    "sources.speech.activity=always",
]


def configurations() -> dict[str, tuple[Path, list[str], str | None]]:
    """Name → (scenario, overrides, the name of the planned head it is compared with)."""
    two = SCENARIOS / "two_talkers.toml"
    office = SCENARIOS / "two_talkers_office.toml"
    known = ["tracking.count=2"]
    return {
        "anechoic, count known": (two, known, None),
        "anechoic, count known, static": (two, [*known, "planner.strategy=static"], "anechoic, count known"),
        "anechoic, count known, random": (two, [*known, "planner.strategy=random"], "anechoic, count known"),
        "anechoic, count estimated": (two, [], None),
        "office, count known": (office, [], None),
        "office, count known, static": (office, ["planner.strategy=static"], "office, count known"),
        "office, count known, random": (office, ["planner.strategy=random"], "office, count known"),
        "held out: placements, count known": (two, [*known, *PLACED], None),
        "held out: placements, count estimated": (two, PLACED, None),
        "held out: levels and pauses, count known": (two, [*known, *LEVELS], None),
    }  # fmt: skip


def judge(folder: Path) -> dict:
    """The figures of a montecarlo folder's saved runs."""
    from binsim_loop.simulation.records import load_saved

    within10, within20, right_count, entropy, worst = [], [], [], [], []
    for path in sorted((folder / "runs").glob("*.json")):
        record = load_saved(path)
        sources = record.sources
        matches = sources.matches()
        errors = [np.inf if m.label is None else m.error_m for m in matches]
        summary = sources.summary(record.pose[-1])
        front_back = [a["front_back_correct"] for a in summary["assignment"]]
        within10.append(all(e <= 0.10 for e in errors) and all(front_back))
        within20.append(all(e <= 0.20 for e in errors))
        counts = sources.counts()
        right_count.append(counts["missed_sources"] == 0 and counts["false_sources"] == 0)
        entropy.append(float(sources.entropy_sum[-1]))
        worst.append(max(errors))
    entropy = np.asarray(entropy)
    return {
        "runs": len(entropy),
        "within10_fb": int(np.sum(within10)),
        "within20": int(np.sum(within20)),
        "right_count": int(np.sum(right_count)),
        "entropy": entropy,
        "entropy_mean": float(entropy.mean()),
        "entropy_ci": float(Z95 * entropy.std(ddof=1) / np.sqrt(len(entropy))),
        "worst_error_median_cm": 100 * float(np.median(worst)),
    }


def difference(a: dict, b: dict) -> tuple[float, float]:
    """Mean summed final entropy of ``a`` minus ``b``, and the 95 % CI of that (Welch), nats."""
    ea, eb = a["entropy"], b["entropy"]
    se = np.sqrt(ea.var(ddof=1) / len(ea) + eb.var(ddof=1) / len(eb))
    return float(ea.mean() - eb.mean()), float(Z95 * se)


def _minus(text: str) -> str:
    """A typographic minus."""
    return text.replace("-", "−")


def table(results: dict[str, dict], versus: dict[str, str | None]) -> str:
    """The Markdown table."""
    lines = [
        "| configuration | runs | both within 10 cm, front/back right | both within 20 cm | "
        "right number of sources | median of the worse error | summed final entropy | "
        "against the planned head |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        against = "—"
        if versus.get(name) in results:
            d, ci = difference(r, results[versus[name]])
            against = f"{_minus(format(d, '+.2f'))} ± {ci:.2f} nats"
        n = r["runs"]
        worst = r["worst_error_median_cm"]
        worst = (
            f"{worst:.1f} cm" if np.isfinite(worst) else "∞ (half the runs or more miss a source)"
        )
        lines.append(
            f"| {name} | {n} | {r['within10_fb']}/{n} | {r['within20']}/{n} | "
            f"{r['right_count']}/{n} | {worst} | "
            f"{_minus(format(r['entropy_mean'], '.2f'))} ± {r['entropy_ci']:.2f} nats | {against} |"
        )
    return "\n".join(lines)


def judged(results: dict[str, dict]) -> list[str]:
    """The issue's judged lines, each with its figure and whether it holds."""
    out = []

    def line(text: str, ok: bool) -> None:
        out.append(f"[{'pass' if ok else 'FAIL'}] {text}")

    if "anechoic, count known" in results:
        r = results["anechoic, count known"]
        line(f"anechoic, count known: both within 10 cm with front/back right in "
             f"{r['within10_fb']}/{r['runs']} (>= 18/20)", r["within10_fb"] >= 0.9 * r["runs"])  # fmt: skip
    if "office, count known" in results:
        r = results["office, count known"]
        line(f"office, count known: both within 20 cm in {r['within20']}/{r['runs']} (>= 16/20)",
             r["within20"] >= 0.8 * r["runs"])  # fmt: skip
    if "anechoic, count estimated" in results:
        r = results["anechoic, count estimated"]
        line(f"anechoic, count estimated: the right number at the end in "
             f"{r['right_count']}/{r['runs']} (>= 19/20)", r["right_count"] >= 0.95 * r["runs"])  # fmt: skip
    for name, (_, _, planned) in configurations().items():
        if planned is None or name not in results or planned not in results:
            continue
        d, ci = difference(results[planned], results[name])
        line(f"{planned}: N-step minus {name.rsplit(', ', 1)[-1]} on the summed final entropy "
             f"{d:+.2f} nats, 95 % CI ± {ci:.2f}", d < 0 and -d > ci)  # fmt: skip
    return out


def main() -> int:
    """Run the configurations and print the judged lines and the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None, help="keep the runs here")
    parser.add_argument("--only", nargs="*", default=None, help="rows whose name holds these")
    args = parser.parse_args()
    work = args.out or Path(tempfile.mkdtemp(prefix="several_sources_"))
    work.mkdir(parents=True, exist_ok=True)
    results, versus = {}, {}
    for i, (name, (scenario, overrides, planned)) in enumerate(configurations().items()):
        if args.only and not any(word in name for word in args.only):
            continue
        folder = work / f"config{i}"
        command = [sys.executable, "-m", "binsim_loop", "montecarlo", str(scenario)]
        command += [f"--set={o}" for o in overrides]
        command += ["--runs", str(args.runs), "--jobs", str(args.jobs), "--out", str(folder)]
        subprocess.run([*command, "--quiet"], check=True)
        results[name], versus[name] = judge(folder), planned
        r = results[name]
        print(
            f"{name}: within 10 cm + f/b {r['within10_fb']}/{r['runs']}, within 20 cm "
            f"{r['within20']}/{r['runs']}, right count {r['right_count']}/{r['runs']}, summed "
            f"final entropy {r['entropy_mean']:.2f} ± {r['entropy_ci']:.2f}",
            file=sys.stderr,
            flush=True,
        )
    print("\n".join(judged(results)))
    print()
    print(table(results, versus))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
