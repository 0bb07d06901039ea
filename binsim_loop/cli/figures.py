"""``binsim-loop figures --out DIR [--runs 1000] [--jobs J]``: the paper's figures from scratch."""

from __future__ import annotations

import argparse

import numpy as np

from binsim_loop.cli.options import add_batch_arguments, add_scenario_arguments, batch_executor
from binsim_loop.constants import REWARD_NAMES
from binsim_loop.errors import UserError
from binsim_loop.outputs import results_folder, write_csv_atomic, write_json_atomic
from binsim_loop.progress import ProgressBar
from binsim_loop.scenario import load_scenario, shipped_scenario
from binsim_loop.scenario.validators import shown_argument
from binsim_loop.simulation.batch import run_batch
from binsim_loop.simulation.figures import (
    FIG2_HORIZONS,
    FIG3_CONFIGS,
    FIG3_FILTERS,
    fig2_jobs,
    fig2_tables,
    fig3_by_label,
    fig3_jobs,
    fig3_label,
    fig3_tables,
    paired_differences,
    prediction_rows,
)

__all__ = ["add_parser", "run"]

FIG3_NAMES = {
    "N1": "N = 1 (receding)",
    "N2": "N = 2 (receding)",
    "N7_open_loop": "N = 7 (planned once, open loop)",
}
#: The caption's protocol for each ``--fig3-truth``.
PROTOCOLS = {
    "prior": "the source drawn from the prior for every run",
    "source": "the source fixed at (1.5, 1.5) m",
}


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``figures``."""
    parser = subparsers.add_parser(
        "figures",
        help="the paper's Fig. 2a, 2b and 3 from scratch, with the data behind each as CSV",
        description="Run the simulations behind the paper's figures and plot them: Fig. 2 "
        "(audio mode, N = 1, 2, 3, 5) and Fig. 3 (model mode, --runs runs for N = 1, 2 and 7, "
        "under each reward), with the N = 7 plan's predictions against what it reached. Runs "
        "are saved in DIR/runs/ as they finish; running again resumes.",
    )
    add_scenario_arguments(parser, scenario=False)
    add_batch_arguments(parser, 1000, "Monte Carlo runs of Fig. 3 per horizon and reward")
    parser.add_argument(
        "--rewards",
        default="paper,filter",
        help="Fig. 3 under these planner rewards: paper, filter, bayes (the exact posterior's; "
        "slow: seconds per plan); default paper,filter",
    )
    parser.add_argument(
        "--fig3-filters",
        default="gmukf",
        help="Fig. 3 with these beliefs (filter.kind): gmukf (the paper's srUKF), grid, "
        "particle; default gmukf",
    )
    parser.add_argument(
        "--fig3-truth",
        default="prior",
        metavar="prior|source",
        help="Fig. 3's source: drawn from the prior for every run, or fixed at the scenario's "
        "position (default prior)",
    )
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run both figures' simulations and draw them."""
    executor = batch_executor(args)  # checks --runs and --jobs first
    with results_folder(args.out, "figures") as out:
        _run_and_draw(args, executor, out)
    return 0


def _predictor(truth: str):
    """``predict(controls, reward)``: the reward of a control sequence from the Fig. 3 prior."""
    from binsim_loop.planning.rewards import expected_entropy
    from binsim_loop.simulation.build import planner_from_scenario

    scenario = load_scenario(shipped_scenario("paper_fig3.toml"), [f"run.truth={truth}"])
    planner = planner_from_scenario(scenario)
    mean = np.array(scenario.prior.mean, dtype=float)
    sqrt_cov = np.linalg.cholesky(np.array(scenario.prior.cov, dtype=float))

    def predict(controls: np.ndarray, reward: str) -> float:
        j = expected_entropy(controls, mean, sqrt_cov, planner.measurement, planner.params, reward)
        return float(j)

    return predict


