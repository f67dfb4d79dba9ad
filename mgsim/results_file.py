"""The HDF5 results file: write it atomically, read it back for ``inspect`` and ``plot``.

Layout (every dataset has a ``units`` attribute; every dimension is an HDF5 dimension scale,
so each group opens as an xarray Dataset with named dimensions:
``xarray.open_dataset(path, group="line", engine="h5netcdf")``)::

    /time                         s      (time)
    /scenario                     the scenario YAML exactly as read (string)
    /scenario_effective           the scenario that ran, after --set, --controller and
                                  --t-end, as YAML (string; every field, SI numbers); it
                                  loads back with mgsim.api.load_scenario
    /bus    v_dq, v_ref_dq        pu     (time, bus, axis)      axis = d, q
            v_mag                 pu     (time, bus)
            f                     Hz     (time, bus)    PLL frequency (mgsim run; not streamed)
    /line   i_dq                  pu     (time, line, axis)
            i_mag                 pu     (time, line)
    /dg     i_a_dq, v_a_dq        pu     (time, dg, axis)       v_a: the control input
            p, q, p_ref           pu     (time, dg)
            current_limited,      1      (time, dg)   with dgs[].limits: 1 where the
            voltage_limited                           limiter acts at the stored sample
    /load   p, q, p_set, q_set    pu     (time, bus)
    /secondary time, apply_time   s      (update)
            iterations, converged        (update)
            K_u, p_ref, delta     1, pu, rad  (update, dg)
            consensus_error       1      (update): max |K_u,i - exact K_u|
            K_u_iterations        1      (update, iteration, dg)  explicit in time only
            iteration_time        s      (update, iteration)      explicit in time only
            consensus_rate        1      (update): lossless |z| per iteration, ditto
    /metrics  see :class:`mgsim.metrics.MetricsReport`   (window[, line | bus | dg])
    /names  bus, line, dg         component ids

Each group carries its own coordinate scales (``time``, ``bus``, ``line``, ``dg``, ``axis``,
``update``, ``window``). Root attributes: ``mgsim_version``, ``numpy_version``,
``scipy_version``, ``created`` (UTC), ``scenario_name``, ``scenario_sha256``,
``command_line``, ``git_commit`` (when mgsim runs from a checkout), ``overrides`` (one
``--set``/``--controller`` per line), ``horizon_s`` [s], ``T_s`` [s] (control sample time),
``output_stride`` (every n-th control sample is stored), ``n_samples`` (control samples
simulated, ``horizon / T_s``), ``engine_path`` (``linear``, ``constant_power`` or
``continuous``), ``controller``. Files written before ``/scenario_effective``, ``T_s``,
``output_stride``, ``n_samples`` and ``engine_path`` existed lack them; readers treat them
as not recorded. Time series are chunked along time (about 1,000 samples per chunk) with the
scenario's compression.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mgsim import __version__
from mgsim.atomic import atomic_hdf5
from mgsim.frequency import frequency_of_results
from mgsim.metrics import MetricsReport
from mgsim.physics.power import magnitude
from mgsim.results import Discarded, Results
from mgsim.results_genset import write_gensets
from mgsim.results_secondary import write_secondary
from mgsim.results_switching import write_switching
from mgsim.scenario.dump import scenario_yaml
from mgsim.scenario.scenario import Outputs

if TYPE_CHECKING:
    from mgsim.assembly import Model

Array = NDArray[np.float64]
CHUNK_TIME = 1000
"""Samples per chunk along time (at most)."""
CHUNK_BYTES = 4 << 20
"""Bytes per chunk of a time series (at most, but one sample): large networks get fewer
samples per chunk, so a chunk is cheap to write whole while the run streams [B]."""


def time_chunk(shape: tuple[int, ...]) -> int:
    """Samples per chunk of a time series of ``shape`` (time first)."""
    row = 8 * int(np.prod(shape[1:], dtype=np.int64))
    return max(1, min(shape[0], CHUNK_TIME, CHUNK_BYTES // max(row, 1)))


@dataclass(frozen=True)
class Provenance:
    """Where a result came from: the command line, the overrides and the input's hash."""

    command_line: str
    overrides: tuple[str, ...] = ()


def git_commit() -> str:
    """The commit of the mgsim checkout this code runs from, or "" if not a checkout."""
    here = Path(__file__).resolve().parent
    try:
        proc = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    if proc.returncode != 0:
        return ""
    return proc.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


