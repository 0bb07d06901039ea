"""The paper's figures from scratch: the runs behind Fig. 2 and Fig. 3, and their data tables.

- **Fig. 2** (`fig2_jobs`): `scenarios/paper_fig2.toml` in audio mode (renderer, cues, GMsrUKF)
  for the horizons N = 1, 2, 3, 5 (receding horizon), one seed: the head trajectories in the
  world frame with the source and the initial 99 % ellipse (2a), and the entropy of the filtered
  belief against time (2b).
- **Fig. 3** (`fig3_jobs`): `scenarios/paper_fig3.toml` in model mode (measurements of eq. (2),
  one srUKF), 7 steps, R seeded runs for N = 1 and 2 (receding horizon) and N = 7 planned once
  at the start and applied open loop: box plots of the entropy at k = 1..7.

The runs go through `binsim_loop.simulation.batch`, so they run in parallel and resume.
"""

from __future__ import annotations

import numpy as np

from binsim_loop.scenario import shipped_scenario
from binsim_loop.simulation.batch import BatchJob

__all__ = [
    "FIG2_HORIZONS",
    "FIG3_CONFIGS",
    "fig2_jobs",
    "fig2_tables",
    "fig3_jobs",
    "fig3_tables",
]

FIG2_HORIZONS = (1, 2, 3, 5)
#: label → overrides of paper_fig3.toml.
FIG3_CONFIGS = {
    "N1": ("planner.horizon=1",),
    "N2": ("planner.horizon=2",),
    "N7_open_loop": ("planner.horizon=7", "planner.receding=false"),
}


def fig2_jobs(seed: int = 1) -> list[BatchJob]:
    """One audio-mode run of paper_fig2 per horizon."""
    path = str(shipped_scenario("paper_fig2.toml"))
    return [BatchJob(path, (f"planner.horizon={n}",), seed, f"fig2_N{n}") for n in FIG2_HORIZONS]


def fig3_jobs(runs: int, first_seed: int = 1) -> list[BatchJob]:
    """``runs`` model-mode runs of paper_fig3 for each of N = 1, 2 and 7 (open loop)."""
    path = str(shipped_scenario("paper_fig3.toml"))
    return [
        BatchJob(path, overrides, first_seed + i, f"fig3_{label}")
        for label, overrides in FIG3_CONFIGS.items()
        for i in range(runs)
    ]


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
    """Fig. 3's data: every run's entropies, and per (N, k) the mean and quartiles."""
    n_steps = len(next(iter(by_label.values()))[0].entropy)
    run_cols = ["config", "seed", *[f"entropy_k{k}_nats" for k in range(n_steps)]]
    run_rows = [[label, r.seed, *r.entropy] for label, recs in by_label.items() for r in recs]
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
        h = np.array([r.entropy for r in recs])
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
