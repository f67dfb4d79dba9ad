"""Engine time on a busy machine against an idle one (run by ``make bench``).

A run must not get slower when other processes use the cores. With BLAS on one thread per
core (OpenBLAS's default) small matrix products synchronize the threads on every call, and a
busy core stalls them all; :mod:`mgsim.threads` caps the count by problem size. Measured here,
in the same run:

1. The 3-DG 2.5 s run of scenarios/three_dg.yaml (model built once): median wall time of
   ``simulate`` with every core idle and with every core busy (one pure-Python busy-loop
   process per core), with mgsim's limit and with the old behaviour (``MGSIM_BLAS_THREADS``
   set to BLAS's default count, so nothing is limited); the busy / idle ratio of each.
2. With ``--grid`` (not run by ``make bench``: minutes): the 100-DG grid of bench_engine.py
   (760 states), the same on one thread, on BLAS's default count and with mgsim's choice
   (which reads the free cores), fewer repeats.

Prints times and ratios (the machine may be shared: compare ratios measured in one run).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from multiprocessing.synchronize import Event, Semaphore
from pathlib import Path

import numpy as np
from bench_engine import grid_scenario

from mgsim.api import Model, build_model, load_scenario, simulate
from mgsim.threads import ENV_VAR, blas_threads_for, cores, current_blas_threads

ROOT = Path(__file__).resolve().parent.parent


def busy_loop(started: Semaphore, stop: Event) -> None:
    """Keep one core busy with pure-Python work until ``stop`` is set."""
    started.release()
    x = 0
    while not stop.is_set():
        for i in range(100_000):
            x += i


@contextmanager
def busy_cores(n: int) -> Iterator[None]:
    """Run the block with ``n`` busy-loop processes (one per core to fill)."""
    ctx = mp.get_context("spawn")
    started, stop = ctx.Semaphore(0), ctx.Event()
    procs = [ctx.Process(target=busy_loop, args=(started, stop), daemon=True) for _ in range(n)]
    for p in procs:
        p.start()
    try:
        for _ in procs:
            started.acquire()
        time.sleep(0.3)  # let them settle into the loop
        yield
    finally:
        stop.set()
        for p in procs:
            p.join()


@contextmanager
def blas_cap(threads: int | None) -> Iterator[None]:
    """Run the block with ``MGSIM_BLAS_THREADS`` set to ``threads`` (None: unset, mgsim's
    size rule)."""
    old = os.environ.pop(ENV_VAR, None)
    if threads is not None:
        os.environ[ENV_VAR] = str(threads)
    try:
        yield
    finally:
        os.environ.pop(ENV_VAR, None)
        if old is not None:
            os.environ[ENV_VAR] = old


def median_times(model: Model, configs: dict[str, int | None], repeats: int) -> dict[str, float]:
    """Median wall time of ``simulate`` [s] per configuration (label -> ``MGSIM_BLAS_THREADS``)
    over ``repeats`` runs, after one warm-up run each; the configurations take turns, so that
    other load on a shared machine falls on all of them alike."""
    times: dict[str, list[float]] = {label: [] for label in configs}
    for k in range(repeats + 1):
        for label, threads in configs.items():
            with blas_cap(threads):
                t0 = time.perf_counter()
                simulate(model)
                if k > 0:
                    times[label].append(time.perf_counter() - t0)
    return {label: float(np.median(t)) for label, t in times.items()}


def measure(
    model: Model, configs: dict[str, int | None], repeats: int
) -> dict[str, tuple[float, float]]:
    """``(idle, busy)`` median times [s] per configuration (label -> ``MGSIM_BLAS_THREADS``)."""
    idle = median_times(model, configs, repeats)
    with busy_cores(cores()):
        busy = median_times(model, configs, repeats)
    return {label: (idle[label], busy[label]) for label in configs}


def report(title: str, rows: dict[str, tuple[float, float]], unit: float, name: str) -> None:
    """Print the idle and busy times [``name``] and their ratio per configuration."""
    print(title)
    for label, (idle, busy) in rows.items():
        print(
            f"  {label:34s} idle {idle / unit:8.1f} {name}, busy {busy / unit:8.1f} {name}, "
            f"busy / idle {busy / idle:5.2f}"
        )


def main() -> None:
    default = current_blas_threads()
    n_cores = cores()
    print(
        f"{n_cores} cores; BLAS default {default} threads; busy = {n_cores} busy-loop "
        f"processes (one per core)"
    )
    m3 = build_model(load_scenario(ROOT / "scenarios" / "three_dg.yaml"))
    rows = measure(
        m3,
        {
            f"mgsim limit ({blas_threads_for(m3.size)} thread)": None,
            f"old: no limit ({default} threads)": default,
        },
        repeats=9,
    )
    report(f"3-DG 2.5 s ({m3.size} states), median of 9:", rows, 1e-3, "ms")
    (li, lb), (oi, ob) = rows.values()
    print(f"  old / limited: idle {oi / li:.1f} x, busy {ob / lb:.1f} x")

    if "--grid" not in sys.argv[1:]:
        return
    big = build_model(load_scenario("grid100.yaml", grid_scenario()))
    rows = measure(
        big,
        {
            "1 thread": 1,
            f"{default} threads (BLAS default)": default,
            "mgsim choice (free cores)": None,
        },
        repeats=3,
    )
    report(f"100-DG grid 2.5 s ({big.size} states), median of 3:", rows, 1.0, "s")


if __name__ == "__main__":
    main()
