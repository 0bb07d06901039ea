"""Statistics of a batch of runs: pure numerics over `binsim_loop.simulation.records.RunRecord`."""

from __future__ import annotations

import numpy as np

__all__ = [
    "QUANTILES",
    "comparison_markdown",
    "comparison_rows",
    "entropy_quantiles",
    "goal_sweep_markdown",
    "goal_sweep_rows",
    "run_rows",
    "source_figures",
    "source_statistics",
    "strategy_overrides",
    "summary_statistics",
]

#: Quantiles reported per step.
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


def entropy_quantiles(records: list) -> tuple[list[str], list[list]]:
    """Per-step entropy statistics: columns and rows ``k, t_s, mean, q05 … q95, runs``."""
    h = np.array([r.entropy for r in records])
    t = records[0].t_s
    q = np.quantile(h, QUANTILES, axis=0)
    columns = ["k", "t_s", "mean_nats", *[f"q{int(p * 100):02d}_nats" for p in QUANTILES], "runs"]
    rows = [[k, t[k], h[:, k].mean(), *q[:, k], len(h)] for k in range(h.shape[1])]
    return columns, rows


def source_figures(record) -> dict | None:
    """A run's figures per true source (its final assignment), None for a run of one belief.

    Returns
    -------
    dict or None
        ``errors`` (name → final error, m, NaN when missed), ``front_back`` (name → 1, 0, or
        NaN when missed), ``believed``, ``missed``, ``false`` (counts) and ``entropy_sum``
        (the believed sources' final entropies summed, nats).
    """
    if record.sources is None:
        return None
    summary = record.sources.summary(record.pose[-1])
    nan = float("nan")
    return {
        "errors": {
            a["name"]: nan if a["final_error_m"] is None else a["final_error_m"]
            for a in summary["assignment"]
        },
        "front_back": {
            a["name"]: nan if a["front_back_correct"] is None else float(a["front_back_correct"])
            for a in summary["assignment"]
        },
        "believed": summary["believed_sources"],
        "missed": summary["missed_sources"],
        "false": summary["false_sources"],
        "entropy_sum": summary["final_entropy_sum_nats"],
    }


def _source_columns(figures: list) -> tuple[list[str], list[list]]:
    """``runs.csv``'s columns of several sources: per true source, then the counts and sum."""
    names = list(figures[0]["errors"])
    columns = [f"{n}_{what}" for n in names for what in ("final_error_m", "front_back_correct")]
    columns += ["believed_sources", "missed_sources", "false_sources", "final_entropy_sum_nats"]
    rows = [
        [v for n in names for v in (f["errors"][n], f["front_back"][n])]
        + [f["believed"], f["missed"], f["false"], f["entropy_sum"]]
        for f in figures
    ]
    return columns, rows


def run_rows(records: list) -> tuple[list[str], list[list]]:
    """One row per run: label, seed, final error and entropy, front/back, planner time, cuts.

    Runs of several sources (a bank of beliefs) add, per true source, its final error and
    front/back (of the believed source assigned to it), then the believed, missed and false
    sources and the summed final entropy (`source_figures`).
    """
    columns = [
        "label",
        "seed",
        "final_error_m",
        "final_entropy_nats",
        "front_back_correct",
        "planner_ms_median",
        "steps_cut",
    ]
    rows = [
        [
            r.label,
            r.seed,
            r.final_error_m,
            r.final_entropy,
            int(r.front_back_correct),
            r.planner_ms_median if r.planner_ms_median is not None else float("nan"),
            r.steps_cut,
        ]
        for r in records
    ]
    figures = [source_figures(r) for r in records]
    if records and all(f is not None for f in figures):
        extra, extra_rows = _source_columns(figures)
        columns += extra
        rows = [row + more for row, more in zip(rows, extra_rows, strict=True)]
    return columns, rows


