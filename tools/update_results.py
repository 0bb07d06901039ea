"""Re-run the experiments behind the numbers the docs quote, and rewrite those numbers.

Usage::

    python tools/update_results.py                 # every section (about 1 h on 2 busy cores)
    python tools/update_results.py fig2 cues       # only these sections
    python tools/update_results.py --quick         # the quick sections (what the test re-runs)
    python tools/update_results.py --check fig2    # rewrite nothing; exit 1 where the docs differ
    python tools/update_results.py --list          # the sections, what each runs, how long

The docs hold each generated passage between two HTML comments, which Markdown does not show::

    <!-- results: fig2 -->...<!-- /results: fig2 -->

Each section runs binsim-loop's own commands (``binsim_loop.cli.main``, in this process, into a
temporary folder), reads what they wrote (``summary.json``, the CSV tables, the saved runs)
and renders its passage; only the text between a section's markers is rewritten, in
``README.md`` and ``docs/*.md``. The prose around the numbers lives in this file (`SECTIONS`):
edit it here, then run the section. ``tests/test_docs_results.py`` re-runs the quick sections
and fails when the docs disagree with what the code gives; the long ones (1000-run figures,
sweeps, batches of room runs) are run by this tool only.

Numbers are rounded as printed; minus signs are typographic (−). Timings are not generated:
they differ from run to run, and the docs give them as measured.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import math
import re
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the checkout's package, whatever is installed

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SCENARIOS = ROOT / "scenarios"
#: Local worker processes of the batch commands.
JOBS = 2


# --------------------------------------------------------------------------- helpers
def num(value: float, digits: int = 2, sign: bool = False) -> str:
    """``value`` rounded to ``digits`` decimals, with a typographic minus (and + if ``sign``)."""
    text = f"{value:+.{digits}f}" if sign else f"{value:.{digits}f}"
    if float(text) == 0:  # no "−0.00"
        text = text.replace("-", "+" if sign else "")
    return text.replace("-", "−")


def wrap(text: str, first: str = "", rest: str = "") -> str:
    """A paragraph folded at 96 columns (lines start with ``first``, then ``rest``)."""
    import textwrap

    return textwrap.fill(
        text,
        width=96,
        initial_indent=first,
        subsequent_indent=rest,
        break_long_words=False,
        break_on_hyphens=False,
    )


def span(low: float, high: float, digits: int = 2) -> str:
    """``low–high``, or one number when they round alike."""
    a, b = num(low, digits), num(high, digits)
    return a if a == b else f"{a}–{b}"


def cm(value_m: float, digits: int = 1) -> str:
    """A length in metres, as centimetres."""
    return num(100 * value_m, digits)


def words_count(n: int) -> str:
    """``n`` in words up to twelve (as the prose writes small counts)."""
    names = "zero one two three four five six seven eight nine ten eleven twelve".split()
    return names[n] if 0 <= n < len(names) else str(n)


def cli(*argv) -> None:
    """``binsim-loop ARGV`` in this process; raise unless it exits 0 (its stderr kept)."""
    from binsim_loop.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = main([str(a) for a in argv])
    if status != 0:
        raise RuntimeError(
            f"binsim-loop {' '.join(map(str, argv))}: exit {status}\n{err.getvalue()}"
        )


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def read_json(path: Path):
    return json.loads(path.read_text(encoding="utf-8"))


def saved_runs(folder: Path) -> list:
    """The `RunRecord` s a batch saved in ``folder/runs``, by file name."""
    from binsim_loop.simulation.records import load_saved

    return [load_saved(p) for p in sorted((folder / "runs").glob("*.json"))]


def path_length_m(record) -> float:
    """How far the head walked, m."""
    return float(np.sum(np.hypot(*np.diff(record.pose[:, :2], axis=0).T)))


# --------------------------------------------------------------------------- sections
def run_example(work: Path) -> str:
    """``binsim-loop run scenarios/paper_fig2.toml``: the paragraph it prints, quoted."""
    out = work / "paper_fig2"
    cli("run", SCENARIOS / "paper_fig2.toml", "--out", out, "--quiet")
    s = read_json(out / "summary.json")
    side = "on the correct side" if s["front_back_correct"] else "on the WRONG side (front/back)"
    return (
        f"*\"the belief's entropy went from {num(s['initial_entropy_nats'])} to "
        f"{num(s['final_entropy_nats'])} nats; the final estimate is {cm(s['final_error_m'])} cm "
        f'from the source, {side}"*'
    )


def cues_example(work: Path) -> str:
    """``render render_circle.toml`` then ``cues``: the confidence over the turn."""
    render, cues = work / "circle", work / "circle_cues"
    cli("render", SCENARIOS / "render_circle.toml", "--out", render)
    cli("cues", render / "binaural.wav", "--out", cues)
    rows = read_csv(cues / "cues.csv")
    confidence = np.array([float(r["confidence"]) for r in rows])
    lateral = np.abs(np.array([float(r["true_azimuth_deg"]) for r in rows]))  # left = right
    centres = np.arange(0, 181, 5)
    median = np.array(
        [np.median(confidence[np.abs(lateral - c) <= 2.5]) for c in centres], dtype=float
    )

    def dip(lo: float, hi: float) -> tuple[int, float]:
        inside = (centres > lo) & (centres < hi)
        k = int(np.argmin(np.where(inside, median, np.inf)))
        return int(centres[k]), float(median[k])

    (front_at, front_low), (back_at, back_low) = dip(0, 90), dip(90, 180)
    ears = median[(centres >= 80) & (centres <= 100)]
    q05, q95 = np.quantile(confidence, [0.05, 0.95])
    return (
        f"for `render_circle.toml` it stays between {num(confidence.min())} and "
        f"{num(confidence.max())} (5–95 %: {num(q05)}–{num(q95)}), highest in front and behind; "
        f"it dips near ±{front_at}° and ±{back_at}° (medians {num(front_low)} and "
        f"{num(back_low)}) and is {span(ears.min(), ears.max())} at the ears (±90°)"
    )


def fig2(work: Path) -> str:
    """Fig. 2's four audio runs (``figures``), the final entropies and errors."""
    from binsim_loop.simulation.figures import FIG2_HORIZONS

    out = work / "figures"
    cli("figures", "--out", out, "--runs", 1, "--rewards", "paper", "--jobs", JOBS, "--quiet")
    figures = read_json(out / "figures.json")
    final = [figures["fig2_final_entropy"][f"N{n}"] for n in FIG2_HORIZONS]
    start = float(read_csv(out / "fig2b_entropy.csv")[0]["entropy_N1_nats"])
    rows = read_csv(out / "fig2a_trajectories.csv")
    source = np.array([1.5, 1.5])
    errors, approach = [], {}
    for n in FIG2_HORIZONS:
        mine = [r for r in rows if int(r["horizon"]) == n]
        last = mine[-1]
        errors.append(np.hypot(float(last["est_y"]) - 1.5, float(last["est_z"]) - 1.5))
        head = np.array([float(last["head_y"]), float(last["head_z"])])
        approach[n] = float(np.hypot(*(head - source)))
    entropies = ", ".join(
        f"{num(h)} (N = {n})" for n, h in zip(FIG2_HORIZONS[:-1], final[:-1], strict=True)
    )
    entropies += f" and {num(final[-1])} (N = {FIG2_HORIZONS[-1]})"
    ordered = all(b < a for a, b in zip(final, final[1:], strict=False))
    trend = "longer horizons end lower" if ordered else "the horizons do not end in order"
    nearest = min(approach, key=approach.get)
    mm = [1000 * e for e in errors]
    return wrap(
        f"Fig. 2: every horizon finds the source (final errors of {num(min(mm), 1)}–"
        f"{num(max(mm), 1)} mm); the entropy falls from {num(start)} nats to {entropies}: "
        f"{trend}, and N = {nearest} ends nearest the source ({num(approach[nearest])} m from "
        f"it, {num(float(np.hypot(*source)))} m at the start).",
        "- ",
        "  ",
    )


