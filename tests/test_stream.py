"""Streamed runs (mgsim/stream): the file, the metrics and the verdict of a run held in
memory, in memory that does not grow with the horizon, and nothing left behind on failure.

The reference is the in-memory path (``simulate`` + ``write_results``), itself tested
against closed forms and ``solve_ivp`` elsewhere; here every dataset and attribute of both
files must be equal bit for bit, on every engine path.
"""

from __future__ import annotations

import errno
import tracemalloc
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

import mgsim.atomic as atomic
from mgsim.api import Provenance, build_model, load_scenario, simulate, write_results
from mgsim.atomic import DiskError
from mgsim.cli import app
from mgsim.divergence import WINDOWS, check_run, growth
from mgsim.results import results_metrics
from mgsim.scenario.generate import grid_scenario
from mgsim.scenario.loader import parse_override
from mgsim.schedule.truncate import with_horizon
from mgsim.stream import reduce as stream_reduce
from mgsim.stream import writer as stream_writer
from mgsim.stream.growth import GrowthTracker
from mgsim.stream.run import stream_run

PROV = Provenance("test", ("a=1",))
DIFFERENT = {"created", "git_commit"}  # attributes that may differ between two writes


def _scenario(root: Path, name: str, sets: tuple[str, ...], horizon: float | None = None) -> Any:
    """The scenario (cut at ``horizon`` [s], later events dropped) and its text."""
    if name.startswith("grid"):
        text, path = grid_scenario(3, 4), Path("grid.yaml")
    else:
        path = root / "scenarios" / f"{name}.yaml"
        text = path.read_text()
    sc = load_scenario(path, text, tuple(parse_override(s) for s in sets))
    return (sc if horizon is None else with_horizon(sc, horizon)), text


def _in_memory(sc: Any, text: str, folder: Path) -> Path:
    res = simulate(build_model(sc), scenario_text=text)
    return write_results(res, results_metrics(res), folder, PROV, check_run(res).attrs())


def _same(a: Any, b: Any) -> bool:
    x, y = np.asarray(a), np.asarray(b)
    if x.dtype.kind == "f" and y.dtype.kind == "f":
        return x.shape == y.shape and np.array_equal(x, y, equal_nan=True)
    return x.shape == y.shape and bool(np.all(x == y))


def _equal_files(a: Path, b: Path) -> list[str]:
    """Names of the datasets and attributes that differ (bit for bit, NaN equal to NaN)."""
    bad: list[str] = []
    with h5py.File(a) as fa, h5py.File(b) as fb:
        names: list[str] = []
        fa.visit(names.append)
        other: list[str] = []
        fb.visit(other.append)
        bad += sorted(set(names) ^ set(other))
        for name in names:
            if name not in fb or not isinstance(fa[name], h5py.Dataset):
                continue
            x, y = np.asarray(fa[name][()]), np.asarray(fb[name][()])
            same = x.shape == y.shape and (
                np.array_equal(x, y, equal_nan=True)
                if x.dtype.kind == "f"
                else bool(np.all(x == y))
            )
            if not same:
                bad.append(name)
        for obj in (name for name in ["/", *names]):
            ax, bx = fa[obj].attrs, fb[obj].attrs
            for key in set(ax) | set(bx):
                if key in DIFFERENT or "DIMENSION_LIST" in key or key == "REFERENCE_LIST":
                    continue
                if key not in ax or key not in bx or not _same(ax[key], bx[key]):
                    bad.append(f"{obj}@{key}")
    return bad


