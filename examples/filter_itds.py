"""Filter a sequence of ITDs with the square-root UKF (the paper's eq. (2) measurements).

A head steps 10 cm a step across its first bearing to a source 2 m away at 45° to its left,
turning 5° to the left a step, and measures the ITD each step with 30 µs of noise. The source
passes in front of it after about nine steps and ends on its right (the ITD changes sign). The
parallax gives the range: the srUKF's belief closes in on the source.

Usage: ``python examples/filter_itds.py [--steps 30]``
"""

import argparse

import numpy as np

from binsim_loop import ItdModel, SquareRootUKF
from binsim_loop.estimation import ItdMeasurement
from binsim_loop.geometry import motion


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30)
    args = parser.parse_args()

    model = ItdModel.woodworth(radius=0.0875, c=343.0)
    noise_s = 30e-6
    rng = np.random.default_rng(7)
    truth = np.array([1.414, 1.414])  # (e_y, e_z): 2 m at 45° to the left, head frame
    belief = SquareRootUKF.from_gaussian([1.0, 1.0], [[0.2, 0.0], [0.0, 0.2]])
    u = np.array([0.0707, -0.0707, -np.deg2rad(5.0)])  # across the bearing, turning left
    for k in range(args.steps):
        truth = motion(truth, u)  # eq. (3): the source seen from the turned head
        belief = belief.predict(u)
        z = float(model.of_position(truth)) + noise_s * rng.standard_normal()
        belief = belief.update(ItdMeasurement(z, model.of_position, noise_s**2))
        error = np.hypot(*(belief.mean - truth))
        print(
            f"step {k + 1:2d}: ITD {z * 1e6:+7.1f} us, error {100 * error:5.1f} cm, "
            f"entropy {belief.entropy:+.2f} nats"
        )


if __name__ == "__main__":
    main()