def _fig3_summary(by_label: dict, rewards, filters=FIG3_FILTERS[:1]) -> tuple[dict, list[list]]:
    """The k = 7 means and the paired differences (95 % CIs) that figures.json reports.

    Per belief and reward: N = 7 against N = 1 and 2, and N = 2 against N = 1 (group
    ``"paper"``, or ``"paper (grid)"`` for another belief); the second reward against the
    first; another belief against the srUKF (group ``"grid - gmukf"``, per reward and N).
    """
    means = {
        label: float(np.mean([r.belief_entropy[-1] for r in recs]))
        for label, recs in by_label.items()
    }
    pairs = []
    for belief in filters:
        tag = "" if belief == FIG3_FILTERS[0] else f" ({belief})"
        for reward in rewards:
            label = {c: fig3_label(reward, c, belief) for c in FIG3_CONFIGS}
            pairs += [
                (reward + tag, "N7_open_loop - N1", label["N7_open_loop"], label["N1"]),
                (reward + tag, "N7_open_loop - N2", label["N7_open_loop"], label["N2"]),
                (reward + tag, "N2 - N1", label["N2"], label["N1"]),
            ]
        if len(rewards) > 1:
            a, b = rewards[1], rewards[0]
            pairs += [
                (f"{a} - {b}{tag}", c, fig3_label(a, c, belief), fig3_label(b, c, belief))
                for c in FIG3_CONFIGS
            ]
    for belief in filters[1:]:
        pairs += [
            (f"{belief} - {filters[0]}", f"{reward} {c}", fig3_label(reward, c, belief),
             fig3_label(reward, c, filters[0]))
            for reward in rewards
            for c in FIG3_CONFIGS
        ]  # fmt: skip
    n_steps = len(next(iter(by_label.values()))[0].belief_entropy)
    rows = []
    for group, pair, la, lb in pairs:
        for k in range(1, n_steps):
            d = paired_differences(by_label[la], by_label[lb], k)
            rows.append([group, pair, k, d["mean_nats"], d["ci95_nats"], d["runs"]])
    return means, rows


def _run_and_draw(args, executor, out) -> None:
    from binsim_loop.plotting.figures import (
        plot_fig2a,
        plot_fig2b,
        plot_fig3_rewards,
        plot_predictions,
    )
    from binsim_loop.plotting.run import save_figure

    rewards = _rewards(args.rewards)
    filters = _filters(args.fig3_filters)
    if args.fig3_truth not in ("prior", "source"):
        raise UserError(f"--fig3-truth: prior or source, got {shown_argument(args.fig3_truth)}")
    # what this call did: the runs it computed and how long that took, the runs it read from
    # disk (saved by an earlier call) and how long that took
    timings = {}
    with executor as pool:
        bar = ProgressBar("Fig. 3 runs", enabled=not args.quiet)
        jobs = fig3_jobs(args.runs, rewards, args.fig3_truth, filters=filters)
        batch = run_batch(jobs, out.path, pool, bar, recompute=args.recompute)
        fig3, timings["fig3"] = batch.records, _timing(batch)
        bar = ProgressBar("Fig. 2 runs", enabled=not args.quiet)
        batch = run_batch(fig2_jobs(), out.path, pool, bar, recompute=args.recompute)
        fig2, timings["fig2"] = batch.records, _timing(batch)

    source = np.array(load_scenario(shipped_scenario("paper_fig2.toml")).source.position)
    (traj, ent) = fig2_tables(fig2)
    write_csv_atomic(out / "fig2a_trajectories.csv", *traj)
    write_csv_atomic(out / "fig2b_entropy.csv", *ent)
    save_figure(plot_fig2a(fig2, FIG2_HORIZONS, source), out / "fig2a_trajectories.png")
    save_figure(plot_fig2b(fig2, FIG2_HORIZONS), out / "fig2b_entropy.png")

    by_label = fig3_by_label(fig3, rewards, filters)
    runs_table, stats_table = fig3_tables(by_label)
    write_csv_atomic(out / "fig3_entropy_runs.csv", *runs_table)
    write_csv_atomic(out / "fig3_entropy_stats.csv", *stats_table)
    protocol = PROTOCOLS[args.fig3_truth]
    by_reward = {
        reward + ("" if belief == FIG3_FILTERS[0] else f" ({belief} belief)"): {
            c: by_label[fig3_label(reward, c, belief)] for c in FIG3_CONFIGS
        }
        for belief in filters
        for reward in rewards
    }
    save_figure(
        plot_fig3_rewards(by_reward, FIG3_NAMES, protocol), out / "fig3_entropy_boxplots.png"
    )
    means, pair_rows = _fig3_summary(by_label, rewards, filters)
    pair_columns = ["group", "pair", "k", "mean_difference_nats", "ci95_nats", "runs"]
    write_csv_atomic(out / "fig3_paired_differences.csv", pair_columns, pair_rows)
    predict, rows = _predictor(args.fig3_truth), []
    for belief in filters:
        open_loop = {r: by_label[fig3_label(r, "N7_open_loop", belief)] for r in rewards}
        columns, more = prediction_rows(open_loop, predict, belief)
        rows += more
    write_csv_atomic(out / "fig3_predictions.csv", columns, rows)
    save_figure(plot_predictions(columns, rows), out / "fig3_predictions.png")

    spread_k1 = {
        label: float(np.ptp([r.belief_entropy[1] for r in recs]))
        for label, recs in by_label.items()
    }
    at_k7 = [row for row in pair_rows if row[2] == len(fig3[0].entropy) - 1]
    write_json_atomic(
        out / "figures.json",
        {
            "runs": args.runs,
            "rewards": list(rewards),
            "fig3_filters": list(filters),
            "fig3_protocol": protocol,
            "this_call": timings,
            "fig3_mean_entropy_at_k7": means,
            "fig3_paired_differences_at_k7": [
                {"group": g, "pair": p, "mean_nats": m, "ci95_nats": c, "runs": n}
                for g, p, _, m, c, n in at_k7
            ],
            "fig3_predicted_j7": {r[0]: r[2] for r in rows if r[1] == 7},
            "fig3_spread_at_k1": spread_k1,
            "fig2_final_entropy": {
                f"N{n}": r.final_entropy for n, r in zip(FIG2_HORIZONS, fig2, strict=True)
            },
        },
    )
    if not args.quiet:
        lines = [
            f"Fig. 2: {_said(timings['fig2'])}. Fig. 3 ({_runs(args.runs)} per horizon and "
            f"reward): {_said(timings['fig3'])}. Figures in {out.path}; {protocol}. Mean "
            "entropy at k = 7:"
        ]
        for belief, reward in ((b, r) for b in filters for r in rewards):
            parts = {c: means[fig3_label(reward, c, belief)] for c in FIG3_CONFIGS}
            best = min(parts, key=parts.get)
            lines.append(
                f"  reward {reward}, {belief} belief: "
                + ", ".join(f"{FIG3_NAMES[c]} {v:.3f}" for c, v in parts.items())
                + f" nats; lowest: {FIG3_NAMES[best]}."
            )
        print("\n".join(lines))


