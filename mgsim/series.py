"""The signals the metrics read, at every control sample of a run (full resolution).

The results file stores every ``output_stride``-th sample; the metrics are computed here,
on every sample, so the stride never changes a metric. Between two samples the exact
solution is known, and :mod:`mgsim.engine.intersample` adds the continuous-time peaks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.power import active_power

if TYPE_CHECKING:
    from mgsim.assembly import Model

Array = NDArray[np.float64]


@dataclass(frozen=True)
class IntersamplePeaks:
    """Maxima inside sample intervals ``[t_k, t_k+1]`` of the exact solution.

    Attributes
    ----------
    interval
        Sample ``k`` that starts each evaluated interval, shape ``(C,)``.
    line_i_mag
        Largest line-current magnitude inside each interval [pu], ``(C, line)``.
    v_dev_vec, v_dev_mag
        Largest ``|v - v*|`` and ``| |v| - |v*| |`` inside each interval [pu], ``(C, bus)``.
    method
        How the interval maxima were found (for reports).
    """

    interval: NDArray[np.int64]
    line_i_mag: Array
    v_dev_vec: Array
    v_dev_mag: Array
    method: str


@dataclass(frozen=True)
class MetricSeries:
    """Per-unit signals at every control sample, ``(K, ...)`` with ``K = N + 1``.

    Attributes
    ----------
    time
        Sample times [s].
    line_i_mag
        Line-current magnitudes [pu], ``(K, line)``.
    bus_v_dq, bus_v_ref_dq
        Bus voltages and their references [pu], ``(K, bus, 2)``.
    dg_p, dg_p_ref
        Generation and its reference [pu], ``(K, dg)``.
    peaks
        Continuous-time maxima between samples, or None where not computed.
    """

    time: Array
    line_i_mag: Array
    bus_v_dq: Array
    bus_v_ref_dq: Array
    dg_p: Array
    dg_p_ref: Array
    peaks: IntersamplePeaks | None = None


def _pair(x: Array, model: Model, d: str, q: str) -> Array:
    lay = model.plant.layout
    out: Array = np.stack([x[:, lay[d]], x[:, lay[q]]], axis=-1)
    return out


def metric_series(model: Model, samples: NDArray[np.int64], X: Array) -> MetricSeries:
    """The metric signals of SI closed-loop states ``X`` ``(K, size)`` at ``samples``."""
    pu, n = model.plant.pu, model.plant.n
    i_l = _pair(X, model, "i_ld", "i_lq") / pu.i_base
    v = _pair(X, model, "v_od", "v_oq") / pu.v_base
    i_a = _pair(X, model, "i_ad", "i_aq") / pu.i_base
    ref = model.references(samples) / pu.v_base
    v_ref = np.stack([ref[:, :n], ref[:, n:]], axis=-1)
    # DG k sits at bus k (mgsim.model.topology); powers in SI, then per unit of s_base
    vs, ia = v * pu.v_base, i_a * pu.i_base
    p = active_power(vs[..., 0], vs[..., 1], ia[..., 0], ia[..., 1]) / pu.s_base
    p_refs = np.stack([u.P_ref for u in model.updates])[model.reference_index(samples)]
    return MetricSeries(
        time=samples.astype(np.float64) * model.T_s,
        line_i_mag=np.hypot(i_l[..., 0], i_l[..., 1]),
        bus_v_dq=v,
        bus_v_ref_dq=v_ref,
        dg_p=p,
        dg_p_ref=p_refs,
    )
