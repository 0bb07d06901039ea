"""The closed loop: decide, move, listen, update, in any scene, with any strategy and belief.

Each control step k (``dt`` seconds, from the head frame F_k):

1. the **strategy** (`binsim_loop.simulation.strategies`) chooses ``u_k`` from the belief and
   the head's pose (the N-step planner applies the first of its N controls, or follows its
   plan open loop);
2. ``u_k`` is shortened where it would take the head off the scene's floor (the rotation
   kept; the belief is told the motion that happened);
3. the belief is predicted through ``u_k`` (eq. (3), with Q);
4. the **scene** hears the step (`binsim_loop.simulation.scenes`): in audio mode the head moves
   over ``dt - listen_s`` and listens still for ``listen_s``, and the listener reports which
   frames of the window heard the source; in model mode a measurement of eq. (2);
5. the belief is updated with it, when it heard the source.

`run_loop` returns the run's `RunRecord`, built once at the end; `simulate` also returns what
was heard (the ears, the head's track) for the WAV and the video. Everything random comes from
the children of ``np.random.SeedSequence(seed)`` (`binsim_loop.simulation.scenes.run_generators`),
so the same objects and seed give the same numbers, alone, in a batch or on a reused worker.

Examples
--------
A short run in model mode, the paper's planner against a strategy of one's own:

>>> import numpy as np
>>> from binsim_loop import Gaussian, NStep, Planner, SquareRootUKF, run_loop
>>> from binsim_loop.cues.itd_model import ItdModel
>>> from binsim_loop.simulation.scenes import ModelScene
>>> scene = ModelScene(ItdModel.woodworth(0.0875, 343.0), source_world=np.array([1.5, 1.5]))
>>> prior = SquareRootUKF.from_gaussian([1.06, 1.06], [[0.126, 0.124], [0.124, 0.126]])
>>> record = run_loop(scene, NStep(Planner(horizon=2)), prior, steps=5, seed=1)
>>> bool(record.final_entropy < record.entropy[0])
True
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from binsim_loop.audio.activity import Activity
from binsim_loop.audio.render import PoseTrack
from binsim_loop.geometry import Rectangle, pose_after_control, world_to_head
from binsim_loop.simulation.memo import Memo
from binsim_loop.simulation.records import RunIdentity, RunRecord, StepLog
from binsim_loop.simulation.scenes import run_generators
from binsim_loop.simulation.sources import SourcesLog
from binsim_loop.simulation.strategies import start, timed

__all__ = ["FLOOR_TOLERANCE_M", "RunResult", "kept_on_floor", "run_loop", "simulate"]


@dataclass
class RunResult:
    """What a closed-loop run produced: its record and, in audio mode, what the head heard.

    Attributes
    ----------
    record : RunRecord
    ears : ndarray, shape (2, n), optional
        The ear signals of the whole run (before any output scaling); None in model mode.
    fs : float, Hz, optional
    track : PoseTrack, optional
        The head's keyframes (the motion that was rendered).
    activity : Activity, optional
        When the source played (audio mode).
    """

    record: RunRecord
    ears: np.ndarray | None = None
    fs: float | None = None
    track: PoseTrack | None = None
    activity: Activity | None = None


#: A step ending this close outside the floor (rounding of a plan that ends on its edge) is kept.
FLOOR_TOLERANCE_M = 1e-9


def kept_on_floor(floor: Rectangle | None, pose: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Control ``u`` with its translation shortened so that the head stays on ``floor``.

    Parameters
    ----------
    floor : Rectangle or None
        None: ``u`` unchanged.
    pose : ndarray, shape (3,)
        ``(y, z, heading)`` in F_0, on the floor.
    u : ndarray, shape (3,)
        ``(T_y, T_z, φ)`` in the head frame of ``pose``.

    Returns
    -------
    ndarray, shape (3,)
        ``(t·T_y, t·T_z, φ)`` with the largest ``t ≤ 1`` that keeps the head on the floor
        (the world displacement is linear in ``T``, see `pose_after_control`).
    """
    if floor is None:
        return u
    end = pose_after_control(pose, u)[:2]
    if floor.contains(end, tol=FLOOR_TOLERANCE_M):  # a planned step ending on the edge
        return u
    t = floor.reach(pose[:2], end)
    if t >= 1.0:
        return u
    return np.array([t * u[0], t * u[1], u[2]])


def _progress_noop(k: int, n: int) -> None:
    pass


def run_loop(
    scene: Any,
    strategy: Any,
    belief: Any,
    steps: int,
    dt: float = 1.0,
    listen_s: float = 0.5,
    seed: int = 0,
    *,
    progress: Callable[[int, int], None] | None = None,
    memo: Memo | None = None,
    identity: RunIdentity | None = None,
) -> RunRecord:
    """Run the closed loop and return its record.

    Parameters
    ----------
    scene : AudioScene, ModelScene, or any object with their ``start`` and attributes
        What the head hears and where it stands (`binsim_loop.simulation.scenes`).
    strategy : object with ``controls(belief, pose, rng)``
        `binsim_loop.simulation.strategies`: `NStep`, `Static`, `Random`, `RotateToward`, or
        one's own.
    belief : object with ``predict``, ``update``, ``gaussian``, ``mixture``
        The prior, in the head frame at the start (`binsim_loop.estimation.beliefs`); a
        ``listens_first`` belief (`ListenPrior`) listens before the first step.
    steps : int
        K control steps.
    dt : float, s
        One step.
    listen_s : float, s
        The still listening at the end of each step (audio mode); ``<= dt``.
    seed : int
        Of every random draw of the run.
    progress : callable, optional
        ``progress(k, steps)`` after each step.
    memo : Memo, optional
        What runs share (the strategy's first plan); the numbers are the same without it.
    identity : RunIdentity, optional
        What the run was computed from, kept in its record.

    Returns
    -------
    RunRecord
        K + 1 rows: the state at each step and the decision taken there.
    """
    result = simulate(
        scene, strategy, belief, steps, dt, listen_s, seed,
        progress=progress, memo=memo, identity=identity,
    )  # fmt: skip
    return result.record


