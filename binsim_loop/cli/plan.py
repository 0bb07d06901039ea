"""``binsim-loop plan --mean Y Z --cov PYY PYZ PZZ --horizon N``: the N-step planner alone.

Either optimises the control sequence (eqs. (13)-(14), `binsim_loop.planning.planner.plan_controls`)
or, with ``--controls``, evaluates the given one: the reward (``--reward paper``: J_N of
eqs. (8)-(9); ``--reward filter``: the entropy the UKF will have) and its gradient by
forward-mode dual numbers. Controls in and out are lists of ``[T_y_m, T_z_m, phi_deg]`` (head frame of the
prior, DESIGN.md conventions); the gradient is in nats per metre and nats per degree.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from binsim_loop.cues.itd_model import DEFAULT_HEAD_RADIUS_M, DEFAULT_SOUND_SPEED, ItdModel
from binsim_loop.errors import UserError
from binsim_loop.estimation.ukf import UnscentedParams, entropy
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.planner import ControlLimits, admissible, plan_controls
from binsim_loop.planning.rewards import REWARDS, value_and_gradient

__all__ = ["add_parser", "run"]

#: Admissibility slack for given controls (the planner's own tests use the same 1e-9).
ADMISSIBLE_TOL = 1e-9


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``plan``."""
    parser = subparsers.add_parser(
        "plan",
        help="optimal N-step controls from a Gaussian belief (or evaluate given ones)",
        description="Minimise the expected posterior entropy J_N (eq. (9)) over N admissible "
        "controls from the belief N(mean, cov) in the head frame, or evaluate --controls. "
        "Controls are [T_y_m, T_z_m, phi_deg]; entropies in nats.",
    )
    parser.add_argument(
        "--mean",
        nargs=2,
        type=float,
        required=True,
        metavar=("Y", "Z"),
        help="belief mean (e_y, e_z), m",
    )
    parser.add_argument(
        "--cov",
        nargs=3,
        type=float,
        required=True,
        metavar=("PYY", "PYZ", "PZZ"),
        help="belief covariance entries, m²",
    )
    parser.add_argument("--horizon", type=int, required=True, metavar="N", help="N >= 1")
    parser.add_argument(
        "--controls",
        metavar="JSON",
        help="evaluate these N controls instead of optimising, e.g. "
        '"[[0.1, 0, 15]]" ([T_y_m, T_z_m, phi_deg] per step)',
    )
    parser.add_argument("--json", action="store_true", help="print JSON on stdout")
    parser.add_argument(
        "--reward",
        choices=sorted(REWARDS),
        default="paper",
        help="paper: J_N of eqs. (8)-(9); filter: the entropy the UKF will have "
        "(default %(default)s)",
    )
    parser.add_argument(
        "--itd-model",
        choices=["woodworth", "sine"],
        default="woodworth",
        help="h̄ of eq. (2) (default woodworth)",
    )
    parser.add_argument(
        "--sine-coefficients",
        nargs=3,
        type=float,
        metavar=("B1", "B3", "B5"),
        help="sine-series coefficients, s (default: fitted to the MIT KEMAR set's calibrated ITDs)",
    )
    parser.add_argument(
        "--head-radius-m",
        type=float,
        default=DEFAULT_HEAD_RADIUS_M,
        help="Woodworth head radius, m (default %(default)s)",
    )
    parser.add_argument(
        "--sound-speed",
        type=float,
        default=DEFAULT_SOUND_SPEED,
        help="speed of sound, m/s (default %(default)s)",
    )
    parser.add_argument(
        "--itd-noise-us",
        type=float,
        default=30.0,
        help="sqrt(R) of eq. (2), µs (default %(default)s)",
    )
    parser.add_argument(
        "--r-max",
        type=float,
        default=0.1,
        help="largest translation per step, m (default %(default)s)",
    )
    parser.add_argument(
        "--phi-max-deg",
        type=float,
        default=15.0,
        help="largest rotation per step, deg (default %(default)s)",
    )
    parser.add_argument("--ut-alpha", type=float, default=1.0, help="default %(default)s")
    parser.add_argument("--ut-beta", type=float, default=2.0, help="default %(default)s")
    parser.add_argument("--ut-kappa", type=float, default=0.0, help="default %(default)s")
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the planner's random starts (default %(default)s)",
    )
    parser.set_defaults(func=run)
    return parser