def source_statistics(records: list) -> dict | None:
    """Per-source figures over runs of several sources (None otherwise).

    Returns
    -------
    dict or None
        ``sources``: per true source, the median and 90 % quantile of its final error (a
        missed source counts as infinitely far) and its front/back success rate (missed:
        wrong); ``right_count_rate``: the share of runs with none missed and none false;
        ``missed_sources_total``, ``false_sources_total``; ``final_entropy_sum_nats_mean``
        and its 95 % CI half-width (1.96 standard errors).
    """
    figures = [source_figures(r) for r in records]
    if not records or any(f is None for f in figures):
        return None
    per_source = {}
    for name in figures[0]["errors"]:
        err = np.array([f["errors"][name] for f in figures])
        err = np.where(np.isnan(err), np.inf, err)
        fb = np.nan_to_num(np.array([f["front_back"][name] for f in figures]), nan=0.0)
        per_source[name] = {
            "final_error_m_median": float(np.median(err)),
            "final_error_m_q90": float(np.quantile(err, 0.9)),
            "front_back_success_rate": float(fb.mean()),
        }
    h = np.array([f["entropy_sum"] for f in figures])
    ci = 1.959963984540054 * h.std(ddof=1) / np.sqrt(len(h)) if len(h) > 1 else float("nan")
    return {
        "sources": per_source,
        "right_count_rate": float(np.mean([f["missed"] == 0 == f["false"] for f in figures])),
        "missed_sources_total": int(sum(f["missed"] for f in figures)),
        "false_sources_total": int(sum(f["false"] for f in figures)),
        "final_entropy_sum_nats_mean": float(h.mean()),
        "final_entropy_sum_nats_ci95": float(ci),
    }


def summary_statistics(records: list) -> dict:
    """Final error, front/back success, final entropy and planner time over the runs.

    Runs of several sources add their `source_statistics`.
    """
    err = np.array([r.final_error_m for r in records])
    ent = np.array([r.final_entropy for r in records])
    fb = np.array([r.front_back_correct for r in records], dtype=float)
    ms = np.array([r.planner_ms_median for r in records if r.planner_ms_median is not None])
    return {
        "runs": len(records),
        "final_error_m_median": float(np.median(err)),
        "final_error_m_mean": float(err.mean()),
        "final_error_m_q90": float(np.quantile(err, 0.9)),
        "front_back_success_rate": float(fb.mean()),
        "final_entropy_nats_mean": float(ent.mean()),
        "final_entropy_nats_median": float(np.median(ent)),
        "planner_ms_median": float(np.median(ms)) if len(ms) else None,
        "steps_cut_total": int(sum(r.steps_cut for r in records)),
        **(source_statistics(records) or {}),
    }


#: Schymura, Grajales, Kolossa, "Monte Carlo exploration for active binaural localization",
#: ICASSP 2017: median localization error of one-step Monte Carlo exploration with a particle
#: filter: 0.51 m anechoic to 0.77 m at an RT60 of 750 ms (as reported there).
SCHYMURA_2017_MEDIAN_ERROR_M = {"anechoic": 0.51, "RT60 0.75 s": 0.77}


def strategy_overrides(spec: str) -> tuple[str, ...]:
    """``nstep:3`` → planner overrides; ``static``, ``random``, ``rotate_toward`` likewise.

    Raises
    ------
    ValueError
        For an unknown strategy or a bad horizon.
    """
    name, _, horizon = spec.partition(":")
    if name == "nstep":
        if not horizon.isdigit() or int(horizon) < 1:
            raise ValueError(f"{spec!r}: nstep needs a horizon, e.g. nstep:3")
        return ("planner.strategy=nstep", f"planner.horizon={int(horizon)}")
    if name in ("static", "random", "rotate_toward") and not horizon:
        return (f"planner.strategy={name}",)
    raise ValueError(f"{spec!r}: strategies are nstep:N, static, random, rotate_toward")


def comparison_rows(groups: dict[tuple[str, str], list]) -> tuple[list[str], list[list]]:
    """One row per (condition, strategy): median final error, front/back rate, entropy, time.

    Runs of several sources add, per true source, its median final error and front/back rate,
    then the share of runs with the right number of sources and the mean summed final entropy
    (`source_statistics`).
    """
    columns = [
        "condition",
        "strategy",
        "runs",
        "final_error_m_median",
        "final_error_m_q90",
        "front_back_success_rate",
        "final_entropy_nats_mean",
        "planner_ms_median",
    ]
    several = all(source_statistics(records) is not None for records in groups.values())
    names = list(source_statistics(next(iter(groups.values())))["sources"]) if several else []
    if several:
        columns += [f"{n}_final_error_m_median" for n in names]
        columns += [f"{n}_front_back_success_rate" for n in names]
        columns += ["right_count_rate", "final_entropy_sum_nats_mean"]
    rows = []
    for (condition, strategy), records in groups.items():
        s = summary_statistics(records)
        rows.append(
            [
                condition,
                strategy,
                s["runs"],
                s["final_error_m_median"],
                s["final_error_m_q90"],
                s["front_back_success_rate"],
                s["final_entropy_nats_mean"],
                s["planner_ms_median"] if s["planner_ms_median"] is not None else float("nan"),
            ]
        )
        if several:
            per = s["sources"]
            rows[-1] += [per[n]["final_error_m_median"] for n in names]
            rows[-1] += [per[n]["front_back_success_rate"] for n in names]
            rows[-1] += [s["right_count_rate"], s["final_entropy_sum_nats_mean"]]
    return columns, rows