def fig3(work: Path) -> str:
    """``figures --runs 1000``: Fig. 3's table under both rewards and the plan's predictions."""
    out = work / "figures"
    cli("figures", "--out", out, "--runs", 1000, "--jobs", JOBS, "--quiet")
    figures = read_json(out / "figures.json")
    means = figures["fig3_mean_entropy_at_k7"]
    pairs = {(p["group"], p["pair"]): p for p in figures["fig3_paired_differences_at_k7"]}
    predicted = figures["fig3_predicted_j7"]
    runs = figures["runs"]

    def diff(group: str, pair: str) -> str:
        p = pairs[(group, pair)]
        return f"{num(p['mean_nats'], 3, sign=True)} ± {num(p['ci95_nats'], 3)}"

    lines = [
        "  | reward | N = 1 | N = 2 | N = 7 (open loop) | N = 7 − N = 1 | N = 7 − N = 2 | "
        "its own J_7 |",
        "  |---|---|---|---|---|---|---|",
    ]
    for reward, name in (("paper", "`paper` (eqs. (8)-(9))"), ("filter", "`filter`")):
        m = {c: means[f"fig3_{reward}_{c}"] for c in ("N1", "N2", "N7_open_loop")}
        lines.append(
            f"  | {name} | {num(m['N1'], 3)} | {num(m['N2'], 3)} | {num(m['N7_open_loop'], 3)} "
            f"| {diff(reward, 'N7_open_loop - N1')} | {diff(reward, 'N7_open_loop - N2')} | "
            f"{num(predicted[reward], 3)} |"
        )
    table = "\n".join(lines)

    rows = read_csv(out / "fig3_predictions.csv")
    by = {reward: [r for r in rows if r["reward"] == reward] for reward in ("paper", "filter")}
    pred = {k: [float(r["predicted_nats"]) for r in v] for k, v in by.items()}
    reach = {k: [float(r["reached_mean_nats"]) for r in v] for k, v in by.items()}
    paper = {c: means[f"fig3_paper_{c}"] for c in ("N1", "N2", "N7_open_loop")}
    filt = {c: means[f"fig3_filter_{c}"] for c in ("N1", "N2", "N7_open_loop")}
    rank = sorted(paper, key=paper.get)
    place = {0: "lowest", 1: "between the receding horizons", 2: "highest"}[
        rank.index("N7_open_loop")
    ]
    gap = reach["paper"][-1] - pred["paper"][-1]
    within = max(abs(a - b) for a, b in zip(pred["filter"], reach["filter"], strict=True))
    within5 = max(abs(a - b) for a, b in zip(pred["filter"][:5], reach["filter"][:5], strict=True))
    gain = paper["N7_open_loop"] - filt["N7_open_loop"]
    vs1 = pairs[("filter", "N7_open_loop - N1")]
    vs2 = pairs[("filter", "N7_open_loop - N2")]

    def relation(p: dict, other: str) -> str:
        low, high = p["mean_nats"] - p["ci95_nats"], p["mean_nats"] + p["ci95_nats"]
        said = f"({num(p['mean_nats'], 3, sign=True)} ± {num(p['ci95_nats'], 3)})"
        if low <= 0 <= high:
            return f"level with {other} {said}"
        return f"{'below' if high < 0 else 'above'} {other} {said}"

    lowest_either = any(
        min(m, key=m.get) == "N7_open_loop"
        and all(
            pairs[(r, f"N7_open_loop - {c}")]["mean_nats"]
            + pairs[(r, f"N7_open_loop - {c}")]["ci95_nats"]
            < 0
            for c in ("N1", "N2")
        )
        for r, m in (("paper", paper), ("filter", filt))
    )
    receding = pairs[("filter - paper", "N2")]
    prose = (
        f"**With the paper's reward the open-loop N = 7 plan ends {place}**"
        + (", unlike the paper's Fig. 3, and it is not a bug of ours" if place != "lowest" else "")
        + f": the plan's own prediction J_7 = {num(pred['paper'][-1])} nats is {num(gap, 1)} "
        f"nats below what it reaches, and prefix by prefix the prediction drifts away (J_1 … "
        f"J_7 = {', '.join(num(v) for v in pred['paper'])} against "
        f"{', '.join(num(v) for v in reach['paper'])} nats reached, `fig3_predictions.csv`). "
        "Its term ½ log(S_i/R) counts the nonlinear spread of the predicted ITDs as information "
        "that no filter can use, and the 21-dimensional optimisation finds the sequences where "
        'it overstates most. **The `filter` reward** (`planner.reward = "filter"`: the '
        "entropy the srUKF will actually have after the N steps, averaged over the sigma points "
        "of the joint Gaussian of the N future ITDs) predicts what the filter reaches: J_7 = "
        f"{num(pred['filter'][-1])} against {num(reach['filter'][-1])} reached (within "
        f"{num(within)} nats, and within {num(within5)} nats up to k = 5). Under it the N = 7 "
        f"plan ends {num(abs(gain))} nats {'lower' if gain > 0 else 'higher'} than under the "
        f"paper's reward, {relation(vs1, 'N = 1 receding')} and {relation(vs2, 'N = 2 receding')}"
        + (
            ": the paper's ordering (N = 7 lowest) does not come out at this prior, under "
            "either reward."
            if not lowest_either
            else "."
        )
        + f" The receding horizons change with the filter reward too (N = 2: "
        f"{num(receding['mean_nats'], 3, sign=True)} ± {num(receding['ci95_nats'], 3)} nats). "
        "At k = 1 every run has the same entropy (the first control does not depend on z)."
    )
    head = (
        f"Fig. 3, the source drawn from the prior, {runs} paired seeds (the same sources and "
        "noise for every horizon). Mean entropy at k = 7, and the paired differences with 95 % "
        "CIs:"
    )
    return "\n".join([wrap(head, "- ", "  "), "", table, "", wrap(prose, "  ", "  ")])


