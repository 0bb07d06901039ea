"""``binsim-loop figures --out DIR [--runs 1000] [--jobs J]``: the paper's figures from scratch."""

from __future__ import annotations

import argparse
import json

import numpy as np

from binsim_loop.cli.options import add_batch_arguments, add_scenario_arguments, batch_executor
from binsim_loop.outputs import folder_lock, output_dir, write_csv_atomic, write_json_atomic
from binsim_loop.progress import ProgressBar
from binsim_loop.scenario import load_scenario, shipped_scenario
from binsim_loop.simulation.batch import run_batch
from binsim_loop.simulation.figures import (
    FIG2_HORIZONS,
    FIG3_CONFIGS,
    fig2_jobs,
    fig2_tables,
    fig3_jobs,
    fig3_tables,
)

__all__ = ["add_parser", "run"]

FIG3_NAMES = {
    "fig3_N1": "N = 1 (receding)",
    "fig3_N2": "N = 2 (receding)",
    "fig3_N7_open_loop": "N = 7 (planned once, open loop)",
}


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``figures``."""
    parser = subparsers.add_parser(
        "figures",
        help="the paper's Fig. 2a, 2b and 3 from scratch, with the data behind each as CSV",
        description="Run the simulations behind the paper's figures and plot them: Fig. 2 "
        "(audio mode, N = 1, 2, 3, 5) and Fig. 3 (model mode, --runs runs for N = 1, 2 and 7). "
        "Runs are saved in DIR/runs/ as they finish; running again resumes.",
    )
    add_scenario_arguments(parser, scenario=False)
    add_batch_arguments(parser, 1000, "Monte Carlo runs of Fig. 3 per horizon")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run both figures' simulations and draw them."""
    executor = batch_executor(args)  # checks --runs and --jobs first
    out = output_dir(args.out)
    with folder_lock(out):
        _run_and_draw(args, executor, out)
    return 0


def _previous_timings(path, runs: int) -> dict:
    """The computation times an earlier call recorded for the same runs (else zeros)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("runs") == runs and isinstance(data.get("timings_s"), dict):
            return {k: float(data["timings_s"].get(k, 0.0)) for k in ("fig3_s", "fig2_s")}
    except (OSError, ValueError, TypeError):
        pass
    return {"fig3_s": 0.0, "fig2_s": 0.0}


def _run_and_draw(args, executor, out) -> None:
    from binsim_loop.plotting.figures import plot_fig2a, plot_fig2b, plot_fig3
    from binsim_loop.plotting.run import save_figure

    # the time of a figure is that of computing its runs, summed over the calls that did
    # (a resume that finds every run saved adds nothing)
    timings = _previous_timings(out / "figures.json", args.runs)
    with executor as pool:
        bar = ProgressBar("Fig. 3 runs", enabled=not args.quiet)
        batch = run_batch(fig3_jobs(args.runs), out, pool, bar, recompute=args.recompute)
        fig3, timings["fig3_s"] = batch.records, timings["fig3_s"] + batch.compute_s
        bar = ProgressBar("Fig. 2 runs", enabled=not args.quiet)
        batch = run_batch(fig2_jobs(), out, pool, bar, recompute=args.recompute)
        fig2, timings["fig2_s"] = batch.records, timings["fig2_s"] + batch.compute_s

    source = np.array(load_scenario(shipped_scenario("paper_fig2.toml")).source.position)
    (traj, ent) = fig2_tables(fig2)
    write_csv_atomic(out / "fig2a_trajectories.csv", *traj)
    write_csv_atomic(out / "fig2b_entropy.csv", *ent)
    save_figure(plot_fig2a(fig2, FIG2_HORIZONS, source), out / "fig2a_trajectories.png")
    save_figure(plot_fig2b(fig2, FIG2_HORIZONS), out / "fig2b_entropy.png")

    by_label = {f"fig3_{label}": [] for label in FIG3_CONFIGS}
    for record in fig3:
        by_label[record.label].append(record)
    runs_table, stats_table = fig3_tables(by_label)
    write_csv_atomic(out / "fig3_entropy_runs.csv", *runs_table)
    write_csv_atomic(out / "fig3_entropy_stats.csv", *stats_table)
    save_figure(plot_fig3(by_label, FIG3_NAMES), out / "fig3_entropy_boxplots.png")

    means = {
        label: float(np.mean([r.entropy[-1] for r in recs])) for label, recs in by_label.items()
    }
    spread_k1 = {
        label: float(np.ptp([r.entropy[1] for r in recs])) for label, recs in by_label.items()
    }
    write_json_atomic(
        out / "figures.json",
        {
            "runs": args.runs,
            "timings_s": timings,
            "fig3_mean_entropy_at_k7": means,
            "fig3_spread_at_k1": spread_k1,
            "fig2_final_entropy": {
                f"N{n}": r.final_entropy for n, r in zip(FIG2_HORIZONS, fig2, strict=True)
            },
        },
    )
    if not args.quiet:
        best = min(means, key=means.get)
        print(
            f"Fig. 2 ({timings['fig2_s']:.0f} s) and Fig. 3 ({args.runs} runs per horizon, "
            f"{timings['fig3_s']:.0f} s) in {out}. Mean entropy at k = 7: "
            + ", ".join(f"{FIG3_NAMES[k]} {v:.3f}" for k, v in means.items())
            + f" nats; lowest: {FIG3_NAMES[best]}."
        )