def comparison_markdown(columns: list[str], rows: list[list], title: str) -> str:
    """The comparison as a Markdown table, with Schymura et al.'s figures beside it.

    With several sources (`comparison_rows`' extra columns), a column per true source and the
    count and summed entropy.
    """
    head = [
        "condition",
        "strategy",
        "runs",
        "median final error",
        "90 % below",
        "front/back right",
        "final entropy",
        "planner ms",
    ]
    names = [c.removesuffix("_final_error_m_median") for c in columns[8:]]
    names = [n for n in names if f"{n}_front_back_success_rate" in columns]
    head += [f"{n}: median error, front/back" for n in names]
    head += ["right number of sources", "summed final entropy"] if names else []
    lines = [f"# {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c, st, n, med, q90, fb, h, ms, *more in rows:
        ms_text = "—" if not np.isfinite(ms) else f"{ms:.1f}"
        cells = [
            f"{e:.3f} m, {f * 100:.0f} %"
            for e, f in zip(more[: len(names)], more[len(names) : 2 * len(names)], strict=True)
        ]
        cells += [f"{more[-2] * 100:.0f} %", f"{more[-1]:.2f} nats"] if names else []
        lines.append(
            f"| {c} | {st} | {n} | {med:.3f} m | {q90:.3f} m | {fb * 100:.0f} % | "
            f"{h:.2f} nats | {ms_text} |" + "".join(f" {x} |" for x in cells)
        )
    lines += [
        "",
        "For comparison, Schymura et al. (ICASSP 2017), one-step Monte Carlo exploration "
        "with a particle filter, median localization error: "
        + ", ".join(f"{k} {v:.2f} m" for k, v in SCHYMURA_2017_MEDIAN_ERROR_M.items())
        + " (their scenes and source, not ours).",
        "",
    ]
    return "\n".join(lines)


def goal_sweep_rows(groups: dict[float, list]) -> tuple[list[str], list[list]]:
    """One row per goal weight λ: how soon the goal was reached, and how well the source was found.

    Steps to the goal are counted over the runs that reached it (the first step within the
    tolerance); the reach rate says how many did.

    Parameters
    ----------
    groups : dict
        λ (nats/m) → the `RunRecord` of each seed.

    Returns
    -------
    columns, rows
    """
    columns = [
        "goal_weight",
        "runs",
        "reached_rate",
        "steps_to_goal_median",
        "steps_to_goal_mean",
        "final_error_m_median",
        "final_error_m_q90",
        "front_back_success_rate",
        "final_entropy_nats_mean",
        "goal_distance_final_m_median",
        "run_steps",
    ]
    rows = []
    for weight, records in groups.items():
        steps = np.array([r.goal_reached_step for r in records if r.goal_reached_step is not None])
        s = summary_statistics(records)
        rows.append(
            [
                float(weight),
                len(records),
                len(steps) / len(records),
                float(np.median(steps)) if len(steps) else float("nan"),
                float(np.mean(steps)) if len(steps) else float("nan"),
                s["final_error_m_median"],
                s["final_error_m_q90"],
                s["front_back_success_rate"],
                s["final_entropy_nats_mean"],
                float(np.median([r.goal_distance_m[-1] for r in records])),
                int(records[0].steps),
            ]
        )
    return columns, rows


def goal_sweep_markdown(columns: list[str], rows: list[list], title: str) -> str:
    """The goal sweep as a Markdown table."""
    head = [
        "λ (nats/m)",
        "runs",
        "goal reached",
        "steps to goal (median)",
        "median final error",
        "90 % below",
        "front/back right",
        "final entropy",
    ]
    lines = [f"# {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for w, n, rate, med, _mean, err, q90, fb, h, _dist, _steps in rows:
        steps = "—" if not np.isfinite(med) else f"{med:.0f}"
        lines.append(
            f"| {w:g} | {n} | {rate * 100:.0f} % | {steps} | {err * 100:.1f} cm | "
            f"{q90 * 100:.1f} cm | {fb * 100:.0f} % | {h:.2f} nats |"
        )
    return "\n".join(lines) + "\n"
