"""Large networks (run by ``make bench``): the sparse engine on meshed grids of 100, 400 and
1,024 DGs (``mgsim generate grid``: a load at every bus, one step at 0.5 s), 2.5 s.

For each size, in a fresh process (so the peak memory is the run's own): build time, run time
(``simulate``: steady state, propagation, metric signals), peak resident memory, and the cost
per closed-loop state per sample. The dense engine runs the 100- and 400-DG grids in the same
benchmark for the ratio and the agreement of the two engines at every stored sample
(``--quick``: 100 and 400 DGs over 0.6 s, no dense 400-DG run). On the largest grid the power
balance is checked at every sample (:func:`power_balance`).

Prints a Markdown table (the machine may be shared: compare numbers measured in one run).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import json, resource, sys, time
from mgsim.api import build_model, load_scenario, simulate
from mgsim.scenario.generate import grid_scenario
from mgsim.scenario.loader import parse_override
side, engine, horizon, mode = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
balanced, saved = sys.argv[5] == "balance", sys.argv[6]
sets = (f"simulation.engine={engine}", f"simulation.horizon={horizon}")
sc = load_scenario("grid.yaml", grid_scenario(side, side),
                   overrides=tuple(parse_override(s) for s in sets))
t0 = time.perf_counter()
model = build_model(sc)
build = time.perf_counter() - t0
t0 = time.perf_counter()
size = 0
if mode == "stream":  # written to the results file as it runs (mgsim/stream)
    import tempfile
    from pathlib import Path
    from mgsim.results_file import Provenance
    from mgsim.stream.run import stream_run
    with tempfile.TemporaryDirectory() as folder:
        res = stream_run(model, Path(folder), Provenance("bench_large"))
        size = res.path.stat().st_size
else:
    res = simulate(model)
run = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
balance = float("nan")
if saved:  # the stored samples' states in per unit, for the engines' agreement
    import numpy as np
    np.save(saved, np.hstack([res.x, res.z]) / model.scale)
if balanced:  # the power balance at every sample
    from mgsim.engine.run import propagate_states
    sys.path.insert(0, "benchmarks")
    from bench_large import power_balance
    balance = power_balance(model, propagate_states(model)[0])
print("RESULT=" + json.dumps({"dgs": side * side, "states": model.size,
      "samples": model.n_samples, "build": build, "run": run, "engine": res.engine_seconds,
      "path": res.engine_path, "peak": peak, "balance": balance, "file": size}))
"""


def power_balance(model: Any, X: Any, chunk: int = 2000) -> float:
    """Largest residual of the power balance over every sample of the SI states ``X``, per
    unit of the total inverter power: ``P_inv = sum r |i|^2 + P_load + dE/dt`` with
    ``P = 3/2 v . i`` and the stored energy ``E = 3/4 (L_f |i_a|^2 + C_f |v|^2 + L_l |i_l|^2)``
    (its rate from the plant equations at the sample)."""
    import numpy as np

    from mgsim.engine.closed_loop import control_output, measure

    pl, lay, n = model.plant, model.plant.layout, model.plant.n
    w = np.zeros(pl.nx)
    for names, values in ((("i_ad", "i_aq"), pl.L_f), (("v_od", "v_oq"), pl.C_f)):
        for name in names:
            w[lay[name]] = values
    for name in ("i_ld", "i_lq"):
        w[lay[name]] = pl.L_l
    r = np.zeros(pl.nx)
    for name in ("i_ad", "i_aq"):
        r[lay[name]] = pl.r_f
    for name in ("i_ld", "i_lq"):
        r[lay[name]] = pl.r_l
    worst = 0.0
    for a in range(0, len(X), chunk):
        ks = np.arange(a, min(a + chunk, len(X)))
        x, z = X[ks, : pl.nx], X[ks, pl.nx :]
        p, q = model.loads.powers(ks)
        y = measure(model, x, p, q, model.references(ks))
        u = control_output(model, y, z)
        i_load = y[:, pl.nx : pl.nx + 2 * n]
        xdot = x @ pl.net.A.T + u @ pl.net.B_u.T + i_load @ pl.net.B_L.T
        ia = x[:, lay.span("i_ad", "i_aq")]
        v = x[:, lay.span("v_od", "v_oq")]
        p_inv = 1.5 * np.sum(u * ia, axis=1)
        losses = 1.5 * np.sum(r * x * x, axis=1)
        p_load = 1.5 * np.sum(v * i_load, axis=1)
        rate = 1.5 * np.sum(w * x * xdot, axis=1)
        res = np.abs(p_inv - losses - p_load - rate) / np.abs(p_inv).max()
        worst = max(worst, float(res.max()))
    return worst


