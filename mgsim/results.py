"""Results of a run: states in memory, per-unit views, and the HDF5 file.

The file (written atomically: a temporary file in the target folder, renamed into place when
complete) holds, each dataset with a ``units`` attribute::

    /time                       s
    /bus/v_dq, v_mag, v_ref_dq  pu of V_base (phase peak)          (time, bus[, 2])
    /line/i_dq, i_mag           pu of I_base                        (time, line[, 2])
    /dg/i_a_dq, v_a_dq          pu (v_a: the inverter voltage applied over the next sample)
    /dg/p, q, p_ref             pu of s_base (P, Q measured at the bus)
    /load/p, q                  pu of s_base (drawn);  /load/p_set, q_set (settings)
    /secondary/...              one row per update: time, apply_time, iterations, converged,
                                K_u, p_ref, delta
    /names/bus, line, dg        component ids
    /scenario                   the YAML text exactly as read
and root attributes ``mgsim_version``, ``created`` (UTC, ISO 8601), ``scenario_name``.
"""

from __future__ import annotations

import datetime as _dt
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mgsim import __version__
from mgsim.atomic import atomic_path
from mgsim.metrics import MetricsReport, compute_metrics
from mgsim.physics.power import active_power, magnitude, reactive_power
from mgsim.scenario.events import LoadStep
from mgsim.scenario.scenario import Scenario

if TYPE_CHECKING:
    from mgsim.model.model import Model

Array = NDArray[np.float64]


def _dq(a: Array, n: int) -> Array:
    """``(K, 2n)`` stacked ``[d; q]`` -> ``(K, n, 2)``."""
    out: Array = np.stack([a[:, :n], a[:, n:]], axis=-1)
    return out