def fig3_exact(work: Path) -> str:
    """``figures --runs 1000 --fig3-filters gmukf,grid``: Fig. 3 with the grid belief."""
    out = work / "figures_exact"
    cli("figures", "--out", out, "--runs", 1000, "--jobs", JOBS, "--fig3-filters", "gmukf,grid",
        "--quiet")  # fmt: skip
    figures = read_json(out / "figures.json")
    means = figures["fig3_mean_entropy_at_k7"]
    pairs = {(p["group"], p["pair"]): p for p in figures["fig3_paired_differences_at_k7"]}
    runs = figures["runs"]
    wall = sum(t["compute_s"] + t["read_s"] for t in figures["this_call"].values())

    def diff(group: str, pair: str) -> str:
        p = pairs[(group, pair)]
        return f"{num(p['mean_nats'], 3, sign=True)} ± {num(p['ci95_nats'], 3)}"

    configs = ("N1", "N2", "N7_open_loop")
    lines = [
        "  | reward | belief | N = 1 | N = 2 | N = 7 (open loop) | N = 7 − N = 1 | N = 7 − N = 2 |",
        "  |---|---|---|---|---|---|---|",
    ]
    for reward in ("paper", "filter"):
        for belief, group, prefix in (
            ("srUKF", reward, f"fig3_{reward}"),
            ("grid", f"{reward} (grid)", f"fig3_grid_{reward}"),
            ("grid − srUKF", None, None),
        ):
            if group is None:
                cells = [diff("grid - gmukf", f"{reward} {c}") for c in configs]
                lines.append(f"  | `{reward}` | {belief} | " + " | ".join(cells) + " | | |")
                continue
            m = [num(means[f"{prefix}_{c}"], 3) for c in configs]
            lines.append(
                f"  | `{reward}` | {belief} | " + " | ".join(m)
                + f" | {diff(group, 'N7_open_loop - N1')} | {diff(group, 'N7_open_loop - N2')} |"
            )  # fmt: skip
    table = "\n".join(lines)
    rows = read_csv(out / "fig3_predictions.csv")
    grid7 = {r["reward"]: r for r in rows if r["k"] == "7"}

    def ordering(group: str) -> str:
        m = {c: means[f"fig3_grid_{group}_{c}"] for c in configs}
        order = sorted(m, key=m.get)
        names = {"N1": "N = 1", "N2": "N = 2", "N7_open_loop": "N = 7"}
        return " < ".join(names[c] for c in order)

    prose = (
        'The same seeds, with the grid belief (`filter.kind = "grid"`): its entropy is the '
        "gridded posterior's own. Ordering "
        f"of the means at k = 7 with the grid: paper reward {ordering('paper')}; filter reward "
        f"{ordering('filter')} (lower is better; the CIs above say which gaps are real). The "
        "N = 7 plan's J_7 against what the grid reaches: paper "
        f"{num(float(grid7['paper (grid)']['predicted_nats']))} against "
        f"{num(float(grid7['paper (grid)']['reached_mean_nats']))}, filter "
        f"{num(float(grid7['filter (grid)']['predicted_nats']))} against "
        f"{num(float(grid7['filter (grid)']['reached_mean_nats']))} nats. Each belief plans "
        "from its own hand-off, so the grid's runs take their own decisions; the N = 7 plan is "
        f"made once from the prior. The {2 * 6 * runs} runs took {wall / 60:.1f} min on 2 cores."
    )
    head = (
        f"Fig. 3 with exact Bayes (`figures --runs {runs} --fig3-filters gmukf,grid`): mean "
        "entropy at k = 7 and paired differences with 95 % CIs:"
    )
    return "\n".join([wrap(head, "- ", "  "), "", table, "", wrap(prose, "  ", "  ")])


