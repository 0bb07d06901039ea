"""Render a walk past a source to a binaural WAV, in code.

The KEMAR head shipped with binsim-loop walks 4 m straight ahead in 8 s past a source of
band-passed noise 1 m to its left; you hear it pass from front-left to behind.

Usage: ``python examples/render_walk.py [--out walk.wav] [--seconds 8]``
"""

import argparse

import numpy as np

from binsim_loop import (
    NoiseSignal,
    PoseTrack,
    Renderer,
    VirtualSource,
    load_hrir_set,
    shipped_hrir_path,
    write_binaural_wav,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="walk.wav")
    parser.add_argument("--seconds", type=float, default=8.0)
    args = parser.parse_args()

    hrirs = load_hrir_set(shipped_hrir_path(), fs=44100)
    fs = hrirs.fs
    n = int(args.seconds * fs)
    signal = NoiseSignal(center_hz=2000.0, bandwidth_hz=3000.0).signal(
        fs, n, np.random.default_rng(1)
    )
    # (y, z, heading): from 2 m behind the source's line to 2 m past it, facing +z
    track = PoseTrack(np.array([0.0, args.seconds]), np.array([[0.0, -2.0, 0.0], [0.0, 2.0, 0.0]]))
    source = VirtualSource(np.array([1.0, 0.0]))  # 1 m to the left of the path
    ears = Renderer(hrirs).render(signal, [source], track, 0, n)
    stats = write_binaural_wav(args.out, ears, fs, gain=0.5 / np.max(np.abs(ears)))
    left, right = (10 * np.log10(np.mean(ear**2)) for ear in ears)
    print(f"wrote {args.out}: {stats.n_frames / fs:.1f} s; left ear {left - right:+.1f} dB louder")


if __name__ == "__main__":
    main()
