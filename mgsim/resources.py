"""What a run or a sweep will need, estimated from the scenario before anything is allocated.

A run keeps the closed-loop state at every control sample (the metrics read them all), builds
dense one-sample maps of the closed loop (``N x N`` for ``N`` states) and, for small loops, the
exact peaks between samples. :func:`estimate_run` predicts its peak memory [bytes] and run time
[s] from the scenario's sizes alone (no model is built); :func:`estimate_sweep` does the same
for a grid of points. :func:`available_memory` reads what the machine has, and :func:`refusal`
says, with the numbers, when an estimate does not fit.

The model is deliberately simple and conservative (it over-estimates), calibrated on the shared
2-core machine of 2026-12-15 with tracemalloc / peak RSS and wall time of real runs
(tests/test_resources.py checks the memory against a measured peak):

* memory: ``8 B x (K_SAMPLES S (N + C) + K_DENSE (N + n_u + 1)^2 [+ K_BETWEEN (N + 20)^2])``
  with ``S`` control samples, ``N`` closed-loop states, ``C`` metric components (lines, buses,
  DGs), ``n_u`` inverter inputs; the last term only with the peaks between samples.
* time: ``S (T_SAMPLE + T_STATE N + T_COMPONENT C + t2 N^2)`` (the run and its metrics;
  ``t2`` = :data:`T_STATE2_SMALL` up to 200 states, :data:`T_STATE2_LARGE` above: one
  matrix-vector product per sample, whose cost per state^2 falls with size until the matrix
  leaves the cache (0.3 ns at 200 states, 0.17 ns at 760, 0.44 ns at 3,120); constant-power loads:
  :data:`T_NONLINEAR_SAMPLE` plus :data:`T_PER_SAMPLE_PATH` times that per sample),
  ``T_MAP (N + n_u + 1)^3`` per distinct one-sample map (events, secondary updates,
  Chebyshev nodes of ramps), ``T_BUILD N^3`` to build the model, and ``T_BETWEEN N^2``
  for the peaks between samples. Expect the real time to be 1-4 times shorter, longer on a
  busy machine.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from mgsim.assembly import BETWEEN_SAMPLES_AUTO_MAX_STATES
from mgsim.scenario.engine_choice import (
    constant_power_buses,
    plant_state_count,
    uses_sparse_engine,
)
from mgsim.scenario.scenario import Scenario
from mgsim.schedule import sample_index

BYTES = 8
"""Bytes per stored number (float64)."""
K_SAMPLES = 3.5
"""Copies of the per-sample state and metric signals alive at the peak [-]."""
K_DENSE = 24.0
"""Dense ``N x N`` matrices alive at the peak (exponential workspace, powers, maps) [-]."""
K_BETWEEN = 800.0
"""``(N + 20)^2`` numbers held by the peaks between samples [-] (candidate intervals)."""
T_SAMPLE = 4e-6
"""Fixed cost per control sample [s] (propagation, metric signals, metrics)."""
T_STATE = 4e-9
"""Cost per control sample and state [s]."""
T_COMPONENT = 1.5e-7
"""Cost per control sample and metric component [s] (signals, windows, peaks)."""
T_STATE2_SMALL = 1e-9
"""Cost per control sample and state^2, loops of up to 200 states [s]."""
T_STATE2_LARGE = 0.4e-9
"""Cost per control sample and state^2, larger loops [s]."""
T_MAP = 1e-9
"""Cost per distinct one-sample map and (augmented) state^3 [s]."""
T_BUILD = 1e-9
"""Cost of building the model per state^3 [s] (dense plant and control matrices)."""
T_BETWEEN = 3e-5
"""Cost of the peaks between samples per state^2 [s]."""
T_PER_SAMPLE_PATH = 1.45
"""Constant-power loads: the state-dependent cost of a sample relative to the linear path [-]
(the compiled kernel, mgsim/engine/cpl_kernel.py: collocation nodes, Newton iterations;
measured with the model build 5.6-6.4 us per sample on three_dg with one or two
constant-power loads, 9.3 us on three_dg_pi, 14.5 us on six_dg with its ramp: this predicts
9.2, 10.8 and 13.7 us). Without numba: :data:`T_PER_SAMPLE_PATH_NUMPY`."""
T_NONLINEAR_SAMPLE = 5e-7
"""Constant-power loads: fixed cost per control sample [s] (the compiled kernel's loop over
the samples, its load settings)."""
T_PER_SAMPLE_PATH_NUMPY = 3.0
"""As :data:`T_PER_SAMPLE_PATH` for the numpy version (numba missing or ``MGSIM_NO_NUMBA``)."""
T_NONLINEAR_SAMPLE_NUMPY = 2.2e-4
"""As :data:`T_NONLINEAR_SAMPLE` for the numpy version: its Python loop (measured 0.14-0.26 ms
per sample on three_dg and six_dg with constant-power loads)."""
K_SPARSE = 400.0
"""Numbers held per closed-loop state by the sparse engine (matrices, action workspace) [-]."""
T_SPARSE_SAMPLE = 1.5e-4
"""Sparse engine: fixed cost per control sample [s] (the Python loop, sparse products)."""
T_SPARSE_STATE = 2.0e-7
"""Sparse engine: cost per control sample and closed-loop state [s] (the Taylor terms of the
map's action: measured 0.77 ms per sample on the 400-DG grid of 3,120 states)."""
T_SPARSE_BUILD = 1.5e-4
"""Sparse engine: cost per state of the model and of each distinct sample system [s]."""
STREAM_FROM_BYTES = 1 << 30
"""``outputs.stream: auto`` streams a run whose samples would take more than this [B]."""
K_STREAM = 4.0
"""Copies of a chunk of states alive in a streamed run (the chunk, its SI copy, outputs) [-]."""
STREAM_FIXED_BYTES = 192 << 20
"""A streamed run's buffers besides its chunk: the metric blocks read after the run, the
chunks of the results file and of the scratch file being filled [B]."""
SWEEP_POINT_BYTES = 100_000
"""Memory of one validated sweep point (its scenario, its record) [bytes]."""
SWEEP_POINT_SECONDS = 3e-4
"""Time to validate one sweep point [s] (measured 0.13 ms on three_dg)."""
T_SWEEP_SAMPLE = 1.2e-7
"""A sweep point's fixed cost per control sample [s] (streaming, headline reduction)."""
T_SWEEP_STATE2 = 1e-9
"""A sweep point's cost per control sample and plant state x closed-loop state [s] (the
projected propagation: every plant state of every sample)."""
T_SWEEP_RAMP_SAMPLE = 6e-6
"""A sweep point's cost per control sample inside a load ramp [s] (the per-sample path)."""
T_SWEEP_POINT = 2e-3
"""A sweep point's fixed cost [s] (building its model, series, compression)."""
MAX_SWEEP_POINTS = 1_000_000
"""Most points a sweep may have (the product of its axes' value counts)."""
REPORT_SECONDS = 10.0
"""Print the estimate when a run is expected to take longer than this [s]."""

CONTROLLER_STATES = {"analytic": 0, "omit": 0, "backward_difference": 2}
"""Controller states per DG of the consensus_fbl variants; every other law: at most 4."""


@dataclass(frozen=True)
class Sizes:
    """The sizes that set a run's cost, read from a scenario.

    Attributes
    ----------
    states
        Closed-loop states ``N`` (plant, then controller) [-].
    inputs
        Inverter voltage inputs ``n_u`` [-].
    components
        Metric components (lines, buses, DGs) [-].
    samples
        Control samples ``S`` of the horizon (``t_0 ... t_S``) [-].
    maps
        Distinct one-sample maps the run builds [-].
    between_samples
        Whether the peaks between samples are computed.
    per_sample
        Whether the general per-sample path runs (constant-power loads).
    sparse
        Whether the sparse engine runs (``simulation.engine``).
    streamed
        Whether the run streams its results (``outputs.stream``, :func:`streams`).
    """

    states: int
    inputs: int
    components: int
    samples: int
    maps: int
    between_samples: bool
    per_sample: bool
    sparse: bool = False
    streamed: bool = False


def _controller_states(sc: Scenario) -> int:
    total = 0
    for _, law, dgs in sc.controller_groups():
        total += len(dgs) * CONTROLLER_STATES.get(str(getattr(law, "di_ref_dt", "")), 4)
    return total


def sizes(sc: Scenario) -> Sizes:
    """The sizes of a validated scenario (no model is built: cheap for any network)."""
    n_dg, n_bus, n_line = len(sc.dgs), len(sc.buses), len(sc.lines)
    states = plant_state_count(sc) + _controller_states(sc)
    sim = sc.simulation
    update = sc.secondary.update
    period = getattr(update, "period", None)
    updates = math.ceil(sim.horizon / period) if period else 1 + 2 * len(sc.events)
    ramps = sum(1 for e in sc.events if e.kind == "load_ramp")
    setting = sc.metrics.between_samples
    between = states <= BETWEEN_SAMPLES_AUTO_MAX_STATES if setting == "auto" else bool(setting)
    nonlinear = bool(constant_power_buses(sc))
    sparse = uses_sparse_engine(sc)
    samples = sample_index(sim.horizon, sim.T_s) + 1
    held = BYTES * K_SAMPLES * samples * (states + n_dg + n_bus + n_line)
    setting = sc.outputs.stream
    return Sizes(
        states=states,
        inputs=2 * n_dg,
        components=n_dg + n_bus + n_line,
        samples=samples,
        maps=1 + 2 * len(sc.events) + updates + 16 * ramps,
        between_samples=between and not sparse,
        per_sample=nonlinear,
        sparse=sparse,
        streamed=held > STREAM_FROM_BYTES if setting == "auto" else bool(setting),
    )


def streams(sc: Scenario) -> bool:
    """Whether ``mgsim run`` streams the results of a validated scenario: ``outputs.stream``,
    or with ``auto`` when its samples would hold more than :data:`STREAM_FROM_BYTES`."""
    return sizes(sc).streamed


@dataclass(frozen=True)
class Estimate:
    """Predicted peak memory and run time; approximate and conservative.

    Attributes
    ----------
    memory
        Peak memory [bytes].
    seconds
        Run time [s].
    sizes
        What they were computed from.
    dominant
        The largest memory term in words (what to change to shrink it).
    """

    memory: float
    seconds: float
    sizes: Sizes
    dominant: str


def _memory_terms(z: Sizes) -> dict[str, float]:
    from mgsim.engine.segments import chunk_samples

    aug = z.states + z.inputs + 1
    held = BYTES * K_SAMPLES * z.samples * (z.states + z.components)
    if z.streamed:  # one chunk of states; the metric signals of a block of components
        held = BYTES * K_STREAM * chunk_samples(z.states) * aug + STREAM_FIXED_BYTES
        if z.between_samples:  # the peaks between samples read every signal at once
            held += BYTES * 8 * z.samples * z.components
    terms = {
        "samples": held,
        "sparse" if z.sparse else "dense": BYTES
        * (K_SPARSE * aug if z.sparse else K_DENSE * aug**2),
    }
    if z.between_samples:
        terms["between"] = BYTES * K_BETWEEN * (z.states + 20) ** 2
    return terms


_ADVICE = {
    "samples": "every control sample is kept for the metrics: shorten simulation.horizon or "
    "raise simulation.T_s",
    "dense": "the dense closed-loop maps grow with the square of the state count: simulate a "
    "smaller network",
    "sparse": "the sparse matrices grow with the network: simulate a smaller network",
    "between": "the peaks between samples grow with the square of the state count: set "
    "metrics.between_samples: false",
}


def compiled_constant_power() -> bool:
    """Whether constant-power loads run on the compiled kernel: numba is installed and
    ``MGSIM_NO_NUMBA`` is not set (mgsim/engine/nonlinear.py; numba is not imported here)."""
    import importlib.util

    if os.environ.get("MGSIM_NO_NUMBA", "") not in ("", "0"):
        return False
    return importlib.util.find_spec("numba") is not None


def seconds_of(z: Sizes) -> float:
    """Predicted run time [s] (build, maps, propagation, peaks between samples)."""
    n = z.states
    if z.sparse:
        build = T_SPARSE_BUILD * n * (1 + z.maps)
        return float(build + z.samples * (T_SPARSE_SAMPLE + T_SPARSE_STATE * n))
    t2 = T_STATE2_SMALL if n <= 200 else T_STATE2_LARGE
    per_sample = T_SAMPLE + T_STATE * n + T_COMPONENT * z.components + t2 * n * n
    if z.per_sample:
        fixed, factor = (
            (T_NONLINEAR_SAMPLE, T_PER_SAMPLE_PATH)
            if compiled_constant_power()
            else (T_NONLINEAR_SAMPLE_NUMPY, T_PER_SAMPLE_PATH_NUMPY)
        )
        per_sample = fixed + factor * per_sample
    aug = n + z.inputs + 1
    total = z.samples * per_sample + T_MAP * z.maps * aug**3 + T_BUILD * n**3
    if z.between_samples:
        total += T_BETWEEN * n * n
    return float(total)


def estimate_run(sc: Scenario) -> Estimate:
    """Peak memory and run time of ``mgsim run`` on a validated scenario."""
    z = sizes(sc)
    terms = _memory_terms(z)
    return Estimate(sum(terms.values()), seconds_of(z), z, max(terms, key=terms.__getitem__))


def sweep_point_seconds(sc: Scenario) -> float:
    """Predicted cost of one sweep point like ``sc`` [s] (the sweep's engine: every plant
    state of every sample, ramps on the per-sample path; measured 6 ms per point on the
    three_dg a_ij sweep, 83 ms on six_dg with its ramp: this predicts 11 and 150 ms)."""
    z = sizes(sc)
    if z.per_sample or z.sparse:  # constant-power loads, large networks: the run's own path
        return seconds_of(z)
    T_s = sc.simulation.T_s
    ramp = sum(b - a for a, b in (e.span() for e in sc.events))  # events that last: ramps
    ramp_samples = min(z.samples, int(ramp / T_s))
    per_sample = T_SWEEP_SAMPLE + T_SWEEP_STATE2 * plant_state_count(sc) * z.states
    aug = z.states + z.inputs + 1
    return float(
        T_SWEEP_POINT
        + z.samples * per_sample
        + ramp_samples * (T_SWEEP_RAMP_SAMPLE + T_STATE2_SMALL * z.states**2)
        + T_MAP * z.maps * aug**3
        + T_BUILD * z.states**3
    )


def estimate_sweep(base: Scenario, points: int, workers: int) -> Estimate:
    """Peak memory and run time of a sweep of ``points`` points like ``base`` on ``workers``
    processes (each may hold one point's run; time: :func:`sweep_point_seconds` per point,
    shared by the workers, plus the validation of every point)."""
    one = estimate_run(base)
    memory = workers * one.memory + SWEEP_POINT_BYTES * points
    per_point = sweep_point_seconds(base)
    seconds = points * (SWEEP_POINT_SECONDS + per_point / max(workers, 1))
    dominant = "points" if SWEEP_POINT_BYTES * points > workers * one.memory else one.dominant
    return Estimate(memory, seconds, one.sizes, dominant)


def available_memory() -> int | None:
    """Memory the machine can still give [bytes]: ``MemAvailable`` of /proc/meminfo, else the
    free physical pages (``os.sysconf``); None where neither is known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def size_text(value: float) -> str:
    """``1.8 GiB``, ``312 MiB``: a byte count [bytes] in binary units."""
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if value >= scale:
            return f"{value / scale:.3g} {unit}"
    return f"{value:.0f} B"


def time_text(seconds: float) -> str:
    """``4.2 s``, ``13 min``, ``2.5 h``, ``3.1 days``: a duration [s] in words."""
    for unit, scale in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds:.3g} s"


def describe(est: Estimate) -> str:
    """``about 1.2 GiB and 40 s (N states, S samples)``."""
    z = est.sizes
    return (
        f"about {size_text(est.memory)} of memory and {time_text(est.seconds)} "
        f"({z.states} states, {z.samples} control samples)"
    )


MEMORY_HEADROOM = 0.8
"""Refuse what needs more than this share of the available memory [-]: the estimate can be
low for very large networks (a generated 30 x 30 grid, 900 DGs: 21 GiB estimated, killed for
memory with 23 GiB available), and the machine needs some for itself."""


def refusal(est: Estimate, available: int | None) -> str | None:
    """Why the estimate does not fit in :data:`MEMORY_HEADROOM` of ``available`` bytes
    (estimated vs available, and what to change), or None when it fits or the available
    memory is unknown."""
    if available is None or est.memory <= MEMORY_HEADROOM * available:
        return None
    advice = _ADVICE.get(est.dominant, "sweep fewer points or use fewer --workers")
    return (
        f"needs an estimated {size_text(est.memory)} of memory, more than "
        f"{MEMORY_HEADROOM:.0%} of the {size_text(available)} available "
        f"({est.sizes.states} states, {est.sizes.samples} control samples; "
        f"estimated time {time_text(est.seconds)}): "
        f"{advice}; --force runs it anyway"
    )