def _timing(batch) -> dict:
    """What `run_batch` did in this call, for figures.json."""
    return {
        "runs_computed": batch.computed,
        "compute_s": batch.compute_s,
        "runs_read": batch.reused,
        "read_s": batch.read_s,
    }


def _said(timing: dict) -> str:
    """``4 runs computed in 5.2 s, 0 read from disk`` (this call's work)."""
    computed = f"{_runs(timing['runs_computed'])} computed in {timing['compute_s']:.1f} s"
    if not timing["runs_read"]:
        return f"{computed}, none read from disk"
    return f"{computed}, {timing['runs_read']} read from disk in {timing['read_s']:.1f} s"


def _runs(n: int) -> str:
    return f"{n} run{'' if n == 1 else 's'}"


def _filters(text: str) -> tuple[str, ...]:
    """``--fig3-filters``: the beliefs, the srUKF first (the others are compared with it)."""
    filters = tuple(dict.fromkeys(f.strip() for f in text.split(",") if f.strip()))
    if not filters or any(f not in FIG3_FILTERS for f in filters):
        raise UserError(
            "--fig3-filters: a comma-separated list of "
            f"{', '.join(FIG3_FILTERS)}; got {shown_argument(text)}"
        )
    return tuple(sorted(filters, key=FIG3_FILTERS.index))


def _rewards(text: str) -> tuple[str, ...]:
    rewards = tuple(dict.fromkeys(r.strip() for r in text.split(",") if r.strip()))
    if not rewards or any(r not in REWARD_NAMES for r in rewards):
        raise UserError(
            f"--rewards: a comma-separated list of {', '.join(REWARD_NAMES)}; got "
            f"{shown_argument(text)}"
        )
    return rewards
