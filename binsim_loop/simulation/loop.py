"""The closed loop: plan, move, listen, update — in audio mode or model mode.

Each control step k (``run.dt`` seconds, from the head frame F_k):

1. the planner (or another **strategy**) chooses ``u_k`` from the Gaussian hand-off of the
   belief; ``nstep`` applies the first of its N controls (receding horizon) or, with
   ``planner.receding = false``, plans once and applies the N controls open loop;
2. the head moves to its new pose over the first ``dt - listen_s`` seconds (position and
   heading interpolated linearly) and holds still for the last ``listen_s``;
3. **audio mode**: the renderer renders that motion; the cue extractor turns the last
   ``listen_s`` of what was heard into an azimuth pseudo-likelihood and its Gaussian mixture;
   the GMsrUKF predicts the belief through ``u_k`` (eq. (3), with Q) and updates it.
   **Model mode**: a measurement ``z = h̄(θ) + v`` of eq. (2) at the new pose, filtered by one
   square-root UKF (the paper's Fig. 3).

Everything random comes from child generators of ``np.random.SeedSequence(scenario.seed)``, so
the same scenario and seed give the same numbers. Models are injected: the loop gets the ITD
model and the listener (ear signals → azimuth mixture) from `binsim_loop.simulation.scene`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from binsim_loop.audio.activity import Activity
from binsim_loop.audio.render import PoseTrack
from binsim_loop.audio.signals import WhiteNoise, noise_key, noise_rms_for_snr
from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.cues.presence import NOISELESS_FLOOR_DB, Listening
from binsim_loop.estimation import gmukf, ukf
from binsim_loop.estimation.gmukf import Mixture, MixtureSettings
from binsim_loop.geometry import (
    Rectangle,
    azimuth,
    pose_after_control,
    world_to_head,
)
from binsim_loop.planning.goal import Goal
from binsim_loop.planning.keepout import KeepOut
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.planner import (
    ControlLimits,
    OptimiserSettings,
    plan_controls,
    plan_controls_mixture,
    random_admissible_controls,
)
from binsim_loop.planning.walls import FloorInFrame
from binsim_loop.simulation.memo import Memo
from binsim_loop.simulation.records import RunRecord, StepLog

__all__ = [
    "LoopSettings",
    "RunResult",
    "choose_controls",
    "kept_on_floor",
    "run_audio_loop",
    "run_model_loop",
]

STRATEGIES = ("nstep", "static", "random", "rotate_toward")


@dataclass(frozen=True)
class LoopSettings:
    """What the loop needs besides the models, in SI units (built by `binsim_loop.simulation.scene`).

    Attributes
    ----------
    steps : int
    dt : float, s
    listen_s : float, s
    strategy : str
        One of `STRATEGIES`.
    horizon : int
    receding : bool
        Re-plan every step (receding horizon) or plan once and apply open loop.
    r_max : float, m
    phi_max : float, rad
    itd_noise_s : float, s
        sqrt(R) of eq. (2).
    params : ukf.UnscentedParams
    q_std_m : float, m
    handoff : str
        ``"max_weight"`` or ``"moment_matched"``.
    mixture : MixtureSettings
    source_world : ndarray, shape (2,), m
    initial_pose : ndarray, shape (3,)
        ``(y, z, heading rad)``.
    floor : Rectangle, optional
        Where the head's centre may go (in a room: the floor plan short of the walls). A
        step that would leave it is shortened to end on its edge, the rotation kept; the
        filter is told the motion that happened. None: the plane is unbounded.
    reward : str
        The planner's reward: ``"paper"`` (J_N of eqs. (8)-(9)) or ``"filter"`` (the entropy
        the UKF will have), `binsim_loop.planning.rewards`.
    belief : str
        What ``nstep`` plans on: ``"handoff"`` (the hand-off Gaussian) or ``"mixture"`` (the
        whole GMsrUKF mixture, its components' rewards weight-averaged; model mode has one
        Gaussian, so both are the same there).
    optimiser : OptimiserSettings
        How the planner searches (``planner.random_starts`` is its ``n_starts``).
    goal_world : ndarray, shape (2,), m, optional
        A position to reach on the way (``planner.goal``), world frame.
    goal_weight : float, nats/m
        λ of the goal's term in the planner's cost (`binsim_loop.planning.goal`).
    goal_tolerance_m : float, m
        Within this distance the goal counts as reached.
    plan_walls : bool
        Whether the planner knows the floor (``planner.walls``); the loop's cut stays either
        way, as a last guard.
    min_source_distance : float, m
        How far the planned head keeps from the belief's mean (``planner.min_source_distance_m``;
        0: no limit). It is what the head believes, so the loop does not cut on the truth.

    In a room the planner knows the walls (``floor``): each step of a plan keeps the head on
    the floor (`binsim_loop.planning.walls`), so a plan is not spoilt by the loop's cut.
    """

    steps: int
    dt: float
    listen_s: float
    strategy: str
    horizon: int
    receding: bool
    r_max: float
    phi_max: float
    itd_noise_s: float
    params: ukf.UnscentedParams
    q_std_m: float
    handoff: str
    mixture: MixtureSettings
    source_world: np.ndarray
    initial_pose: np.ndarray
    floor: Rectangle | None = None
    reward: str = "paper"
    belief: str = "mixture"
    optimiser: OptimiserSettings = OptimiserSettings()
    goal_world: np.ndarray | None = None
    goal_weight: float = 0.0
    goal_tolerance_m: float = 0.1
    plan_walls: bool = True
    min_source_distance: float = 0.0

    def limits(
        self, pose: np.ndarray | None = None, mean: np.ndarray | None = None
    ) -> ControlLimits:
        """The planner's admissible set (eq. (14)) at ``pose``, the walls included.

        With ``mean`` (the belief's, head frame) and ``min_source_distance > 0``, the head
        also keeps that far from it (`binsim_loop.planning.keepout`).
        """
        floor = None
        if self.floor is not None and self.plan_walls and pose is not None:
            floor = FloorInFrame.of(self.floor, pose)
        keep_out = None
        if mean is not None and self.min_source_distance > 0:
            keep_out = KeepOut(np.array(mean, dtype=float), self.min_source_distance)
        return ControlLimits(self.r_max, self.phi_max, floor, keep_out)

    def goal(self, pose: np.ndarray | None) -> Goal | None:
        """The goal seen from the head at ``pose`` (None without one, or with λ = 0)."""
        if self.goal_world is None or self.goal_weight == 0 or pose is None:
            return None
        return Goal(world_to_head(self.goal_world, pose), self.goal_weight)

    def measurement(self, itd_model: ItdModel) -> MeasurementModel:
        """The planner's h and R of eq. (2): ``itd_model`` with ``R = itd_noise_s²``."""
        return MeasurementModel.from_noise_std(itd_model, self.itd_noise_s)

    @property
    def sqrt_q(self) -> np.ndarray | None:
        """Square root of Q (isotropic), m."""
        return None if self.q_std_m == 0 else self.q_std_m * np.eye(2)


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
        When the source played (audio mode; None: always).
    """

    record: RunRecord
    ears: np.ndarray | None = None
    fs: float | None = None
    track: PoseTrack | None = None
    activity: Activity | None = None


def choose_controls(
    settings: LoopSettings,
    itd_model: ItdModel,
    mean: np.ndarray,
    cov: np.ndarray,
    rng: np.random.Generator,
    previous: np.ndarray | None = None,
    mixture: Mixture | None = None,
    pose: np.ndarray | None = None,
) -> tuple[np.ndarray, float, float]:
    """The strategy's controls from the hand-off Gaussian ``N(mean, cov)`` (head frame).

    Parameters
    ----------
    settings : LoopSettings
    itd_model : ItdModel
    mean : ndarray, shape (2,), m
    cov : ndarray, shape (2, 2), m²
    rng : numpy.random.Generator
        For ``random``, and the seed of the planner's random starts.
    previous : ndarray, shape (N, 3), optional
        The previous plan, shifted by one step, as a warm start of ``nstep``.
    mixture : Mixture, optional
        The whole belief; ``nstep`` plans on it when ``settings.belief == "mixture"``.
    pose : ndarray, shape (3,), optional
        The head's pose in F_0 ``(y, z, heading)``: where the walls and the goal are seen from.

    Returns
    -------
    controls : ndarray, shape (n, 3)
        ``(T_y, T_z, φ)`` rows (m, m, rad): N rows for ``nstep``, one otherwise.
    expected_entropy : float, nats
        The reward of ``nstep``'s plan; NaN for the other strategies.
    ms : float
        Time taken to decide.
    """
    t0 = time.perf_counter()
    if settings.strategy == "nstep":
        common = dict(
            measurement=settings.measurement(itd_model),
            limits=settings.limits(pose, mean),
            params=settings.params,
            reward=settings.reward,
            settings=settings.optimiser,
            seed=int(rng.integers(2**31)),
            initial_controls=previous,
            goal=settings.goal(pose),
        )
        if settings.belief == "mixture" and mixture is not None and len(mixture) > 1:
            plan = plan_controls_mixture(mixture, settings.horizon, **common)
        else:
            plan = plan_controls(mean, cov, settings.horizon, **common)
        return plan.controls, float(plan.expected_entropy), (time.perf_counter() - t0) * 1e3
    if settings.strategy == "static":
        u = np.zeros((1, 3))
    elif settings.strategy == "random":
        u = random_admissible_controls(rng, (1,), settings.r_max, settings.phi_max)
    elif settings.strategy == "rotate_toward":
        theta = azimuth(mean[0], mean[1])
        u = np.array([[0.0, 0.0, float(np.clip(theta, -settings.phi_max, settings.phi_max))]])
    else:
        raise ValueError(f"unknown strategy {settings.strategy!r}")
    return u, float("nan"), (time.perf_counter() - t0) * 1e3


def _plan_key(settings: LoopSettings, itd_model: ItdModel, mean, cov, warm, mixture, seed, pose):
    """Everything a plan of ``nstep`` reads: the memo key of `_Decider`'s first plan.

    The belief (mean, covariance, mixture), the warm start, every planner setting, the model
    (its function by qualified name and its parameters), the seed of the random starts, and
    where the walls and the goal are from the head's pose.
    """
    fn = itd_model.function
    model = (fn.__module__, fn.__qualname__, tuple(sorted(itd_model.parameters.items())))
    belief = None
    if mixture is not None:
        belief = tuple(
            np.asarray(a, float).tobytes()
            for a in (mixture.weights, mixture.means, mixture.sqrt_covs)
        )
    planner = (settings.strategy, settings.horizon, settings.r_max, settings.phi_max,
               settings.itd_noise_s, settings.params, settings.reward, settings.belief,
               settings.optimiser, settings.goal_weight,
               settings.min_source_distance)  # fmt: skip
    where = tuple(
        None if a is None else np.asarray(a, float).tobytes()
        for a in (
            pose if (settings.floor is not None or settings.goal_world is not None) else None,
            np.array(settings.plan_walls),
            settings.goal_world,
            None if settings.floor is None else settings.floor.corner,
            None if settings.floor is None else settings.floor.axes,
            None if settings.floor is None else settings.floor.extent,
        )
    )
    return (
        "first_plan",
        np.asarray(mean, float).tobytes(),
        np.asarray(cov, float).tobytes(),
        None if warm is None else np.asarray(warm, float).tobytes(),
        belief,
        planner,
        model,
        seed,
        where,
    )


class _Decider:
    """Receding horizon or open loop: hands out one control per step.

    The planner's random starts at step k are seeded by k alone, so runs that differ only in
    their measurements plan the same first control (the paper's Fig. 3: no spread at k = 1).
    Receding horizon: each plan starts from the previous one shifted by one step, with a zero
    last control (the model-predictive-control warm start).

    ``memo`` (a `binsim_loop.simulation.memo.Memo`, owned by the caller) may keep the first
    plan for the next run, under a key holding every input of the plan (`_plan_key`); the
    controls and their expected entropy are kept, never a timing: a run's decisions are the
    same with or without it, and its ``planner_ms`` is the time it took to decide.
    """

    def __init__(
        self,
        settings: LoopSettings,
        itd_model: ItdModel,
        rng: np.random.Generator,
        memo: Memo | None = None,
    ):
        self.settings, self.itd_model, self.rng, self.memo = settings, itd_model, rng, memo
        self.queue: np.ndarray | None = None
        self.expected = float("nan")
        self.k = 0

    def __call__(
        self,
        mean: np.ndarray,
        cov: np.ndarray,
        mixture: Mixture | None = None,
        pose: np.ndarray | None = None,
    ) -> tuple[np.ndarray, float, float]:
        """The control of this step, its plan's expected entropy and the planning time (ms)."""
        s = self.settings
        self.k += 1
        if s.strategy == "nstep" and not s.receding and self.queue is not None and len(self.queue):
            u, self.queue = self.queue[0], self.queue[1:]
            return u, self.expected, 0.0
        warm = None
        if s.strategy == "nstep" and s.receding and self.queue is not None and s.horizon > 1:
            warm = np.vstack([self.queue, np.zeros((1, 3))])
        if s.strategy == "nstep":
            t0 = time.perf_counter()
            if s.belief != "mixture" or mixture is None or len(mixture) < 2:
                mixture = None  # the hand-off Gaussian is planned on

            def plan() -> tuple[np.ndarray, float]:
                controls, expected, _ = choose_controls(
                    s,
                    self.itd_model,
                    mean,
                    cov,
                    np.random.default_rng(self.k),
                    warm,
                    mixture,
                    pose,
                )
                controls.flags.writeable = False  # shared through the memo: never written
                return controls, expected

            if self.memo is not None and self.k == 1:
                seed = int(np.random.default_rng(self.k).integers(2**31))  # choose_controls'
                key = _plan_key(s, self.itd_model, mean, cov, warm, mixture, seed, pose)
                controls, expected = self.memo.get(key, plan)
            else:
                controls, expected = plan()
            controls = controls.copy()
            ms = (time.perf_counter() - t0) * 1e3
        else:
            controls, expected, ms = choose_controls(s, self.itd_model, mean, cov, self.rng)
        self.queue, self.expected = controls[1:], expected
        return controls[0], expected, ms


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


def run_model_loop(
    settings: LoopSettings,
    itd_model: ItdModel,
    prior_mean: np.ndarray,
    prior_cov: np.ndarray,
    seed: int,
    progress: Callable[[int, int], None] = _progress_noop,
    memo: Memo | None = None,
) -> RunResult:
    """Model mode: measurements of eq. (2), one square-root UKF (the paper's Fig. 3).

    Parameters
    ----------
    settings : LoopSettings
    itd_model : ItdModel
        h̄ of eq. (2), for the measurements, the filter and the planner alike.
    prior_mean : ndarray, shape (2,), m
        Initial belief in F_0.
    prior_cov : ndarray, shape (2, 2), m²
    seed : int
    progress : callable, optional
        ``progress(k, steps)`` after each step.
    memo : Memo, optional
        May keep the first plan for the next run (see `_Decider`); the run is the same with or
        without it.

    Returns
    -------
    RunResult
    """
    t_start = time.perf_counter()
    plan_rng, noise_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    r = settings.itd_noise_s**2
    mean = np.asarray(prior_mean, dtype=float)
    sqrt_cov = np.linalg.cholesky(np.asarray(prior_cov, dtype=float))
    pose = np.asarray(settings.initial_pose, dtype=float)
    decide = _Decider(settings, itd_model, plan_rng, memo)
    log = StepLog(settings.source_world)
    progress(0, settings.steps)
    for k in range(settings.steps + 1):
        cov = sqrt_cov @ sqrt_cov.T
        measured = {"updated": k > 0, "playing": 1.0 if k > 0 else float("nan")}
        if k == settings.steps:
            log.add(k * settings.dt, pose, mean, cov, **measured)
            break
        planned, expected, ms = decide(mean, cov, pose=pose)
        u = kept_on_floor(settings.floor, pose, planned)
        log.add(k * settings.dt, pose, mean, cov, u, expected, ms, cut=u is not planned, **measured)
        pose = pose_after_control(pose, u)
        mean, sqrt_cov = ukf.predict(mean, sqrt_cov, u, settings.sqrt_q, settings.params)
        x_true = world_to_head(settings.source_world, pose)
        z = ukf.simulate_measurement(x_true, itd_model, r, noise_rng)
        mean, sqrt_cov, _ = ukf.update(mean, sqrt_cov, z, itd_model.of_position, r, settings.params)
        progress(k + 1, settings.steps)
    return RunResult(log.build(time.perf_counter() - t_start))


def run_audio_loop(
    settings: LoopSettings,
    itd_model: ItdModel,
    render: Callable[[PoseTrack, int, int], np.ndarray],
    fs: float,
    listen: Callable[[np.ndarray, float], Listening],
    prior: Mixture | None,
    range_m: tuple[float, float],
    n_ranges: int,
    snr_db: float | None,
    seed: int,
    progress: Callable[[int, int], None] = _progress_noop,
    reference_render: Callable[[PoseTrack, int, int], np.ndarray] | None = None,
    source_on: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> RunResult:
    """Audio mode: renderer → cues → GMsrUKF → planner, every step.

    A listening window updates the belief only with the frames that heard the source
    (`binsim_loop.cues.presence`); a window with too few of them leaves the belief predicted.

    Parameters
    ----------
    settings : LoopSettings
    itd_model : ItdModel
        The planner's h̄ of eq. (2).
    render : callable
        ``render(track, start, stop)``: the clean ear signals, shape (2, stop - start), of
        samples ``[start, stop)`` for the head's poses so far (free field or a room; exact in
        chunks, see `binsim_loop.audio.render`).
    fs : float, Hz
    listen : callable
        ``listen(ears, n_window, noise_rms)``: the ear signals of one step, shape (2, m), whose
        last ``n_window`` samples are the listening window (the rest, the head moving, is its
        history), and the sensor noise's RMS per ear the listener tests them against →
        `Listening`.
    prior : Mixture or None
        The initial belief in F_0; None: listen first (``prior.kind = "listen"``) and build
        the mixture from the first window that hears the source (`gmukf.initial_mixture`);
        until then the belief is uniform in azimuth (`gmukf.unheard_mixture`).
    range_m : (float, float), m
    n_ranges : int
    snr_db : float or None
        Sensor noise relative to the clean ears' power of the first step, the source playing.
    seed : int
    progress : callable, optional
    reference_render : callable, optional
        As ``render``, with the source playing throughout: the ears the SNR refers to (default
        ``render``, for a source that always plays).
    source_on : callable, optional
        ``source_on(times_s, pose) -> bool``: whether the source's direct sound reaches a head
        still at ``pose`` at those times (the truth the record keeps); default always.

    Returns
    -------
    RunResult
        With the ear signals of the whole run (before any output scaling).
    """
    t_start = time.perf_counter()
    plan_rng, noise_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    dt, listen_s = settings.dt, settings.listen_s
    pose = np.asarray(settings.initial_pose, dtype=float)
    times, poses = [0.0], [pose]
    chunks: list[np.ndarray] = []
    levels: dict[str, float] = {}
    noise = WhiteNoise(noise_key(noise_rng), channels=2)  # random access, as in a render

    def hear(t0: float, t1: float) -> np.ndarray:
        track = PoseTrack(np.array(times), np.array(poses))
        start, stop = int(round(t0 * fs)), int(round(t1 * fs))
        clean = render(track, start, stop)
        if not levels:  # the first step fixes the noise from the source playing
            reference = clean if reference_render is None else reference_render(track, start, stop)
            levels["noise"] = 0.0 if snr_db is None else noise_rms_for_snr(reference, snr_db)
            quiet = noise_rms_for_snr(reference, NOISELESS_FLOOR_DB)
            levels["floor"] = quiet if snr_db is None else levels["noise"]
        heard = clean if snr_db is None else clean + levels["noise"] * noise.samples(start, stop)
        chunks.append(heard)
        return heard

    def truth(window_start: float, listening: Listening, at: np.ndarray) -> float:
        if source_on is None:
            return 1.0
        return float(np.mean(source_on(window_start + listening.frame_times_s, at)))

    t = 0.0
    heard_once = True
    window = {"likelihood": None, "heard_share": np.nan, "updated": False, "playing": np.nan}
    if prior is None:
        first = hear(0.0, listen_s)
        listening = listen(first, first.shape[1], levels["floor"])
        heard_once = listening.updates
        if heard_once:
            mixture = gmukf.initial_mixture(listening.modes, range_m, n_ranges, settings.mixture)
        else:
            mixture = gmukf.unheard_mixture(range_m, settings.mixture)
        window = {
            "likelihood": listening.likelihood,
            "heard_share": listening.heard_share,
            "updated": listening.updates,
            "playing": truth(0.0, listening, pose),
        }
        t = listen_s
        times.append(t)
        poses.append(pose)
    else:
        mixture = prior
    decide = _Decider(settings, itd_model, plan_rng)
    log = StepLog(settings.source_world)
    progress(0, settings.steps)
    for k in range(settings.steps + 1):
        mean, cov = gmukf.handoff(mixture, settings.handoff)
        if k == settings.steps:
            log.add(t, pose, mean, cov, mixture=mixture, **window)
            break
        planned, expected, ms = decide(mean, cov, mixture, pose)
        u = kept_on_floor(settings.floor, pose, planned)
        log.add(
            t, pose, mean, cov, u, expected, ms, cut=u is not planned, mixture=mixture, **window
        )
        new_pose = pose_after_control(pose, u)
        move_end = t + max(dt - listen_s, 0.0)
        if move_end > t:
            times.append(move_end)
            poses.append(new_pose)
        times.append(t + dt)
        poses.append(new_pose)
        heard = hear(t, t + dt)
        n_window = int(round(listen_s * fs))
        mixture = gmukf.predict(mixture, u, settings.sqrt_q, settings.params)
        listening = listen(heard, n_window, levels["floor"])
        if listening.updates and not heard_once:  # the first window that hears: a listen prior
            mixture = gmukf.initial_mixture(listening.modes, range_m, n_ranges, settings.mixture)
            heard_once = True
        elif listening.updates:
            mixture = gmukf.update(mixture, listening.modes, settings.mixture)
        window = {
            "likelihood": listening.likelihood if listening.updates else window["likelihood"],
            "heard_share": listening.heard_share,
            "updated": listening.updates,
            "playing": truth(t + dt - n_window / fs, listening, new_pose),
        }
        pose, t = new_pose, t + dt
        progress(k + 1, settings.steps)
    record = log.build(time.perf_counter() - t_start, {"noise_rms": levels.get("noise", 0.0)})
    track = PoseTrack(np.array(times), np.array(poses))
    return RunResult(record, ears=np.concatenate(chunks, axis=1), fs=fs, track=track)