def _positive(args: argparse.Namespace, name: str) -> float:
    value = getattr(args, name.lstrip("-").replace("-", "_"))
    if not np.isfinite(value) or value <= 0:
        raise UserError(f"{name}: must be a positive number, got {value:g}")
    return float(value)


def _belief(args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray]:
    mean = np.asarray(args.mean, dtype=float)
    if not np.all(np.isfinite(mean)):
        raise UserError(f"--mean: must be finite, got {args.mean}")
    pyy, pyz, pzz = args.cov
    cov = np.array([[pyy, pyz], [pyz, pzz]], dtype=float)
    if not np.all(np.isfinite(cov)) or pyy <= 0 or pyy * pzz - pyz * pyz <= 0:
        raise UserError(
            f"--cov: {pyy:g} {pyz:g} {pzz:g} is not positive definite "
            "(need PYY > 0 and PYY·PZZ > PYZ²)"
        )
    return mean, cov


def _itd_model(args: argparse.Namespace) -> ItdModel:
    if args.itd_model == "woodworth":
        return ItdModel.woodworth(
            _positive(args, "--head-radius-m"), _positive(args, "--sound-speed")
        )
    if args.sine_coefficients is not None:
        coefficients = np.asarray(args.sine_coefficients, dtype=float)
        if not np.all(np.isfinite(coefficients)):
            raise UserError("--sine-coefficients: must be finite numbers (s)")
        return ItdModel.sine(coefficients)
    return ItdModel.sine(_kemar_sine_coefficients(_positive(args, "--sound-speed")))


def _kemar_sine_coefficients(sound_speed: float) -> np.ndarray:
    """b_1, b_3, b_5 (s) fitted to the default KEMAR set's calibrated ITDs (`cues.calibrate`)."""
    try:
        from binsim_loop.audio.sofa_io import load_hrir_set
        from binsim_loop.cues import calibrate
        from binsim_loop.scenario import default_hrir_path
    except ImportError as error:  # pragma: no cover - depends on the installed modules
        raise UserError(
            "--itd-model sine: give --sine-coefficients B1 B3 B5 (s); the KEMAR "
            f"calibration is unavailable ({error})"
        ) from None
    model = calibrate(
        load_hrir_set(default_hrir_path()), sound_speed=sound_speed, sharpness_snr_db=None
    )
    return np.asarray(model.sine_coefficients, dtype=float)


def _unscented_params(args: argparse.Namespace, horizon: int) -> UnscentedParams:
    params = UnscentedParams(args.ut_alpha, args.ut_beta, args.ut_kappa)
    if not all(np.isfinite([args.ut_alpha, args.ut_beta, args.ut_kappa])):
        raise UserError("--ut-alpha/--ut-beta/--ut-kappa: must be finite")
    if args.ut_alpha <= 0:
        raise UserError(f"--ut-alpha: must be positive, got {args.ut_alpha:g}")
    for n in range(1, max(horizon - 1, 2) + 1):  # the dimensions of every UT inside J_N
        if n + params.lam(n) <= 0:
            raise UserError(
                f"--ut-kappa: n + λ = α²(n + κ) must be positive for n = {n}, "
                f"got {n + params.lam(n):g}"
            )
    return params


