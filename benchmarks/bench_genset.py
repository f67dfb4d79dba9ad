"""The genset path (run by ``make bench``): cost beside the inverter-only run, and accuracy
against an independent reference.

1. Cost: ``scenarios/six_dg.yaml`` (DG6 the genset, 3 s, 30,000 samples) on the genset path
   against ``scenarios/six_dg_inverter.yaml`` (DG6 an inverter stand-in) on the linear path,
   median of 3 ``simulate`` runs after a warm-up, in the same run (a shared machine: compare
   the ratio).
2. Accuracy: three DGs, DG3 a genset with every control, a 0.15 pu load step at its bus at
   10 ms, 0.3 s; the largest error at any sample against the flux-form machine integrated by
   Radau at rtol 1e-11 (tests/genset_reference.py), by substeps and refresh interval.
   ``--no-accuracy`` skips it (the reference takes about two minutes).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from mgsim.api import Model, build_model, load_scenario, simulate
from mgsim.engine.genset_path import GensetPath
from mgsim.engine.run import propagate_states
from mgsim.engine.steady import steady_state

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from genset_reference import FluxFormReference, genset_text  # noqa: E402

REPEATS = 3
SETTINGS = ((1, 1), (1, 10), (1, 50), (1, 200), (1, 1000), (2, 200), (4, 200), (8, 200))
"""``(substeps, refresh samples)`` of the accuracy table; ``(1, 200)`` is the default."""


def median_seconds(model: Model) -> float:
    """Median wall time of :data:`REPEATS` ``simulate`` runs after one warm-up [s]."""
    simulate(model)
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        simulate(model)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def cost() -> None:
    """Part 1 (module docstring)."""
    genset = median_seconds(build_model(load_scenario(ROOT / "scenarios" / "six_dg.yaml")))
    stand_in = median_seconds(
        build_model(load_scenario(ROOT / "scenarios" / "six_dg_inverter.yaml"))
    )
    samples = 30_000
    print("six_dg 3 s: genset path against the inverter stand-in on the linear path")
    print(f"  genset    {genset:8.3f} s  ({1e6 * genset / samples:6.1f} us per sample)")
    print(f"  stand-in  {stand_in:8.3f} s  ({1e6 * stand_in / samples:6.1f} us per sample)")
    print(f"  ratio     {genset / stand_in:8.1f}")


def accuracy() -> None:
    """Part 2 (module docstring)."""
    events = "[{kind: load_step, time: 10 ms, bus: B3, P: 0.45}]"
    model = build_model(load_scenario("g3.yaml", genset_text(0.3, events)))
    t0 = time.perf_counter()
    xs, machines = FluxFormReference(model, steady_state(model)).run()
    print(f"\naccuracy, 3 DGs with a genset, 0.3 s (reference {time.perf_counter() - t0:.0f} s)")
    own = model.plant.gensets.indices(model.plant.layout)[0]  # type: ignore[union-attr]
    net = np.array([i for i in range(model.plant.nx) if i not in set(own.tolist())])
    sc = model.plant.scale[net]
    print("substeps  refresh  network [pu]  delta [rad]  omega [pu]  propagation [s]")
    defaults = GensetPath.__init__.__defaults__
    try:
        for substeps, refresh in SETTINGS:
            GensetPath.__init__.__defaults__ = (substeps, refresh)
            t0 = time.perf_counter()
            X, _ = propagate_states(model)
            took = time.perf_counter() - t0
            e_net = np.max(np.abs(X[:, net] - xs[:, net]) / sc)
            e_delta = np.max(np.abs(X[:, own[4]] - machines[:, 0, 0]))
            e_omega = np.max(np.abs(X[:, own[5]] - machines[:, 0, 1]))
            print(f"{substeps:8d}  {refresh:7d}  {e_net:12.2e}  {e_delta:11.2e}  "
                  f"{e_omega:10.2e}  {took:15.2f}")  # fmt: skip
    finally:
        GensetPath.__init__.__defaults__ = defaults


if __name__ == "__main__":
    cost()
    if "--no-accuracy" not in sys.argv:
        accuracy()
