"""Sweep benchmark (run by ``make bench``): the 1,001-point ``--aij 0:1:0.001`` sweep of
scenarios/three_dg.yaml (3 DGs, 2.5 s, 25,000 control samples per point), three ways:

1. the batched engine (:func:`mgsim.engine.batched.simulate_batch`, batches of 32, one
   process, BLAS on one thread);
2. our single-point engine (:func:`mgsim.engine.run.simulate`) point by point;
3. scipy ``solve_ivp`` (LSODA, rtol 1e-8) restarted at every control sample, point by point:
   measured on 3 points and extrapolated to 1,001 (each point takes ~10 s or more).

Engine time is what ``simulate`` counts (steady state + propagation). Then the whole
``mgsim sweep`` command (start-up, validation, executor, metrics, HDF5, CSV, figures) is timed
as a subprocess. Times and ratios are measured in the same run (the machine may be shared).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_engine import lsoda_restarted
from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

from mgsim.assembly import build_model
from mgsim.engine.batched import simulate_batch
from mgsim.engine.run import simulate
from mgsim.results import Results
from mgsim.sweep import make_plan

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "three_dg.yaml"
VALUES = "0:1:0.001"
IVP_POINTS = 3


def main() -> None:
    t0 = time.perf_counter()
    plan = make_plan(SCENARIO, VALUES)
    n = len(plan.points)
    t_plan = time.perf_counter() - t0
    t0 = time.perf_counter()
    models = [build_model(sc) for sc in plan.scenarios]
    t_build = time.perf_counter() - t0
    print(f"{n}-point a_ij sweep of {SCENARIO.name} ({models[0].n_samples} samples per point):")
    print(f"  plan + validate every point   {t_plan:7.2f} s;  build_model x {n}  {t_build:6.2f} s")

    with threadpool_limits(limits=1):
        simulate_batch(models[:32])  # warm-up
        t0 = time.perf_counter()
        engine_batched = 0.0
        for a in range(0, n, 32):
            out = simulate_batch(models[a : a + 32])
            engine_batched += sum(r.engine_seconds for r in out if isinstance(r, Results))
        wall_batched = time.perf_counter() - t0

        t0 = time.perf_counter()
        engine_single = 0.0
        for m in models:
            engine_single += simulate(m).engine_seconds
        wall_single = time.perf_counter() - t0

        ivp = 0.0
        for m in models[:: (n - 1) // (IVP_POINTS - 1)][:IVP_POINTS]:
            ivp += lsoda_restarted(m, m.n_samples)[0]
    ivp_total = ivp / IVP_POINTS * n
    print(
        f"  batched engine (1 process)    {engine_batched:7.2f} s engine, "
        f"{wall_batched:6.2f} s with outputs"
    )
    print(
        f"  single-point engine, per point{engine_single:7.2f} s engine, "
        f"{wall_single:6.2f} s with outputs"
    )
    print(
        f"  solve_ivp restarted/sample    {ivp_total:7.0f} s (EXTRAPOLATED from {IVP_POINTS} "
        f"points measured: {ivp / IVP_POINTS:.1f} s each)"
    )
    print(f"  ratio point-by-point / batched engine time  {engine_single / engine_batched:8.1f} x")
    print(f"  ratio solve_ivp / batched engine time       {ivp_total / engine_batched:8.0f} x")
    print(f"  ratio solve_ivp / point-by-point engine     {ivp_total / engine_single:8.0f} x")

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "mgsim", "sweep", str(SCENARIO), "--aij", VALUES]
        t0 = time.perf_counter()
        done = subprocess.run([*cmd, "-o", tmp], capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
        size = (Path(tmp) / "sweep.h5").stat().st_size
    print(f"  `mgsim sweep --aij {VALUES}` wall (start-up to figures) {wall:6.1f} s")
    print(f"    {done.stdout.strip().splitlines()[-8]}")
    print(f"    sweep.h5 {size / 1e6:.0f} MB")


if __name__ == "__main__":
    main()
