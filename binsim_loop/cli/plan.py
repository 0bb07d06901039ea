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

from binsim_loop.constants import DEFAULT_HEAD_RADIUS_M, DEFAULT_SOUND_SPEED
from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.errors import ScenarioError, UserError
from binsim_loop.estimation.ukf import UnscentedParams, entropy
from binsim_loop.geometry import motion
from binsim_loop.planning.admissible import KeepOut
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.planner import ControlLimits, admissible, plan_controls
from binsim_loop.planning.rewards import REWARDS, value_and_gradient
from binsim_loop.scenario import ITD_MODELS, MAX_HORIZON, check_value
from binsim_loop.scenario.validators import (
    MAX_DISTANCE_M,
    MAX_PRIOR_VARIANCE_M2,
    MIN_PRIOR_VARIANCE_M2,
    MIN_SOURCE_DISTANCE_M,
)

__all__ = ["add_parser", "run"]

#: Admissibility slack for given controls (the planner's own tests use the same 1e-9).
ADMISSIBLE_TOL = 1e-9
#: Largest |b_m| of ``--sine-coefficients``, s (ten times any head's ITD).
MAX_SINE_S = 0.01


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
    parser.add_argument(
        "--horizon",
        type=int,
        required=True,
        metavar="N",
        help=f"1 <= N <= {MAX_HORIZON} (as planner.horizon)",
    )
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
        choices=ITD_MODELS,
        default="woodworth",
        help="h̄ of eq. (2), as planner.itd_model: woodworth (--head-radius-m), "
        "fitted_woodworth (the radius fitted to the MIT KEMAR set) or sine (default woodworth)",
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
    parser.add_argument(
        "--min-source-distance-m",
        type=float,
        default=0.3,
        help="keep the head this far from the belief's mean at every step, m (as "
        "planner.min_source_distance_m, but at least 0.1: a plan with the source inside the "
        "head is meaningless; default %(default)s)",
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


#: Options checked as the scenario keys of the same name are (type and range).
SCENARIO_KEYS = {
    "--r-max": "planner.r_max",
    "--phi-max-deg": "planner.phi_max_deg",
    "--itd-noise-us": "planner.itd_noise_us",
    "--head-radius-m": "planner.head_radius_m",
    "--sound-speed": "planner.sound_speed",
    "--ut-alpha": "planner.ut_alpha",
    "--ut-beta": "planner.ut_beta",
    "--ut-kappa": "planner.ut_kappa",
    "--min-source-distance-m": "planner.min_source_distance_m",
}


def _option(args: argparse.Namespace, name: str) -> float:
    """The value of option ``name``, checked as its scenario key (`SCENARIO_KEYS`) is."""
    value = getattr(args, name.lstrip("-").replace("-", "_"))
    try:
        return float(check_value(SCENARIO_KEYS[name], value, name))
    except ScenarioError as error:
        raise UserError(str(error)) from None


def _belief(args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray]:
    mean = np.asarray(args.mean, dtype=float)
    shown = " ".join(f"{v:g}" for v in args.mean)
    if not np.all(np.isfinite(mean)) or np.max(np.abs(mean)) > MAX_DISTANCE_M:
        raise UserError(f"--mean {shown}: must be finite numbers within {MAX_DISTANCE_M:g} m")
    if np.hypot(*mean) < MIN_SOURCE_DISTANCE_M:
        raise UserError(
            f"--mean {shown}: the belief's mean is inside the head (closer than "
            f"{MIN_SOURCE_DISTANCE_M:g} m to its centre); the source must be outside it"
        )
    pyy, pyz, pzz = args.cov
    cov = np.array([[pyy, pyz], [pyz, pzz]], dtype=float)
    if not np.all(np.isfinite(cov)) or pyy <= 0 or pyy * pzz - pyz * pyz <= 0:
        raise UserError(
            f"--cov: {pyy:g} {pyz:g} {pzz:g} is not positive definite "
            "(need PYY > 0 and PYY·PZZ > PYZ²)"
        )
    variances = np.linalg.eigvalsh(cov)
    if variances.min() < MIN_PRIOR_VARIANCE_M2 or variances.max() > MAX_PRIOR_VARIANCE_M2:
        raise UserError(
            f"--cov: {pyy:g} {pyz:g} {pzz:g}: its variances (eigenvalues) must lie between "
            f"{MIN_PRIOR_VARIANCE_M2:g} and {MAX_PRIOR_VARIANCE_M2:g} m² (as prior.cov)"
        )
    return mean, cov


def _itd_model(args: argparse.Namespace) -> ItdModel:
    sound_speed = _option(args, "--sound-speed")
    if args.itd_model == "woodworth":
        return ItdModel.woodworth(_option(args, "--head-radius-m"), sound_speed)
    if args.itd_model == "fitted_woodworth":
        return ItdModel.woodworth(_kemar_calibration(sound_speed).woodworth_radius_m, sound_speed)
    if args.sine_coefficients is not None:
        coefficients = np.asarray(args.sine_coefficients, dtype=float)
        if not np.all(np.isfinite(coefficients)) or np.max(np.abs(coefficients)) > MAX_SINE_S:
            raise UserError(
                "--sine-coefficients: must be finite numbers within ±"
                f"{MAX_SINE_S:g} s (a head's ITDs are below 1 ms), got "
                + " ".join(f"{v:g}" for v in args.sine_coefficients)
            )
        return ItdModel.sine(coefficients)
    return ItdModel.sine(np.asarray(_kemar_calibration(sound_speed).sine_coefficients, float))


def _kemar_calibration(sound_speed: float):
    """The cue calibration of the default KEMAR set (`cues.calibrate`): its fitted ITD models."""
    try:
        from binsim_loop.audio.sofa_io import load_hrir_set
        from binsim_loop.cues import calibrate
        from binsim_loop.scenario import default_hrir_path
    except ImportError as error:  # pragma: no cover - depends on the installed modules
        raise UserError(
            "--itd-model: the fitted models need the KEMAR calibration, which is unavailable "
            f"({error}); use woodworth, or sine with --sine-coefficients B1 B3 B5 (s)"
        ) from None
    return calibrate(
        load_hrir_set(default_hrir_path()), sound_speed=sound_speed, sharpness_snr_db=None
    )


def _unscented_params(args: argparse.Namespace, horizon: int) -> UnscentedParams:
    params = UnscentedParams(
        _option(args, "--ut-alpha"), _option(args, "--ut-beta"), _option(args, "--ut-kappa")
    )
    for n in range(1, max(horizon - 1, 2) + 1):  # the dimensions of every UT inside J_N
        if n + params.lam(n) <= 0:
            raise UserError(
                f"--ut-kappa: n + λ = α²(n + κ) must be positive for n = {n}, "
                f"got {n + params.lam(n):g}"
            )
    return params


def _parse_controls(
    text: str, horizon: int, r_max: float, phi_max_deg: float, mean: np.ndarray
) -> np.ndarray:
    """``[[T_y_m, T_z_m, phi_deg], ...]`` → controls (N, 3) in m, m, rad; checked."""
    if len(text) > 100_000:
        raise UserError(f"--controls: {len(text)} characters; {horizon} controls need far fewer")
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise UserError(f"--controls: not valid JSON ({error.msg} at char {error.pos})") from None
    except RecursionError:
        raise UserError(
            "--controls: lists nested too deeply; give [[T_y_m, T_z_m, phi_deg], ...]"
        ) from None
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
    source = np.asarray(mean, dtype=float)
    for step, u in enumerate(controls):  # eq. (3): the mean seen from each new pose
        source = motion(source, u)
        if np.hypot(*source) < MIN_SOURCE_DISTANCE_M:
            raise UserError(
                f"--controls: step {step} brings the head within {MIN_SOURCE_DISTANCE_M:g} m of "
                "the belief's mean (into the source)"
            )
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
    if not 1 <= args.horizon <= MAX_HORIZON:
        raise UserError(
            f"--horizon: must be an integer >= 1 and <= {MAX_HORIZON} (as planner.horizon), "
            f"got {args.horizon}"
        )
    if not 0 <= args.seed < 2**63:
        raise UserError(f"--seed: must be an integer >= 0 and < 2^63, got {args.seed}")
    mean, cov = _belief(args)
    r_max = _option(args, "--r-max")
    phi_max_deg = _option(args, "--phi-max-deg")
    itd_noise_s = _option(args, "--itd-noise-us") * 1e-6
    params = _unscented_params(args, args.horizon)
    model = _itd_model(args)
    keep_distance = _option(args, "--min-source-distance-m")
    if keep_distance < MIN_SOURCE_DISTANCE_M:
        raise UserError(
            f"--min-source-distance-m: must be at least {MIN_SOURCE_DISTANCE_M:g} m (the "
            f"head's own size: the planner would drive the head into the source), got "
            f"{keep_distance:g}"
        )
    keep_out = KeepOut(mean, keep_distance)

    measurement = MeasurementModel.from_noise_std(model, itd_noise_s)
    result: dict[str, Any] = {
        "horizon": args.horizon,
        "mean": mean.tolist(),
        "cov": cov.tolist(),
        "itd_model": args.itd_model,
        "reward": args.reward,
    }
    sqrt_cov = np.linalg.cholesky(cov)
    if args.controls is not None:
        controls = _parse_controls(args.controls, args.horizon, r_max, phi_max_deg, mean)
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
            ControlLimits(r_max, float(np.deg2rad(phi_max_deg)), keep_out=keep_out),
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
