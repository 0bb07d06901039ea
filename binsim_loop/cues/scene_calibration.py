"""The cue extractor calibrated for a scene's listening conditions: band, noise, room.

`calibrate_cues` calibrates a `CueModel` (`binsim_loop.cues.calibrate`) for the inputs of
`CueCalibrationInputs`, everything it reads, so that a memo keyed by them returns the same
model to every run that shares them. In a room the likelihoods' sharpness is calibrated on
windows rendered in that very room (`room_listening`), so the pseudo-likelihood is as broad
as the reflections make the errors.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from binsim_loop.audio.hrir import HrirSet
from binsim_loop.audio.render import PoseTrack, Renderer, add_sensor_noise
from binsim_loop.audio.room import Shoebox, on_floor, render_room, room_floor, room_model
from binsim_loop.audio.signals import bandpass_noise, noise_rms_for_snr
from binsim_loop.cues.calibration import MIN_SIGMA_EXACT_DEG, calibrate, calibrate_sharpness
from binsim_loop.cues.presence import NOISELESS_FLOOR_DB
from binsim_loop.geometry import head_to_world

__all__ = [
    "SHARPNESS_SNR_NO_NOISE_DB",
    "CueCalibrationInputs",
    "calibrate_cues",
    "room_listening",
]

#: SNR of the sharpness calibration when the scene has no sensor noise, dB (the noise floor
#: the presence detector then assumes).
SHARPNESS_SNR_NO_NOISE_DB = NOISELESS_FLOOR_DB


@dataclass(frozen=True)
class CueCalibrationInputs:
    """Everything the cue calibration of a scene reads (its memo key).

    Attributes
    ----------
    hrir_sha256 : str
        The SOFA file (its horizontal ring, and its elevation rings in a room).
    fs : int, Hz
    center_hz, bandwidth_hz : float, Hz
        The source band.
    frame_s : float, s
    sound_speed : float, m/s
    snr_db : float or None, dB
        Sensor noise of the sharpness calibration (None: `SHARPNESS_SNR_NO_NOISE_DB`).
    room : binsim_loop.audio.room.Shoebox or None
    source_position : tuple or None, m
        In a room: where the source is (the listening distance and the reflections).
    head_pose : tuple or None
        In a room: the head's start ``(y, z, heading rad)``.
    block : int or None, samples
        In a room: the renderer's block.
    min_sigma_deg : float, deg
        Narrowest mode of the pseudo-likelihood (``cues.min_sigma_deg``, resolved).
    """

    hrir_sha256: str
    fs: int
    center_hz: float
    bandwidth_hz: float
    frame_s: float
    sound_speed: float
    snr_db: float | None
    room: Shoebox | None = None
    source_position: tuple | None = None
    head_pose: tuple | None = None
    block: int | None = None
    min_sigma_deg: float = MIN_SIGMA_EXACT_DEG


def calibrate_cues(inputs: CueCalibrationInputs, hrir_set: HrirSet, rings=None):
    """The cue extractor calibrated on an HRIR set, a source band, sensor noise and a room.

    The calibration belongs to these inputs, not to a run: its Monte Carlo (at ``snr_db``) is
    seeded with 0. In a room the sharpness is calibrated on windows rendered in that very room
    (`room_listening`), so the pseudo-likelihood is as broad as the reflections make the
    errors (the costliest part of a run in a room, hence the memo).

    Parameters
    ----------
    inputs : CueCalibrationInputs
    hrir_set : HrirSet
        The horizontal ring of the file ``inputs.hrir_sha256``, at ``inputs.fs``.
    rings : HrirRings, optional
        Its elevation rings (needed in a room).

    Returns
    -------
    CueModel
    """
    sharpness_snr = SHARPNESS_SNR_NO_NOISE_DB if inputs.snr_db is None else inputs.snr_db
    model = calibrate(
        hrir_set,
        center_hz=inputs.center_hz,
        bandwidth_hz=inputs.bandwidth_hz,
        frame_s=inputs.frame_s,
        sound_speed=inputs.sound_speed,
        sharpness_snr_db=None if inputs.room is not None else sharpness_snr,
        seed=0,
        min_sigma_deg=inputs.min_sigma_deg,
    )
    if inputs.room is None:
        return model
    gcc_k, hrtf_k = calibrate_sharpness(
        model,
        hrir_set,
        sharpness_snr,
        rng=np.random.default_rng(0),
        simulate=room_listening(inputs, hrir_set, rings),
    )
    return dataclasses.replace(model, gcc_sharpness=gcc_k, hrtf_sharpness=hrtf_k)


def room_listening(inputs: CueCalibrationInputs, hrir_set: HrirSet, rings):
    """``simulate(theta, n, snr_db, rng)`` in the inputs' room, for `calibrate_sharpness`.

    A still head at its start hears band-passed noise from azimuth θ at the source's distance
    (brought closer where a wall is nearer), after 0.3 s of reverberation building up.
    """
    room = inputs.room
    pose = np.array(inputs.head_pose, dtype=float)
    distance = float(np.hypot(*(np.array(inputs.source_position) - pose[:2])))
    renderer = Renderer(hrir_set, block=inputs.block, sound_speed=inputs.sound_speed)
    track = PoseTrack.static(pose)
    lead = int(0.3 * hrir_set.fs)

    floor = room_floor(room)

    def simulate(theta, n, snr_db, rng):
        direction = np.array([-np.sin(theta), np.cos(theta)])
        for r in distance * 0.8 ** np.arange(12):  # the farthest spot inside the room
            source = head_to_world(r * direction, pose)
            if on_floor(room, source) and on_floor(room, pose[:2]):
                break
        else:  # a wall nearer still (a head close to it): 90 % of the way there
            far = head_to_world(100.0 * direction, pose)
            source = pose[:2] + 0.9 * floor.reach(pose[:2], far) * (far - pose[:2])
        model = room_model(room, source, hrir_set, renderer.sound_speed, rng, rings)
        signal = bandpass_noise(lead + n, hrir_set.fs, rng, inputs.center_hz, inputs.bandwidth_hz)
        ears = render_room(renderer, signal, model, track, lead, lead + n)
        if snr_db is None:
            return ears
        return add_sensor_noise(ears, noise_rms_for_snr(ears, snr_db), rng)

    return simulate
