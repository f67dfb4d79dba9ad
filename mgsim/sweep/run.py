"""Run a planned sweep: batches out to an executor, finished points into the sweep file."""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import TypeVar

import h5py

import mgsim.sweep.report as report
import mgsim.sweep.store as store
from mgsim.sweep.executors import execute
from mgsim.sweep.plan import SweepPlan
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


def make_jobs(plan: SweepPlan, indices: list[int], batch_size: int = BATCH_SIZE) -> list[BatchJob]:
    """Cut the points ``indices`` (in grid order) into batches of ``batch_size``."""
    return [
        BatchJob(
            tuple(chunk),
            tuple(plan.scenarios[i] for i in chunk),
            plan.series_stride,
        )
        for chunk in (indices[a : a + batch_size] for a in range(0, len(indices), batch_size))
    ]


class _Interrupt:
    """Ctrl-C as a request: it stops the sweep while it waits for a batch (at once) or after
    the batch being written, never in the middle of writing one. (A ``KeyboardInterrupt``
    raised inside h5py's clean-up callbacks would be swallowed, and one raised between two
    datasets of a batch would leave it half written.)"""

    def __init__(self) -> None:
        self.requested = False
        self.waiting = False

    def handler(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True
        if self.waiting:
            raise KeyboardInterrupt

    def between(self, results: Iterator[T]) -> Iterator[T]:
        """``results``, stopping with ``KeyboardInterrupt`` once Ctrl-C was pressed."""
        while True:
            self.waiting = True
            try:
                if self.requested:
                    raise KeyboardInterrupt
                item = next(results, None)
            finally:
                self.waiting = False
            if item is None:
                return
            yield item
            if self.requested:
                raise KeyboardInterrupt


@contextlib.contextmanager
def _interruptible() -> Iterator[_Interrupt]:
    """Install :class:`_Interrupt`'s SIGINT handler (main thread, default handler only)."""
    guard = _Interrupt()
    own = (
        threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    if own:
        signal.signal(signal.SIGINT, guard.handler)
    try:
        yield guard
    finally:
        if own:
            signal.signal(signal.SIGINT, signal.default_int_handler)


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
) -> SweepOutcome:
    """Run every pending point of ``plan`` and write ``folder/sweep.h5``, ``summary.csv`` and
    the figures.

    ``progress(n)`` is called with the number of points each finished batch adds. On
    ``KeyboardInterrupt`` the finished points stay in the file (and in ``summary.csv``), the
    file is marked incomplete and the interrupt is re-raised.

    Raises
    ------
    ResumeError
        With ``resume`` and an existing file of another sweep.
    """
    t0 = time.perf_counter()
    h5 = folder / store.FILE_NAME
    todo = list(range(len(plan.points)))
    if resume and h5.exists():
        left = store.pending(h5, plan)
        if isinstance(left, str):
            raise ResumeError(f"{h5}: cannot resume: {left}")
        todo = left
    else:
        store.create(h5, plan, batch_size)
    skipped = len(plan.points) - len(todo)
    engine, failures = 0.0, []
    try:
        with h5py.File(h5, "r+") as f, _interruptible() as stop:
            jobs = make_jobs(plan, todo, batch_size)
            with execute(jobs, executor, workers, scheduler) as results:
                for batch in stop.between(results):
                    store.write_points(f, batch.points, batch.engine_seconds)
                    engine += batch.engine_seconds
                    failures += [(p.index, p.error) for p in batch.points if not p.ok]
                    if progress is not None:
                        progress(len(batch.points))
            complete = store.finish(f)
    finally:
        files = [h5, report.write_summary(h5, folder / "summary.csv")]
    if figures:
        files += report.write_figures(h5, folder)
    return SweepOutcome(
        points=len(plan.points),
        run=len(todo),
        skipped=skipped,
        failed=len(failures),
        complete=complete,
        engine_seconds=engine,
        wall_seconds=time.perf_counter() - t0,
        files=tuple(files),
        failures=tuple(sorted(failures)),
    )
