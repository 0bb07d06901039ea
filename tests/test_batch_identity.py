"""Run identity and no hidden state: a saved run is reused only for the same inputs, and a run
in a batch equals the same seed run alone, bit for bit, whatever the worker ran before."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from binsim_loop.cli import main
from binsim_loop.simulation.batch import BatchJob, StaleRuns, local_executor, run_batch
from binsim_loop.simulation.records import (
    STEP_COLUMNS,
    RecordError,
    RunRecord,
    load_saved,
    saved_document,
)
from binsim_loop.simulation.scene import run_scenario

ROOT = Path(__file__).resolve().parents[1]
FIG3 = ROOT / "scenarios" / "paper_fig3.toml"
OFFICE = ROOT / "scenarios" / "room_office.toml"
#: model mode, random strategy: fast runs whose results depend on the seed only
FAST = ("planner.strategy=random", "run.steps=3")
#: a cheap office: two steps, first-order reflections, no tail (the cue calibration still runs
#: in the room, and depends on the source position: the state that used to leak)
CHEAP_OFFICE = ("run.steps=2", "planner.horizon=1", "room.max_order=1", "room.tail=false")


def same_steps(a: RunRecord, b: RunRecord) -> bool:
    """``steps.csv`` of the two runs, compared exactly (NaN equal to NaN)."""
    return np.array_equal(np.array(a.step_rows(), float), np.array(b.step_rows(), float), True)


def test_record_round_trips_through_json(tmp_path):
    from binsim_loop.scenario import load_scenario

    record = run_scenario(load_scenario(FIG3, list(FAST))).record
    again = RunRecord.from_json(json.loads(json.dumps(record.to_json())))
    assert same_steps(record, again) and again.identity == record.identity
    assert len(record.step_rows()[0]) == len(STEP_COLUMNS)
    path = tmp_path / "run.json"
    path.write_text(saved_document(record))
    assert same_steps(load_saved(path), record)


@pytest.mark.parametrize(
    "damage",
    [
        lambda text: text[: len(text) // 2],  # truncated
        lambda text: "",  # empty
        lambda text: "\x89\xff\x00garbage",  # random bytes
        lambda text: json.dumps({"record": {}, "sha256": "0"}),  # keys missing
        lambda text: text.replace('"entropy": [', '"entropy": [NaN, ', 1),  # numbers altered
    ],
)
def test_a_damaged_saved_run_is_refused(tmp_path, damage):
    from binsim_loop.scenario import load_scenario

    record = run_scenario(load_scenario(FIG3, list(FAST))).record
    path = tmp_path / "run.json"
    path.write_text(damage(saved_document(record)), encoding="utf-8", errors="surrogateescape")
    with pytest.raises(RecordError):
        load_saved(path)


def test_a_damaged_saved_run_is_recomputed_not_reused(tmp_path, capsys):
    from concurrent.futures import ThreadPoolExecutor

    jobs = [BatchJob(str(FIG3), FAST, s, "t") for s in (1, 2)]
    with ThreadPoolExecutor(1) as pool:
        first = run_batch(jobs, tmp_path, pool).records
    path = tmp_path / "runs" / jobs[0].filename
    path.write_text(path.read_text().replace("-", "+", 3))
    with ThreadPoolExecutor(1) as pool:
        outcome = run_batch(jobs, tmp_path, pool)
    assert (outcome.reused, outcome.computed) == (1, 1)
    assert all(same_steps(a, b) for a, b in zip(first, outcome.records, strict=True))


def test_changed_inputs_are_refused_or_recomputed(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    shutil.copy(FIG3, scenario)
    out = tmp_path / "mc"
    base = ["montecarlo", str(scenario), "--runs", "2", "--out", str(out), "--jobs", "1"]
    args = [*base, "--quiet", *[f"--set={o}" for o in FAST]]
    assert main(args) == 0
    runs = (out / "runs.csv").read_text()
    # a changed --set
    assert main([*args, "--set=planner.itd_noise_us=3000"]) == 2
    err = capsys.readouterr().err
    assert "planner.itd_noise_us" in err and "--recompute" in err and err.count("\n") == 1
    # the scenario file's content changed, same path and --set
    text = scenario.read_text()
    scenario.write_text(text.replace("itd_noise_us = 30.0", "itd_noise_us = 300.0"))
    assert "itd_noise_us = 300.0" in scenario.read_text()
    assert main(args) == 2
    assert "planner.itd_noise_us: 30.0 in the saved run, 300.0 now" in capsys.readouterr().err
    # asked to, it recomputes: new numbers, every run replaced
    assert main([*args, "--recompute"]) == 0
    assert (out / "runs.csv").read_text() != runs
    assert main(args) == 0  # and the folder now holds the new inputs' runs


def test_an_interrupted_recompute_says_which_saved_runs_are_replaced(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from binsim_loop.errors import Interrupted

    jobs = [BatchJob(str(FIG3), FAST, s, "t") for s in (1, 2, 3)]
    with ThreadPoolExecutor(1) as pool:
        run_batch(jobs, tmp_path, pool)
    before = {p.name: p.read_text() for p in (tmp_path / "runs").iterdir()}
    changed = [BatchJob(str(FIG3), (*FAST, "planner.itd_noise_us=300"), s, "t") for s in (1, 2, 3)]

    def stop_after_one(done, total, reused=0):
        if done == 1:
            raise KeyboardInterrupt

    message = r"1 of 3 runs are saved .* \(1 of them replace saved runs of other inputs; 2 such"
    with pytest.raises(Interrupted, match=message), ThreadPoolExecutor(1) as pool:
        run_batch(changed, tmp_path, pool, stop_after_one, recompute=True)
    after = {p.name: p.read_text() for p in (tmp_path / "runs").iterdir()}
    assert sorted(after) == sorted(before)  # nothing removed up front
    assert sum(after[name] != before[name] for name in before) == 1


def test_compare_with_a_changed_set_is_refused(tmp_path, capsys):
    out = tmp_path / "cmp"
    args = ["compare", str(FIG3), "--strategies", "static", "--runs", "2", "--out", str(out)]
    args += ["--quiet", "--jobs", "1", "--set=run.steps=2"]
    assert main(args) == 0
    assert main([*args, "--set=planner.itd_noise_us=3000"]) == 2
    assert "planner.itd_noise_us" in capsys.readouterr().err


@pytest.mark.slow
def test_run_alone_equals_run_in_a_batch_on_a_reused_local_worker(tmp_path):
    """One worker process serves a batch of another source position first."""
    from binsim_loop.scenario import load_scenario

    other = (*CHEAP_OFFICE, "source.position=[1.5,1.5]")
    mine = (*CHEAP_OFFICE, "source.position=[0.4,0.6]")
    with local_executor(1) as pool:
        run_batch([BatchJob(str(OFFICE), other, 1, "a")], tmp_path / "a", pool)
        batch = run_batch([BatchJob(str(OFFICE), mine, 1, "b")], tmp_path / "b", pool).records
    alone = run_scenario(load_scenario(OFFICE, [*mine, "seed=1"])).record
    assert same_steps(batch[0], alone)


@pytest.mark.slow
def test_run_alone_equals_run_in_a_batch_on_a_reused_dask_worker(tmp_path):
    distributed = pytest.importorskip("distributed")
    from binsim_loop.scenario import load_scenario

    other = (*CHEAP_OFFICE, "source.position=[1.5,1.5]")
    mine = (*CHEAP_OFFICE, "source.position=[0.4,0.6]")
    with (
        distributed.LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=True,
            protocol="tcp",
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        pool = client.get_executor()
        run_batch([BatchJob(str(OFFICE), other, 1, "a")], tmp_path / "a", pool)
        batch = run_batch([BatchJob(str(OFFICE), mine, 1, "b")], tmp_path / "b", pool).records
    alone = run_scenario(load_scenario(OFFICE, [*mine, "seed=1"])).record
    assert same_steps(batch[0], alone)


def test_stale_runs_name_the_first_key_that_differs(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as pool:
        run_batch([BatchJob(str(FIG3), FAST, 1, "t")], tmp_path, pool)
        changed = (*FAST, "filter.q_std_m=0.01")
        with pytest.raises(
            StaleRuns, match="scenario.filter.q_std_m: 0.0 in the saved run, 0.01 now"
        ):
            run_batch([BatchJob(str(FIG3), changed, 1, "t")], tmp_path, pool)
