"""Batches of seeded runs: a `concurrent.futures` executor, results saved as they complete.

`run_batch` runs jobs (a scenario, overrides, a seed, a label) through any
``concurrent.futures``-style executor: local processes by default (`local_executor`), or a Dask
cluster (`dask_executor`, needs the ``dask`` extra), so a sweep that outgrows one machine runs
on an existing engine unchanged.

**Saved runs.** Each finished run's `RunRecord` is written at once to
``DIR/runs/<label>_seed<seed>.json`` (atomically, with a checksum), so an interrupted batch
resumes where it stopped, losing nothing and recomputing no finished run.

**Identity.** Before any work, every job's `RunIdentity` is computed (its resolved scenario,
the SHA-256 of the files it reads, the job, the package version) and compared with the saved
run's: a saved run is reused only when they are equal. A folder holding runs of other inputs
stops the batch with one line naming the first key that differs (`StaleRuns`), unless asked
to recompute them: each is then replaced when its new run is saved (an interrupted batch says
how many are replaced so far). A saved run that does not parse or fails its checksum is recomputed, with a
note.

**No state between runs.** A worker keeps a `Memo` of what runs share (the HRIRs, the cue
calibration), keyed by everything those computations read; a run in a batch equals the same
seed run alone, bit for bit, whatever the worker ran before.
"""

from __future__ import annotations

import errno
import os
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from binsim_loop.errors import Interrupted, UserError
from binsim_loop.notices import note
from binsim_loop.outputs import signals_held, write_text_atomic
from binsim_loop.simulation.memo import Memo
from binsim_loop.simulation.records import RecordError, RunRecord, load_saved, saved_document

__all__ = [
    "BatchJob",
    "BatchOutcome",
    "StaleRuns",
    "dask_executor",
    "expected_identities",
    "local_executor",
    "run_batch",
    "run_one",
    "strategy_name",
]


def strategy_name(scenario) -> str:
    """``nstep:3``, ``static``, … : the strategy a scenario runs."""
    p = scenario.planner
    return f"nstep:{p.horizon}" if p.strategy == "nstep" else p.strategy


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

    def load(self):
        """The job's checked scenario (the overrides, then its seed)."""
        from binsim_loop.scenario import load_scenario

        return load_scenario(self.scenario, [*self.overrides, f"seed={self.seed}"])

    def describe(self, scenario) -> dict:
        """The job part of a run's identity."""
        return {"label": self.label, "strategy": strategy_name(scenario), "seed": self.seed}


class StaleRuns(UserError):
    """A results folder holds runs computed from other inputs than the batch's."""


#: What this process's runs share, by full keys (see `binsim_loop.simulation.memo`).
_WORKER_MEMO = Memo()


def run_one(job: BatchJob) -> RunRecord:
    """Run one job (in a worker): load the scenario, run the loop, return its record."""
    from binsim_loop.simulation.scene import run_scenario

    scenario = job.load()
    return run_scenario(scenario, memo=_WORKER_MEMO, job=job.describe(scenario)).record


def _exit_with(parent: int) -> None:
    """In a worker: end the process when the parent that started it is gone (even SIGKILLed)."""

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="binsim-loop-parent-watch").start()