def _parse_controls(text: str, horizon: int, r_max: float, phi_max_deg: float) -> np.ndarray:
    """``[[T_y_m, T_z_m, phi_deg], ...]`` → controls (N, 3) in m, m, rad; checked."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise UserError(f"--controls: not valid JSON ({error.msg} at char {error.pos})") from None
    try:
        controls = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise UserError("--controls: must be a list of [T_y_m, T_z_m, phi_deg] numbers") from None
    if controls.shape != (horizon, 3):
        raise UserError(
            f"--controls: need {horizon} controls [T_y_m, T_z_m, phi_deg] "
            f"(--horizon {horizon}), got an array of shape {controls.shape}"
        )
    if not np.all(np.isfinite(controls)):
        raise UserError("--controls: must be finite numbers")
    controls[:, 2] = np.deg2rad(controls[:, 2])
    phi_max = np.deg2rad(phi_max_deg)
    for step, u in enumerate(controls):
        if not admissible(u, r_max, phi_max, ADMISSIBLE_TOL):
            raise UserError(
                f"--controls: step {step} is not admissible: |T| = {np.hypot(u[0], u[1]):g} m "
                f"(--r-max {r_max:g}), |phi| = {abs(np.rad2deg(u[2])):g} deg "
                f"(--phi-max-deg {phi_max_deg:g})"
            )
    return controls


def _to_user_units(controls: np.ndarray) -> list[list[float]]:
    out = np.array(controls, dtype=float)
    out[:, 2] = np.rad2deg(out[:, 2])
    return out.tolist()


def _gradient_per_degree(gradient: np.ndarray) -> list[list[float]]:
    # ∂J/∂φ_deg = ∂J/∂φ_rad · π/180 (the chain rule of φ_rad = φ_deg · π/180)
    out = np.array(gradient, dtype=float)
    out[:, 2] *= np.pi / 180.0
    return out.tolist()


def run(args: argparse.Namespace) -> int:
    """Plan (or evaluate) and print the result."""
    t0 = time.perf_counter()
    if args.horizon < 1:
        raise UserError(f"--horizon: must be >= 1, got {args.horizon}")
    mean, cov = _belief(args)
    r_max = _positive(args, "--r-max")
    phi_max_deg = _positive(args, "--phi-max-deg")
    itd_noise_s = _positive(args, "--itd-noise-us") * 1e-6
    params = _unscented_params(args, args.horizon)
    model = _itd_model(args)

    measurement = MeasurementModel.from_noise_std(model, itd_noise_s)
    result: dict[str, Any] = {
        "horizon": args.horizon,
        "mean": mean.tolist(),
        "cov": cov.tolist(),
        "itd_model": model.name,
        "reward": args.reward,
    }
    sqrt_cov = np.linalg.cholesky(cov)
    if args.controls is not None:
        controls = _parse_controls(args.controls, args.horizon, r_max, phi_max_deg)
        j, gradient = value_and_gradient(controls, mean, sqrt_cov, measurement, params, args.reward)
        result.update(
            controls=_to_user_units(controls),
            expected_entropy=float(j),
            entropy=float(entropy(sqrt_cov)),
            gradient=_gradient_per_degree(gradient),
            iterations=0,
            ms=1e3 * (time.perf_counter() - t0),
        )
    else:
        plan = plan_controls(
            mean,
            cov,
            args.horizon,
            measurement,
            ControlLimits(r_max, float(np.deg2rad(phi_max_deg))),
            params,
            reward=args.reward,
            seed=args.seed,
        )
        result.update(
            controls=_to_user_units(plan.controls),
            expected_entropy=plan.expected_entropy,
            entropy=plan.entropy,
            gradient=_gradient_per_degree(plan.gradient),
            iterations=plan.iterations,
            ms=plan.ms,
        )
    if args.json:
        print(json.dumps(result))
    else:
        print(_table(result))
    return 0


def _table(result: dict[str, Any]) -> str:
    lines = [f"{'step':>4} {'T_y (m)':>9} {'T_z (m)':>9} {'phi (deg)':>10}"]
    for step, (ty, tz, phi) in enumerate(result["controls"]):
        lines.append(f"{step:>4} {ty:>9.4f} {tz:>9.4f} {phi:>10.3f}")
    lines.append(f"prior entropy      {result['entropy']:.4f} nats")
    lines.append(
        f"expected entropy   {result['expected_entropy']:.4f} nats "
        f"(N = {result['horizon']}, {result['itd_model']}, reward {result['reward']})"
    )
    lines.append(f"iterations {result['iterations']}, {result['ms']:.1f} ms")
    return "\n".join(lines)
