"""``binsim-loop montecarlo SCENARIO --runs R --out DIR --jobs J``: seeded runs, resumable."""

from __future__ import annotations

import argparse
from pathlib import Path

from binsim_loop.cli.options import add_batch_arguments, add_scenario_arguments, batch_executor
from binsim_loop.outputs import results_folder, write_csv_atomic, write_json_atomic
from binsim_loop.progress import ProgressBar
from binsim_loop.scenario import load_scenario
from binsim_loop.simulation.batch import BatchJob, run_batch
from binsim_loop.simulation.stats import entropy_quantiles, run_rows, summary_statistics

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``montecarlo``."""
    parser = subparsers.add_parser(
        "montecarlo",
        help="seeded runs of a scenario in parallel, resumable; statistics and a plot",
        description="Run SCENARIO for seeds S, S+1, …, S+R-1 (S = the scenario's seed) in a "
        "process pool (or on a Dask cluster with --scheduler). Each run's result is saved in "
        "DIR/runs/ as it completes; running the same command again resumes. A folder of runs "
        "computed from other inputs is refused (or replaced with --recompute). Writes runs.csv, "
        "entropy_per_step.csv, summary.json and montecarlo.png.",
    )
    add_scenario_arguments(parser)
    add_batch_arguments(parser, 100, "number of runs")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the batch and write its statistics."""
    from binsim_loop.plotting.base import title_text
    from binsim_loop.plotting.batch import plot_batch, save_figure

    executor = batch_executor(args)  # checks --runs and --jobs first
    scenario = load_scenario(args.scenario, args.set)  # checks everything before any work
    path = str(Path(args.scenario).resolve())
    jobs = [BatchJob(path, tuple(args.set), scenario.seed + i, "run") for i in range(args.runs)]
    with results_folder(args.out, "montecarlo") as out:
        with executor as pool:
            bar = ProgressBar(scenario.name, enabled=not args.quiet)
            records = run_batch(jobs, out.path, pool, bar, recompute=args.recompute).records
        write_csv_atomic(out / "runs.csv", *run_rows(records))
        write_csv_atomic(out / "entropy_per_step.csv", *entropy_quantiles(records))
        stats = summary_statistics(records)
        write_json_atomic(out / "summary.json", {**stats, "scenario": scenario.to_dict()})
        save_figure(plot_batch(records, title=title_text(scenario.name)), out / "montecarlo.png")
    if not args.quiet:
        print(
            f"{scenario.name}: {stats['runs']} runs; final error median "
            f"{stats['final_error_m_median'] * 100:.1f} cm (90 % below "
            f"{stats['final_error_m_q90'] * 100:.1f} cm), front/back right in "
            f"{stats['front_back_success_rate'] * 100:.0f} %, final entropy "
            f"{stats['final_entropy_nats_mean']:.2f} nats on average. Results in {out.path}."
        )
    return 0