def office(work: Path) -> str:
    """``compare room_office.toml``, 20 seeds per strategy: the README's table."""
    out = work / "office"
    strategies = "nstep:3,nstep:1,static,rotate_toward"
    cli("compare", SCENARIOS / "room_office.toml", "--strategies", strategies, "--runs", 20,
        "--out", out, "--jobs", JOBS, "--quiet")  # fmt: skip
    names = {
        "nstep3": "N = 3",
        "nstep1": "N = 1",
        "static": "static",
        "rotate_toward": "rotate_toward",
    }
    lines = [
        "| condition | strategy | median final error | 90 % below | front/back right | final "
        "entropy |",
        "|---|---|---|---|---|---|",
    ]
    first = {}
    for row in read_csv(out / "comparison.csv"):
        condition = row["condition"]
        shown = condition
        if condition == "room":
            shown = "room (RT60 0.4 s)" if condition not in first else "room"
        first[condition] = True
        med, q90 = float(row["final_error_m_median"]), float(row["final_error_m_q90"])
        digits = 1 if med < 0.1 else 0
        lines.append(
            f"| {shown} | {names[row['strategy'].replace(':', '')]} | {cm(med, digits)} cm | "
            f"{cm(q90, 1 if q90 < 0.1 else 0)} cm | "
            f"{float(row['front_back_success_rate']) * 100:.0f} % | "
            f"{num(float(row['final_entropy_nats_mean']))} nats |"
        )
    return "\n".join(lines)


