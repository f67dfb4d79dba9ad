"""Every executor gives bit-identical sweep files (Dask through a LocalCluster)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from mgsim.sweep import make_plan, run_sweep
from mgsim.sweep.executors import choose

pytest.importorskip("dask.distributed")


def _datasets(path: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path) as f:
        f.visititems(
            lambda name, obj: (
                out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None
            )
        )
    return out


@pytest.mark.slow
def test_serial_process_and_dask_are_bit_identical(root: Path, tmp_path: Path) -> None:
    plan = make_plan(
        root / "scenarios" / "three_dg.yaml",
        "0:1:0.2",
        params=("controller.K_i=20,25",),
        sets=("simulation.horizon=0.55",),
    )
    files = {}
    for name in ("serial", "process", "dask"):
        with warnings.catch_warnings():
            # distributed's LocalCluster may warn about ports and worker memory; only those
            warnings.filterwarnings("ignore", category=UserWarning, module="distributed")
            run_sweep(plan, tmp_path / name, name, workers=2, batch_size=4, figures=False)
        files[name] = _datasets(tmp_path / name / "sweep.h5")
    ref = files["serial"]
    assert ref["points/status"].tolist() == [1] * 12
    for name in ("process", "dask"):
        assert files[name].keys() == ref.keys()
        for key, value in ref.items():
            np.testing.assert_array_equal(files[name][key], value, err_msg=f"{name}: {key}")


def test_auto_uses_processes_only_when_it_pays() -> None:
    assert choose("auto", 10, 2) == "serial"
    assert choose("auto", 1001, 2) == "process"
    assert choose("auto", 1001, 1) == "serial"
    assert choose("dask", 3, 2) == "dask"


@pytest.mark.slow
def test_the_process_executor_shares_the_batches_with_this_process(
    root: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--workers 2``: one spawned worker and this process; every batch once, results
    identical to the serial executor's, and both did some of the work."""
    import mgsim.sweep.executors as executors
    import mgsim.sweep.local_pool as local_pool
    from mgsim.sweep.records import BatchJob, BatchResult
    from mgsim.sweep.run import make_jobs

    plan = make_plan(root / "scenarios" / "three_dg.yaml", "0:1:0.025")  # 41 points, 2.5 s
    jobs = make_jobs(plan, list(range(len(plan.points))), batch_size=1)
    here: list[int] = []
    original = local_pool.run_here

    def spy(job: BatchJob) -> BatchResult:
        here.append(job.indices[0])
        return original(job)

    monkeypatch.setattr(local_pool, "run_here", spy)
    with executors.start("process", 2) as ex, ex.run(jobs) as results:
        got = {r.points[0].index: r for r in results}
    assert ex.workers == 2
    assert sorted(got) == list(range(len(jobs)))  # every batch once
    assert 0 < len(here) < len(jobs), here  # this process and the spawned worker both ran
    for job in jobs[:: len(jobs) // 5]:
        want = original(job).points[0]
        assert got[job.indices[0]].points[0].metrics == want.metrics


@pytest.mark.slow
def test_a_process_sweep_draws_its_figures_in_two_processes(root: Path, tmp_path: Path) -> None:
    from mgsim.sweep.records import METRICS

    plan = make_plan(
        root / "scenarios" / "three_dg.yaml", "0:1:0.25", sets=("simulation.horizon=0.55",)
    )
    outcome = run_sweep(plan, tmp_path, "process", workers=2, batch_size=2)
    pngs = [p for p in outcome.files if p.suffix == ".png"]
    assert [p.stem for p in pngs] == list(METRICS)  # every metric, in order, none twice
    assert all(p.stat().st_size > 1000 for p in pngs)


def _live_workers() -> list[Any]:
    """Child processes still running at the OS level. ``multiprocessing.active_children()``
    can keep listing a killed worker when the pool's manager thread reaped it first (two
    threads wait on one child: the loser never sees its exit status), so each listed child
    is looked up by pid (gone, or a zombie waiting only for its exit status, is not running).
    """
    import multiprocessing

    alive = []
    for child in multiprocessing.active_children():
        try:
            with open(f"/proc/{child.pid}/stat", encoding="ascii") as fh:
                state = fh.read().rsplit(")", 1)[-1].split()[0]
        except OSError:  # no such process
            continue
        if state != "Z":
            alive.append(child)
    return alive


@pytest.mark.slow
def test_a_warm_pool_is_taken_over_or_stopped(root: Path, tmp_path: Path) -> None:
    """The pool started while a sweep is validated: ``start`` takes it (no second pool);
    a sweep refused after it started leaves no worker behind."""

    from typer.testing import CliRunner

    import mgsim.sweep.executors as executors
    from mgsim.cli import app
    from mgsim.sweep.local_pool import WarmPool

    warm = WarmPool(2)
    pool = warm.pool
    with executors.start("process", 2, warm=warm) as ex:
        assert ex.local is pool and warm.pool is None  # taken over, not a new one
    warm.close()  # nothing left to stop
    assert not _live_workers()
    other = WarmPool(3)  # a size the sweep does not ask for: not taken
    with executors.start("process", 2, warm=other) as ex:
        assert ex.local is not other.pool
    other.close()
    assert not _live_workers()
    # validation fails after the point count started the pool: exit 2, no worker left
    bad = ["sweep", "three_dg", "--param", "controller.K_v=-1:-0.5:0.0025", "-o", str(tmp_path)]
    res = CliRunner().invoke(app, [*bad, "--executor", "process", "--workers", "2"])
    assert res.exit_code == 2, res.output
    assert not _live_workers()