@dataclass(frozen=True)
class Results:
    """A run's stored samples, in SI, with per-unit views.

    Attributes
    ----------
    model
        The model that was run.
    sample
        Stored control-sample indices.
    x, z
        Plant and controller states [SI] at the stored samples.
    u
        Inverter voltages ``[v_ad; v_aq]`` [V] applied from each stored sample.
    i_load
        Load currents ``[i_Ld; i_Lq]`` [A].
    v_ref
        Bus-voltage references ``[v_d*; v_q*]`` [V] in effect.
    p_set, q_set
        Load settings [pu].
    ref_index
        Index of the secondary update in effect.
    scenario_text
        The scenario file's text, if known.
    engine_seconds
        Wall time of steady state + propagation [s].
    """

    model: Model
    sample: NDArray[np.int64]
    x: Array
    z: Array
    u: Array
    i_load: Array
    v_ref: Array
    p_set: Array
    q_set: Array
    ref_index: NDArray[np.int64]
    scenario_text: str | None
    engine_seconds: float

    @property
    def time(self) -> Array:
        """Sample times [s]."""
        out: Array = self.sample.astype(np.float64) * self.model.T_s
        return out

    def _blk(self, name: str) -> Array:
        return self.x[:, self.model.plant.layout[name]]

    @property
    def bus_v_dq(self) -> Array:
        """Bus voltages [pu], ``(time, bus, 2)``."""
        v = np.stack([self._blk("v_od"), self._blk("v_oq")], axis=-1)
        out: Array = v / self.model.plant.pu.v_base
        return out

    @property
    def bus_v_ref_dq(self) -> Array:
        """Bus-voltage references [pu], ``(time, bus, 2)``."""
        return _dq(self.v_ref, self.model.plant.n) / self.model.plant.pu.v_base

    @property
    def line_i_dq(self) -> Array:
        """Line currents [pu], ``(time, line, 2)``."""
        i = np.stack([self._blk("i_ld"), self._blk("i_lq")], axis=-1)
        out: Array = i / self.model.plant.pu.i_base
        return out

    @property
    def dg_i_a_dq(self) -> Array:
        """Filter (inverter-side) currents [pu], ``(time, dg, 2)``."""
        i = np.stack([self._blk("i_ad"), self._blk("i_aq")], axis=-1)
        out: Array = i / self.model.plant.pu.i_base
        return out

    @property
    def dg_v_a_dq(self) -> Array:
        """Inverter voltages (the control input) [pu], ``(time, dg, 2)``."""
        return _dq(self.u, self.model.plant.n) / self.model.plant.pu.v_base

    @property
    def load_i_dq(self) -> Array:
        """Load currents [pu], ``(time, bus, 2)``."""
        return _dq(self.i_load, self.model.plant.n) / self.model.plant.pu.i_base

    def _pq(self, i: Array) -> tuple[Array, Array]:
        # in SI (P = 3/2 v.i), then per unit of s_base
        pu = self.model.plant.pu
        v = self.bus_v_dq * pu.v_base
        i = i * pu.i_base
        return (
            active_power(v[..., 0], v[..., 1], i[..., 0], i[..., 1]) / pu.s_base,
            reactive_power(v[..., 0], v[..., 1], i[..., 0], i[..., 1]) / pu.s_base,
        )

    @property
    def dg_p(self) -> Array:
        """Generation ``3/2 (v_od i_ad + v_oq i_aq)`` [pu], ``(time, dg)``."""
        return self._pq(self.dg_i_a_dq)[0]

    @property
    def dg_q(self) -> Array:
        """Reactive generation ``3/2 (v_oq i_ad - v_od i_aq)`` [pu], ``(time, dg)``."""
        return self._pq(self.dg_i_a_dq)[1]

    @property
    def load_p(self) -> Array:
        """Active power drawn by the loads [pu], ``(time, bus)``."""
        return self._pq(self.load_i_dq)[0]

    @property
    def load_q(self) -> Array:
        """Reactive power drawn by the loads [pu], ``(time, bus)``."""
        return self._pq(self.load_i_dq)[1]

    @property
    def dg_p_ref(self) -> Array:
        """Generation references P_G* in effect [pu], ``(time, dg)``."""
        refs = np.stack([u.P_ref for u in self.model.updates])
        out: Array = refs[self.ref_index]
        return out

    @property
    def line_losses(self) -> Array:
        """Line losses ``3/2 r |i_l|^2`` per line [pu of s_base], ``(time, line)``."""
        r_pu = self.model.plant.r_l / self.model.plant.pu.z_base
        out: Array = r_pu * np.sum(self.line_i_dq**2, axis=-1)
        return out

    def summary(self) -> dict[str, Any]:
        """Headline numbers: peak line current, peak bus-voltage deviation, final sharing."""
        i_mag = magnitude(self.line_i_dq[..., 0], self.line_i_dq[..., 1])
        dev = self.bus_v_dq - self.bus_v_ref_dq
        dev_mag = magnitude(dev[..., 0], dev[..., 1])
        v_mag = magnitude(self.bus_v_dq[..., 0], self.bus_v_dq[..., 1])
        v_set = np.array([dg.V_set for dg in self.model.scenario.dgs])
        t_peak, l_peak = np.unravel_index(np.argmax(i_mag), i_mag.shape)
        topo = self.model.plant.topology
        return {
            "peak_line_current_pu": float(i_mag.max()),
            "peak_line": topo.line_ids[int(l_peak)] if topo.line_ids else "",
            "peak_line_time_s": float(self.time[t_peak]),
            "initial_line_current_pu": float(i_mag[0].max()) if i_mag.size else 0.0,
            "peak_voltage_deviation_pu": float(dev_mag.max()),
            "peak_voltage_magnitude_deviation_pu": float(np.abs(v_mag - v_set).max()),
            "final_p_pu": self.dg_p[-1].tolist(),
            "final_p_ref_pu": self.dg_p_ref[-1].tolist(),
            "final_sharing_error_pu": float(np.abs(self.dg_p[-1] - self.dg_p_ref[-1]).max()),
        }