def sweep(work: Path) -> str:
    """``sweep goal_office.toml --goal-weights 0,1,2,4 --runs 20``: the table and its reading."""
    from binsim_loop.scenario import load_scenario

    out = work / "sweep"
    cli("sweep", SCENARIOS / "goal_office.toml", "--goal-weights", "0,1,2,4", "--runs", 20,
        "--out", out, "--jobs", JOBS, "--quiet")  # fmt: skip
    scenario = load_scenario(SCENARIOS / "goal_office.toml")
    p = scenario.planner
    distance = math.hypot(*(np.array(p.goal) - np.array(scenario.head.position)))
    fewest = math.ceil((distance - p.goal_tolerance_m) / p.r_max - 1e-9)
    rows = read_csv(out / "sweep.csv")
    lines = [
        "| λ (nats/m) | runs | goal reached | steps to goal (median) | median final error | "
        "90 % below | front/back right | final entropy |",
        "|---|---|---|---|---|---|---|---|",
    ]
    table = {}
    for row in rows:
        w = float(row["goal_weight"])
        median = float(row["steps_to_goal_median"])
        table[w] = row
        lines.append(
            f"| {w:g} | {row['runs']} | {float(row['reached_rate']) * 100:.0f} % | "
            f"{'—' if not math.isfinite(median) else f'{median:.0f}'} | "
            f"{cm(float(row['final_error_m_median']))} cm | {cm(float(row['final_error_m_q90']))} "
            f"cm | {float(row['front_back_success_rate']) * 100:.0f} % | "
            f"{num(float(row['final_entropy_nats_mean']))} nats |"
        )
    records = saved_runs(out)
    by_weight = {w: [r for r in records if r.label == f"goal{w:g}"] for w in table}
    everyone = [w for w in table if float(table[w]["reached_rate"]) == 1]
    fastest = {w: sum(r.goal_reached_step == fewest for r in by_weight[w]) for w in everyone}
    errors = [float(table[w]["final_error_m_median"]) for w in sorted(table)]
    some = [w for w in table if 0 < float(table[w]["reached_rate"]) < 1]
    never = [w for w in table if float(table[w]["reached_rate"]) == 0]
    sentences = [
        f"In `goal_office.toml` the goal is {num(distance, 2)} m from the head's start: "
        f"{fewest} steps of {p.r_max:g} m are the fewest that come within "
        f"`planner.goal_tolerance_m` = {p.goal_tolerance_m:g} m of it."
    ]
    for w in sorted(everyone):
        sentences.append(
            f"With λ = {w:g} every seed reaches it, in "
            f"{float(table[w]['steps_to_goal_median']):.0f} steps (median; "
            + (
                f"none in {fewest})."
                if fastest[w] == 0
                else f"{words_count(fastest[w])} of {len(by_weight[w])} seeds in {fewest})."
            )
        )
    for w in sorted(some):
        reached = round(float(table[w]["reached_rate"]) * len(by_weight[w]))
        sentences.append(
            f"With λ = {w:g} {words_count(reached)} of {len(by_weight[w])} seeds "
            f"{'reaches' if reached == 1 else 'reach'} it within "
            f"the {scenario.run.steps} steps."
        )
    for w in sorted(never):
        stays = float(
            np.median([np.hypot(*(r.pose[-1, :2] - r.source_world)) for r in by_weight[w]])
        )
        sentences.append(
            f"With λ = {w:g} the head never goes: it stays by the source, {num(stays)} m from it "
            f"(median; `planner.min_source_distance_m` = {p.min_source_distance_m:g} m)."
        )
    sentences.append(
        f"The median final error goes from {cm(errors[0])} cm at λ = {min(table):g} to "
        f"{cm(errors[-1])} cm at λ = {max(table):g} nats/m."
    )
    return "\n".join(lines) + "\n\n" + wrap(" ".join(sentences))


def _batch(work: Path, name: str, scenario: Path, runs: int, *sets: str, first_seed=None):
    """``montecarlo`` of ``scenario``: its summary and saved runs."""
    out = work / name
    argv = ["montecarlo", scenario, "--runs", runs, "--out", out, "--jobs", JOBS, "--quiet"]
    if first_seed is not None:
        sets = (*sets, f"seed={first_seed}")
    cli(*argv, *[f"--set={s}" for s in sets])
    return read_json(out / "summary.json"), saved_runs(out)


