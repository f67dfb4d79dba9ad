"""``/secondary`` of the results file: the secondary control's updates and, explicit in time,
every agent's utilization estimate after each consensus iteration."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from mgsim.assembly import Model
    from mgsim.results_file import ScaleWriter


def write_secondary(w: ScaleWriter, model: Model) -> None:
    """``/secondary``: the secondary control's updates."""
    ups = model.updates
    w.scale("secondary", "update", np.arange(len(ups)))
    w.scale("secondary", "dg", list(model.plant.topology.dg_ids))
    dims = ("update",)
    w.data("secondary", "time", [u.time for u in ups], dims, "s")
    w.data("secondary", "apply_time", [u.apply_time for u in ups], dims, "s")
    w.data("secondary", "iterations", np.array([u.iterations for u in ups], np.int64), dims, "1")
    w.data("secondary", "converged", np.array([u.converged for u in ups], np.int8), dims, "1")
    w.data("secondary", "K_u", np.stack([u.K_u for u in ups]), ("update", "dg"), "1")
    w.data("secondary", "p_ref", np.stack([u.P_ref for u in ups]), ("update", "dg"), "pu")
    w.data("secondary", "delta", np.stack([u.delta for u in ups]), ("update", "dg"), "rad")
    error = [float(getattr(u, "consensus_error", 0.0)) for u in ups]
    w.data("secondary", "consensus_error", error, dims, "1")
    write_iterations(w, ups)


def write_iterations(w: ScaleWriter, ups: Sequence[Any]) -> None:
    """``/secondary/K_u_iterations`` (update, iteration, dg), ``iteration_time`` [s]
    (update, iteration) and ``consensus_rate`` (update) when the consensus runs explicitly
    in time."""
    found = [getattr(u, "K_u_iterations", None) for u in ups]
    paths = [p for p in found if p is not None]
    if not paths or len(paths) < len(found):
        return
    period = float(getattr(ups[0], "iteration_period", 0.0))
    w.scale("secondary", "iteration", np.arange(paths[0].shape[0]))
    w.data("secondary", "K_u_iterations", np.stack(paths), ("update", "iteration", "dg"), "1")
    times = np.array([u.time for u in ups])[:, None] + period * np.arange(paths[0].shape[0])
    w.data("secondary", "iteration_time", times, ("update", "iteration"), "s")
    rates = [float(getattr(u, "consensus_rate", np.nan)) for u in ups]
    w.data("secondary", "consensus_rate", rates, ("update",), "1")
