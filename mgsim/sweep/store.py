"""The sweep file: one HDF5 file with a ``point`` dimension, valid at every moment.

Layout (every dataset has ``units`` and ``dims`` attributes)::

    /parameters/names        (param,)                swept labels ('a_ij', 'controller.K_v')
    /parameters/paths        (param,)                fields each sets (';'-separated)
    /parameters/values       (point, param)          the grid, in point order
    /points/status           (point,)   int8         0 pending, 1 done, 2 failed
    /points/error            (point,)   str          why a point failed ('' otherwise)
    /metrics/<name>          (point,)                Table III metrics (pu, s; nan if failed)
    /time                    (time,)    s            times of the stored series
    /series/<group>/<name>   (point, time, ...)      pu, like `mgsim run`'s datasets
    /names/bus, line, dg     component ids
    /scenario, /sweep        the scenario's YAML text; the sweep file or command line
root attributes: ``kind = 'sweep'``, ``sweep_name``, ``scenario_name``, ``mgsim_version``,
``created``, ``fingerprint`` (what ``--resume`` checks), ``series_stride`` (control samples,
0 when no series are stored), ``n_points``, ``points_done``, ``points_failed``, ``complete``.

The skeleton (every point pending) is written to a temporary name and renamed into place; then
each finished batch is written and flushed, so an interrupted sweep leaves a valid file whose
``points/status`` says which points are done.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from mgsim import __version__
from mgsim.atomic import atomic_path
from mgsim.model.loads import sample_index
from mgsim.sweep.plan import SweepPlan
from mgsim.sweep.worker import METRICS, SERIES, PointResult

PENDING, DONE, FAILED = 0, 1, 2
FILE_NAME = "sweep.h5"


def _str() -> Any:
    return h5py.string_dtype("utf-8")


def _put(f: h5py.File, name: str, data: Any, units: str, dims: str, **kw: Any) -> None:
    ds = f.create_dataset(name, data=data, **kw)
    ds.attrs["units"] = units
    ds.attrs["dims"] = dims


def series_times(plan: SweepPlan) -> NDArray[np.float64]:
    """Times of the stored series [s] (empty without series)."""
    if plan.series_stride is None:
        return np.zeros(0)
    sim = plan.scenarios[0].simulation
    k = np.arange(0, sample_index(sim.horizon, sim.T_s) + 1, plan.series_stride)
    out: NDArray[np.float64] = k.astype(np.float64) * sim.T_s
    return out


def create(path: Path, plan: SweepPlan, batch_size: int = 32) -> None:
    """Write the skeleton of ``plan``'s file (every point pending) atomically at ``path``;
    series are chunked by ``batch_size`` points (one chunk per batch)."""
    sc = plan.scenarios[0]
    n_pt = len(plan.points)
    sizes = {"bus": len(sc.dgs), "line": len(sc.lines), "dg": len(sc.dgs), "dq": 2}
    comp: dict[str, Any] = {}
    if sc.outputs.compression == "gzip":
        comp = {"compression": "gzip", "compression_opts": sc.outputs.compression_level}
    elif sc.outputs.compression == "lzf":
        comp = {"compression": "lzf"}
    times = series_times(plan)
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(
            kind="sweep",
            sweep_name=plan.name,
            scenario_name=sc.name,
            mgsim_version=__version__,
            created=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            fingerprint=plan.fingerprint,
            series_stride=plan.series_stride or 0,
            n_points=n_pt,
            points_done=0,
            points_failed=0,
            complete=False,
        )
        _put(f, "parameters/names", [a.name for a in plan.axes], "1", "param", dtype=_str())
        paths = [";".join(a.paths) for a in plan.axes]
        _put(f, "parameters/paths", paths, "1", "param", dtype=_str())
        _put(f, "parameters/values", np.array(plan.points, dtype=float), "1", "point,param")
        _put(f, "points/status", np.zeros(n_pt, np.int8), "1", "point")
        f["points/status"].attrs["meaning"] = "0 pending, 1 done, 2 failed"
        _put(f, "points/error", [""] * n_pt, "1", "point", dtype=_str())
        for key, units in METRICS.items():
            _put(f, f"metrics/{key}", np.full(n_pt, np.nan), units, "point")
        _put(f, "time", times, "s", "time")
        if len(times):
            chunk = max(1, min(n_pt, batch_size))
            for name, (_, dims) in SERIES.items():
                shape = (n_pt, len(times), *(sizes[d] for d in dims.split(",")))
                ds = f.create_dataset(
                    f"series/{name}", shape, float, fillvalue=np.nan,
                    chunks=(chunk, *shape[1:]), **comp,
                )  # fmt: skip
                ds.attrs.update(units="pu", dims=f"point,time,{dims}")
        topo = {"bus": [d.bus for d in sc.dgs], "line": [ln.id for ln in sc.lines]}
        topo["dg"] = [d.id for d in sc.dgs]
        for group, ids in topo.items():
            _put(f, f"names/{group}", ids, "1", group, dtype=_str())
        f.create_dataset("scenario", data=plan.scenario_text, dtype=_str())
        f.create_dataset("sweep", data=plan.definition, dtype=_str())


def pending(path: Path, plan: SweepPlan) -> list[int] | str:
    """Indices of the points not yet run in an existing file, or why it cannot be resumed."""
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("kind") != "sweep" or f.attrs.get("fingerprint") != plan.fingerprint:
                return "it holds a different sweep (scenario, parameters or stride differ)"
            status = f["points/status"][()]
    except (OSError, KeyError) as exc:
        return f"cannot read it as a sweep file ({exc})"
    return [int(i) for i in np.flatnonzero(status == PENDING)]


def _runs(points: tuple[PointResult, ...]) -> list[list[PointResult]]:
    """Split points into runs of consecutive indices (each run is one slice write)."""
    runs: list[list[PointResult]] = []
    for p in sorted(points, key=lambda p: p.index):
        if runs and runs[-1][-1].index + 1 == p.index:
            runs[-1].append(p)
        else:
            runs.append([p])
    return runs


def write_points(f: h5py.File, points: tuple[PointResult, ...], engine_seconds: float) -> None:
    """Store finished points and flush (the file stays valid if the sweep stops next)."""
    series = [name for name in SERIES if f"series/{name}" in f]
    for run in _runs(points):
        sl = slice(run[0].index, run[-1].index + 1)
        for key in METRICS:
            f[f"metrics/{key}"][sl] = [p.metrics[key] if p.ok else np.nan for p in run]
        for name in series:
            ds = f[f"series/{name}"]
            block = np.full((len(run), *ds.shape[1:]), np.nan)
            for j, p in enumerate(run):
                if p.ok:
                    block[j] = p.series[name]
            ds[sl] = block
        f["points/status"][sl] = np.array([DONE if p.ok else FAILED for p in run], np.int8)
        if not all(p.ok for p in run):
            f["points/error"][sl] = [p.error for p in run]
    status = f["points/status"][()]
    f.attrs["points_done"] = int(np.sum(status == DONE))
    f.attrs["points_failed"] = int(np.sum(status == FAILED))
    f.attrs["engine_seconds"] = float(f.attrs.get("engine_seconds", 0.0)) + engine_seconds
    f.flush()


def finish(f: h5py.File) -> bool:
    """Mark the file complete when no point is pending; return whether it is."""
    done = bool(np.all(f["points/status"][()] != PENDING))
    f.attrs["complete"] = done
    f.flush()
    return done
