"""Large networks (run by ``make bench``): the sparse engine on meshed grids of 100, 400 and
1,024 DGs (``mgsim generate grid``: a load at every bus, one step at 0.5 s), 2.5 s.

For each size, in a fresh process (so the peak memory is the run's own): build time, run time
(``simulate``: steady state, propagation, metric signals), peak resident memory, and the cost
per closed-loop state per sample. The dense engine runs the 100- and 400-DG grids in the same
benchmark for the ratio (``--quick``: 100 and 400 DGs over 0.6 s, no dense 400-DG run).

Prints a Markdown table (the machine may be shared: compare numbers measured in one run).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import json, resource, sys, time
from mgsim.api import build_model, load_scenario, simulate
from mgsim.scenario.generate import grid_scenario
from mgsim.scenario.loader import parse_override
side, engine, horizon = int(sys.argv[1]), sys.argv[2], sys.argv[3]
sets = (f"simulation.engine={engine}", f"simulation.horizon={horizon}")
sc = load_scenario("grid.yaml", grid_scenario(side, side),
                   overrides=tuple(parse_override(s) for s in sets))
t0 = time.perf_counter()
model = build_model(sc)
build = time.perf_counter() - t0
t0 = time.perf_counter()
res = simulate(model)
run = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print("RESULT=" + json.dumps({"dgs": side * side, "states": model.size,
      "samples": model.n_samples, "build": build, "run": run, "engine": res.engine_seconds,
      "path": res.engine_path, "peak": peak}))
"""


def measure(side: int, engine: str, horizon: str) -> dict[str, float | str]:
    """One run in a fresh interpreter; its numbers."""
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(side), engine, horizon],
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
    for side, engine in runs:
        r = measure(side, engine, horizon)
        rows[(side, engine)] = r
        per = 1e9 * float(r["engine"]) / (float(r["states"]) * float(r["samples"]))
        print(
            f"| {r['dgs']} | {engine} | {r['states']} | {float(r['build']):.2f} | "
            f"{float(r['run']):.1f} | {float(r['peak']) / 2**30:.2f} | {per:.0f} |",
            flush=True,
        )
    for side in (10, 20):
        if (side, "dense") in rows and (side, "sparse") in rows:
            ratio = float(rows[(side, "dense")]["run"]) / float(rows[(side, "sparse")]["run"])
            print(f"dense / sparse run time, {side * side} DGs: {ratio:.2f}")


if __name__ == "__main__":
    main()
