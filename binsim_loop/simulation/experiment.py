"""An experiment built in code, run over many seeds on a local pool or a Dask cluster.

An `Experiment` is the objects of a run (scene, strategy, prior belief, and the loop's timing)
without its seed; `run_seeds` runs it for each seed on local worker processes
(`binsim_loop.simulation.batch.local_executor`) or on any ``concurrent.futures`` executor, such as
a Dask client's (``Client(cluster).get_executor()``). A run on a worker equals the same seed run
alone, bit for bit: the objects are frozen, and what a worker keeps between runs (the first
plan) is keyed by everything it reads.

Examples
--------
>>> import numpy as np
>>> from binsim_loop import Experiment, ModelScene, NStep, Planner, SquareRootUKF, Static, run_seeds
>>> from binsim_loop.cues.itd_model import ItdModel
>>> scene = ModelScene(ItdModel.woodworth(0.0875, 343.0), source_world=np.array([1.5, 1.5]))
>>> prior = SquareRootUKF.from_gaussian([1.06, 1.06], [[0.126, 0.124], [0.124, 0.126]])
>>> planned = Experiment(scene, NStep(Planner(horizon=1)), prior, steps=4)
>>> still = Experiment(scene, Static(), prior, steps=4)
>>> a, b = run_seeds(planned, range(3), jobs=1), run_seeds(still, range(3), jobs=1)
>>> bool(np.mean([r.final_entropy for r in a]) < np.mean([r.final_entropy for r in b]))
True
"""

from __future__ import annotations

from collections.abc import Iterable
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

from binsim_loop.simulation.loop import run_loop
from binsim_loop.simulation.memo import Memo
from binsim_loop.simulation.records import RunRecord

__all__ = ["Experiment", "run_seeds"]


@dataclass(frozen=True, eq=False)
class Experiment:
    """The objects of a closed-loop run, without its seed.

    Attributes
    ----------
    scene : AudioScene or ModelScene (or one's own)
    strategy : object with ``controls(belief, pose, rng)``
    belief : the prior (`binsim_loop.estimation.beliefs`)
    steps : int
    dt : float, s
    listen_s : float, s
    """

    scene: Any
    strategy: Any
    belief: Any
    steps: int
    dt: float = 1.0
    listen_s: float = 0.5

    def run(self, seed: int, memo: Memo | None = None) -> RunRecord:
        """The run of ``seed`` (`binsim_loop.simulation.loop.run_loop`)."""
        return run_loop(
            self.scene, self.strategy, self.belief, self.steps, self.dt, self.listen_s, seed,
            memo=memo,
        )  # fmt: skip


#: What this process's runs share (the first plan), keyed by everything it reads.
_WORKER_MEMO = Memo()


def _run_seed(experiment: Experiment, seed: int) -> RunRecord:
    return experiment.run(seed, _WORKER_MEMO)


def run_seeds(
    experiment: Experiment,
    seeds: Iterable[int],
    jobs: int = 2,
    executor: Executor | None = None,
) -> list[RunRecord]:
    """Run ``experiment`` once per seed, in parallel; the records in the order of the seeds.

    Parameters
    ----------
    experiment : Experiment
        It must pickle (a strategy class of one's own defined at a module's top level).
    seeds : iterable of int
    jobs : int
        Local worker processes when no ``executor`` is given (1: in this process).
    executor : concurrent.futures.Executor, optional
        Where to run: e.g. ``distributed.Client(cluster).get_executor()``.

    Returns
    -------
    list of RunRecord
    """
    seeds = [int(s) for s in seeds]
    if executor is not None:
        futures = [executor.submit(_run_seed, experiment, s) for s in seeds]
        return [f.result() for f in futures]
    if jobs <= 1:
        return [_run_seed(experiment, s) for s in seeds]
    from binsim_loop.simulation.batch import local_executor

    with local_executor(jobs) as pool:
        futures = [pool.submit(_run_seed, experiment, s) for s in seeds]
        return [f.result() for f in futures]