class ScaleWriter:
    """Writes datasets with dimension scales, one set of scales per group."""

    def __init__(self, f: Any, compression: dict[str, Any]) -> None:
        self.f = f
        self.compression = compression

    def scale(self, group: str, name: str, values: Any, units: str = "1") -> None:
        import h5py

        arr = np.asarray(values)
        kw: dict[str, Any] = {}
        if arr.dtype.kind in "UO":
            kw["dtype"] = h5py.string_dtype("utf-8")
            arr = np.array([str(v) for v in arr], dtype=object)
        path = f"{group}/{name}" if group else name
        ds = self.f.create_dataset(path, data=arr, **kw)
        ds.make_scale(name)
        ds.attrs["units"] = units

    def data(self, group: str, name: str, values: Any, dims: tuple[str, ...], units: str) -> None:
        arr = np.asarray(values)
        kw: dict[str, Any] = {}
        if arr.ndim and arr.size > 1:
            chunks = list(arr.shape)
            if dims and dims[0] == "time":
                chunks[0] = time_chunk(arr.shape)
            kw = {"chunks": tuple(max(c, 1) for c in chunks), **self.compression}
        ds = self.f.create_dataset(f"{group}/{name}", data=arr, **kw)
        ds.attrs["units"] = units
        for axis, dim in enumerate(dims):
            ds.dims[axis].attach_scale(self.f[f"{group}/{dim}"])


def compression_options(outputs: Outputs) -> dict[str, Any]:
    """h5py dataset options of a scenario's ``outputs.compression``. A compressed dataset
    is byte-shuffled first (the bytes of like significance together): with gzip, a third
    smaller and a third faster to write on mgsim's series; readers see no difference."""
    if outputs.compression == "gzip":
        return {
            "compression": "gzip",
            "compression_opts": outputs.compression_level,
            "shuffle": True,
        }
    if outputs.compression == "lzf":
        return {"compression": "lzf", "shuffle": True}
    return {}


SeriesData = tuple[str, str, Array, tuple[str, ...], str]
"""``(group, name, values, dims, units)`` of one stored time series."""


def series_datasets(res: Results) -> list[SeriesData]:
    """The stored time series of ``res`` (every row of it), in the file's layout."""
    v, v_ref, i_l = res.bus_v_dq, res.bus_v_ref_dq, res.line_i_dq
    bus, line, dg, load = (
        ("time", "bus", "axis"),
        ("time", "line", "axis"),
        ("time", "dg"),
        (
            "time",
            "bus",
        ),
    )
    out: list[SeriesData] = [
        ("bus", "v_dq", v, bus, "pu"),
        ("bus", "v_ref_dq", v_ref, bus, "pu"),
        ("bus", "v_mag", magnitude(v[..., 0], v[..., 1]), bus[:2], "pu"),
        ("line", "i_dq", i_l, line, "pu"),
        ("line", "i_mag", magnitude(i_l[..., 0], i_l[..., 1]), line[:2], "pu"),
        ("dg", "i_a_dq", res.dg_i_a_dq, (*dg, "axis"), "pu"),
        ("dg", "v_a_dq", res.dg_v_a_dq, (*dg, "axis"), "pu"),
    ]
    out += [("dg", name, values, dg, "pu") for name, values in (
        ("p", res.dg_p), ("q", res.dg_q), ("p_ref", res.dg_p_ref)
    )]  # fmt: skip
    out += [("load", name, values, load, "pu") for name, values in (
        ("p", res.load_p), ("q", res.load_q), ("p_set", res.p_set), ("q_set", res.q_set)
    )]  # fmt: skip
    i_f = res.fault_i_dq
    if i_f is not None:  # bus faults: the current of each fault branch
        fault = ("time", "fault", "axis")
        out.append(("fault", "i_dq", i_f, fault, "pu"))
        out.append(("fault", "i_mag", magnitude(i_f[..., 0], i_f[..., 1]), fault[:2], "pu"))
    if res.model.limits is not None:  # inverter limits: when each limiter acts
        from mgsim.engine.limited import limiter_flags

        current, voltage = limiter_flags(res.model, res.sample, np.hstack([res.x, res.z]))
        out.append(("dg", "current_limited", current.astype(np.int8), dg, "1"))
        out.append(("dg", "voltage_limited", voltage.astype(np.int8), dg, "1"))
    return out