def walls(work: Path) -> str:
    """``montecarlo room_office_wall.toml``, knowing the walls and blind to them."""
    wall = SCENARIOS / "room_office_wall.toml"
    blind = "planner.walls=false"
    known, known_runs = _batch(work, "known", wall, 20)
    blind_s, blind_runs = _batch(work, "blind", wall, 20, blind)
    known2, _ = _batch(work, "known2", wall, 20, first_seed=21)
    blind2, _ = _batch(work, "blind2", wall, 20, blind, first_seed=21)
    model, _ = _batch(work, "model", wall, 20, "run.measurement=model")
    model_blind, _ = _batch(work, "model_blind", wall, 20, "run.measurement=model", blind)
    steps = sum(len(r.t_s) - 1 for r in known_runs)
    errors = np.array([r.error_m for r in blind_runs])
    later = np.median(errors, axis=0)[3:]

    def path(records) -> str:
        return num(float(np.median([path_length_m(r) for r in records])), 2)

    fb = (
        "front and back right in every run"
        if known["front_back_success_rate"] == 1
        else (f"front and back right in {known['front_back_success_rate'] * 100:.0f} % of the runs")
    )
    return wrap(
        "With the planner knowing the walls "
        + (
            f"no step of the {steps} is cut"
            if known["steps_cut_total"] == 0
            else f"{known['steps_cut_total']} of the {steps} steps are cut"
        )
        + f", against {blind_s['steps_cut_total']} of {steps} when it is blind to them "
        "(it keeps asking to move through the wall and the loop shortens the step). Knowing "
        f"the walls, the head walks {path(known_runs)} m (median) and localizes "
        f"{'far better' if known['final_error_m_median'] < blind_s['final_error_m_median'] else 'no better'}: "
        f"median final error {cm(known['final_error_m_median'])} cm (90 % below "
        f"{cm(known['final_error_m_q90'])} cm) against {cm(blind_s['final_error_m_median'])} cm "
        f"({cm(blind_s['final_error_m_q90'])} cm) blind, final entropy "
        f"{num(known['final_entropy_nats_mean'])} against {num(blind_s['final_entropy_nats_mean'])} "
        f"nats, {fb} (seeds 21–40: {cm(known2['final_error_m_median'])} cm against "
        f"{cm(blind2['final_error_m_median'])} cm). The blind head walks {path(blind_runs)} m: "
        "from one spot its cues give the bearing but hardly the range, and its median error "
        f"stays at {cm(float(later.min()), 0)}–{cm(float(later.max()), 0)} cm from step 3 on. "
        "With the ITDs of the model instead of the room's sound (`--set run.measurement=model`) "
        f"it is {cm(model['final_error_m_median'])} cm against "
        f"{cm(model_blind['final_error_m_median'])} cm ({model['steps_cut_total']} against "
        f"{model_blind['steps_cut_total']} steps cut)."
    )


def narrow_band(work: Path) -> str:
    """``room_office_wall.toml`` with the default 0.5-1.5 kHz noise, and simpler rooms."""
    wall = SCENARIOS / "room_office_wall.toml"
    band = ("source.center_hz=1000", "source.bandwidth_hz=1000")
    blind = "planner.walls=false"
    known, _ = _batch(work, "narrow", wall, 20, *band)
    blind_s, _ = _batch(work, "narrow_blind", wall, 20, *band, blind)
    o1 = ("room.max_order=1", "room.tail=false")
    first, _ = _batch(work, "o1", wall, 20, *band, *o1)
    first_blind, _ = _batch(work, "o1_blind", wall, 20, *band, *o1, blind)
    o3, _ = _batch(work, "o3", wall, 20, *band, "room.tail=false")
    o1_tail, _ = _batch(work, "o1_tail", wall, 20, *band, "room.max_order=1")
    cut = known["steps_cut_total"]  # of the head that knows the walls
    return wrap(
        f"**A limitation: a narrow band in a room.** With the default 0.5–1.5 kHz noise (`--set "
        "source.center_hz=1000 --set source.bandwidth_hz=1000`) the planned head "
        f"{'loses' if known['final_error_m_median'] > blind_s['final_error_m_median'] else 'wins'}: "
        f"{cm(known['final_error_m_median'])} cm (90 % below {cm(known['final_error_m_q90'])} "
        f"cm) knowing the walls against {cm(blind_s['final_error_m_median'])} cm "
        f"({cm(blind_s['final_error_m_q90'])} cm) blind, "
        + ("still no step cut." if cut == 0 else f"{cut} of its steps cut.")
        + " With the narrow band, first-order reflections only and no late tail (`--set "
        "room.max_order=1 --set room.tail=false`) the planned head is at "
        f"{cm(first['final_error_m_median'])} cm against {cm(first_blind['final_error_m_median'])} "
        f"cm blind; with order 3 and no tail it is {cm(o3['final_error_m_median'])} cm, with "
        f"order 1 and the tail {cm(o1_tail['final_error_m_median'])} cm."
    )


