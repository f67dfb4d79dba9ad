"""Run a planned sweep: batches out to an executor, finished points into the sweep file."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import mgsim.interrupts as interrupts
import mgsim.sweep.report as report
import mgsim.sweep.store as store
from mgsim.sweep.chunks import ChunkPacking
from mgsim.sweep.executors import start
from mgsim.sweep.local_pool import Executor, WarmPool
from mgsim.sweep.plan import SweepPlan
from mgsim.sweep.records import METRICS
from mgsim.sweep.worker import BatchJob

T = TypeVar("T")

BATCH_SIZE = 32
"""Points per batch (fixed, so every executor runs the same batches)."""


class ResumeError(ValueError):
    """``--resume`` on a file that holds another sweep."""


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did: counts, times [s] and the files written."""

    points: int
    run: int
    skipped: int
    failed: int
    complete: bool
    engine_seconds: float
    wall_seconds: float
    files: tuple[Path, ...]
    failures: tuple[tuple[int, str], ...]
    diverging: tuple[int, ...] = ()
    """Points (of those run now) whose last stretch still grows (metric ``diverging``)."""
    phases: dict[str, float] = field(default_factory=dict)
    """Wall time of each phase [s]: ``start`` (the executor), ``points`` (running the
    points, writes included), ``writing`` (of which storing batches), ``summary`` and
    ``figures``."""
    spread: tuple[str, ...] = ()
    """Terminal lines of the distribution over the random axes (``distribution.csv``)."""


def make_jobs(
    plan: SweepPlan,
    indices: list[int],
    batch_size: int = BATCH_SIZE,
    chunking: tuple[int, int] | None = None,
) -> list[BatchJob]:
    """Cut the points ``indices`` (in grid order) into batches of ``batch_size``.

    ``chunking`` (points per series chunk, gzip level; :func:`mgsim.sweep.store.chunking`):
    a batch that covers one whole chunk is told so, and its worker compresses the chunk.
    """
    n = len(plan.points)
    jobs = []
    for a in range(0, len(indices), batch_size):
        chunk = indices[a : a + batch_size]
        packing = None
        if chunking is not None:
            rows, level = chunking
            first = chunk[0] - chunk[0] % rows
            if chunk == list(range(first, min(first + rows, n))):
                packing = ChunkPacking(first, rows, level)
        scenarios = tuple(plan.scenarios[i] for i in chunk)
        jobs.append(BatchJob(tuple(chunk), scenarios, plan.series_stride, packing))
    return jobs


def _between(results: Iterator[T]) -> Iterator[T]:
    """``results``, stopping with ``KeyboardInterrupt`` once Ctrl-C or SIGTERM arrived: at
    once while waiting for a batch, after the batch being written otherwise (the caller
    writes inside :func:`mgsim.interrupts.deferred`)."""
    while True:
        with interrupts.immediate():
            item = next(results, None)
        if item is None:
            return
        yield item
        interrupts.raise_if_requested()