def write_series_scales(w: ScaleWriter, model: Model, time: Array) -> None:
    """The coordinate scales of the series groups (``time``, component ids, ``axis``)."""
    topo = model.plant.topology
    groups = {"bus": topo.bus_ids, "line": topo.line_ids, "dg": topo.dg_ids, "load": topo.bus_ids}
    if "i_fd" in model.plant.layout:  # the buses of the fault branches
        groups["fault"] = tuple(model.plant.layout.block("i_fd").owners)
    for group, ids in groups.items():
        w.scale(group, "time", time, "s")
        w.scale(group, "bus" if group == "load" else group, list(ids))
        if group != "load":
            w.scale(group, "axis", ["d", "q"])


def _write_series(w: ScaleWriter, res: Results) -> None:
    write_series_scales(w, res.model, res.time)
    for group, name, values, dims, units in series_datasets(res):
        w.data(group, name, values, dims, units)


METRIC_DATASETS: tuple[tuple[str, str, str], ...] = (
    ("line_peak", "line", "pu"),
    ("line_peak_time", "line", "s"),
    ("v_dev_mag", "bus", "pu"),
    ("v_dev_vec", "bus", "pu"),
    ("line_overshoot", "line", "1"),
    ("v_overshoot", "bus", "1"),
    ("p_overshoot", "dg", "1"),
    ("line_settling", "line", "s"),
    ("v_settling", "bus", "s"),
    ("p_settling", "dg", "s"),
    ("sharing_error", "dg", "pu"),
)

CONTINUOUS_METRICS: tuple[tuple[str, str, str], ...] = (
    ("line_peak_continuous", "line", "pu"),
    ("v_dev_vec_continuous", "bus", "pu"),
    ("v_dev_mag_continuous", "bus", "pu"),
)
"""Peaks between samples (exact solution); absent in files from before they existed."""
"""Per-window metric datasets: name, component dimension, units."""


def write_metrics(w: ScaleWriter, model: Model, report: MetricsReport) -> None:
    """``/metrics``: every metric per window, and the headline numbers as attributes."""
    topo = model.plant.topology
    w.scale("metrics", "window", [win.label for win in report.windows])
    for dim, ids in (("line", topo.line_ids), ("bus", topo.bus_ids), ("dg", topo.dg_ids)):
        w.scale("metrics", dim, list(ids))
    w.data("metrics", "window_start", [win.start for win in report.windows], ("window",), "s")
    w.data("metrics", "window_end", [win.end for win in report.windows], ("window",), "s")
    for name, dim, units in METRIC_DATASETS:
        w.data("metrics", name, getattr(report, name), ("window", dim), units)
    for name, dim, units in CONTINUOUS_METRICS:
        values = getattr(report, name)
        if values is not None:
            w.data("metrics", name, values, ("window", dim), units)
    w.data("metrics", "overcurrent_time", report.overcurrent_time, ("line",), "s")
    group = w.f["metrics"]
    group.attrs["continuous_method"] = report.continuous_method
    group.attrs["overcurrent_pickup_pu"] = report.pickup
    group.attrs["settling_band"] = report.band
    for key, value in report.headline().items():
        group.attrs[key] = value
    write_protection(w, model, report)


def write_protection(w: ScaleWriter, model: Model, report: MetricsReport) -> None:
    """``/protection``: one row per relay that would operate (``trip`` dimension, in time
    order) and one per relay element with how close it came (``relay_element``:
    ``element_*``);
    the attribute ``relays`` counts the scenario's relay entries."""
    tables = (
        ("trip", "", report.trips, ("relay", "device", "element"),
         (("time", "s"), ("pickup_time", "s"), ("value", "pu"), ("threshold", "pu"))),
        ("relay_element", "element_", report.margins, ("relay", "element"),
         (("threshold", "pu"), ("extreme", "pu"), ("progress", "1"))),
    )  # fmt: skip
    for dim, prefix, rows, words, numbers in tables:
        w.scale("protection", dim, np.arange(len(rows), dtype=np.int64))
        for name in words:
            _strings(w, f"protection/{prefix}{name}", [getattr(r, name) for r in rows], dim)
        for name, units in numbers:
            values = np.array([getattr(r, name) for r in rows], dtype=np.float64)
            w.data("protection", f"{prefix}{name}", values, (dim,), units)
    w.f["protection"].attrs["relays"] = len(model.scenario.protection.relays)
    w.f["protection"].attrs["acts"] = "no: the relays report, the run goes on"


