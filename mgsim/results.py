"""Results of a run in memory: states in SI, per-unit views, and the run's metrics.

Writing and reading the HDF5 file is :mod:`mgsim.results_file`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mgsim.metrics import MetricsReport, compute_metrics
from mgsim.physics.power import active_power, magnitude, reactive_power
from mgsim.protection import ProtectionScan, protection_scan
from mgsim.series import IntersamplePeaks, MetricSeries
from mgsim.switching_report import SwitchingReport

if TYPE_CHECKING:
    from mgsim.assembly import Model

Array = NDArray[np.float64]


def _dq(a: Array, n: int) -> Array:
    """``(K, 2n)`` stacked ``[d; q]`` -> ``(K, n, 2)``."""
    out: Array = np.stack([a[:, :n], a[:, n:]], axis=-1)
    return out


@dataclass(frozen=True)
class Discarded:
    """Energy a state reset removed from the network (an ideal breaker interrupting a line's
    current discards its magnetic energy).

    Attributes
    ----------
    time
        The reset's sample [s].
    what
        What the reset models.
    energy
        Stored energy before the reset less after it [J].
    """

    time: float
    what: str
    energy: float


def discarded_energy(model: Model, k: int, X: Array) -> Discarded:
    """The energy the reset of sample ``k`` removes from the SI state ``X`` (``[x; z]``, the
    state the run reached at sample ``k``, before the reset)."""
    reset = dict(model.schedule.resets)[k]
    plant = model.at(k - 1).plant  # the network the state was reached in (a fault's branch)
    x = np.asarray(X[: plant.nx], dtype=np.float64)
    after = x.copy()
    plant_part = reset.indices < plant.nx  # controller states carry no stored energy
    after[reset.indices[plant_part]] = reset.values[plant_part]
    energy = float(plant.energy(x[None])[0] - plant.energy(after[None])[0])
    return Discarded(float(np.float64(k) * model.T_s), reset.reason, energy)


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
    engine_path
        Which engine path ran: ``"linear"`` (sampled control, linear loads),
        ``"constant_power"`` (sampled control, per-sample load iteration), ``"continuous"``
        (continuous control); ``""`` when not recorded.
    series
        The metric signals at every control sample (whatever the stride) and the
        continuous-time peaks between samples; None: the metrics use the stored samples.
    discarded
        The energy each state reset removed (a tripped line's, :func:`discarded_energy`).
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
    engine_path: str = ""
    series: MetricSeries | None = None
    discarded: tuple[Discarded, ...] = ()
    switching: SwitchingReport | None = None
    """The switch-level model's report (over-modulation, waveform windows); None: averaged."""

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
    def fault_i_dq(self) -> Array | None:
        """Fault-branch currents [pu], ``(time, faulted bus, 2)``; None without faults."""
        if "i_fd" not in self.model.plant.layout:
            return None
        i = np.stack([self._blk("i_fd"), self._blk("i_fq")], axis=-1)
        out: Array = i / self.model.plant.pu.i_base
        return out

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

    def metric_series(self) -> MetricSeries:
        """The signals the metrics read: every control sample when the engine kept them,
        else the stored samples."""
        if self.series is not None:
            return self.series
        i = self.line_i_dq
        return MetricSeries(
            self.time,
            magnitude(i[..., 0], i[..., 1]),
            self.bus_v_dq,
            self.bus_v_ref_dq,
            self.dg_p,
            self.dg_p_ref,
        )

    def summary(self) -> dict[str, Any]:
        """Headline numbers at every control sample: peak line current, peak bus-voltage
        deviation, final sharing."""
        s = self.metric_series()
        i_mag = s.line_i_mag
        dev = s.bus_v_dq - s.bus_v_ref_dq
        dev_mag = magnitude(dev[..., 0], dev[..., 1])
        v_mag = magnitude(s.bus_v_dq[..., 0], s.bus_v_dq[..., 1])
        v_set = np.array([dg.V_set for dg in self.model.scenario.dgs])
        t_peak, l_peak = np.unravel_index(np.argmax(i_mag), i_mag.shape)
        topo = self.model.plant.topology
        return {
            "peak_line_current_pu": float(i_mag.max()),
            "peak_line": topo.line_ids[int(l_peak)] if topo.line_ids else "",
            "peak_line_time_s": float(s.time[t_peak]),
            "initial_line_current_pu": float(i_mag[0].max()) if i_mag.size else 0.0,
            "peak_voltage_deviation_pu": float(dev_mag.max()),
            "peak_voltage_magnitude_deviation_pu": float(np.abs(v_mag - v_set).max()),
            "final_p_pu": s.dg_p[-1].tolist(),
            "final_p_ref_pu": s.dg_p_ref[-1].tolist(),
            "final_sharing_error_pu": float(np.abs(s.dg_p[-1] - s.dg_p_ref[-1]).max()),
        }


def series_metrics(
    model: Model, s: MetricSeries, peaks: IntersamplePeaks | None = None
) -> MetricsReport:
    """The metrics of the signals ``s`` (:func:`mgsim.metrics.compute_metrics`) with the
    scenario's settings and the peaks between samples ``peaks``; no relays."""
    settings = model.scenario.metrics
    return compute_metrics(
        s.time,
        s.line_i_mag,
        s.bus_v_dq,
        s.bus_v_ref_dq,
        s.dg_p,
        s.dg_p_ref,
        list(model.schedule.event_starts),
        pickup=settings.overcurrent_pickup,
        band=settings.settling_band,
        peaks=peaks,
    )


def results_metrics(res: Results) -> MetricsReport:
    """Every metric of a run (see :mod:`mgsim.metrics`), with the scenario's settings, and
    the relays' trips and margins."""
    s = res.metric_series()
    report = series_metrics(res.model, s, s.peaks)
    scan = series_protection(res.model, s)
    return dataclasses.replace(report, trips=scan.trips(), margins=scan.margins())


def series_protection(model: Model, s: MetricSeries) -> ProtectionScan:
    """The scenario's relays scanned over the samples of ``s``."""
    stride = round(float(s.time[1] - s.time[0]) / model.T_s) if len(s.time) > 1 else 1
    step = model.T_s * stride  # every control sample, or the stored ones
    scan = protection_scan(model.scenario, model.plant.topology, step)
    scan.advance(s.line_i_mag, s.bus_v_dq)
    return scan