@contextmanager
def local_executor(jobs: int):
    """Local worker processes (``jobs`` of them) that end with their parent; numpy on 1 thread."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    pool = ProcessPoolExecutor(
        max_workers=max(1, jobs), initializer=_exit_with, initargs=(os.getpid(),)
    )
    try:
        yield pool
    except BaseException:
        _stop_now(pool)
        raise
    else:
        pool.shutdown(wait=True)


def _stop_now(pool: Executor) -> None:
    """Cancel what has not started and end the running work of a local pool at once."""
    # ProcessPoolExecutor has no public way to stop a running task: end its processes (taken
    # before the shutdown, which forgets them)
    processes = list((getattr(pool, "_processes", None) or {}).values())
    try:
        pool.shutdown(wait=False, cancel_futures=True)
    except TypeError:  # Dask's executor: shutdown(wait=False) cancels its futures
        pool.shutdown(wait=False)
    for process in processes:
        process.terminate()


@contextmanager
def dask_executor(address: str):
    """A ``concurrent.futures`` executor on an existing Dask scheduler at ``address``."""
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


@dataclass(frozen=True)
class BatchOutcome:
    """What `run_batch` returns.

    Attributes
    ----------
    records : list of RunRecord
        One per job, in the order given.
    reused : int
        Runs read from the folder.
    computed : int
        Runs computed by this call.
    compute_s : float, s
        Wall-clock time this call spent computing (0 when every run was saved).
    read_s : float, s
        Wall-clock time this call spent checking the jobs' identities and reading the saved
        runs from disk.
    """

    records: list[RunRecord]
    reused: int
    computed: int
    compute_s: float
    read_s: float = 0.0


def expected_identities(jobs: list[BatchJob]) -> dict[str, object]:
    """Every job's identity, computed once per distinct configuration.

    Jobs that differ only in their seed share one loaded scenario and one reading of its files:
    the seed enters an identity only as the scenario's ``seed`` and the job's (a batch of 6000
    runs loaded 6000 scenarios here, 9 s before the first run).
    """
    from binsim_loop.simulation.records import RunIdentity
    from binsim_loop.simulation.scene import run_identity

    digests: dict[Path, str] = {}  # files shared by the jobs are read once
    first: dict[tuple, RunIdentity] = {}
    out = {}
    for job in jobs:
        base = first.get((job.scenario, job.overrides))
        if base is None:
            scenario = job.load()
            out[job.filename] = run_identity(scenario, job.describe(scenario), digests)
            first[job.scenario, job.overrides] = out[job.filename]
            continue
        out[job.filename] = RunIdentity(
            {**base.scenario, "seed": job.seed},
            base.files,
            {**base.job, "label": job.label, "seed": job.seed},
            base.version,
        )
    return out


def _saved_runs(
    jobs: list[BatchJob], runs: Path, recompute: bool
) -> tuple[dict[str, RunRecord], list[BatchJob]]:
    """The saved runs that can be reused, and the jobs left to run.

    Raises
    ------
    StaleRuns
        A saved run has another identity and ``recompute`` is false.
    """
    expected = expected_identities(jobs)
    saved, todo = {}, []
    for job in jobs:
        path = runs / job.filename
        if not path.is_file():
            if os.path.lexists(path):  # a folder or another file where the run is saved
                raise UserError(
                    f"{path}: {'a folder' if path.is_dir() else 'not a regular file'} where "
                    "the batch saves a run; move it away and run the same command again"
                )
            todo.append(job)
            continue
        try:
            record = load_saved(path)
        except RecordError as error:
            note(f"{path}: {error}; recomputing this run")
            path.unlink()
            todo.append(job)
            continue
        difference = (
            "no identity"
            if record.identity is None
            else record.identity.first_difference(expected[job.filename])
        )
        if difference is None:
            saved[job.filename] = record
        elif recompute:  # replaced when its new run is saved
            todo.append(job)
        else:
            raise StaleRuns(
                f"--out {runs.parent}: holds runs computed from other inputs (runs/{path.name}: "
                f"{difference.replace(' here,', ' in the saved run,').replace(' there', ' now')}); "
                "use --recompute to replace them, or another --out"
            )
    return saved, todo


def _remedy(error: OSError) -> str:
    """What to do about a saved run that cannot be written, by its cause."""
    if error.errno in (errno.ENOSPC, errno.EDQUOT):
        return "free some space"
    if error.errno in (errno.EISDIR, errno.ENOTDIR, errno.EEXIST):
        return "move what is in the way"
    if error.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return "make the folder writable"
    return "fix that"


def run_batch(
    jobs: Iterable[BatchJob],
    folder: str | Path,
    executor: Executor,
    progress: Callable[..., None] | None = None,
    recompute: bool = False,
) -> BatchOutcome:
    """Run the jobs whose results are not in ``folder/runs`` yet; return every record.

    Parameters
    ----------
    jobs : iterable of BatchJob
    folder : str or Path
        Results go to ``folder/runs/``; saved runs of the same identity are reused.
    executor : concurrent.futures.Executor
    progress : callable, optional
        ``progress(done, total)``; called once with ``progress(0, total, reused=K)`` before the
        work starts.
    recompute : bool
        Replace saved runs of other inputs instead of stopping.

    Returns
    -------
    BatchOutcome

    Raises
    ------
    StaleRuns
        The folder holds runs of other inputs (and ``recompute`` is false).
    UserError
        A result could not be written (one line: the file, the runs saved, how to resume).
    Interrupted
        On Ctrl-C: how many runs are saved, and that the same command resumes.
    """
    runs = Path(folder) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    jobs = list(jobs)
    t_read = time.perf_counter()
    saved, todo = _saved_runs(jobs, runs, recompute)
    read_s = time.perf_counter() - t_read
    total, done = len(jobs), len(saved)
    stale = {job.filename for job in todo if (runs / job.filename).is_file()}
    written: set[str] = set()
    if progress:
        progress(0, total, reused=done)
    t0 = time.perf_counter()
    try:
        futures = {executor.submit(run_one, job): i for i, job in enumerate(todo)}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=futures.get):  # in the order of the jobs
                job = todo[futures[future]]
                record = future.result()
                path = runs / job.filename
                document = saved_document(record)
                try:
                    with signals_held():  # the file and its count together
                        write_text_atomic(path, document)
                        written.add(job.filename)
                except OSError as error:
                    raise UserError(
                        f"cannot write {path} ({error.strerror or error}): {done} of {total} "
                        f"runs are saved; {_remedy(error)} and run the same command to resume"
                    ) from None
                saved[job.filename] = record
                done += 1
                if progress:
                    progress(done, total)
    except KeyboardInterrupt:
        # the executor cancels what has not started (cancelling futures here as well races
        # with a process pool's own bookkeeping)
        _stop_now(executor)
        done = total - len(todo) + len(written)
        replaced = ""
        if stale:
            kept = len(stale - written)
            replaced = (
                f" ({len(stale & written)} of them replace saved runs of other inputs; "
                f"{kept} such run{'s' if kept != 1 else ''} not recomputed yet "
                f"{'are' if kept != 1 else 'is'} still there)"
            )
        raise Interrupted(
            f"interrupted: {done} of {total} runs are saved in {runs}{replaced}; "
            "run the same command to resume"
        ) from None
    compute_s = time.perf_counter() - t0 if todo else 0.0
    records = [saved[job.filename] for job in jobs]
    return BatchOutcome(records, total - len(todo), len(todo), compute_s, read_s)