def run_sweep(
    plan: SweepPlan,
    folder: Path,
    executor: str = "serial",
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    batch_size: int = BATCH_SIZE,
    progress: Callable[[int], None] | None = None,
    figures: bool = True,
    started: Callable[[Executor], None] | None = None,
    warm: WarmPool | None = None,
) -> SweepOutcome:
    """Run every pending point of ``plan`` and write ``folder/sweep.h5``, ``summary.csv`` and
    the figures.

    The executor is started (a Dask scheduler reached) before anything is written;
    ``started(executor)`` is then called with it (its real worker count). ``progress(n)`` is
    called with the number of points each finished batch adds. On ``KeyboardInterrupt``
    (Ctrl-C, SIGTERM) the finished points stay in the file (and in ``summary.csv``), the file
    is marked incomplete and the interrupt is re-raised; the workers are stopped at once.

    Raises
    ------
    ResumeError
        With ``resume`` and an existing file of another sweep.
    SchedulerError
        For a Dask ``scheduler`` that is malformed, unreachable or without workers (nothing
        is written).
    mgsim.atomic.DiskError
        When the disk cannot take the next batch: the points finished before stay in the
        file, which ``resume`` finishes (no ``summary.csv`` or figures are written).
    """
    t0 = time.perf_counter()
    h5 = folder / store.FILE_NAME
    todo, fresh = _pending(plan, h5, resume)
    phases: dict[str, float] = {}
    clock = time.perf_counter()
    run_on = executor if todo else "serial"
    spread: list[str] = []
    with interrupts.handled(), start(run_on, workers, scheduler, warm) as ex:
        phases["start"] = time.perf_counter() - clock
        if started is not None:
            started(ex)
        if fresh:
            store.create(h5, plan, batch_size)
        try:
            with _timed(phases, "points"):
                engine, failures, complete, growing = _run(
                    plan, h5, ex, todo, batch_size, progress, phases
                )
        except Exception:
            if interrupts.requested() is not None:  # e.g. a worker that got the signal too
                raise KeyboardInterrupt from None
            raise
        finally:
            if not store.abandoned(h5):
                with interrupts.cleaning_up(), _timed(phases, "summary"):
                    files = [h5, report.write_summary(h5, folder / "summary.csv")]
                    spread_file, spread = report.write_spread(h5, folder / "distribution.csv")
                    files += [spread_file] if spread_file is not None else []
        if figures:
            with _timed(phases, "figures"):
                files += _figures(ex, h5, folder)
    return SweepOutcome(
        points=len(plan.points),
        run=len(todo),
        skipped=len(plan.points) - len(todo),
        failed=len(failures),
        complete=complete,
        engine_seconds=engine,
        wall_seconds=time.perf_counter() - t0,
        files=tuple(files),
        failures=tuple(sorted(failures)),
        diverging=tuple(sorted(growing)),
        phases=phases,
        spread=tuple(spread),
    )


def _figures(ex: Executor, h5: Path, folder: Path) -> list[Path]:
    """The sweep's figures; with a local pool, one of its workers draws half of them while
    this process draws the rest (each imports the plotting library first)."""
    keys = list(METRICS)
    if ex.local is None or len(keys) < 2:
        return report.write_figures(h5, folder)
    mine = tuple(keys[0::2])
    rest = tuple(k for k in keys if k not in mine)
    theirs = ex.local.submit(report.write_figures, h5, folder, rest)
    ours = report.write_figures(h5, folder, mine)
    drawn = {p.stem: p for p in (*ours, *theirs.result())}
    return [drawn[k] for k in keys if k in drawn]


def _pending(plan: SweepPlan, h5: Path, resume: bool) -> tuple[list[int], bool]:
    """The points to run and whether the file is to be created (not resumed).

    Raises
    ------
    ResumeError
        With ``resume`` and an existing file of another sweep.
    """
    if not (resume and h5.exists()):
        return list(range(len(plan.points))), True
    left = store.pending(h5, plan)
    if isinstance(left, str):
        raise ResumeError(f"{h5}: cannot resume: {left}")
    return left, False


@contextlib.contextmanager
def _timed(phases: dict[str, float], key: str) -> Iterator[None]:
    """Add the wall time of the block to ``phases[key]`` [s] (also when it raises)."""
    clock = time.perf_counter()
    try:
        yield
    finally:
        phases[key] = phases.get(key, 0.0) + time.perf_counter() - clock


def _run(
    plan: SweepPlan,
    h5: Path,
    ex: Executor,
    todo: list[int],
    batch_size: int,
    progress: Callable[[int], None] | None,
    phases: dict[str, float],
) -> tuple[float, list[tuple[int, str]], bool, list[int]]:
    """Run the points ``todo`` on ``ex`` into the file ``h5``; return the engine time [s],
    the failures, whether the file is complete and the diverging points
    (``phases["writing"]``: the time spent storing batches [s])."""
    engine, failures, growing = 0.0, [], []
    phases["writing"] = 0.0
    with store.writing(h5) as f, interrupts.deferred():
        store.record_executor(f, ex.name, ex.workers)
        jobs = make_jobs(plan, todo, batch_size, store.chunking(f))
        with ex.run(jobs) as results:
            for batch in _between(results):
                with _timed(phases, "writing"):
                    store.check_space(f, batch.points, batch.chunks)
                    store.write_points(f, batch.points, batch.engine_seconds, batch.chunks)
                engine += batch.engine_seconds
                failures += [(p.index, p.error) for p in batch.points if not p.ok]
                growing += [p.index for p in batch.points if p.ok and p.metrics["diverging"] == 1]
                if progress is not None:
                    progress(len(batch.points))
        complete = store.finish(f)
    return engine, failures, complete, growing