#: The audio scenes each belief is run in (`exact_audio`): name, scenario, its overrides.
EXACT_SCENES = (
    ("office", "room_office.toml", ()),
    ("wall, broadband", "room_office_wall.toml", ()),
    ("wall, 0.5–1.5 kHz", "room_office_wall.toml", ("source.center_hz=1000",
                                                    "source.bandwidth_hz=1000")),
    ("source behind", "source_behind.toml", ()),
    ("speech", "speech_source.toml", ()),
)  # fmt: skip
#: ``filter.kind`` → its name in the table.
EXACT_BELIEFS = {"gmukf": "GMsrUKF", "grid": "grid", "particle": "4000 particles"}


def exact_audio(work: Path) -> str:
    """Every belief in five audio scenes, 20 seeds each: error, front/back, entropy, coverage."""
    from binsim_loop.simulation.figures import Z95 as z95

    lines = [
        "| scene | belief | median final error | mean final error (− GMsrUKF's, paired) | "
        "front/back right | median final entropy | truth in its 95 % region |",
        "|---|---|---|---|---|---|---|",
    ]
    verdicts = []
    for scene, file, sets in EXACT_SCENES:
        base = None
        for kind, name in EXACT_BELIEFS.items():
            key = f"{file.removesuffix('.toml')}_{len(sets)}_{kind}"
            _, records = _batch(work, key, SCENARIOS / file, 20, *sets, f"filter.kind={kind}")
            records.sort(key=lambda r: r.seed)
            error = np.array([r.final_error_m for r in records])
            inside = np.mean([r.truth_level[-1] <= 0.95 for r in records])
            entropy = np.median([r.belief_entropy[-1] for r in records])
            front = np.mean([r.front_back_correct for r in records])
            if base is None:
                base, paired = error, ""
            else:
                d = error - base
                half = z95 * d.std(ddof=1) / np.sqrt(len(d))
                paired = f" ({'+' if d.mean() >= 0 else '−'}{cm(abs(d.mean()))} ± {cm(half)} cm)"
                verdicts.append((scene, name, d.mean() - half <= 0, inside))
            lines.append(
                f"| {scene} | {name} | {cm(float(np.median(error)))} cm | "
                f"{cm(float(error.mean()))} cm{paired} | {front:.0%} | {num(float(entropy))} nats "
                f"| {inside:.0%} |"
            )
    worse = [f"{b} in {s}" for s, b, ok, _ in verdicts if not ok]
    short = [f"{b} in {s} ({cover:.0%})" for s, b, _, cover in verdicts if cover < 0.9]
    prose = (
        "Final error: "
        + ("no grid or particle belief is worse than the GMsrUKF by more than the paired 95 % "
           "CI in any scene" if not worse else "worse than the GMsrUKF beyond the CI: "
           + ", ".join(worse))
        + ". The truth inside the belief's 95 % region (the hand-off's ellipse for the "
        "GMsrUKF, the highest-density region for the grid and the particles) "
        + ("in at least 90 % of the runs for every grid and particle belief."
           if not short else "in fewer than 90 % of the runs for " + ", ".join(short) + ".")
    )  # fmt: skip
    return "\n".join(lines) + "\n\n" + wrap(prose)


def pausing(work: Path) -> str:
    """A source that pauses: 20 seeds per scene (`tools/pausing_source.py`), the table."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "pausing_source", ROOT / "tools" / "pausing_source.py"
    )
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    results = {}
    for i, (name, (scenario, overrides)) in enumerate(tool.scenes(work).items()):
        out = work / f"pausing{i}"
        cli("montecarlo", scenario, *[f"--set={o}" for o in overrides], "--runs", 20, "--out",
            out, "--jobs", JOBS, "--quiet")  # fmt: skip
        results[name] = tool.judge(out)
    return tool.table(results)


def several_sources(work: Path) -> str:
    """Several sources: two_talkers.toml and its variants, 20 seeds each (`tools/several_sources.py`)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "several_sources", ROOT / "tools" / "several_sources.py"
    )
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    results, versus = {}, {}
    for i, (name, (scenario, overrides, planned)) in enumerate(tool.configurations().items()):
        out = work / f"config{i}"
        cli("montecarlo", scenario, *[f"--set={o}" for o in overrides], "--runs", 20, "--out",
            out, "--jobs", JOBS, "--quiet")  # fmt: skip
        results[name], versus[name] = tool.judge(out), planned
    lines = "\n".join(f"- {line}" for line in tool.judged(results))
    return lines + "\n\n" + tool.table(results, versus)


