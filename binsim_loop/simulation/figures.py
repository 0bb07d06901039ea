"""The paper's figures from scratch: the runs behind Fig. 2 and Fig. 3, and their data tables.

- **Fig. 2** (`fig2_jobs`): `scenarios/paper_fig2.toml` in audio mode (renderer, cues, GMsrUKF)
  for the horizons N = 1, 2, 3, 5 (receding horizon), one seed: the head trajectories in the
  world frame with the source and the initial 99 % ellipse (2a), and the entropy of the filtered
  belief against time (2b).
- **Fig. 3** (`fig3_jobs`): `scenarios/paper_fig3.toml` in model mode (measurements of eq. (2),
  one srUKF), 7 steps, R seeded runs for N = 1 and 2 (receding horizon) and N = 7 planned once
  at the start and applied open loop, under each reward (``planner.reward``: the paper's J_N,
  and the entropy the filter will reach): box plots of the entropy at k = 1..7. The protocol:
  the source drawn from the prior for every run (``run.truth = "prior"``, the default: the
  measurement process of eq. (2) with the state distributed as the planner believes), or
  fixed at the scenario's position. The same seeds run every configuration, so differences
  are paired (`paired_differences`).
- **Predictions** (`prediction_rows`): the N = 7 plan's own prediction J_1 … J_7 (the reward of
  its first k controls, from the prior) against the mean entropy reached at k = 1..7.
- **Other beliefs** (``filters``): the same runs with ``filter.kind = "grid"`` or
  ``"particle"`` (`binsim_loop.estimation.exact`), which keep the whole posterior; the entropy
  compared is each belief's own (``RunRecord.belief_entropy``: the srUKF's Gaussian entropy, the
  grid's differential entropy).

The runs go through `binsim_loop.simulation.batch`, so they run in parallel and resume.
"""

from __future__ import annotations

import numpy as np

from binsim_loop.scenario import shipped_scenario
from binsim_loop.simulation.batch import BatchJob

__all__ = [
    "FIG2_HORIZONS",
    "FIG3_CONFIGS",
    "FIG3_FILTERS",
    "FIG3_REWARDS",
    "fig2_jobs",
    "fig2_tables",
    "fig3_by_label",
    "fig3_jobs",
    "fig3_label",
    "fig3_tables",
    "paired_differences",
    "prediction_rows",
]

FIG2_HORIZONS = (1, 2, 3, 5)
#: label → overrides of paper_fig3.toml.
FIG3_CONFIGS = {
    "N1": ("planner.horizon=1",),
    "N2": ("planner.horizon=2",),
    "N7_open_loop": ("planner.horizon=7", "planner.receding=false"),
}
#: The rewards Fig. 3 is drawn under (``planner.reward``).
FIG3_REWARDS = ("paper", "filter")
#: The beliefs Fig. 3 may be drawn with (``filter.kind``); the first is the paper's srUKF.
FIG3_FILTERS = ("gmukf", "grid", "particle")
#: z of a two-sided 95 % interval of a normal mean.
Z95 = 1.959963984540054


def fig2_jobs(seed: int = 1) -> list[BatchJob]:
    """One audio-mode run of paper_fig2 per horizon."""
    path = str(shipped_scenario("paper_fig2.toml"))
    return [BatchJob(path, (f"planner.horizon={n}",), seed, f"fig2_N{n}") for n in FIG2_HORIZONS]


def fig3_label(reward: str, config: str, belief: str = "gmukf") -> str:
    """The batch label of a Fig. 3 configuration, e.g. ``fig3_filter_N7_open_loop``.

    Another belief than the srUKF is named first: ``fig3_grid_filter_N7_open_loop``.
    """
    prefix = "" if belief == FIG3_FILTERS[0] else f"{belief}_"
    return f"fig3_{prefix}{reward}_{config}"


def fig3_jobs(
    runs: int,
    rewards=FIG3_REWARDS,
    truth: str = "prior",
    first_seed: int = 1,
    filters=FIG3_FILTERS[:1],
) -> list[BatchJob]:
    """``runs`` model-mode runs of paper_fig3 for N = 1, 2 and 7 (open loop), per reward.

    Parameters
    ----------
    runs : int
    rewards : sequence of str
        ``planner.reward`` values.
    truth : {"prior", "source"}
        ``run.truth``: the source drawn from the prior per run, or fixed.
    first_seed : int
    filters : sequence of str
        ``filter.kind`` values (`FIG3_FILTERS`).

    Returns
    -------
    list of BatchJob
        Seed by seed across the configurations (so that progress estimates average them).
    """
    path = str(shipped_scenario("paper_fig3.toml"))
    configs = [
        (
            fig3_label(reward, label, belief),
            (*overrides, f"planner.reward={reward}", f"run.truth={truth}")
            + (() if belief == FIG3_FILTERS[0] else (f"filter.kind={belief}",)),
        )
        for belief in filters
        for reward in rewards
        for label, overrides in FIG3_CONFIGS.items()
    ]
    return [
        BatchJob(path, overrides, first_seed + i, label)
        for i in range(runs)
        for label, overrides in configs
    ]


