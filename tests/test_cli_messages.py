"""Messages that point to the real cause, inputs a fuzzer found slipping through (issue 26).

Each refusal is exit status 2 and one line on standard error; each note one ``note:`` line.
"""

import json
import time
from pathlib import Path

import pytest

from binsim_loop.cli import main
from binsim_loop.scenario import ITD_MODELS, MAX_HORIZON, load_scenario
from binsim_loop.scenario.validators import shown

ROOT = Path(__file__).resolve().parents[1]
FIG2 = str(ROOT / "scenarios" / "paper_fig2.toml")
FIG3 = str(ROOT / "scenarios" / "paper_fig3.toml")
SPEECH = str(ROOT / "scenarios" / "speech_like.wav")
FAST = ["--set=planner.strategy=random", "--set=run.steps=2"]
#: A refusal comes before any work (generous, for a loaded machine).
REFUSAL_S = 3.0


def one_error(capsys, argv, expected, status=2):
    """``main(argv)`` exits ``status`` with one error line holding ``expected``."""
    t0 = time.perf_counter()
    assert main(argv) == status
    assert time.perf_counter() - t0 < REFUSAL_S
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert expected in err, err
    return err


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("planer.horizon=2", "--set planer.horizon=2: unknown key planer (did you mean planner?)"),
        ("planner.horizn=2", "--set planner.horizn=2: unknown key planner.horizn (did you mean"),
        ("run.steps=0", "--set run.steps=0: run.steps: must be an integer >= 1"),
    ],
)
def test_a_bad_set_is_blamed_on_the_set_not_on_the_file(capsys, tmp_path, override, expected):
    err = one_error(
        capsys, ["run", FIG2, "--out", str(tmp_path / "o"), "--set", override], expected
    )
    assert "paper_fig2.toml" not in err
    assert not (tmp_path / "o").exists()


