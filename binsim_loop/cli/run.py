"""``binsim-loop run SCENARIO --out DIR``: the closed loop, its audio, log and pictures."""

from __future__ import annotations

import argparse
import time

import numpy as np

from binsim_loop.audio.wav import PEAK_LEVEL, write_binaural_wav
from binsim_loop.cli.options import add_scenario_arguments
from binsim_loop.errors import ScenarioError, UserError
from binsim_loop.notices import note
from binsim_loop.outputs import (
    pose_track_json,
    render_truth,
    results_folder,
    write_csv_atomic,
    write_json_atomic,
)
from binsim_loop.plotting.base import title_text
from binsim_loop.progress import ProgressBar
from binsim_loop.scenario import load_scenario
from binsim_loop.scenario.loading import reblame
from binsim_loop.simulation.scene import check_run, run_scenario, scenario_shoebox

__all__ = ["add_parser", "run", "run_wav_gain"]


def run_wav_gain(scenario, noise_rms: float, ears: np.ndarray) -> float:
    """The WAV's scale of a closed-loop run, which never clips.

    The render's rule at the start's distance, lowered to put the peak at `PEAK_LEVEL` where
    the head came nearer the source than its start.

    Parameters
    ----------
    scenario : Scenario
    noise_rms : float
        The run's sensor noise.
    ears : ndarray, shape (2, n)
        The whole run's ear signals (a run holds them in memory for its WAV and video).

    Returns
    -------
    float
    """
    from binsim_loop.simulation.scene import initial_pose, load_scenario_hrirs
    from binsim_loop.simulation.streaming import wav_gain

    head = initial_pose(scenario)[:2]
    starts = [float(np.hypot(*(np.array(s.position) - head))) for s in scenario.all_sources]
    if scenario.sources is None:
        gain = wav_gain(scenario, load_scenario_hrirs(scenario), starts[0], noise_rms)
    else:  # [[sources]]: the sum of their bounds
        signals = [None] * len(starts)
        gain = wav_gain(scenario, load_scenario_hrirs(scenario), starts, noise_rms, signals)
    peak = float(np.max(np.abs(ears))) if ears.size else 0.0
    return min(gain, PEAK_LEVEL / peak) if peak > 0 else gain


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``run``."""
    parser = subparsers.add_parser(
        "run",
        help="run a scenario's closed loop (plan, move, listen, update)",
        description="Run the closed loop of SCENARIO and write DIR/binaural.wav and "
        "render.json (audio mode), steps.csv, summary.json, trajectory.png and entropy.png "
        "(and run.mp4 with --video).",
    )
    add_scenario_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    parser.add_argument(
        "--video",
        action="store_true",
        help="also write DIR/run.mp4 (audio mode): the run seen from above with its belief, "
        "entropy and pseudo-likelihood, binaural.wav as its soundtrack (needs the [video] extra)",
    )
    parser.set_defaults(func=run)
    return parser


def _paragraph(summary: dict, scenario, steps: int, out) -> str:
    p = scenario.planner
    strategy = f"{p.strategy} (N = {p.horizon})" if p.strategy == "nstep" else p.strategy
    side = (
        "on the correct side" if summary["front_back_correct"] else "on the WRONG side (front/back)"
    )
    whole = ""
    first, last = summary["initial_mixture_entropy_nats"], summary["final_mixture_entropy_nats"]
    if "final_belief_entropy_nats" in summary:  # a grid or particles: their own entropy
        own = summary["initial_belief_entropy_nats"], summary["final_belief_entropy_nats"]
        whole = f" (the {summary['belief']} belief's own: {own[0]:.2f} to {own[1]:.2f})"
    elif abs(first - summary["initial_entropy_nats"]) > 1e-6:  # it started as a mixture
        whole = f" (the whole mixture's, moment-matched: {first:.2f} to {last:.2f})"
    return (
        f"{scenario.name}: {steps} steps of {scenario.run.dt:g} s in {scenario.run.measurement} "
        f"mode with the {strategy} strategy. The belief's entropy went from "
        f"{summary['initial_entropy_nats']:.2f} to {summary['final_entropy_nats']:.2f} nats{whole}; the "
        f"final estimate is {summary['final_error_m'] * 100:.1f} cm from the source, {side}. "
        f"{_heard(summary)}"
        f"Planning took {summary['planner_ms_median'] or 0:.0f} ms per step (median); the run "
        f"{summary['wall_s']:.1f} s. Outputs in {out.path}."
    )


def _heard(summary: dict) -> str:
    """How many windows updated the belief, when some heard too little."""
    if not summary["updates_skipped"]:
        return ""
    windows = summary["updates"] + summary["updates_skipped"]
    return (
        f"The source was heard in {summary['updates']} of {windows} listening windows (the "
        "others left the belief only predicted). "
    )


def _video_title(scenario) -> str:
    """The video's headline: the scenario, the strategy and the rhythm of a step."""
    p, r = scenario.planner, scenario.run
    strategy = f"{p.strategy} (N = {p.horizon})" if p.strategy == "nstep" else p.strategy
    move = max(r.dt - r.listen_s, 0.0)
    return (
        f"{title_text(scenario.name)}: {strategy} strategy, {r.steps} steps of {r.dt:g} s "
        f"(move {move:g} s, then listen {r.listen_s:g} s)"
    )


