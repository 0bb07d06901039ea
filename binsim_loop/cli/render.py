"""``binsim-loop render SCENARIO --out DIR``: the scripted head motion, heard."""

from __future__ import annotations

import argparse

from binsim_loop.audio.wav import write_binaural_stream
from binsim_loop.cli.options import add_scenario_arguments
from binsim_loop.errors import ScenarioError
from binsim_loop.notices import note
from binsim_loop.outputs import render_truth, results_folder, write_json_atomic
from binsim_loop.progress import ProgressBar
from binsim_loop.scenario import load_scenario
from binsim_loop.scenario.loading import reblame
from binsim_loop.simulation.scene import check_render, scenario_shoebox
from binsim_loop.simulation.streaming import render_stream

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``render``."""
    parser = subparsers.add_parser(
        "render",
        help="render a scenario's scripted head motion to DIR/binaural.wav",
        description="Render the source of SCENARIO as heard by the head moving along "
        "[head].waypoints; write DIR/binaural.wav (left first, 24-bit, block by block at a gain "
        "fixed up front, see render.json) and DIR/render.json "
        "(and DIR/run.mp4 with --video).",
    )
    add_scenario_arguments(parser)
    parser.add_argument(
        "--video",
        action="store_true",
        help="also write DIR/run.mp4: the head's motion seen from above, the source's azimuth "
        "and the ear levels, binaural.wav as its soundtrack (needs the [video] extra)",
    )
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Render and write the WAV and its description."""
    if args.video:
        from binsim_loop.plotting.base import title_text
        from binsim_loop.plotting.video import require_video, room_walls, write_video

        require_video()
    scenario = load_scenario(args.scenario, args.set)
    try:
        check_render(scenario)  # before the --out folder is made
    except ScenarioError as error:
        raise reblame(error, scenario.path, args.set) from None
    with results_folder(args.out, "render") as out:
        stream = render_stream(scenario)
        wav = out / "binaural.wav"
        stats = write_binaural_stream(wav, stream.blocks(), stream.fs, stream.gain)
        gain = stats.gain
        if stats.clipped:
            note(
                f"{out.path / 'binaural.wav'}: {stats.clipped} samples clipped at full scale (peak {stats.peak:.2f})"
            )
        truth = render_truth(
            scenario,
            stream.fs,
            gain,
            stats.n_frames,
            stream.noise_rms,
            stream.track,
            stream.activity,
        )
        write_json_atomic(out / "render.json", truth)
        if args.video:
            import soundfile

            ears = soundfile.read(str(wav), dtype="float64")[0].T / gain  # the video holds it all
            video = write_video(
                out / "run.mp4",
                stream.track,
                ears,
                stream.fs,
                gain,
                [s.position for s in scenario.sources]
                if scenario.sources
                else scenario.source.position,
                walls=room_walls(scenario_shoebox(scenario)),
                activity=stream.activity,
                title=f"{title_text(scenario.name)}: the scripted head motion, heard",
                progress=ProgressBar("run.mp4"),
            )
    if stream.never:
        note("source.activity = []: the source never plays; binaural.wav holds the sensor noise")
    seconds = stats.n_frames / stream.fs
    print(f"wrote {out.path / 'binaural.wav'} ({seconds:.1f} s, gain {gain:.3g}) and render.json")
    if args.video:
        print(f"wrote {out.path / 'run.mp4'} ({video.frames} frames, made in {video.wall_s:.1f} s)")
    return 0