def test_a_bad_key_in_the_file_is_blamed_on_the_file(capsys, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[planer]\nhorizon = 2\n")
    err = one_error(capsys, ["run", str(path), "--out", str(tmp_path / "o")], "unknown key planer")
    assert f"{path}: unknown key planer" in err


@pytest.mark.parametrize(
    ("override", "spelt"),
    [
        ("run.steps=true", "got true"),
        ("run.steps=false", "got false"),
        ('run.steps="5"', 'got "5"'),
        ("run.steps=[1, 2]", "got [1, 2]"),
        ("run.steps={a = 1}", "got {a = 1}"),
        ("run.steps=1979-05-27", "got 1979-05-27"),
        ("run.dt=nan", "got nan"),
        ("planner.strategy=greedy", 'must be one of "nstep", "static"'),
    ],
)
def test_values_are_quoted_as_toml_spells_them(capsys, tmp_path, override, spelt):
    one_error(capsys, ["run", FIG2, "--out", str(tmp_path / "o"), "--set", override], spelt)


def test_shown_is_toml_and_short():
    assert shown(True) == "true" and shown("a\nb") == '"a\\nb"' and shown((1.5, 2)) == "[1.5, 2]"
    assert shown(float("-inf")) == "-inf" and shown({"a b": [True]}) == '{"a b" = [true]}'
    assert len(shown("x" * 10**6)) <= 80 and len(shown([[[[[[[[1]]]]]]]] * 100)) <= 80
    assert "digits" in shown(10**5000)


def test_cues_of_a_folder_says_it_is_a_folder(capsys, tmp_path):
    one_error(
        capsys,
        ["cues", str(tmp_path), "--out", str(tmp_path / "o")],
        f"{tmp_path}: a folder, not an audio file",
    )


def test_a_misspelt_option_points_to_the_subcommand_help(capsys, tmp_path):
    with pytest.raises(SystemExit) as info:  # argparse's usage errors end the process
        main(["run", FIG2, "--out", str(tmp_path / "o"), "--vidoe"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err == (
        "binsim-loop run: error: unrecognized arguments: --vidoe (did you mean --video?) "
        "(see binsim-loop run --help)\n"
    )


def test_a_long_name_is_refused_at_once(capsys, tmp_path):
    """A name of 10^6 characters made ``run`` hang past 200 s, drawing it in the titles."""
    err = one_error(
        capsys,
        ["run", FIG2, "--out", str(tmp_path / "o"), "--set", f"name={'x' * 10**6}"],
        "name: must be at most 200 characters, got 1000000",
    )
    assert len(err) < 300


@pytest.mark.parametrize("mean", ["[0,0]", "[0,1e-300]", "[0.05,-0.05]"])
def test_a_prior_mean_at_the_head_is_refused(capsys, tmp_path, mean):
    one_error(
        capsys,
        ["run", FIG3, "--out", str(tmp_path / "o"), "--set", f"prior.mean={mean}"],
        "prior.mean: the belief's mean is inside the head (closer than 0.1 m",
    )


def test_a_listen_prior_does_not_use_its_mean(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[prior]\nkind = "listen"\nmean = [0.0, 0.0]\n')
    assert load_scenario(path).prior.mean == (0.0, 0.0)


def test_a_source_file_without_signal_file_is_noted(capsys, tmp_path):
    args = ["run", FIG3, "--out", str(tmp_path / "o"), "--quiet", *FAST]
    assert main([*args, "--set", f"source.file={json.dumps(SPEECH)}"]) == 0
    err = capsys.readouterr().err
    assert err == (
        'binsim-loop run: note: source.file is not played: source.signal = "bandpass_noise" '
        '(set source.signal = "file" to play it)\n'
    )


# --------------------------------------------------------------------------- plan
PLAN = ["plan", "--cov", "0.1", "0", "0.1"]


@pytest.mark.parametrize("mean", [["0", "0"], ["0", "1e-300"], ["0.05", "0"]])
def test_plan_refuses_a_belief_at_the_head(capsys, mean):
    one_error(
        capsys,
        [*PLAN, "--mean", *mean, "--horizon", "1"],
        "the belief's mean is inside the head",
    )


def test_plan_refuses_given_controls_that_drive_into_the_source(capsys):
    one_error(
        capsys,
        [*PLAN, "--mean", "0", "0.15", "--horizon", "1", "--controls", "[[0, 0.1, 0]]"],
        "--controls: step 0 brings the head within 0.1 m of the belief's mean",
    )


@pytest.mark.filterwarnings("error")
def test_a_plan_near_the_head_is_finite_and_warns_of_nothing(capsys):
    """``plan --mean 0 0.1``: the head drove onto the mean (numpy warned, 0/0 in the kernel)."""
    for reward in ("paper", "filter"):
        status = main([*PLAN, "--mean", "0", "0.1", "--horizon", "3", "--reward", reward, "--json"])
        out = capsys.readouterr()
        assert status == 0 and out.err == ""
        result = json.loads(out.out)
        assert all(abs(v) < 1e3 for row in result["gradient"] for v in row)


def test_plan_and_scenarios_share_the_itd_models_and_the_horizon_bound(capsys):
    for model in ITD_MODELS:
        assert main([*PLAN, "--mean", "1", "1", "--horizon", "1", "--itd-model", model]) == 0
        assert f"{model}, reward paper" in capsys.readouterr().out
    one_error(
        capsys,
        [*PLAN, "--mean", "1", "1", "--horizon", str(MAX_HORIZON + 1)],
        f"--horizon: must be an integer >= 1 and <= {MAX_HORIZON} (as planner.horizon), got 13",
    )
    one_error(capsys, [*PLAN, "--mean", "1", "1", "--horizon", "1", "--r-max", "20"], "--r-max")


@pytest.mark.filterwarnings("default::RuntimeWarning")  # as a user's Python shows them
def test_a_warning_that_slips_through_is_one_note_line(capsys, monkeypatch):
    import warnings

    import binsim_loop.cli.plan as plan

    belief = plan._belief

    def warns(args):
        warnings.warn("overflow encountered in square", RuntimeWarning, stacklevel=1)
        return belief(args)

    monkeypatch.setattr(plan, "_belief", warns)
    assert main([*PLAN, "--mean", "1", "1", "--horizon", "1", "--json"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("binsim-loop plan: note: RuntimeWarning: overflow encountered in square")
    assert err.count("\n") == 1


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        ([*PLAN, "--mean", "1", "1", "--horizon", "1", "--seed", "-1"], "--seed: must be"),
        (
            [*PLAN, "--mean", "1", "1", "--horizon", "1", "--itd-model", "sine"]
            + ["--sine-coefficients", "1e300", "0", "0"],
            "--sine-coefficients: must be finite numbers within",
        ),
        (
            [*PLAN, "--mean", "1", "1", "--horizon", "2", "--controls", "[" * 5000 + "]" * 5000],
            "--controls: lists nested too deeply",
        ),
        (["montecarlo", FIG3, "--runs", "1000000000", "--out", "o"], "--runs: must be from 1"),
        (["montecarlo", FIG3, "--jobs", "100000", "--out", "o"], "--jobs: must be from 1"),
    ],
)
def test_odd_options_are_one_line_naming_the_option(capsys, argv, expected):
    one_error(capsys, argv, expected)


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--window-s", "1e300"], "--window-s 1e+300: must be from --frame-s"),
        (["--frame-s", "1e300"], "--frame-s 1e+300: must be from 0.004 s"),
        (["--bandwidth-hz", "1e-300"], "--bandwidth-hz: must be a number >= 100"),
    ],
)
def test_odd_cues_options_name_themselves(capsys, tmp_path, options, expected):
    import numpy as np
    import soundfile

    wav = tmp_path / "a.wav"
    soundfile.write(str(wav), np.random.default_rng(0).normal(0, 0.1, (4410, 2)), 44100)
    one_error(capsys, ["cues", str(wav), "--out", str(tmp_path / "o"), *options], expected)


def test_an_out_folder_under_a_file_names_the_file(capsys, tmp_path):
    (tmp_path / "notes.md").write_text("x\n")
    one_error(
        capsys,
        ["run", FIG3, "--out", str(tmp_path / "notes.md" / "run"), *FAST],
        f"{tmp_path / 'notes.md'} is a file, not a folder",
    )


def test_a_long_name_is_cut_in_the_titles(tmp_path):
    from binsim_loop.plotting.base import TITLE_NAME_CHARS, title_text

    assert title_text("x" * 200) == "x" * (TITLE_NAME_CHARS - 1) + "…"
    assert title_text("a\nb") == "a b" and title_text("paper-fig2") == "paper-fig2"
