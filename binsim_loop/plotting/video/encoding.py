"""Encoding a video: the pictures of `RunFrames` and the ear signals, in one MP4 file.

The soundtrack is the ear signals scaled exactly as ``binaural.wav`` (pass the WAV's gain),
left ear on the left channel, in AAC at 320 kbit/s (without intensity stereo or noise
substitution, which would alter the interaural cues and a noise source's waveform); picture and sound both start at t = 0
(the frame shown at ``i / fps`` is the scene at that time, the audio sample ``n`` plays at
``n / fs``). After the end of the sound the last picture is held for ``hold_s`` (in silence)
so that the final belief is seen.

**Encoder.** PyAV (the optional ``[video]`` extra), which ships FFmpeg with libx264 and its
AAC encoder in its wheels, and so encodes in-process from numpy arrays, with exact
presentation times and both streams in one pass (no external ``ffmpeg`` program, no second
muxing pass). H.264 (yuv420p, BT.709) and AAC in MP4 with ``+faststart`` play in browsers
and in every common player.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from binsim_loop.errors import UserError
from binsim_loop.plotting.video.frames import RunFrames, VideoSettings, ear_levels

__all__ = [
    "INSTALL_HINT",
    "VideoInfo",
    "require_video",
    "write_video",
]

#: What to type to get the encoder (the extra from a checkout, or PyAV alone).
INSTALL_HINT = 'pip install -e ".[video]" in binsim-loop\'s folder, or pip install "av>=14"'


def require_video() -> None:
    """Check that the encoder (PyAV) is installed.

    Raises
    ------
    UserError
        One line saying how to install it.
    """
    try:
        import av  # noqa: F401
    except ImportError:
        raise UserError(
            f"--video: needs PyAV (an MP4 encoder), which is not installed: {INSTALL_HINT}"
        ) from None


@dataclass(frozen=True)
class VideoInfo:
    """What `write_video` wrote.

    Attributes
    ----------
    frames : int
    fps : int
    duration_s : float, s
        Of the picture, ``frames / fps`` (the sound plus the hold).
    audio_samples : int
        Of the soundtrack (the ear signals plus the hold's silence).
    wall_s : float, s
        Time taken to draw and encode.
    """

    frames: int
    fps: int
    duration_s: float
    audio_samples: int
    wall_s: float


def _audio_frames(audio: np.ndarray, fs: int, frame_size: int) -> Iterator:
    """The soundtrack as AAC-sized planar float frames, with their presentation times."""
    import av

    for start in range(0, audio.shape[1], frame_size):
        chunk = np.ascontiguousarray(audio[:, start : start + frame_size], dtype=np.float32)
        frame = av.AudioFrame.from_ndarray(chunk, format="fltp", layout="stereo")
        frame.sample_rate = fs
        frame.pts = start
        frame.time_base = Fraction(1, fs)
        yield start + chunk.shape[1], frame


def write_video(
    path: str | Path,
    track,
    ears: np.ndarray,
    fs: float,
    gain: float,
    source_world,
    record=None,
    walls=None,
    title: str = "",
    settings: VideoSettings | None = None,
    progress: Callable[[int, int], None] | None = None,
    activity=None,
) -> VideoInfo:
    """Draw and encode the video of a run or a render, atomically (`outputs.replacing`).

    Parameters
    ----------
    path : str or Path
        The MP4 to write.
    track : PoseTrack
        The head's keyframes.
    ears : ndarray, shape (2, n)
        The ear signals, left first, before scaling.
    fs : float, Hz
        Their sample rate (an integer number of hertz).
    gain : float
        The WAV's scale factor (``binaural.wav = gain × ears``, `WavStats.gain` of the writer):
        the soundtrack holds the same samples as the WAV.
    source_world : array_like, shape (2,), m
    record : RunRecord, optional
        A closed-loop run (its belief is shown); None for a render.
    walls : ndarray, shape (n, 2), optional, m
        A room's corners ``(y, z)`` in the world frame.
    title : str
    settings : VideoSettings, optional
    progress : callable, optional
        ``progress(frames_done, frames)``.
    activity : binsim_loop.audio.activity.Activity, optional
        When the source plays: the source's star is hollow while its sound does not reach the
        head (default: it always plays).

    Returns
    -------
    VideoInfo
    """
    import av

    from binsim_loop.outputs import replacing

    start = time.perf_counter()
    settings = settings or VideoSettings()
    rate = int(round(fs))
    if abs(rate - fs) > 1e-6 or rate <= 0:
        raise ValueError(f"fs {fs}: the soundtrack needs an integer sample rate")
    scaled = gain * np.asarray(ears, dtype=float)
    duration_s = scaled.shape[1] / rate
    audio = np.concatenate(
        [scaled, np.zeros((2, int(round(settings.hold_s * rate))))], axis=1
    ).astype(np.float32)
    fps = settings.fps
    n_frames = max(int(round(audio.shape[1] / rate * fps)), 1)
    levels = None if record is not None else ear_levels(scaled, rate, 0.1)
    frames = RunFrames(
        track, duration_s, source_world, record, levels, walls, title, settings, activity
    )
    with replacing(path) as tmp:
        with av.open(str(tmp), "w", format="mp4", options={"movflags": "+faststart"}) as out:
            video = out.add_stream("libx264", rate=fps)
            video.width, video.height, video.pix_fmt = settings.width, settings.height, "yuv420p"
            video.options = {"crf": str(settings.crf), "preset": settings.preset}
            context = video.codec_context
            context.colorspace = context.color_primaries = context.color_trc = 1  # BT.709
            context.color_range = 1  # limited ("MPEG") range, what players expect
            sound = out.add_stream("aac", rate=rate, layout="stereo")
            sound.bit_rate = settings.audio_bit_rate
            # no intensity stereo (it would replace the upper bands of the two ears by one
            # panned signal, erasing their time and phase differences) and no perceptual
            # noise substitution (it would replace noise-like bands, i.e. a noise source, by
            # fresh noise): the soundtrack keeps the ears' waveforms
            sound.options = {"aac_is": "0", "aac_pns": "0"}
            chunks = _audio_frames(audio, rate, sound.codec_context.frame_size or 1024)
            sent = 0
            for i in range(n_frames):
                t = min(i / fps, duration_s)
                picture = av.VideoFrame.from_ndarray(frames.draw(t), format="rgba")
                picture = picture.reformat(format="yuv420p", dst_colorspace="ITU709")
                picture.pts, picture.time_base = i, Fraction(1, fps)
                out.mux(video.encode(picture))
                # keep the two streams interleaved: the sound up to the next frame's time
                while sent < min((i + 1) * rate / fps, audio.shape[1]):
                    sent, chunk = next(chunks)
                    out.mux(sound.encode(chunk))
                if progress is not None:
                    progress(i + 1, n_frames)
            for _, chunk in chunks:
                out.mux(sound.encode(chunk))
            out.mux(video.encode(None))
            out.mux(sound.encode(None))
    return VideoInfo(n_frames, fps, n_frames / fps, audio.shape[1], time.perf_counter() - start)