def run(args: argparse.Namespace) -> int:
    """Run the loop and write its outputs."""
    from binsim_loop.plotting.run import plot_entropy, plot_trajectory, save_figure
    from binsim_loop.plotting.video import require_video, room_walls, write_video

    if args.video:
        require_video()
    scenario = load_scenario(args.scenario, args.set)
    audio = scenario.run.measurement == "audio"
    if args.video and not audio:
        raise UserError(
            '--video: model mode has no sound to put in a video; use run.measurement = "audio"'
        )
    try:
        check_run(scenario)  # before the --out folder is made
    except ScenarioError as error:
        raise reblame(error, scenario.path, args.set) from None
    # the outputs are written aside and replace the folder's earlier ones as a set at the end
    with results_folder(args.out, "run") as out:
        bar = ProgressBar(f"{scenario.name}", enabled=not args.quiet)
        t0 = time.perf_counter()
        result = run_scenario(scenario, progress=bar)
        record = result.record.replace(wall_s=time.perf_counter() - t0)
        summary = {**record.summary(), "seed": scenario.seed, "scenario": scenario.to_dict()}
        summary["identity"] = record.identity.to_json()
        summary.update(record.extra)
        if audio:
            gain = run_wav_gain(scenario, record.extra.get("noise_rms", 0.0), result.ears)
            stats = write_binaural_wav(out / "binaural.wav", result.ears, result.fs, gain)
            if stats.clipped:
                note(f"binaural.wav: {stats.clipped} samples clipped at full scale")
            summary["wav_gain"] = gain
            summary["poses"] = pose_track_json(result.track)
            truth = render_truth(
                scenario,
                result.fs,
                gain,
                result.ears.shape[1],
                record.extra.get("noise_rms", 0.0),
                result.track,
                result.activity,
            )
            write_json_atomic(out / "render.json", truth)
        write_csv_atomic(out / "steps.csv", record.step_columns, record.csv_rows())
        ax = plot_trajectory(record)
        ax.set_title(f"{title_text(scenario.name)}: the run seen from above")
        save_figure(ax, out / "trajectory.png")
        lead = (
            scenario.planner.horizon * scenario.run.dt
            if scenario.planner.strategy == "nstep"
            else None
        )
        ax = plot_entropy(
            record, label="filtered belief (the planner's Gaussian)", expected_lead_s=lead
        )
        ax.legend(loc="best", fontsize=8)
        ax.set_title(f"{title_text(scenario.name)}: entropy of the belief")
        save_figure(ax, out / "entropy.png")
        if args.video:
            video = write_video(
                out / "run.mp4",
                result.track,
                result.ears,
                result.fs,
                gain,
                record.source_world if record.sources is None else record.sources.positions,
                record,
                walls=room_walls(scenario_shoebox(scenario)),
                title=_video_title(scenario),
                activity=result.activity,
                progress=ProgressBar("run.mp4", enabled=not args.quiet),
            )
        write_json_atomic(out / "summary.json", summary)
    if summary["heard_nothing"]:
        note(
            "nothing was heard: no listening window held the source, so the belief is the "
            "prior, only predicted through the head's motion (see steps.csv: heard_share)"
        )
    if not args.quiet:
        print(_paragraph(summary, scenario, scenario.run.steps, out))
        if args.video:
            print(
                f"run.mp4: {video.duration_s:.1f} s, {video.frames} frames at {video.fps} "
                f"frames/s, made in {video.wall_s:.1f} s."
            )
    return 0
