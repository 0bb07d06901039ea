"""``binsim-loop plan``: JSON output, evaluation of given controls, units, bad input → exit 2."""

import json

import numpy as np
import pytest

from binsim_loop.cli import main
from binsim_loop.cues.itd_model import ItdModel
from binsim_loop.planning.measurement import MeasurementModel
from binsim_loop.planning.planner import admissible, expected_entropy

# JSON round-trips doubles exactly (repr), so the CLI and the library agree to rounding only.
J_ATOL = 1e-12
# Central differences over degrees with H_DEG = 1e-4 deg (1.7e-6 rad) and 1e-6 m: truncation
# ~H² |J'''| and rounding ~1e-16 / H, both far below the 1e-6 relative tolerance.
H_M, H_DEG = 1e-6, 1e-4
FD_RTOL = 1e-6
MEAN = ["1.06", "1.06"]
COV = ["0.126", "0.124", "0.126"]
R = (30e-6) ** 2


def run_plan(capsys, *extra):
    status = main(["plan", "--mean", *MEAN, "--cov", *COV, *extra])
    out = capsys.readouterr()
    return status, out


def test_json_plan_is_admissible_and_consistent(capsys):
    status, out = run_plan(capsys, "--horizon", "2", "--json")
    assert status == 0
    result = json.loads(out.out)
    controls = np.array(result["controls"], dtype=float)
    assert controls.shape == (2, 3)
    assert admissible(
        np.column_stack([controls[:, :2], np.deg2rad(controls[:, 2])]), 0.1, np.deg2rad(15.0)
    )
    assert result["entropy"] == pytest.approx(
        0.5 * np.log((2 * np.pi * np.e) ** 2 * (0.126**2 - 0.124**2))
    )
    assert result["expected_entropy"] < result["entropy"]
    assert set(result) >= {
        "controls",
        "expected_entropy",
        "entropy",
        "gradient",
        "iterations",
        "ms",
    }


def test_given_controls_give_the_library_expected_entropy(capsys):
    given = [[0.05, -0.03, 10.0], [0.0, 0.1, -15.0], [-0.07, 0.07, 3.0]]
    status, out = run_plan(capsys, "--horizon", "3", "--controls", json.dumps(given), "--json")
    assert status == 0
    result = json.loads(out.out)
    u = np.array(given)
    u[:, 2] = np.deg2rad(u[:, 2])
    cov = np.array([[0.126, 0.124], [0.124, 0.126]])
    j = float(
        expected_entropy(
            u,
            np.array([1.06, 1.06]),
            np.linalg.cholesky(cov),
            MeasurementModel(ItdModel.woodworth(), R),
        )
    )
    assert abs(result["expected_entropy"] - j) <= J_ATOL
    np.testing.assert_allclose(result["controls"], given, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "model",
    [
        ["--itd-model", "woodworth"],
        ["--itd-model", "sine", "--sine-coefficients", "0.00066", "-0.000055", "-0.000009"],
    ],
    ids=["woodworth", "sine"],
)
def test_gradient_per_degree_matches_finite_differences(capsys, model):
    given = np.array([[0.04, -0.05, 7.0], [-0.02, 0.06, -11.0]])

    def j_of(controls):
        status, out = run_plan(
            capsys, "--horizon", "2", "--controls", json.dumps(controls.tolist()), "--json", *model
        )
        assert status == 0
        return json.loads(out.out)

    result = j_of(given)
    gradient = np.array(result["gradient"])
    fd = np.zeros_like(given)
    for index in np.ndindex(given.shape):
        h = H_DEG if index[1] == 2 else H_M
        plus, minus = given.copy(), given.copy()
        plus[index] += h
        minus[index] -= h
        fd[index] = (j_of(plus)["expected_entropy"] - j_of(minus)["expected_entropy"]) / (2 * h)
    assert np.linalg.norm(gradient - fd) <= FD_RTOL * np.linalg.norm(fd)


def test_human_readable_table(capsys):
    status, out = run_plan(capsys, "--horizon", "1")
    assert status == 0
    assert "expected entropy" in out.out and "phi (deg)" in out.out
    assert "reward paper" in out.out


@pytest.mark.parametrize("reward", ["paper", "filter"])
def test_the_output_names_the_reward(capsys, reward):
    status, out = run_plan(capsys, "--horizon", "2", "--reward", reward, "--json")
    assert status == 0 and json.loads(out.out)["reward"] == reward
    status, out = run_plan(capsys, "--horizon", "2", "--reward", reward)
    assert status == 0 and f"reward {reward}" in out.out


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--horizon", "0"], "--horizon"),
        (["--horizon", "2", "--controls", "[[0, 0, 0], [0, 0"], "--controls"),
        (["--horizon", "2", "--controls", "[[0, 0, 0]]"], "--controls"),
        (["--horizon", "2", "--controls", '[[0, 0, 0], [0, 0, "x"]]'], "--controls"),
        (["--horizon", "1", "--controls", "[[0.2, 0, 0]]"], "step 0 is not admissible"),
        (["--horizon", "2", "--controls", "[[0, 0, 0], [0, 0, 20]]"], "step 1 is not admissible"),
        (["--horizon", "1", "--r-max", "-0.1"], "--r-max"),
        (["--horizon", "1", "--phi-max-deg", "-5"], "--phi-max-deg"),
        (["--horizon", "1", "--itd-noise-us", "0"], "--itd-noise-us"),
        (["--horizon", "3", "--ut-alpha", "0.5", "--ut-kappa", "-1.5"], "--ut-kappa"),
    ],
)
def test_bad_input_exits_2_with_one_line_naming_the_option(capsys, args, option):
    status, out = run_plan(capsys, *args)
    assert status == 2
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and option in lines[0], out.err
    assert out.out == ""


def test_non_positive_definite_covariance_exits_2(capsys):
    status = main(["plan", "--mean", "1", "1", "--cov", "0.1", "0.2", "0.1", "--horizon", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "--cov" in err[0]
