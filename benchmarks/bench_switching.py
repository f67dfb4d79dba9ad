"""Switch-level benchmark (run by ``make bench``): scenarios/six_dg_inverter.yaml, 3 s, on the
averaged model and on PWM bridges (``simulation.model: switching``) at 10 kHz (one carrier
per 100 us sample) and 40 kHz, wall time of ``build_model`` + ``simulate`` in the same run,
and the ratios. Also the PI scenario scenarios/three_dg_pi.yaml, 1 s, and the cost of
``start: periodic``, of a dead time and of constant-power loads.

The issue's goal: six_dg at switch level, 3 s, 10 kHz, under 10 s wall on this machine.
Prints times and ratios measured in the same run (the machine may be shared: compare ratios).
"""

from __future__ import annotations

import time
from pathlib import Path

from mgsim.api import build_model, load_scenario, simulate
from mgsim.scenario.loader import parse_override

ROOT = Path(__file__).resolve().parent.parent


def wall(name: str, *sets: str) -> float:
    """Wall time [s] of build + simulate of a bundled scenario with overrides."""
    sc = load_scenario(ROOT / "scenarios" / name, overrides=tuple(parse_override(s) for s in sets))
    t0 = time.perf_counter()
    simulate(build_model(sc))
    return time.perf_counter() - t0


def main() -> None:
    wall("three_dg_pi.yaml", "simulation.model=switching")  # warm up imports and caches
    rows = [
        ("six_dg 3 s", "six_dg_inverter.yaml", ()),
        ("three_dg_pi 1 s", "three_dg_pi.yaml", ("simulation.horizon=1",)),
    ]
    for label, name, sets in rows:
        averaged = wall(name, *sets)
        switching = wall(name, *sets, "simulation.model=switching")
        fast = wall(name, *sets, "simulation.model=switching",
                    "simulation.switching.carriers_per_sample=4")  # fmt: skip
        print(
            f"{label}: averaged {averaged:.2f} s; switching 10 kHz {switching:.2f} s "
            f"(x{switching / averaged:.1f}), 40 kHz {fast:.2f} s (x{fast / averaged:.1f})"
        )
    base = wall("three_dg_pi.yaml", "simulation.horizon=1", "simulation.model=switching")
    periodic = wall("three_dg_pi.yaml", "simulation.horizon=1", "simulation.model=switching",
                    "simulation.switching.start=periodic")  # fmt: skip
    dead = wall("three_dg_pi.yaml", "simulation.horizon=1", "simulation.model=switching",
                "simulation.switching.dead_time=2e-6")  # fmt: skip
    cpl_loads = ("buses[0].load.model=constant_power", "buses[2].load.model=constant_power")
    cpl = wall("three_dg_pi.yaml", "simulation.horizon=1", "simulation.model=switching", *cpl_loads)
    print(
        f"three_dg_pi 1 s switching: {base:.2f} s; start periodic {periodic:.2f} s "
        f"(x{periodic / base:.2f}); dead time 2 us {dead:.2f} s (x{dead / base:.2f}); "
        f"constant-power loads at B1 and B3 {cpl:.2f} s (x{cpl / base:.2f})"
    )


if __name__ == "__main__":
    main()