def measure(
    side: int, engine: str, horizon: str, balance: bool, mode: str = "memory", save: str = ""
) -> dict[str, float | str]:
    """One run in a fresh interpreter (held in memory, or streamed to a results file); its
    numbers (and the power balance at every sample; its stored states saved to ``save``)."""
    args = [str(side), engine, horizon, mode, "balance" if balance else "-", save]
    out = subprocess.run(
        [sys.executable, "-c", CHILD, *args],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("RESULT="))
    result: dict[str, float | str] = json.loads(line.removeprefix("RESULT="))
    return result


def main() -> None:
    quick = "--quick" in sys.argv
    horizon = "0.6" if quick else "2.5"
    runs = [(10, "dense"), (10, "sparse"), (20, "sparse")]
    runs += [] if quick else [(20, "dense"), (32, "sparse")]
    print(f"Meshed grids, {horizon} s, one load step (the sparse engine's action of the map):")
    print(
        "| DGs | engine | states | build [s] | run [s] | peak memory [GiB] | ns / state / sample |"
    )
    print("|---|---|---|---|---|---|---|")
    rows = {}
    with tempfile.TemporaryDirectory() as folder:
        for side, engine in runs:
            both = (side, "dense") in runs and (side, "sparse") in runs
            save = str(Path(folder) / f"{side}_{engine}.npy") if both else ""
            r = measure(side, engine, horizon, side == max(s for s, _ in runs), save=save)
            rows[(side, engine)] = r
            _row(r, engine)
        for side in (10, 20):
            if (side, "dense") in rows and (side, "sparse") in rows:
                ratio = float(rows[(side, "dense")]["run"]) / float(rows[(side, "sparse")]["run"])
                saved = [Path(folder) / f"{side}_{e}.npy" for e in ("dense", "sparse")]
                gap = agreement(*saved)
                print(f"dense / sparse run time, {side * side} DGs: {ratio:.2f}")
                print(f"  dense against sparse, every stored sample: {gap:.1e} pu")
    streamed(quick, horizon, rows)


def agreement(a: Path, b: Path) -> float:
    """The largest difference [pu] between two runs' saved states."""
    import numpy as np

    return float(np.max(np.abs(np.load(a, mmap_mode="r") - np.load(b, mmap_mode="r"))))


def _row(r: dict[str, float | str], label: str) -> None:
    per = 1e9 * float(r["engine"]) / (float(r["states"]) * float(r["samples"]))
    print(
        f"| {r['dgs']} | {label} | {r['states']} | {float(r['build']):.2f} | "
        f"{float(r['run']):.1f} | {float(r['peak']) / 2**30:.2f} | {per:.0f} |",
        flush=True,
    )
    if r["balance"] == r["balance"]:  # not NaN
        print(f"  power balance at every sample: residual {float(r['balance']):.1e} of P_inv")


def streamed(
    quick: bool, horizon: str, held: dict[tuple[int, str], dict[str, float | str]]
) -> None:
    """Streamed runs (outputs.stream: the results file written as the run goes, metrics from
    the scratch file): the same grids, and four times the horizon, for the peak memory."""
    long = str(4 * float(horizon))
    runs = [(10, horizon), (10, long)] if quick else [(20, horizon), (20, long), (32, horizon)]
    print("\nStreamed to the results file (sparse engine; run = propagation, file, metrics):")
    print("| DGs | horizon [s] | states | build [s] | run [s] | peak memory [GiB] | file [MiB] |")
    print("|---|---|---|---|---|---|---|")
    for side, h in runs:
        r = measure(side, "sparse", h, balance=False, mode="stream")
        print(
            f"| {r['dgs']} | {h} | {r['states']} | {float(r['build']):.2f} | "
            f"{float(r['run']):.1f} | {float(r['peak']) / 2**30:.2f} | "
            f"{float(r['file']) / 2**20:.0f} |",
            flush=True,
        )
        if h == horizon and (side, "sparse") in held:
            base = held[(side, "sparse")]
            time_ratio = float(r["run"]) / float(base["run"])
            memory_ratio = float(r["peak"]) / float(base["peak"])
            print(
                f"  against the run held in memory: run time x{time_ratio:.2f}, "
                f"peak memory x{memory_ratio:.3f}"
            )


if __name__ == "__main__":
    main()
