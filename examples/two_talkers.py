"""Two sources at once, in code: a bank of beliefs, one per source, planned for together.

The scene is built by hand: the shipped KEMAR head hears, in free field at 30 dB SNR, a
broadband noise 1.5 m away 30° to its right and a narrower band 2.5 m away 30° to its left,
each pausing on its own rhythm. A `SegregatingListener` localizes each window's
time-frequency cells by the source that dominates them; a `SourceBank` (two sources known)
associates what it hears with one belief per source; `NStep` plans for the sum of their
expected entropies. At the end, the believed sources are assigned to the true ones.

Usage: ``python examples/two_talkers.py [--steps 30] [--seed 1]``
"""

import argparse

from binsim_loop import (
    Activity,
    AudioScene,
    ListenPrior,
    NoiseSignal,
    NStep,
    Planner,
    Source,
    calibrate,
    load_hrir_set,
    run_loop,
    shipped_hrir_path,
)
from binsim_loop.cues import SegregatingListener
from binsim_loop.estimation import BankSettings, SourceBank


def build_scene() -> AudioScene:
    hrirs = load_hrir_set(shipped_hrir_path(), fs=44100)
    cues = calibrate(hrirs, center_hz=1500.0, bandwidth_hz=2000.0, sharpness_snr_db=30.0)
    broadband = Source(
        position=(-0.75, 1.299),  # (y, z), world frame: 1.5 m at 30° to the right
        signal=NoiseSignal(center_hz=4000.0, bandwidth_hz=7000.0),
        activity=Activity(on_s=((0.0, 3.2), (5.0, 8.6), (10.4, 13.0), (15.2, 18.8), (20.6, 40.0))),
        level_db=-6.0,
        name="broadband",
    )
    band = Source(
        position=(1.25, 2.165),  # 2.5 m at 30° to the left
        signal=NoiseSignal(center_hz=1500.0, bandwidth_hz=2000.0),
        activity=Activity(on_s=((0.0, 1.4), (2.6, 6.0), (7.4, 11.0), (12.2, 15.6), (16.8, 40.0))),
        name="band",
    )
    return AudioScene(hrirs, (broadband, band), SegregatingListener(cues), snr_db=30.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()

    bank = SourceBank(unheard=ListenPrior(range_m=(0.5, 5.0)), settings=BankSettings(count=2))
    record = run_loop(
        build_scene(), NStep(Planner(horizon=2)), bank, args.steps, listen_s=0.75, seed=args.seed
    )
    for match in record.sources.matches():
        error = "missed" if match.label is None else f"{100 * match.error_m:.1f} cm off"
        print(f"{match.name:9s}: believed source {match.label}, {error}")
    print(f"summed final entropy {record.sources.entropy_sum[-1]:.2f} nats")


if __name__ == "__main__":
    main()