@dataclass(frozen=True)
class Section:
    """A passage of the docs and the experiment behind it.

    Attributes
    ----------
    make : callable
        ``make(work_folder) -> str``: runs the experiment, returns the passage.
    quick : bool
        Re-run by ``tests/test_docs_results.py`` (seconds); the others take minutes.
    about : str
        What it runs and roughly how long it takes on 2 cores.
    """

    make: Callable[[Path], str]
    quick: bool
    about: str


SECTIONS = {
    "run": Section(run_example, True, "run paper_fig2.toml (5 s)"),
    "cues": Section(cues_example, True, "render render_circle.toml, then cues (15 s)"),
    "fig2": Section(fig2, True, "figures --runs 1: Fig. 2's four audio runs (15 s)"),
    "fig3": Section(fig3, False, "figures --runs 1000: 6000 model runs (3 min)"),
    "fig3_exact": Section(
        fig3_exact, False, "figures --runs 1000 --fig3-filters gmukf,grid: 12000 runs (5 min)"
    ),
    "office": Section(
        office, False, "compare room_office.toml, 4 strategies x 20 seeds x 2 rooms (12 min)"
    ),
    "sweep": Section(sweep, False, "sweep goal_office.toml, 4 weights x 20 seeds (25 min)"),
    "walls": Section(walls, False, "6 montecarlo batches of room_office_wall.toml (9 min)"),
    "narrow_band": Section(narrow_band, False, "6 more, with the 0.5-1.5 kHz band (9 min)"),
    "pausing": Section(pausing, False, "montecarlo of 9 paused and steady scenes x 20 (6 min)"),
    "exact_audio": Section(
        exact_audio, False, "montecarlo of 5 audio scenes x 3 beliefs x 20 seeds (20 min)"
    ),
    "several_sources": Section(
        several_sources, False, "montecarlo of two_talkers.toml, 10 variants x 20 (20 min)"
    ),
}


# --------------------------------------------------------------------------- the docs
def _pattern(name: str) -> re.Pattern:
    return re.compile(
        rf"(<!-- results: {re.escape(name)} -->\n?)(.*?)(\n?<!-- /results: {re.escape(name)} -->)",
        re.S,
    )


def quoted(name: str, docs=DOCS) -> list[tuple[Path, str]]:
    """Every passage of section ``name`` in the docs, as ``(file, text)``."""
    found = []
    for path in docs:
        for match in _pattern(name).finditer(path.read_text(encoding="utf-8")):
            found.append((path, match.group(2)))
    return found


def rewrite(name: str, text: str, docs=DOCS) -> list[Path]:
    """Put ``text`` between section ``name`` 's markers; the files that changed."""
    changed = []
    for path in docs:
        old = path.read_text(encoding="utf-8")
        new = _pattern(name).sub(lambda m: m.group(1) + text + m.group(3), old)
        if new != old:
            path.write_text(new, encoding="utf-8")
            changed.append(path)
    return changed


def generate(names: list[str], work: Path | None = None, say=print) -> dict[str, str]:
    """Run sections ``names``; their passages by name."""
    out = {}
    with tempfile.TemporaryDirectory(prefix="binsim-results-") as folder:
        base = Path(folder) if work is None else work
        for name in names:
            t0 = time.perf_counter()
            section_work = base / name
            section_work.mkdir(parents=True, exist_ok=True)
            out[name] = SECTIONS[name].make(section_work)
            say(f"{name}: {time.perf_counter() - t0:.0f} s")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sections", nargs="*", help=f"any of {', '.join(SECTIONS)} (default all)")
    parser.add_argument("--quick", action="store_true", help="the quick sections only")
    parser.add_argument(
        "--check", action="store_true", help="rewrite nothing; exit 1 on a difference"
    )
    parser.add_argument("--list", action="store_true", help="list the sections")
    parser.add_argument("--work", type=Path, help="keep the experiments' outputs in this folder")
    args = parser.parse_args(argv)
    if args.list:
        width = max(map(len, SECTIONS))
        for name, section in SECTIONS.items():
            print(f"{name:{width}s} {'quick' if section.quick else 'long ':5s} {section.about}")
        return 0
    names = args.sections or [n for n, s in SECTIONS.items() if s.quick or not args.quick]
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        parser.error(f"unknown section {unknown[0]} (--list shows them)")
    missing = [n for n in names if not quoted(n)]
    if missing:
        parser.error(f"no <!-- results: {missing[0]} --> passage in {', '.join(map(str, DOCS))}")
    status = 0
    for name, text in generate(names, args.work).items():
        if args.check:
            stale = [path for path, old in quoted(name) if old != text]
            for path in stale:
                print(f"{path.relative_to(ROOT)}: section {name} is stale")
            status |= bool(stale)
        else:
            for path in rewrite(name, text):
                print(f"rewrote section {name} in {path.relative_to(ROOT)}")
    return status


if __name__ == "__main__":
    sys.exit(main())
