"""A video of a run (or a render): the scene from above, the belief, with the binaural sound.

- `frames`: the pictures (`RunFrames`, drawn on the Agg canvas for any time of the run);
- `encoding`: the MP4 (`write_video`: the pictures and the ear signals, through PyAV).

``write_video(path, track, ears, fs, gain, source_world, record)`` does both.
"""

from binsim_loop.plotting.video.encoding import (
    INSTALL_HINT,
    VideoInfo,
    require_video,
    write_video,
)
from binsim_loop.plotting.video.frames import (
    HEAD_FACE,
    HEAD_NOSE,
    LEFT_EAR,
    RIGHT_EAR,
    RunFrames,
    VideoSettings,
    ear_levels,
    room_walls,
)

__all__ = [
    "HEAD_FACE",
    "HEAD_NOSE",
    "INSTALL_HINT",
    "LEFT_EAR",
    "RIGHT_EAR",
    "RunFrames",
    "VideoInfo",
    "VideoSettings",
    "ear_levels",
    "require_video",
    "room_walls",
    "write_video",
]
