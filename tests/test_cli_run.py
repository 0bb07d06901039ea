"""``binsim-loop run`` and ``figures`` and ``compare``: outputs whole, reproducible, errors clear."""

import csv
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from binsim_loop.cli import main
from binsim_loop.simulation.figures import FIG3_CONFIGS, fig3_tables
from binsim_loop.simulation.records import load_saved

ROOT = Path(__file__).resolve().parents[1]
FIG2 = str(ROOT / "scenarios" / "paper_fig2.toml")
FIG3 = str(ROOT / "scenarios" / "paper_fig3.toml")
OUTPUTS = ("binaural.wav", "steps.csv", "summary.json", "trajectory.png", "entropy.png")


def test_audio_run_writes_everything_and_repeats_exactly(tmp_path, capsys):
    args = ["run", FIG2, "--set", "run.steps=3", "--set", "planner.horizon=2"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert "entropy went from" in capsys.readouterr().out
    for name in OUTPUTS:
        assert (tmp_path / "a" / name).is_file()
    assert main([*args, "--out", str(tmp_path / "b"), "--quiet"]) == 0
    a = (tmp_path / "a" / "steps.csv").read_text()
    assert a == (tmp_path / "b" / "steps.csv").read_text()
    rows = list(csv.DictReader(a.splitlines()))
    assert [int(r["k"]) for r in rows] == [0, 1, 2, 3]
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    for key in (
        "final_error_m",
        "final_entropy_nats",
        "front_back_correct",
        "planner_ms_median",
        "wall_s",
    ):
        assert key in summary
    assert summary["scenario"]["planner"]["horizon"] == 2 and summary["seed"] == 1
    # the csv's estimate and error agree with each other and with the source
    last = rows[-1]
    err = np.hypot(float(last["est_y"]) - 1.5, float(last["est_z"]) - 1.5)
    assert err == pytest.approx(float(last["error_m"]))
    assert summary["final_error_m"] == pytest.approx(err)


def test_model_run_has_no_wav(tmp_path):
    assert main(["run", FIG3, "--out", str(tmp_path), "--quiet"]) == 0
    assert not (tmp_path / "binaural.wav").exists() and (tmp_path / "steps.csv").is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "planner.strategy=greedy"], "planner.strategy: must be one of"),
        (
            ["--set", "run.measurement=model", "--set", "prior.kind=listen"],
            "prior.kind: model mode",
        ),
        (["--set", "run.listen_s=2"], "run.listen_s: must be <= run.dt"),
        (["--set", "nosuch=1"], "unknown key nosuch"),
    ],
)
def test_run_bad_input_exit_2(tmp_path, capsys, args, message):
    assert main(["run", FIG2, "--out", str(tmp_path / "o"), "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "o" / "summary.json").exists()


def test_paired_differences_against_numpy():
    from binsim_loop.simulation.figures import paired_differences

    rng = np.random.default_rng(3)
    a = [SimpleNamespace(seed=s, belief_entropy=rng.normal(size=8)) for s in range(50)]
    b = [SimpleNamespace(seed=s, belief_entropy=rng.normal(size=8)) for s in range(50)]
    d = np.array([x.belief_entropy[7] - y.belief_entropy[7] for x, y in zip(a, b, strict=True)])
    got = paired_differences(a, b, 7)
    assert got["mean_nats"] == pytest.approx(d.mean())
    assert got["ci95_nats"] == pytest.approx(1.959964 * d.std(ddof=1) / np.sqrt(50), rel=1e-6)
    with pytest.raises(ValueError, match="same seeds"):
        paired_differences(a, b[::-1], 7)


def test_fig3_tables_against_numpy():
    rng = np.random.default_rng(0)
    by_label = {
        f"fig3_{k}": [SimpleNamespace(seed=s, belief_entropy=rng.normal(size=8)) for s in range(9)]
        for k in FIG3_CONFIGS
    }
    (_, run_rows), (_, stat_rows) = fig3_tables(by_label)
    assert len(run_rows) == 27
    h = np.array([r.belief_entropy for r in by_label["fig3_N2"]])
    row = next(r for r in stat_rows if r[0] == "fig3_N2" and r[1] == 5)
    assert row[2] == pytest.approx(h[:, 5].mean()) and row[5] == pytest.approx(np.median(h[:, 5]))


def test_compare_table(tmp_path):
    out = tmp_path / "cmp"
    assert (
        main(
            [
                "compare",
                FIG3,
                "--strategies",
                "nstep:1,static",
                "--runs",
                "3",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    rows = list(csv.DictReader((out / "comparison.csv").read_text().splitlines()))
    assert [r["strategy"] for r in rows] == ["nstep:1", "static"]
    assert float(rows[0]["final_entropy_nats_mean"]) < float(rows[1]["final_entropy_nats_mean"])
    assert "Schymura" in (out / "comparison.md").read_text()
    assert (out / "comparison.png").is_file()


def test_compare_bad_strategy(tmp_path, capsys):
    assert main(["compare", FIG3, "--strategies", "nstep", "--out", str(tmp_path), "--quiet"]) == 2
    assert "--strategies" in capsys.readouterr().err


@pytest.mark.slow
def test_figures_command_writes_every_figure_and_its_data(tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["figures", "--out", str(out), "--runs", "3", "--jobs", "2"]) == 0
    assert "Mean entropy at k = 7" in capsys.readouterr().out
    for name in ("fig2a_trajectories", "fig2b_entropy", "fig3_entropy_boxplots"):
        assert (out / f"{name}.png").is_file()
    runs = list(csv.DictReader((out / "fig3_entropy_runs.csv").read_text().splitlines()))
    assert len(runs) == 18  # 3 runs, 3 horizons, 2 rewards
    # k = 1: no spread within a horizon (the first control ignores the measurements)
    for reward in ("paper", "filter"):
        for config in ("N1", "N2", "N7_open_loop"):
            k1 = {r["entropy_k1_nats"] for r in runs if r["config"] == f"fig3_{reward}_{config}"}
            assert len(k1) == 1
    # the N = 7 plan's predicted J_7, recomputed from the prior, is what the planner promised
    saved = [load_saved(p) for p in sorted((out / "runs").glob("fig3_*_N7_open_loop_*.json"))]
    predictions = list(csv.DictReader((out / "fig3_predictions.csv").read_text().splitlines()))
    for row in (r for r in predictions if r["k"] == "7"):
        promised = {
            rec.expected_entropy[0] for rec in saved if rec.label.split("_")[1] == row["reward"]
        }
        assert len(promised) == 1 and float(row["predicted_nats"]) == pytest.approx(
            promised.pop(), abs=1e-9
        )
    pairs = list(csv.DictReader((out / "fig3_paired_differences.csv").read_text().splitlines()))
    assert {p["pair"] for p in pairs} >= {"N7_open_loop - N1", "N2 - N1"}
    entropy = list(csv.DictReader((out / "fig2b_entropy.csv").read_text().splitlines()))
    assert (
        len(entropy) == 26
        and float(entropy[-1]["entropy_N3_nats"]) < float(entropy[0]["entropy_N3_nats"]) - 2.5
    )
    figures = json.loads((out / "figures.json").read_text())
    assert figures["fig3_protocol"] == "the source drawn from the prior for every run"
    first = figures["this_call"]
    assert (first["fig3"]["runs_computed"], first["fig3"]["runs_read"]) == (18, 0)
    assert (first["fig2"]["runs_computed"], first["fig2"]["runs_read"]) == (4, 0)
    assert first["fig2"]["compute_s"] > 0
    # a call that finds every run saved says what it did: read them, computed nothing
    assert main(["figures", "--out", str(out), "--runs", "3", "--jobs", "2"]) == 0
    said = capsys.readouterr().out
    assert "Fig. 2: 0 runs computed in 0.0 s, 4 read from disk in" in said
    assert "18 read from disk" in said
    again = json.loads((out / "figures.json").read_text())["this_call"]
    assert again["fig3"] == {**again["fig3"], "runs_computed": 0, "compute_s": 0.0, "runs_read": 18}


@pytest.mark.slow
def test_figures_with_the_grid_belief_pair_it_with_the_srukf(tmp_path, capsys):
    out = tmp_path / "figs"
    argv = ["figures", "--out", str(out), "--runs", "3", "--jobs", "2", "--rewards", "filter"]
    assert main([*argv, "--fig3-filters", "grid,gmukf"]) == 0
    said = capsys.readouterr().out
    assert "reward filter, grid belief:" in said and "reward filter, gmukf belief:" in said
    saved = {}
    for path in (out / "runs").glob("fig3_*.json"):
        record = load_saved(path)
        saved.setdefault(record.label, []).append(record)
    assert {r.belief for r in saved["fig3_grid_filter_N1"]} == {"grid"}
    assert {r.belief for r in saved["fig3_filter_N1"]} == {"gmukf"}
    pairs = list(csv.DictReader((out / "fig3_paired_differences.csv").read_text().splitlines()))
    row = next(
        p
        for p in pairs
        if p["group"] == "grid - gmukf" and p["pair"] == "filter N2" and p["k"] == "7"
    )
    grid = sorted(saved["fig3_grid_filter_N2"], key=lambda r: r.seed)
    srukf = sorted(saved["fig3_filter_N2"], key=lambda r: r.seed)
    d = [g.belief_entropy[7] - s.belief_entropy[7] for g, s in zip(grid, srukf, strict=True)]
    assert float(row["mean_difference_nats"]) == pytest.approx(np.mean(d), abs=1e-12)
    figures = json.loads((out / "figures.json").read_text())
    assert figures["fig3_filters"] == ["gmukf", "grid"]
    predictions = list(csv.DictReader((out / "fig3_predictions.csv").read_text().splitlines()))
    assert {p["reward"] for p in predictions} == {"filter", "filter (grid)"}


def test_figures_refuses_an_unknown_belief(tmp_path, capsys):
    argv = ["figures", "--out", str(tmp_path / "f"), "--fig3-filters", "gmukf,kalman"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--fig3-filters" in err and err.count("\n") == 1


def test_a_run_nearing_the_source_is_scaled_down_not_clipped():
    """The start's gain holds while the ears stay within it; a louder peak (the head walked up
    to the source) lowers the gain to put that peak at -1 dBFS."""
    from binsim_loop.audio.wav import PEAK_LEVEL
    from binsim_loop.cli.run import run_wav_gain
    from binsim_loop.scenario import load_scenario

    scenario = load_scenario(ROOT / "scenarios" / "paper_fig2.toml")
    quiet = np.full((2, 100), 1e-6)
    start_gain = run_wav_gain(scenario, 0.0, quiet)
    assert start_gain * 1e-6 < PEAK_LEVEL  # the fixed rule
    loud = quiet.copy()
    loud[1, 50] = -10.0 / start_gain  # ten times full scale at the start's gain
    gain = run_wav_gain(scenario, 0.0, loud)
    assert gain * 10.0 / start_gain == pytest.approx(PEAK_LEVEL, rel=1e-12)
    assert gain < start_gain