def fig3_by_label(records: list, rewards=FIG3_REWARDS, filters=FIG3_FILTERS[:1]) -> dict[str, list]:
    """Fig. 3's records by label, in the order filters × rewards × `FIG3_CONFIGS`, by seed."""
    by_label = {fig3_label(r, c, f): [] for f in filters for r in rewards for c in FIG3_CONFIGS}
    for record in records:
        by_label[record.label].append(record)
    for recs in by_label.values():
        recs.sort(key=lambda r: r.seed)
    return by_label


def paired_differences(a: list, b: list, k: int) -> dict:
    """Mean of ``H_a(k) - H_b(k)`` over runs paired by seed, with its 95 % interval.

    H is each belief's own entropy (``belief_entropy``).

    Parameters
    ----------
    a, b : list of RunRecord
        The same seeds.
    k : int
        Step.

    Returns
    -------
    dict
        ``mean_nats``, ``ci95_nats`` (half-width, normal approximation), ``runs``.
    """
    seeds_a, seeds_b = [r.seed for r in a], [r.seed for r in b]
    if seeds_a != seeds_b:
        raise ValueError("paired differences need the same seeds in the same order")
    d = np.array([x.belief_entropy[k] - y.belief_entropy[k] for x, y in zip(a, b, strict=True)])
    half = Z95 * d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
    return {"mean_nats": float(d.mean()), "ci95_nats": float(half), "runs": len(d)}


def prediction_rows(
    records_by_reward: dict, predict, belief: str = "gmukf"
) -> tuple[list[str], list[list]]:
    """The N = 7 plan's predictions J_1..J_7 against the mean entropy reached at k = 1..7.

    Parameters
    ----------
    records_by_reward : dict
        reward → the N = 7 open-loop runs under it (one plan: the same controls in every run).
    predict : callable
        ``predict(controls (k, 3), reward) -> J_k`` (nats): the reward of the plan's first k
        controls from the prior.
    belief : str
        The runs' ``filter.kind``; the rows of another belief than the srUKF name it after the
        reward (``"filter (grid)"``).

    Returns
    -------
    columns, rows
        ``reward, k, predicted_nats, reached_mean_nats, reached_ci95_nats, runs``.
    """
    columns = ["reward", "k", "predicted_nats", "reached_mean_nats", "reached_ci95_nats", "runs"]
    rows = []
    for reward, recs in records_by_reward.items():
        plan = recs[0].control[:-1]
        h = np.array([r.belief_entropy for r in recs])
        for k in range(1, len(plan) + 1):
            col = h[:, k]
            half = Z95 * col.std(ddof=1) / np.sqrt(len(col)) if len(col) > 1 else float("nan")
            name = reward if belief == FIG3_FILTERS[0] else f"{reward} ({belief})"
            rows.append([name, k, float(predict(plan[:k], reward)), col.mean(), half, len(col)])
    return columns, rows


def fig2_tables(records: list):
    """Fig. 2's data: trajectories (2a) and entropies over time (2b), as (columns, rows) pairs."""
    traj_cols = [
        "horizon",
        "k",
        "t_s",
        "head_y",
        "head_z",
        "head_heading_deg",
        "est_y",
        "est_z",
        "cov_yy",
        "cov_yz",
        "cov_zz",
    ]
    traj_rows = []
    for n, rec in zip(FIG2_HORIZONS, records, strict=True):
        for k, (t, head, est, cov) in enumerate(
            zip(rec.t_s, rec.pose, rec.estimate_world, rec.cov_world, strict=True)
        ):
            traj_rows.append(
                [
                    n,
                    k,
                    t,
                    head[0],
                    head[1],
                    float(np.rad2deg(head[2])),
                    est[0],
                    est[1],
                    cov[0][0],
                    cov[0][1],
                    cov[1][1],
                ]
            )
    ent_cols = ["t_s", *[f"entropy_N{n}_nats" for n in FIG2_HORIZONS]]
    ent_rows = [[t, *[rec.entropy[k] for rec in records]] for k, t in enumerate(records[0].t_s)]
    return (traj_cols, traj_rows), (ent_cols, ent_rows)


def fig3_tables(by_label: dict[str, list]):
    """Fig. 3's data: every run's entropies, and per (N, k) the mean and quartiles.

    Each belief's own entropy (``belief_entropy``).
    """
    n_steps = len(next(iter(by_label.values()))[0].belief_entropy)
    run_cols = ["config", "seed", *[f"entropy_k{k}_nats" for k in range(n_steps)]]
    run_rows = [
        [label, r.seed, *r.belief_entropy] for label, recs in by_label.items() for r in recs
    ]
    stat_cols = [
        "config",
        "k",
        "mean_nats",
        "min_nats",
        "q25_nats",
        "median_nats",
        "q75_nats",
        "max_nats",
        "std_nats",
        "runs",
    ]
    stat_rows = []
    for label, recs in by_label.items():
        h = np.array([r.belief_entropy for r in recs])
        for k in range(n_steps):
            col = h[:, k]
            stat_rows.append(
                [
                    label,
                    k,
                    col.mean(),
                    col.min(),
                    *np.quantile(col, [0.25, 0.5, 0.75]),
                    col.max(),
                    col.std(),
                    len(col),
                ]
            )
    return (run_cols, run_rows), (stat_cols, stat_rows)
