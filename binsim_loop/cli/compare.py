"""``binsim-loop compare SCENARIO --strategies nstep:1,nstep:3,static --runs R``: a table."""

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
from binsim_loop.scenario import MAX_HORIZON, load_scenario
from binsim_loop.scenario.validators import shown_argument
from binsim_loop.simulation.batch import BatchJob, run_batch
from binsim_loop.simulation.stats import comparison_markdown, comparison_rows, strategy_overrides

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``compare``."""
    parser = subparsers.add_parser(
        "compare",
        help="compare motion strategies over seeded runs, anechoic and in the scenario's room",
        description="Run SCENARIO for every strategy and --runs seeds, in the scenario's room "
        "and anechoic (the same scenario with room=false), and write comparison.csv, "
        "comparison.md and comparison.png to DIR. Runs are saved as they finish; running the "
        "same command again resumes; a folder of runs computed from other inputs is refused "
        "(or replaced with --recompute).",
    )
    add_scenario_arguments(parser)
    add_batch_arguments(parser, 20, "seeds per strategy and condition")
    parser.add_argument(
        "--strategies",
        default="nstep:1,nstep:3,static,rotate_toward",
        help="comma-separated: nstep:N, static, random, rotate_toward "
        "(default nstep:1,nstep:3,static,rotate_toward)",
    )
    parser.add_argument(
        "--conditions",
        default="auto",
        help="'auto' (anechoic, plus room if the scenario has one), 'anechoic' or 'room' "
        "(default auto)",
    )
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run every (condition, strategy, seed) and tabulate."""
    from binsim_loop.plotting.batch import plot_comparison, save_figure

    executor = batch_executor(args)  # checks --runs and --jobs first
    try:
        strategies = {spec: strategy_overrides(spec) for spec in args.strategies.split(",") if spec}
    except ValueError as error:
        raise UserError(f"--strategies: {error}") from None
    if not strategies:
        raise UserError("--strategies: name at least one strategy")
    for spec in strategies:  # the horizon's bound is planner.horizon's
        name, _, horizon = spec.partition(":")
        if name == "nstep" and int(horizon) > MAX_HORIZON:
            raise UserError(
                f"--strategies: {spec}: the horizon must be at most {MAX_HORIZON} "
                "(as planner.horizon)"
            )
    scenario = load_scenario(args.scenario, args.set)
    if args.conditions == "auto":
        conditions = ["anechoic"] + (["room"] if scenario.room is not None else [])
    elif args.conditions in ("anechoic", "room"):
        conditions = [args.conditions]
    else:
        raise UserError(
            f"--conditions: auto, anechoic or room, got {shown_argument(args.conditions)}"
        )
    if "room" in conditions and scenario.room is None:
        raise UserError(f"--conditions room: {args.scenario} has no [room] section")
    path = str(Path(args.scenario).resolve())
    groups = {}
    for condition in conditions:
        extra = ("room=false",) if condition == "anechoic" and scenario.room is not None else ()
        for spec, overrides in strategies.items():
            label = f"{condition}_{spec.replace(':', '')}"
            groups[(condition, spec)] = [
                BatchJob(path, (*args.set, *extra, *overrides), scenario.seed + i, label)
                for i in range(args.runs)
            ]
    for group in groups.values():  # every configuration must load before any work starts
        group[0].load()
    # seed by seed across the configurations, so that the time estimate averages over them
    jobs = [job for i in range(args.runs) for job in (group[i] for group in groups.values())]
    with results_folder(args.out, "compare") as out:
        with executor as pool:
            bar = ProgressBar(f"compare {scenario.name}", enabled=not args.quiet)
            records = run_batch(jobs, out.path, pool, bar, recompute=args.recompute).records
        by_job = dict(zip([j.filename for j in jobs], records, strict=True))
        grouped = {key: [by_job[j.filename] for j in group] for key, group in groups.items()}
        columns, rows = comparison_rows(grouped)
        write_csv_atomic(out / "comparison.csv", columns, rows)
        markdown = comparison_markdown(
            columns, rows, f"{scenario.name}: {args.runs} seeds per strategy"
        )
        write_text_atomic(out / "comparison.md", markdown)
        save_figure(plot_comparison(grouped), out / "comparison.png")
        write_json_atomic(
            out / "compare.json",
            {
                "strategies": list(strategies),
                "conditions": conditions,
                "runs": args.runs,
                "scenario": scenario.to_dict(),
            },
        )
    if not args.quiet:
        print(markdown)
    return 0
