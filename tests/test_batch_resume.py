"""Batches: resumable (no finished run recomputed), deterministic, and the same on Dask."""

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from binsim_loop.cli import main
from binsim_loop.simulation.batch import BatchJob, run_batch, run_one
from binsim_loop.simulation.records import load_saved
from binsim_loop.simulation.stats import entropy_quantiles, summary_statistics

ROOT = Path(__file__).resolve().parents[1]
FIG3 = str(ROOT / "scenarios" / "paper_fig3.toml")
#: model mode, random strategy: fast runs whose results depend on the seed only
OVERRIDES = ("planner.strategy=random", "run.steps=4")


def jobs(n, first=1):
    return [BatchJob(FIG3, OVERRIDES, first + i, "t") for i in range(n)]


def test_interrupted_batch_resumes_without_recomputing(tmp_path):
    class Interrupt(Exception):
        pass

    def stop_after_three(done, total, reused=0):
        if done == 3:
            raise Interrupt  # like a failure while the batch runs

    with ThreadPoolExecutor(1) as pool, pytest.raises(Interrupt):
        run_batch(jobs(6), tmp_path, pool, progress=stop_after_three)
    saved = sorted((tmp_path / "runs").glob("*.json"))
    assert len(saved) == 3
    before = {p.name: p.stat().st_mtime_ns for p in saved}

    ran = []

    class Counting(ThreadPoolExecutor):
        def submit(self, fn, job):
            ran.append(job.seed)
            return super().submit(fn, job)

    with Counting(2) as pool:
        outcome = run_batch(jobs(6), tmp_path, pool)
    assert sorted(ran) == [4, 5, 6]  # only the missing runs
    assert (outcome.reused, outcome.computed) == (3, 3)
    assert [r.seed for r in outcome.records] == [1, 2, 3, 4, 5, 6]
    assert {p.name: p.stat().st_mtime_ns for p in saved} == before  # finished runs untouched


def test_a_run_is_a_function_of_its_seed(tmp_path):
    a = run_one(jobs(1, first=9)[0])
    b = run_one(jobs(1, first=9)[0])
    np.testing.assert_array_equal(a.entropy, b.entropy)
    np.testing.assert_array_equal(a.pose, b.pose)


def test_statistics_against_numpy():
    records = [run_one(j) for j in jobs(5)]
    columns, rows = entropy_quantiles(records)
    h = np.array([r.entropy for r in records])
    assert columns[2] == "mean_nats"
    np.testing.assert_allclose([row[2] for row in rows], h.mean(axis=0))
    np.testing.assert_allclose([row[5] for row in rows], np.median(h, axis=0))
    stats = summary_statistics(records)
    assert stats["final_error_m_median"] == pytest.approx(
        np.median([r.final_error_m for r in records])
    )


def test_montecarlo_command_and_its_resume(tmp_path, capsys):
    out = tmp_path / "mc"
    args = ["montecarlo", FIG3, "--runs", "4", "--out", str(out), "--jobs", "2", "--quiet"]
    args += [f"--set={o}" for o in OVERRIDES]
    assert main(args) == 0
    first = (out / "runs.csv").read_text()
    assert len(first.strip().splitlines()) == 5
    for name in ("entropy_per_step.csv", "summary.json", "montecarlo.png"):
        assert (out / name).is_file()
    assert main(args) == 0
    assert (out / "runs.csv").read_text() == first


def test_dask_cluster_runs_the_same_batch(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        out = tmp_path / "dask"
        args = [
            "montecarlo",
            FIG3,
            "--runs",
            "3",
            "--out",
            str(out),
            "--scheduler",
            cluster.scheduler_address,
            "--quiet",
            *[f"--set={o}" for o in OVERRIDES],
        ]
        assert main(args) == 0
    local = [
        run_one(j)
        for j in [BatchJob(str(Path(FIG3).resolve()), OVERRIDES, s, "run") for s in (1, 2, 3)]
    ]
    remote = [load_saved(p) for p in sorted((out / "runs").glob("*.json"))]
    for a, b in zip(remote, local, strict=True):
        np.testing.assert_array_equal(a.entropy, b.entropy)


def testexpected_identities_equal_each_jobs_own():
    """The batch derives the identities of jobs that differ only in their seed from one loaded
    scenario; each must equal the identity of that job's own scenario, loaded alone."""
    from binsim_loop.simulation.batch import expected_identities
    from binsim_loop.simulation.scene import run_identity

    batch = [
        *jobs(3, first=5),
        BatchJob(FIG3, OVERRIDES, 7, "other"),
        BatchJob(FIG3, ("planner.horizon=1", "run.steps=3"), 7, "n1"),
        BatchJob(FIG3, ("planner.horizon=1", "run.steps=3"), 2**40, "n1"),
    ]
    expected = expected_identities(batch)
    for job in batch:
        scenario = job.load()
        alone = run_identity(scenario, job.describe(scenario))
        assert expected[job.filename] == alone
        assert expected[job.filename].first_difference(alone) is None
