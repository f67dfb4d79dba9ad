"""What ``simulation.hold`` does to every shipped scenario (the table of docs/engine.md,
"Voltage hold").

For each ``scenarios/*.yaml`` and each hold (``rotating_frame``; ``stationary_frame``;
``stationary_frame`` + ``hold_compensation: half_sample``): the closed loop's spectral radius
``max |lambda|``, slowest continuous-equivalent real part and least damping ratio at t = 0
and at the horizon's operating point, and the run's headline peaks (line current, voltage
deviation from the reference; at the samples and between them), or where the run stops.
Run: ``.venv/bin/python benchmarks/hold_measure.py`` (prints a Markdown table).
"""

from __future__ import annotations

from pathlib import Path

from mgsim.analysis.eigen import spectrum
from mgsim.api import build_model, load_scenario, simulate
from mgsim.divergence import check_run
from mgsim.engine.run import SimulationError
from mgsim.results import results_metrics
from mgsim.scenario.loader import parse_override

ROOT = Path(__file__).resolve().parent.parent
HOLDS = {
    "rotating": (),
    "stationary": ("simulation.hold=stationary_frame",),
    "stationary + half_sample": (
        "simulation.hold=stationary_frame",
        "simulation.hold_compensation=half_sample",
    ),
}


def _row(path: Path, label: str, sets: tuple[str, ...]) -> list[str]:
    """One table row: the spectrum at t = 0 and at the horizon, then the run."""
    sc = load_scenario(path, overrides=tuple(parse_override(s) for s in sets))
    model = build_model(sc)
    cells = [path.stem, label]
    for at in (0.0, sc.simulation.horizon):
        spec = spectrum(model, at)
        zeta = min(m.damping for m in spec.modes)
        cells += [f"{spec.radius:.6f}", f"{spec.slowest:.4g}", f"{zeta:.3f}"]
    try:
        res = simulate(model)
    except SimulationError as exc:
        return [*cells, f"stops at t = {exc.time:.3g} s ({exc.component})", "", "", "", ""]
    head = results_metrics(res).headline()
    verdict = check_run(res)
    return [
        *cells,
        f"{head['peak_line_current_pu']:.5f}",
        f"{head['peak_line_current_continuous_pu']:.5f}",
        f"{head['peak_voltage_deviation_pu']:.5f}",
        f"{head['peak_voltage_deviation_continuous_pu']:.5f}",
        "diverging" if verdict.diverging else "not diverging",
    ]


def main() -> None:
    """Print the table (Markdown)."""
    header = [
        "scenario",
        "hold",
        "max abs(lambda) t=0",
        "slowest Re s t=0 [1/s]",
        "min zeta t=0",
        "max abs(lambda) end",
        "slowest Re s end [1/s]",
        "min zeta end",
        "peak i_line [pu]",
        "between samples",
        "peak abs(v - v*) [pu]",
        "between samples",
        "run verdict",
    ]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for path in sorted((ROOT / "scenarios").glob("*.yaml")):
        for label, sets in HOLDS.items():
            print("| " + " | ".join(_row(path, label, sets)) + " |", flush=True)


if __name__ == "__main__":
    main()
