"""Read an mgsim results file back (``inspect``, ``plot``, the figures of ``run``).

The layout is described in :mod:`mgsim.results_file`, which writes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgsim.plots import OverviewData, SecondaryData
from mgsim.protection import Margin, Trip
from mgsim.results import Discarded
from mgsim.results_file import CONTINUOUS_METRICS, METRIC_DATASETS

Array = NDArray[np.float64]


class ResultsFileError(ValueError):
    """A file that is not an mgsim results file (or is damaged)."""


def _optional(f: Any, name: str) -> Any:
    """Dataset ``name`` of an open results file, or None where the run wrote none."""
    return f[name][()] if name in f else None


def _names(f: Any, group: str) -> tuple[str, ...]:
    return tuple(s.decode() if isinstance(s, bytes) else str(s) for s in f[f"names/{group}"][()])


@dataclass(frozen=True)
class StoredResults:
    """What ``inspect`` and ``plot`` need from a results file.

    ``scenario_as_read`` and ``scenario_effective`` are the texts of ``/scenario`` and
    ``/scenario_effective``; None where the file has no such dataset (older files).
    ``trips`` are the relay operations of ``/protection``, ``relays`` the number of relay
    entries of the scenario (0 in files without ``/protection``), ``margins`` how close each
    relay element came to operating; ``resets`` the state resets of ``/resets`` (line trips)
    with the energy each discarded; ``fault_i_mag`` the fault-branch currents ``(time, fault)``
    [pu] of the buses ``fault_names`` (None without faults).
    """

    path: Path
    attrs: dict[str, Any]
    overview: OverviewData
    secondary: SecondaryData
    metrics: dict[str, Array]
    window_labels: tuple[str, ...]
    periodic_secondary: bool
    scenario_as_read: str | None = None
    scenario_effective: str | None = None
    trips: tuple[Trip, ...] = ()
    relays: int = 0
    margins: tuple[Margin, ...] = ()
    resets: tuple[Discarded, ...] = ()
    fault_i_mag: Array | None = None
    fault_names: tuple[str, ...] = ()
    limiters: tuple[str, ...] = ()
    """Per DG and limiter that acts: when, in words (from ``/dg/*_limited``)."""
    bus_f: Array | None = None
    """PLL frequency of each bus [Hz], ``(time, bus)`` (None in files without ``/bus/f``)."""
    switching: tuple[str, ...] = ()
    """The switch-level model's settings, over-modulation and windows, in words."""
    rotor_f: Array | None = None
    """Each genset's rotor speed as a frequency [Hz], ``(time, genset)`` (``/genset``)."""
    genset_names: tuple[str, ...] = ()
    """The gensets of ``rotor_f``."""


def read_results_file(path: Path, time_step: int = 1) -> StoredResults:
    """Read a results file written by :func:`write_results` (the series at every
    ``time_step``-th stored sample: a large file's figures, :func:`figure_step`).

    Raises
    ------
    ResultsFileError
        If the file is missing, not HDF5, or lacks the datasets of an mgsim results file.
    """
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return _read(path, f, time_step)
    except FileNotFoundError:
        raise ResultsFileError(f"{path}: no such file") from None
    except OSError as exc:
        raise ResultsFileError(f"{path}: not an HDF5 file ({exc})") from None
    except KeyError as exc:
        raise ResultsFileError(f"{path}: not an mgsim results file (missing {exc})") from None


FIGURE_BYTES = 256 << 20
"""The series read for figures take at most about this much memory [B]."""


def figure_step(path: Path) -> int:
    """Every how many stored samples the figures of ``path`` read, so that the series they
    read stay within :data:`FIGURE_BYTES` (1 for all but large, long runs)."""
    import h5py

    with h5py.File(path, "r") as f:
        names = ("bus/v_dq", "bus/v_ref_dq", "line/i_mag", "dg/p", "dg/p_ref", "dg/v_a_dq")
        total = sum(f[n].size * 8 for n in names if n in f)
        samples = len(f["time"])
    return max(1, -(-total // FIGURE_BYTES)) if samples > 1 else 1


def _read(path: Path, f: Any, step: int = 1) -> StoredResults:
    attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
    events = tuple(float(t) for t in np.atleast_1d(attrs.get("event_times_s", [])))
    title = f"{attrs['scenario_name']} ({attrs.get('controller', '?')})"
    dg = _names(f, "dg")
    every = slice(None, None, step)
    overview = OverviewData(
        time=f["time"][every],
        bus_names=_names(f, "bus"),
        line_names=_names(f, "line"),
        dg_names=dg,
        bus_v_dq=f["bus/v_dq"][every],
        bus_v_ref_dq=f["bus/v_ref_dq"][every],
        line_i_mag=f["line/i_mag"][every],
        dg_p=f["dg/p"][every],
        dg_p_ref=f["dg/p_ref"][every],
        dg_v_a_dq=f["dg/v_a_dq"][every],
        event_times=events,
        title=title,
    )
    secondary = SecondaryData(
        update_time=f["secondary/apply_time"][()],
        K_u=f["secondary/K_u"][()],
        delta=f["secondary/delta"][()],
        dg_names=dg,
        t_end=float(f["time"][-1]),
        event_times=events,
        title=title,
        iteration_time=_optional(f, "secondary/iteration_time"),
        K_u_iterations=_optional(f, "secondary/K_u_iterations"),
        consensus_error=_optional(f, "secondary/consensus_error"),
        consensus_rate=_optional(f, "secondary/consensus_rate"),
    )
    metrics = {name: f[f"metrics/{name}"][()] for name, _, _ in METRIC_DATASETS}
    metrics.update(
        {
            name: f[f"metrics/{name}"][()]
            for name, _, _ in CONTINUOUS_METRICS
            if name in f["metrics"]
        }
    )
    metrics["overcurrent_time"] = f["metrics/overcurrent_time"][()]
    labels = tuple(s.decode() if isinstance(s, bytes) else str(s) for s in f["metrics/window"][()])
    for key, value in f["metrics"].attrs.items():
        attrs[f"metrics.{key}"] = value
    periodic = attrs.get("secondary_update") == "periodic"
    as_read, effective = (_text(f, name) for name in ("scenario", "scenario_effective"))
    trips, relays, margins = _protection(f)
    return StoredResults(
        path, attrs, overview, secondary, metrics, labels, periodic, as_read, effective,
        trips, relays, margins, _resets(f), *_faults(f, every), _limiters(f),
        f["bus/f"][every] if "bus/f" in f else None, _switching(f),
        f["genset/f_rotor"][every] if "genset" in f else None,
        tuple(_decoded(f["genset/genset"][()])) if "genset" in f else (),
    )  # fmt: skip


def _decoded(values: Array) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in values]


def _percent(values: Array, names: Sequence[str]) -> str:
    return ", ".join(f"{n} {100 * v:.3g} %" for n, v in zip(names, values, strict=True))


def _switching(f: Any) -> tuple[str, ...]:
    """``/switching`` in words: the bridge, over-modulation and each window's THD and
    ripple (phase a); nothing for an averaged run."""
    if "switching" not in f:
        return ()
    g, dgs = f["switching"], _names(f, "dg")
    a = g.attrs
    carriers, T_c = int(a["carriers_per_sample"]), float(a["T_c"])
    share = g["overmodulated_share"][()]
    over = _percent(share[share > 0], [d for d, v in zip(dgs, share, strict=True) if v > 0])
    out = [
        f"two-level PWM bridges, {_decode(a['modulation'])} modulation, {carriers} carrier "
        f"period{'s' if carriers > 1 else ''} per sample ({1e-3 / T_c:g} kHz), V_dc "
        f"{float(a['V_dc']):g} V, angle {_decode(a['angle'])}; over-modulation: "
        f"{over or 'none'} (of the carrier periods)"
    ]
    if _decode(a.get("start", "averaged")) == "periodic":
        out.append(
            f"start: the periodic steady state over {int(a['period_samples'])} samples; the "
            f"averaged steady state is {float(a['start_distance_pu']):.3g} pu from it, one "
            f"period repeats to {float(a['repeat_error_pu']):.3g} pu"
        )
    for key in sorted(k for k in g if k.startswith("window_")):
        w = g[key]
        buses = _names(f, "bus")
        out.append(
            f"{float(w.attrs['start']):g}-{float(w.attrs['end']):g} s: THD i_a "
            f"{_percent(w['thd_i_a'][()], dgs)}; ripple i_a (p-p) "
            + ", ".join(f"{d} {v:.3g} A" for d, v in zip(dgs, w["ripple_i_a"][()], strict=True))
            + f"; THD v_o {_percent(w['thd_v_o'][()], buses)}"
        )
    return tuple(out)


def _limiters(f: Any) -> tuple[str, ...]:
    """``"DG1 current limited 0.1001 s to 0.2003 s (1 interval, 250 stored samples)"``."""
    out = []
    time, names = f["time"][()], _names(f, "dg")
    for kind in ("current", "voltage"):
        name = f"dg/{kind}_limited"
        if name not in f:
            continue
        flags = f[name][()].astype(bool)
        for j, dg in enumerate(names):
            on = flags[:, j]
            if not on.any():
                continue
            starts = int(np.sum(on[1:] & ~on[:-1]) + on[0])
            hit = time[on]
            out.append(
                f"{dg} {kind} limited from {hit[0]:.4f} s to {hit[-1]:.4f} s "
                f"({starts} interval{'s' if starts > 1 else ''}, {int(on.sum())} stored samples)"
            )
    return tuple(out)


def _protection(f: Any) -> tuple[tuple[Trip, ...], int, tuple[Margin, ...]]:
    """The relay operations of ``/protection``, the relay count and the element margins
    (none in older files)."""
    if "protection" not in f:
        return (), 0, ()
    g = f["protection"]

    def rows(prefix: str, words: tuple[str, ...], numbers: tuple[str, ...]) -> list[Any]:
        text = [[_decode(v) for v in g[prefix + k][()]] for k in words]
        return list(zip(*text, *(g[prefix + k][()].tolist() for k in numbers), strict=True))

    trips = rows("", ("relay", "device", "element"), ("time", "pickup_time", "value", "threshold"))
    margins = rows("element_", ("relay", "element"), ("threshold", "extreme", "progress"))
    return (
        tuple(Trip(*r) for r in trips),
        int(g.attrs.get("relays", 0)),
        tuple(Margin(*r) for r in margins),
    )


def _faults(f: Any, every: slice) -> tuple[Array | None, tuple[str, ...]]:
    """The fault-branch current magnitudes and their buses (none without faults)."""
    if "fault" not in f:
        return None, ()
    names = tuple(_decode(v) for v in f["fault/fault"][()])
    return f["fault/i_mag"][every], names


def _resets(f: Any) -> tuple[Discarded, ...]:
    """The state resets of ``/resets`` (none in older files)."""
    if "resets" not in f:
        return ()
    g = f["resets"]
    rows = zip(g["time"][()].tolist(), g["what"][()], g["energy"][()].tolist(), strict=True)
    return tuple(Discarded(t, _decode(w), e) for t, w, e in rows)


def _decode(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _text(f: Any, name: str) -> str | None:
    """The string dataset ``name``, or None where the file does not have it."""
    if name not in f:
        return None
    value = f[name][()]
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)
