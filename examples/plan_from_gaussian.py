"""Plan the next N motions from a Gaussian belief (eqs. (8)-(14) of the paper).

Usage: ``python examples/plan_from_gaussian.py [--horizon 3] [--reward paper|filter]``
"""

import argparse

import numpy as np

from binsim_loop import Gaussian, Planner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=int, default=3)
    parser.add_argument("--reward", choices=("paper", "filter"), default="paper")
    args = parser.parse_args()

    # the Fig. 2 prior: along the true bearing (45° left) but too close, 0.5 m long, 4 cm wide
    belief = Gaussian([1.06, 1.06], [[0.126, 0.124], [0.124, 0.126]])
    plan = Planner(reward=args.reward, horizon=args.horizon).plan(belief, rng=1)
    print(
        f"entropy now {plan.entropy:.3f} nats, expected after {args.horizon} steps "
        f"{plan.expected_entropy:.3f} nats ({plan.iterations} iterations)"
    )
    for i, (ty, tz, phi) in enumerate(plan.controls):
        print(
            f"  step {i + 1}: move ({100 * ty:+5.1f}, {100 * tz:+5.1f}) cm, "
            f"turn {np.rad2deg(phi):+6.1f} deg"
        )


if __name__ == "__main__":
    main()