def _write_datasets(f: Any, res: Results, comp: dict[str, Any]) -> None:
    def put(name: str, data: Any, units: str, **kw: Any) -> None:
        arr = np.asarray(data)
        opts = comp if arr.ndim > 0 and arr.size > 1 else {}
        ds = f.create_dataset(name, data=arr, **opts, **kw)
        ds.attrs["units"] = units

    topo = res.model.plant.topology
    put("time", res.time, "s")
    put("bus/v_dq", res.bus_v_dq, "pu")
    put("bus/v_mag", magnitude(res.bus_v_dq[..., 0], res.bus_v_dq[..., 1]), "pu")
    put("bus/v_ref_dq", res.bus_v_ref_dq, "pu")
    put("line/i_dq", res.line_i_dq, "pu")
    put("line/i_mag", magnitude(res.line_i_dq[..., 0], res.line_i_dq[..., 1]), "pu")
    put("dg/i_a_dq", res.dg_i_a_dq, "pu")
    put("dg/v_a_dq", res.dg_v_a_dq, "pu")
    put("dg/p", res.dg_p, "pu")
    put("dg/q", res.dg_q, "pu")
    put("dg/p_ref", res.dg_p_ref, "pu")
    put("load/p", res.load_p, "pu")
    put("load/q", res.load_q, "pu")
    put("load/p_set", res.p_set, "pu")
    put("load/q_set", res.q_set, "pu")
    ups = res.model.updates
    put("secondary/time", [u.time for u in ups], "s")
    put("secondary/apply_time", [u.apply_time for u in ups], "s")
    put("secondary/iterations", np.array([u.iterations for u in ups], dtype=np.int64), "1")
    put("secondary/converged", np.array([u.converged for u in ups], dtype=bool), "1")
    put("secondary/K_u", np.stack([u.K_u for u in ups]), "1")
    put("secondary/p_ref", np.stack([u.P_ref for u in ups]), "pu")
    put("secondary/delta", np.stack([u.delta for u in ups]), "rad")
    for group, ids in (("bus", topo.bus_ids), ("line", topo.line_ids), ("dg", topo.dg_ids)):
        put(f"names/{group}", np.array(ids, dtype=object), "1", dtype=_str_dtype())
    f.create_dataset("scenario", data=res.scenario_text or "", dtype=_str_dtype())
    f["scenario"].attrs["units"] = "1"


def _str_dtype() -> Any:
    import h5py

    return h5py.string_dtype("utf-8")


def write_results(res: Results, folder: str | Path) -> Path:
    """Write ``folder/<scenario name>.h5`` atomically and return its path.

    The file is written to a temporary name in ``folder`` and renamed into place only when
    complete, so a failed or interrupted write leaves no partial file.
    """
    import h5py

    folder = Path(folder)
    sc = res.model.scenario
    target = folder / f"{sc.name}.h5"
    outputs = sc.outputs
    comp: dict[str, Any] = {}
    if outputs.compression == "gzip":
        comp = {"compression": "gzip", "compression_opts": outputs.compression_level}
    elif outputs.compression == "lzf":
        comp = {"compression": "lzf"}
    with atomic_path(target) as tmp:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with h5py.File(tmp, "w") as f:
            f.attrs["mgsim_version"] = __version__
            f.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
            f.attrs["scenario_name"] = sc.name
            _write_datasets(f, res, comp)
    return target


def event_start_times(scenario: Scenario) -> list[float]:
    """Start times of the scenario's load events [s] (a step's time, a ramp's start)."""
    return [e.time if isinstance(e, LoadStep) else e.start for e in scenario.events]


def results_metrics(res: Results) -> MetricsReport:
    """Every metric of a run (see :mod:`mgsim.metrics`), with the scenario's settings."""
    settings = res.model.scenario.metrics
    i = res.line_i_dq
    return compute_metrics(
        res.time,
        magnitude(i[..., 0], i[..., 1]),
        res.bus_v_dq,
        res.bus_v_ref_dq,
        res.dg_p,
        res.dg_p_ref,
        event_start_times(res.model.scenario),
        pickup=settings.overcurrent_pickup,
        band=settings.settling_band,
    )
