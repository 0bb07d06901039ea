"""Statistics of a batch of runs (pure numerics over the records of `binsim_loop.batch`)."""

from __future__ import annotations

import numpy as np

__all__ = ["QUANTILES", "entropy_quantiles", "run_rows", "summary_statistics"]

#: Quantiles reported per step.
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


def entropy_quantiles(records: list[dict]) -> tuple[list[str], list[list]]:
    """Per-step entropy statistics: columns and rows ``k, t_s, mean, q05 … q95, runs``."""
    h = np.array([r["entropy_nats"] for r in records])
    t = np.array(records[0]["t_s"])
    q = np.quantile(h, QUANTILES, axis=0)
    columns = ["k", "t_s", "mean_nats", *[f"q{int(p * 100):02d}_nats" for p in QUANTILES], "runs"]
    rows = [[k, t[k], h[:, k].mean(), *q[:, k], len(h)] for k in range(h.shape[1])]
    return columns, rows


def run_rows(records: list[dict]) -> tuple[list[str], list[list]]:
    """One row per run: ``label, seed, final_error_m, final_entropy_nats, front_back_correct``."""
    columns = [
        "label",
        "seed",
        "final_error_m",
        "final_entropy_nats",
        "front_back_correct",
        "planner_ms_median",
    ]
    rows = [
        [
            r.get("label", ""),
            r["seed"],
            r["final_error_m"],
            r["final_entropy_nats"],
            int(r["front_back_correct"]),
            r["planner_ms_median"] if r["planner_ms_median"] is not None else float("nan"),
        ]
        for r in records
    ]
    return columns, rows


def summary_statistics(records: list[dict]) -> dict:
    """Final error, front/back success, final entropy and planner time over the runs."""
    err = np.array([r["final_error_m"] for r in records])
    ent = np.array([r["final_entropy_nats"] for r in records])
    fb = np.array([r["front_back_correct"] for r in records], dtype=float)
    ms = np.array([r["planner_ms_median"] for r in records if r["planner_ms_median"] is not None])
    return {
        "runs": len(records),
        "final_error_m_median": float(np.median(err)),
        "final_error_m_mean": float(err.mean()),
        "final_error_m_q90": float(np.quantile(err, 0.9)),
        "front_back_success_rate": float(fb.mean()),
        "final_entropy_nats_mean": float(ent.mean()),
        "final_entropy_nats_median": float(np.median(ent)),
        "planner_ms_median": float(np.median(ms)) if len(ms) else None,
    }
