"""A closed loop with a strategy of your own against the paper's N-step planner, over seeds.

The scene is built in code: the shipped KEMAR head hears band-passed noise 2.1 m away to its
front-left at 40 dB SNR, in free field; the listener is calibrated on the same head. Two
strategies run from the same Gaussian prior for each seed, in a batch on a local pool of
processes (or, with ``--dask``, on a Dask ``LocalCluster``): ``Sweep`` (of our own: it turns
15° one way for 4 steps, then the other) and ``NStep`` (N = 2, receding horizon).

Usage: ``python examples/own_strategy.py [--seeds 20] [--steps 15] [--jobs 2] [--dask]``
"""

import argparse

import numpy as np

from binsim_loop import (
    AudioScene,
    Experiment,
    GaussianMixtureUKF,
    Listener,
    NoiseSignal,
    NStep,
    Planner,
    Source,
    calibrate,
    load_hrir_set,
    run_seeds,
    shipped_hrir_path,
)


class Sweep:
    """Turn 15° to one side for 4 steps, then to the other for 4, and so on; never walk."""

    def controls(self, belief, pose, rng):
        step = int(round(np.rad2deg(pose[2]) / 15.0))  # how many turns so far, by the heading
        direction = 1.0 if (step // 4) % 2 == 0 else -1.0
        return np.array([[0.0, 0.0, direction * np.deg2rad(15.0)]])


def build_scene() -> AudioScene:
    hrirs = load_hrir_set(shipped_hrir_path(), fs=44100)
    cues = calibrate(hrirs, center_hz=1000.0, bandwidth_hz=1000.0, sharpness_snr_db=40.0)
    source = Source(position=(1.5, 1.5), signal=NoiseSignal(1000.0, 1000.0))
    return AudioScene(hrirs, source, Listener(cues), snr_db=40.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--steps", type=int, default=15)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--dask", action="store_true", help="on a Dask LocalCluster")
    args = parser.parse_args()

    scene = build_scene()
    prior = GaussianMixtureUKF.from_gaussian([1.06, 1.06], [[0.126, 0.124], [0.124, 0.126]])
    experiments = {
        "Sweep (our own)": Experiment(scene, Sweep(), prior, args.steps),
        "NStep, N = 2": Experiment(scene, NStep(Planner(horizon=2)), prior, args.steps),
    }
    seeds = range(1, args.seeds + 1)
    if args.dask:
        from distributed import Client, LocalCluster

        with (
            LocalCluster(n_workers=args.jobs, threads_per_worker=1) as cluster,
            Client(cluster) as client,
        ):
            executor = client.get_executor()
            results = {
                name: run_seeds(e, seeds, executor=executor) for name, e in experiments.items()
            }
    else:
        results = {name: run_seeds(e, seeds, jobs=args.jobs) for name, e in experiments.items()}
    for name, records in results.items():
        errors = np.array([r.final_error_m for r in records])
        entropy = np.array([r.final_entropy for r in records])
        print(
            f"{name:16s}: median final error {100 * np.median(errors):6.1f} cm, mean final "
            f"entropy {entropy.mean():+.2f} nats over {len(records)} seeds"
        )


if __name__ == "__main__":
    main()
