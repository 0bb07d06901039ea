"""How far a still head's cues are off, pose by pose: the cue extractor's bias in a scene.

At each pose given (world frame: y, z in m, heading in degrees, positive = turned right) a
still head listens to the scenario's source in the scenario's scene (its room, if it has one,
with a fresh late tail per window) for ``--windows`` windows of ``run.listen_s``, each after
0.3 s of sound so that the reverberation has built up, with the scenario's sensor noise. Each
window goes through the scenario's calibrated cue extractor, as in a run; printed per pose: the
true azimuth, the offset of the pseudo-likelihood's mode nearest the truth (mean and standard
deviation over the windows) and that mode's calibrated spread. An offset larger than the spread
in every window is a bias, not noise; one that changes from pose to pose is what a moving head's
filter cannot average out (the narrow-band wall scene of README, "Walls").

Usage::

    python tools/cue_bias.py scenarios/room_office_wall.toml --pose 0.57,0.2,91 --pose 0.1,0.2,77
    python tools/cue_bias.py scenarios/room_office_wall.toml --set source.center_hz=1000 \\
        --set source.bandwidth_hz=1000 --pose 0.57,0.2,91

Without ``--pose``: the scenario's start pose. About 10 s per scenario in a room (the cue
calibration), then a fraction of a second per window.
"""

from __future__ import annotations

import argparse

import numpy as np

from binsim_loop.audio.render import PoseTrack, add_sensor_noise
from binsim_loop.audio.room import on_floor
from binsim_loop.audio.signals import noise_rms_for_snr
from binsim_loop.cues.presence import NOISELESS_FLOOR_DB
from binsim_loop.geometry import azimuth, world_to_head
from binsim_loop.scenario import Scenario, load_scenario
from binsim_loop.simulation.build import initial_pose, scenario_shoebox, scene_from_scenario

#: Sound before each analysed window, s (the office's reverberation builds up in about 0.3 s).
LEAD_S = 0.3


def cue_bias(scenario: Scenario, poses: np.ndarray, windows: int) -> list[dict]:
    """The nearest mode's offset from the true azimuth, for a still head at each pose.

    Parameters
    ----------
    scenario : Scenario
        Audio mode; its source, scene, band, sensor noise and cue extractor.
    poses : ndarray, shape (n, 3)
        ``(y, z, heading)`` in the world frame, m and rad.
    windows : int
        Listening windows per pose (window ``w`` of every pose draws from the seed
        ``(scenario.seed, w)``).

    Returns
    -------
    list of dict, one per pose
        ``true_azimuth`` (rad), ``offsets`` (rad, shape (windows,): nearest mode minus truth,
        wrapped) and ``spreads`` (rad, shape (windows,): that mode's standard deviation).
    """
    scene = scene_from_scenario(scenario)
    fs = scenario.audio.fs
    lead, n = int(round(LEAD_S * fs)), int(round(scenario.run.listen_s * fs))
    source = np.array(scenario.source.position, dtype=float)
    out = []
    for pose in np.atleast_2d(poses):
        in_head = np.ravel(world_to_head(source[None], pose))
        truth = float(azimuth(in_head[0], in_head[1]))
        offsets, spreads = [], []
        for w in range(windows):
            rng = np.random.default_rng([scenario.seed, w])
            signal = scene.source.played(fs, lead + n, rng)[0]
            ears = scene.renderer(rng)(signal, PoseTrack.static(pose), lead, lead + n)
            snr = NOISELESS_FLOOR_DB if scenario.audio.snr_db is None else scenario.audio.snr_db
            noise_rms = noise_rms_for_snr(ears, snr)
            if scenario.audio.snr_db is not None:
                ears = add_sensor_noise(ears, noise_rms, rng)
            modes = scene.listener(ears, ears.shape[1], noise_rms).modes
            index, offset = modes.nearest(truth)
            offsets.append(offset)
            spreads.append(float(np.sqrt(modes.variances[index])))
        out.append(
            {"true_azimuth": truth, "offsets": np.array(offsets), "spreads": np.array(spreads)}
        )
    return out


def _pose(text: str) -> np.ndarray:
    try:
        y, z, heading = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected y,z,heading_deg, got {text!r}") from None
    return np.array([y, z, np.deg2rad(heading)])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument(
        "--pose", action="append", type=_pose, default=[], metavar="Y,Z,HEADING_DEG"
    )
    parser.add_argument("--windows", type=int, default=4, help="windows per pose (default 4)")
    args = parser.parse_args(argv)
    if args.windows < 1:
        parser.error(f"--windows: at least 1, got {args.windows}")
    scenario = load_scenario(args.scenario, args.set)
    if scenario.run.measurement != "audio":
        parser.error("the bias needs run.measurement = audio")
    poses = np.array(args.pose) if args.pose else initial_pose(scenario)[None]
    room = scenario_shoebox(scenario)
    for pose in poses:
        if room is not None and not on_floor(room, pose[:2]):
            parser.error(f"--pose {pose[0]:g},{pose[1]:g}: not on the room's floor")
    print(" head y, z (m)  heading  true az | nearest mode off (deg) | its spread (deg)")
    for pose, found in zip(poses, cue_bias(scenario, poses, args.windows), strict=True):
        off, spread = np.rad2deg(found["offsets"]), np.rad2deg(found["spreads"])
        print(
            f" {pose[0]:6.2f} {pose[1]:6.2f}  {np.rad2deg(pose[2]):7.1f}  "
            f"{np.rad2deg(found['true_azimuth']):7.1f} | {off.mean():+6.1f} ± {off.std():4.1f}"
            f"          | {spread.mean():5.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
