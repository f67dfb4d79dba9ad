"""The per-sample path for constant-power loads against the linear path (run by ``make bench``).

Issue 13 item 7: the general path must run within 10x of the linear path on the same scenario.
Measured here, in the same run, with each model built once:

1. scenarios/three_dg.yaml (2.5 s, 25,000 control samples) with the load at bus B1 made
   constant-power, on the compiled kernel (:mod:`mgsim.engine.cpl_kernel`, numba) and on the
   numpy fallback (``MGSIM_NO_NUMBA=1``'s path), against the unmodified scenario (impedance
   loads) on the linear path.
2. scenarios/six_dg_inverter.yaml (2.5 s) with the load at B1 made constant-power (kernel)
   against the unmodified scenario.

Each time is the median of 3 runs of ``simulate`` after one warm-up run, which is reported
separately: for the kernel it compiles, or loads the compiled code from numba's cache in
``__pycache__`` (said which). ``--cold`` deletes that cache first, so that the warm-up
compiles. Prints per-sample times and the ratios (the machine may be shared: compare ratios
measured in one run).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import mgsim.engine.nonlinear as nonlinear
from mgsim.api import Model, build_model, load_scenario, simulate
from mgsim.scenario.loader import parse_override

ROOT = Path(__file__).resolve().parent.parent
CPL = "buses[0].load.model=constant_power"
REPEATS = 3


def model_of(name: str, *sets: str) -> Model:
    """The model of ``scenarios/<name>`` with the ``--set`` style overrides ``sets``."""
    sc = load_scenario(ROOT / "scenarios" / name, overrides=tuple(parse_override(s) for s in sets))
    return build_model(sc)


@contextmanager
def kernel_switch(on: bool) -> Iterator[None]:
    """Run the block with the compiled kernel on or off (:data:`nonlinear.USE_KERNEL`)."""
    old = nonlinear.USE_KERNEL
    nonlinear.USE_KERNEL = on
    try:
        yield
    finally:
        nonlinear.USE_KERNEL = old


def timed(model: Model, repeats: int = REPEATS) -> tuple[float, float]:
    """``(warm-up, median)`` wall times of ``simulate`` [s]: the first run, then the median
    of ``repeats`` more."""
    t0 = time.perf_counter()
    simulate(model)
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(model)
        times.append(time.perf_counter() - t0)
    return first, float(np.median(times))


def kernel_cache() -> list[Path]:
    """numba's cache files of :mod:`mgsim.engine.cpl_kernel` and its building blocks."""
    folder = Path(nonlinear.__file__).parent / "__pycache__"
    return sorted(p for name in ("cpl_kernel", "cpl_jit") for p in folder.glob(f"{name}.*.nb[ic]"))


def report(label: str, model: Model, warm: float, median: float, linear: float) -> None:
    """Print one line: per-sample time [us], warm-up [s] and the ratio to ``linear`` [s]."""
    per = median / model.n_samples * 1e6
    print(
        f"  {label:34s} {per:8.2f} us/sample ({median:6.3f} s; warm-up {warm:6.2f} s)"
        f"  / linear {median / linear:6.1f}"
    )


def compare(name: str, with_numpy: bool) -> None:
    """Time ``name`` on the linear path and with one constant-power bus (kernel, and the numpy
    path if ``with_numpy``) and print the ratios."""
    linear_model, cpl_model = model_of(name), model_of(name, CPL)
    assert not linear_model.loads.nonlinear and cpl_model.loads.nonlinear
    print(f"{name} ({cpl_model.n_samples} samples, {cpl_model.size} states):")
    warm, linear = timed(linear_model)
    report("linear path (impedance loads)", linear_model, warm, linear, linear)
    with kernel_switch(True):
        cached = bool(kernel_cache())
        warm, t = timed(cpl_model)
    if nonlinear.kernel() is None:
        print("  (numba does not import: the kernel line below is the numpy path)")
    what = "cache load" if cached else "compile"
    report(f"constant power, kernel ({what})", cpl_model, warm, t, linear)
    if with_numpy:
        with kernel_switch(False):
            warm, t = timed(cpl_model)
        report("constant power, numpy path", cpl_model, warm, t, linear)


def main() -> None:
    if "--cold" in sys.argv[1:]:
        for path in kernel_cache():
            path.unlink()
    compare("three_dg.yaml", with_numpy=True)
    compare("six_dg_inverter.yaml", with_numpy=False)


if __name__ == "__main__":
    main()
