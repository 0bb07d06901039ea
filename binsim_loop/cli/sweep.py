"""``binsim-loop sweep SCENARIO --goal-weights 0,1,2,4 --runs R``: localization against reaching.

For each weight λ of the goal term (`binsim_loop.planning.goal`), the scenario runs for R seeds;
the table and the Pareto plot set the final localization error and entropy against the steps
the head needed to come within ``planner.goal_tolerance_m`` of ``planner.goal``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from binsim_loop.cli.options import add_batch_arguments, add_scenario_arguments, batch_executor
from binsim_loop.errors import UserError
from binsim_loop.outputs import (
    results_folder,
    write_csv_atomic,
    write_json_atomic,
    write_text_atomic,
)
from binsim_loop.progress import ProgressBar
from binsim_loop.scenario import load_scenario
from binsim_loop.scenario.validators import MAX_GOAL_WEIGHT, shown_argument
from binsim_loop.simulation.batch import BatchJob, run_batch
from binsim_loop.simulation.stats import goal_sweep_markdown, goal_sweep_rows

__all__ = ["add_parser", "run"]

DEFAULT_WEIGHTS = "0,0.5,1,2,4"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``sweep``."""
    parser = subparsers.add_parser(
        "sweep",
        help="localization against reaching a goal: seeded runs for several goal weights",
        description="Run SCENARIO (which sets planner.goal) for every goal weight λ of "
        "--goal-weights and --runs seeds; write sweep.csv, sweep.md and sweep.png (final error "
        "and entropy against the steps taken to reach the goal) to DIR. Runs are saved as they "
        "finish; running the same command again resumes.",
    )
    add_scenario_arguments(parser)
    add_batch_arguments(parser, 20, "seeds per goal weight")
    parser.add_argument(
        "--goal-weights",
        default=DEFAULT_WEIGHTS,
        metavar="LAMBDAS",
        help=f"comma-separated weights λ of the goal, nats per metre (default {DEFAULT_WEIGHTS})",
    )
    parser.set_defaults(func=run)
    return parser


def _weights(text: str) -> list[float]:
    try:
        weights = [float(w) for w in text.split(",") if w.strip()]
    except ValueError:
        raise UserError(
            f"--goal-weights: a comma-separated list of numbers, got {shown_argument(text)}"
        ) from None
    if not weights or any(not 0 <= w <= MAX_GOAL_WEIGHT for w in weights):
        raise UserError(
            f"--goal-weights: numbers from 0 to {MAX_GOAL_WEIGHT:g} nats/m (as "
            f"planner.goal_weight), got {shown_argument(text)}"
        )
    return sorted(set(weights))


def run(args: argparse.Namespace) -> int:
    """Run every (weight, seed) and tabulate the trade-off."""
    from binsim_loop.plotting.base import title_text
    from binsim_loop.plotting.goal import plot_goal_sweep, save_figure

    executor = batch_executor(args)  # checks --runs and --jobs first
    weights = _weights(args.goal_weights)
    scenario = load_scenario(args.scenario, args.set)
    if scenario.planner.goal is None:
        raise UserError(
            f"{args.scenario}: planner.goal: the sweep needs a goal, e.g. --set "
            "'planner.goal=[2.0,1.0]'"
        )
    path = str(Path(args.scenario).resolve())
    groups = {
        w: [
            BatchJob(
                path, (*args.set, f"planner.goal_weight={w!r}"), scenario.seed + i, f"goal{w:g}"
            )
            for i in range(args.runs)
        ]
        for w in weights
    }
    for group in groups.values():  # every configuration must load before any work starts
        group[0].load()
    jobs = [group[i] for i in range(args.runs) for group in groups.values()]
    with results_folder(args.out, "sweep") as out:
        with executor as pool:
            bar = ProgressBar(f"sweep {scenario.name}", enabled=not args.quiet)
            records = run_batch(jobs, out.path, pool, bar, recompute=args.recompute).records
        by_job = dict(zip([j.filename for j in jobs], records, strict=True))
        grouped = {w: [by_job[j.filename] for j in group] for w, group in groups.items()}
        columns, rows = goal_sweep_rows(grouped)
        write_csv_atomic(out / "sweep.csv", columns, rows)
        markdown = goal_sweep_markdown(columns, rows, f"{scenario.name}: {args.runs} seeds per λ")
        write_text_atomic(out / "sweep.md", markdown)
        save_figure(plot_goal_sweep(columns, rows, title_text(scenario.name)), out / "sweep.png")
        write_json_atomic(
            out / "sweep.json",
            {"goal_weights": weights, "runs": args.runs, "scenario": scenario.to_dict()},
        )
    if not args.quiet:
        print(markdown)
    return 0