def _strings(w: ScaleWriter, path: str, values: list[str], dim: str) -> None:
    """A UTF-8 string dataset along the scale ``dim`` of its group."""
    import h5py

    data = np.array(values, dtype=object)
    ds = w.f.create_dataset(path, data=data, dtype=h5py.string_dtype("utf-8"))
    ds.attrs["units"] = "1"
    ds.dims[0].attach_scale(w.f[f"{path.rsplit('/', 1)[0]}/{dim}"])


def write_resets(w: ScaleWriter, discarded: tuple[Discarded, ...]) -> None:
    """``/resets``: each state reset of the run (a tripped line's current interrupted): its
    ``time`` [s], ``what`` and the stored ``energy`` it discarded [J]."""
    w.scale("resets", "reset", np.arange(len(discarded), dtype=np.int64))
    _strings(w, "resets/what", [d.what for d in discarded], "reset")
    w.data("resets", "time", np.array([d.time for d in discarded]), ("reset",), "s")
    w.data("resets", "energy", np.array([d.energy for d in discarded]), ("reset",), "J")


def write_header(
    f: Any,
    model: Model,
    scenario_text: str | None,
    provenance: Provenance,
    engine_path: str,
    time: Array,
) -> ScaleWriter:
    """The root attributes, ``/time``, the scenario texts and ``/names`` of a results file;
    returns the writer for the rest (the scenario's compression)."""
    import h5py
    import scipy

    sc = model.scenario
    text = scenario_text or ""
    f.attrs["mgsim_version"] = __version__
    f.attrs["numpy_version"] = np.__version__
    f.attrs["scipy_version"] = scipy.__version__
    f.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    f.attrs["scenario_name"] = sc.name
    f.attrs["scenario_sha256"] = hashlib.sha256(text.encode("utf-8")).hexdigest()
    f.attrs["command_line"] = provenance.command_line
    f.attrs["overrides"] = "\n".join(provenance.overrides)
    f.attrs["git_commit"] = git_commit()
    f.attrs["horizon_s"] = sc.simulation.horizon
    f.attrs["T_s"] = sc.simulation.T_s
    f.attrs["output_stride"] = sc.simulation.output_stride
    f.attrs["n_samples"] = model.n_samples
    f.attrs["engine_path"] = engine_path
    f.attrs["controller"] = sc.controller_summary()
    f.attrs["secondary_update"] = sc.secondary.update.policy
    f.attrs["event_times_s"] = np.array(model.schedule.event_starts, dtype=np.float64)
    w = ScaleWriter(f, compression_options(sc.outputs))
    w.scale("", "time", time, "s")
    for name, value in (("scenario", text), ("scenario_effective", scenario_yaml(sc))):
        f.create_dataset(name, data=value, dtype=h5py.string_dtype("utf-8"))
        f[name].attrs["units"] = "1"
    topo = model.plant.topology
    for group, ids in (("bus", topo.bus_ids), ("line", topo.line_ids), ("dg", topo.dg_ids)):
        f.create_dataset(
            f"names/{group}",
            data=np.array(list(ids), dtype=object),
            dtype=h5py.string_dtype("utf-8"),
        )
        f[f"names/{group}"].attrs["units"] = "1"
    return w


def write_results(
    res: Results,
    report: MetricsReport,
    folder: str | Path,
    provenance: Provenance,
    attrs: dict[str, Any] | None = None,
) -> Path:
    """Write ``folder/<scenario name>.h5`` atomically (complete or absent); return its path.

    ``attrs`` are extra file attributes (the divergence verdict of :mod:`mgsim.divergence`).
    """
    target = Path(folder) / f"{res.model.scenario.name}.h5"
    with atomic_hdf5(target) as f:  # HDF5 in memory: a full disk is one OSError
        w = write_header(f, res.model, res.scenario_text, provenance, res.engine_path, res.time)
        _write_series(w, res)
        frequency_of_results(w, f, res)
        write_secondary(w, res.model)
        write_switching(w, f, res)
        write_gensets(w, f, res)
        write_metrics(w, res.model, report)
        write_resets(w, res.discarded)
        for key, value in (attrs or {}).items():
            f.attrs[key] = value
    return target