def simulate(
    scene: Any,
    strategy: Any,
    belief: Any,
    steps: int,
    dt: float = 1.0,
    listen_s: float = 0.5,
    seed: int = 0,
    *,
    progress: Callable[[int, int], None] | None = None,
    memo: Memo | None = None,
    identity: RunIdentity | None = None,
) -> RunResult:
    """`run_loop`, with what the head heard (the ears and the track, in audio mode).

    Parameters and randomness as `run_loop`.

    Returns
    -------
    RunResult
    """
    t_start = time.perf_counter()
    progress = progress or _progress_noop
    hearing = scene.start(seed, steps * dt + listen_s)
    decide = start(strategy, memo)
    rng = run_generators(seed).strategy
    pose = np.asarray(scene.initial_pose, dtype=float)
    window = {"likelihood": None, "heard_share": np.nan, "updated": False, "playing": np.nan}
    t = 0.0
    if getattr(belief, "listens_first", False):
        if not hasattr(hearing, "listen_first"):
            raise ValueError(
                f"a {type(belief).__name__} listens first: it needs a scene that listens"
            )
        listening, playing = hearing.listen_first(listen_s)
        if listening.updates:
            belief = belief.update(listening)
        window = _window(listening, playing, window)
        t = listen_s
    step_clock = getattr(hearing, "step_clock", False)
    log = StepLog(hearing.source_world)
    sources = _sources_log(belief, hearing)
    progress(0, steps)
    for k in range(steps + 1):
        handoff = belief.gaussian()
        mean, cov, mixture = handoff.mean, handoff.cov, belief.mixture
        if sources is not None:
            sources.add(pose, belief)
        window["belief_entropy"] = getattr(belief, "entropy", None)
        window["truth_level"] = _truth_level(belief, hearing, pose)
        if k == steps:
            log.add(t, pose, mean, cov, mixture=mixture, **window)
            break
        decision, ms = timed(decide, belief, pose, rng)
        planned = decision.controls[0]
        u = kept_on_floor(scene.floor, pose, planned)
        log.add(
            t, pose, mean, cov, u, decision.expected_entropy, ms,
            cut=u is not planned, mixture=mixture, **window,
        )  # fmt: skip
        new_pose = pose_after_control(pose, u)
        belief = belief.predict(u)
        measurement, playing = hearing.listen(t, dt, listen_s, pose, new_pose)
        if measurement.updates:
            belief = belief.update(measurement)
        window = _window(measurement, playing, window)
        pose = new_pose
        t = (k + 1) * dt if step_clock else t + dt
        progress(k + 1, steps)
    record = log.build(
        time.perf_counter() - t_start,
        hearing.facts(),
        identity=identity,
        likelihood_grid=getattr(getattr(scene, "listener", None), "grid", None),
        goal_world=scene.goal_world,
        goal_tolerance_m=scene.goal_tolerance_m,
        sources=None if sources is None else sources.build(),
        belief=getattr(belief, "kind", "gmukf"),
    )
    if not hasattr(hearing, "ears"):
        return RunResult(record)
    return RunResult(record, hearing.ears, hearing.fs, hearing.track, hearing.activity)


def _truth_level(belief, hearing, pose: np.ndarray) -> float:
    """The mass of the belief's smallest credible region holding the true source.

    NaN for a belief without ``credible_level`` (a bank of sources).
    """
    level = getattr(belief, "credible_level", None)
    if level is None:
        return float("nan")
    return level(world_to_head(np.asarray(hearing.source_world, dtype=float), pose))


def _sources_log(belief, hearing) -> SourcesLog | None:
    """A log of every believed source, for a belief of several (one with ``tracks``)."""
    if getattr(belief, "tracks", None) is None:
        return None
    positions = getattr(hearing, "sources_world", np.asarray(hearing.source_world)[None, :])
    names = getattr(hearing, "source_names", ("",) * len(positions))
    count = getattr(getattr(belief, "settings", None), "count", None)
    return SourcesLog(names, positions, count)


def _window(measurement, playing: float, before: dict) -> dict:
    """The log's columns of the window that led to the next belief."""
    likelihood = getattr(measurement, "likelihood", None)
    if not hasattr(measurement, "heard"):  # a model measurement: no frames
        return {"likelihood": None, "heard_share": np.nan, "updated": True, "playing": playing}
    return {
        "likelihood": likelihood if measurement.updates else before["likelihood"],
        "heard_share": measurement.heard_share,
        "updated": measurement.updates,
        "playing": playing,
    }
