"""Batches of seeded runs: a `concurrent.futures` executor, results saved as they complete.

`run_batch` runs one scenario for many seeds through any ``concurrent.futures``-style executor:
local processes by default (`local_executor`), or a Dask cluster (`dask_executor`, needs the
``dask`` extra) so a sweep that outgrows one machine runs on an existing engine unchanged.
Each finished run is written at once to ``DIR/runs/<label>_seed<seed>.json`` (atomically), and
a batch started again skips every run whose file exists: an interrupted batch resumes where it
stopped, losing nothing and recomputing no finished run.

A run's record (`run_record`) holds what the statistics need: the per-step entropies, errors
and azimuths, the final error, front/back correctness, planner times.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binsim_loop.outputs import write_json_atomic

__all__ = [
    "BatchJob",
    "dask_executor",
    "load_records",
    "local_executor",
    "run_batch",
    "run_one",
    "run_record",
]


@dataclass(frozen=True)
class BatchJob:
    """One run of a batch: a scenario file, overrides and a seed, under a label.

    Attributes
    ----------
    scenario : str
        Path of the scenario file.
    overrides : tuple of str
        ``key=value`` overrides (as ``--set``), the seed excluded.
    seed : int
    label : str
        Names the configuration (e.g. ``nstep1``), so several share one results folder.
    """

    scenario: str
    overrides: tuple[str, ...]
    seed: int
    label: str = "run"

    @property
    def filename(self) -> str:
        """The run's result file, within ``DIR/runs``."""
        return f"{self.label}_seed{self.seed:06d}.json"


def run_record(result, scenario) -> dict:
    """What a batch keeps of one run.

    Parameters
    ----------
    result : binsim_loop.simulation.loop.RunResult
    scenario : binsim_loop.scenario.Scenario

    Returns
    -------
    dict
        JSON-ready.
    """
    planner_ms = [r.planner_ms for r in result.records if np.isfinite(r.planner_ms)]
    return {
        "seed": scenario.seed,
        "final_error_m": result.final.error_m,
        "final_entropy_nats": result.final.entropy,
        "front_back_correct": result.front_back_correct,
        "entropy_nats": [r.entropy for r in result.records],
        "error_m": [r.error_m for r in result.records],
        "t_s": [r.t_s for r in result.records],
        "head": [r.pose.tolist() for r in result.records],
        "estimate_world": [r.estimate_world.tolist() for r in result.records],
        "cov_world": [r.cov_world.tolist() for r in result.records],
        "planner_ms_median": float(np.median(planner_ms)) if planner_ms else None,
        "wall_s": result.wall_s,
    }


def run_one(job: BatchJob) -> tuple[BatchJob, dict]:
    """Run one job (in a worker process): load the scenario, run the loop, keep the record."""
    from binsim_loop.scenario import load_scenario
    from binsim_loop.simulation.scene import run_scenario

    scenario = load_scenario(job.scenario, [*job.overrides, f"seed={job.seed}"])
    record = run_record(run_scenario(scenario), scenario)
    record["label"] = job.label
    record["overrides"] = list(job.overrides)
    return job, record


@contextmanager
def local_executor(jobs: int):
    """Local worker processes (``jobs`` of them); threads of numpy kept to one per process."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        yield pool


@contextmanager
def dask_executor(address: str):
    """A ``concurrent.futures`` executor on an existing Dask scheduler at ``address``."""
    from binsim_loop.errors import UserError

    try:
        from distributed import Client
    except ImportError:
        raise UserError(
            "--scheduler needs dask.distributed: pip install 'binsim-loop[dask]'"
        ) from None
    try:
        client = Client(address, timeout=10)
    except (OSError, TimeoutError) as error:
        raise UserError(f"--scheduler {address}: cannot connect ({error})") from None
    try:
        yield client.get_executor()
    finally:
        client.close()


def run_batch(
    jobs: Iterable[BatchJob],
    folder: str | Path,
    executor: Executor,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict]:
    """Run the jobs whose results are not in ``folder/runs`` yet; return every record.

    Parameters
    ----------
    jobs : iterable of BatchJob
    folder : str or Path
        Results go to ``folder/runs/``; existing ones are kept and not recomputed.
    executor : concurrent.futures.Executor
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    list of dict
        The records of all the jobs, in the order given.
    """
    runs = Path(folder) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    jobs = list(jobs)
    todo = [job for job in jobs if not (runs / job.filename).is_file()]
    done = len(jobs) - len(todo)
    if progress:
        progress(0, len(jobs))
        if done:
            progress(done, len(jobs))
    futures = [executor.submit(run_one, job) for job in todo]
    for future in as_completed(futures):
        job, record = future.result()
        write_json_atomic(runs / job.filename, record)
        done += 1
        if progress:
            progress(done, len(jobs))
    return [json.loads((runs / job.filename).read_text()) for job in jobs]


def load_records(folder: str | Path, label: str | None = None) -> list[dict]:
    """Every saved record in ``folder/runs`` (of one label), sorted by label and seed."""
    pattern = f"{label}_seed*.json" if label else "*_seed*.json"
    return [json.loads(p.read_text()) for p in sorted((Path(folder) / "runs").glob(pattern))]