CASES: dict[str, tuple[str, tuple[str, ...], float | None]] = {
    "linear": ("three_dg", (), None),
    "stride_7_pi": ("three_dg_pi", ("simulation.output_stride=7",), None),
    "mixed_laws": ("three_dg_mixed", (), None),
    "continuous": ("three_dg", ("simulation.control=continuous",), 0.7),
    "constant_power": ("three_dg", ("buses[0].load.model=constant_power",), 0.7),
    "sparse": ("grid", ("simulation.engine=sparse",), 0.6),
    "line_trip": (
        "three_dg_pi",
        (
            "events=[{kind: load_step, time: 0.1, bus: B1, P: 0.61}, {kind: line_trip, "
            "time: 0.2, line: L23}, {kind: line_reclose, time: 0.3, line: L23}]",
        ),
        0.4,
    ),
    "bus_fault": (
        "three_dg_pi",
        ("events=[{kind: bus_fault, time: 0.1, clear: 0.2, bus: B2, R: 0.5, X: 0.5}]",),
        0.3,
    ),
    "link_fail": (
        "three_dg",
        (
            "events=[{kind: link_fail, time: 0.1, from: DG1, to: DG2}, {kind: load_step, "
            "time: 0.2, bus: B1, P: 0.61}, {kind: link_restore, time: 0.3, from: DG1, to: DG2}]",
        ),
        0.4,
    ),
    "dg_trip": (
        "three_dg_pi",
        (
            "events=[{kind: dg_trip, time: 0.1, dg: DG2}, {kind: dg_reconnect, time: 0.2, "
            "dg: DG2}, {kind: dg_leave, time: 0.25, dg: DG1}, {kind: dg_join, time: 0.3, dg: DG1}]",
        ),
        0.4,
    ),
    "genset": ("six_dg", (), 0.7),
    "relays": (
        "three_dg",
        (
            "protection.relays=[{kind: overcurrent, line: all, pickup: 0.3, instantaneous: 0.5},"
            " {kind: voltage_ride_through, dg: all}]",
        ),
        0.7,
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_a_streamed_file_is_the_file_of_a_run_held_in_memory(
    root: Path, tmp_path: Path, case: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    name, sets, horizon = CASES[case]
    sc, text = _scenario(root, name, (*sets, "outputs.stream=false"), horizon)
    memory = _in_memory(sc, text, tmp_path / "memory")
    # small chunks of time for the metrics and of the results file: every seam is crossed
    monkeypatch.setattr(stream_reduce, "TIME_ROWS", 37)
    monkeypatch.setattr(stream_writer, "time_chunk", lambda shape: min(shape[0], 37))
    run = stream_run(build_model(sc), tmp_path / "stream", PROV, scenario_text=text)
    assert _equal_files(memory, run.path) == []
    held = simulate(build_model(sc))
    assert run.summary == held.summary()
    assert run.verdict == check_run(held)
    assert len(list((tmp_path / "stream").iterdir())) == 1  # no scratch file left


@pytest.mark.parametrize("chunks", [[1] * 41, [3, 7, 11, 20], [41], [10, 1, 1, 29]])
@pytest.mark.parametrize("shape", ["growing", "decaying", "nan"])
def test_the_growth_tracker_gives_the_growth_of_the_stretch_in_memory(
    root: Path, chunks: list[int], shape: str
) -> None:
    sc, _ = _scenario(root, "three_dg", (), 0.0041)  # 41 samples
    model = build_model(sc)
    stored = np.arange(model.n_samples + 1, dtype=np.int64)
    rng = np.random.default_rng(7)
    t = stored * model.T_s
    rate = {"growing": 900.0, "decaying": -900.0, "nan": 900.0}[shape]
    x = np.exp(rate * t)[:, None] * np.sin(3000 * t[:, None] + rng.uniform(0, 6, model.plant.nx))
    if shape == "nan":
        x[35, 2] = np.nan
    from mgsim.divergence import last_stretch

    xs, ts = last_stretch(model, stored, x)
    assert len(xs) >= 2 * WINDOWS + 1
    expected = growth(xs, ts)
    tracker = GrowthTracker(model, stored)
    start = 0
    for size in [*chunks, len(x)]:  # the last: whatever is left
        tracker.add(start, x[start : start + size])
        start = min(start + size, len(x))
    found, rows = tracker.result()
    assert rows == len(xs)
    assert found == expected
    assert (found is not None) == (shape == "growing")


def _peak_bytes(fn: Any) -> int:
    tracemalloc.start()
    try:
        fn()
        return int(tracemalloc.get_traced_memory()[1])
    finally:
        tracemalloc.stop()


@pytest.mark.slow
def test_streamed_memory_does_not_grow_with_the_horizon(tmp_path: Path) -> None:
    """Four times the horizon: the run held in memory grows by the samples it keeps (the
    control of this test); the streamed run keeps chunks and buffers of fixed size, during
    the run and in the two passes of its metrics over the scratch file (what grows is a few
    vectors of one number per sample: the sample times and indices)."""

    def scenario(horizon: float) -> Any:
        sets = (f"simulation.horizon={horizon}", "metrics.between_samples=false")
        return load_scenario("g.yaml", grid_scenario(3, 3), tuple(parse_override(s) for s in sets))

    peaks = {}
    for horizon in (1.0, 4.0):
        model = build_model(scenario(horizon))
        peaks["stream", horizon] = _peak_bytes(lambda m=model: stream_run(m, tmp_path / "s", PROV))
        peaks["memory", horizon] = _peak_bytes(lambda m=model: simulate(m))
    grown = {kind: peaks[kind, 4.0] - peaks[kind, 1.0] for kind in ("stream", "memory")}
    samples = 30_000  # added by the longer horizon (T_s = 100 us)
    assert grown["memory"] > 8 * samples * model.size, peaks  # at least the states kept
    # what may grow: vectors of one number per sample (times, sample indices), not states
    assert grown["stream"] < 16 * 8 * samples, peaks
    assert grown["stream"] < 0.1 * grown["memory"], peaks
    assert peaks["stream", 4.0] < 0.5 * peaks["memory", 4.0], peaks


def test_an_interrupted_streamed_run_leaves_nothing(root: Path, tmp_path: Path) -> None:
    sc, _ = _scenario(root, "three_dg", (), 1.0)
    calls = []

    def interrupt(fraction: float) -> None:
        calls.append(fraction)
        if fraction > 0.4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        stream_run(build_model(sc), tmp_path, PROV, progress=interrupt)
    assert calls and list(tmp_path.iterdir()) == []


def test_a_full_disk_while_streaming_is_a_disk_error_and_leaves_nothing(
    root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(atomic, "_left_open", [])  # what the failure abandons stays here

    def full(self: Any, key: Any, count: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(stream_writer.StoredSeriesWriter, "_write", full)
    sc, _ = _scenario(root, "three_dg", (), 0.3)
    with pytest.raises(DiskError):
        stream_run(build_model(sc), tmp_path, PROV)
    assert list(tmp_path.iterdir()) == []
    assert atomic.left_open()


def test_mgsim_run_streams_when_asked_and_says_so(root: Path, tmp_path: Path) -> None:
    scenario = str(root / "scenarios" / "three_dg.yaml")
    res = CliRunner().invoke(
        app, ["run", scenario, "-o", str(tmp_path), "--set", "outputs.stream=true"]
    )
    assert res.exit_code == 0, res.output
    assert "streamed)" in res.stdout and "peak line current" in res.stdout
    assert (tmp_path / "three_dg_overview.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["three_dg.h5", "three_dg_overview.png"]


def test_auto_streams_large_runs_only(root: Path) -> None:
    from mgsim.resources import streams

    small, _ = _scenario(root, "three_dg", ())
    assert not streams(small)
    long, _ = _scenario(root, "six_dg", ("simulation.horizon=150",))  # 1.5 M samples
    assert streams(long)
    off, _ = _scenario(root, "six_dg", ("simulation.horizon=150", "outputs.stream=false"))
    assert not streams(off)
