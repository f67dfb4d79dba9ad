"""The assembled model: plant, loads, primary control law, secondary references, schedule."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from mgsim.control.base import ControlLaw, build_control_law
from mgsim.model.layout import StateLayout
from mgsim.model.loads import LoadSet, build_loads, load_breakpoints, sample_index
from mgsim.model.plant import Plant, build_plant
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]


class SecondaryRecord(Protocol):
    """What the engine reads from a secondary update (``mgsim.secondary.SecondaryUpdate``)."""

    time: float
    apply_time: float
    iterations: int
    converged: bool
    K_u: Array
    P_ref: Array
    delta: Array
    v_ref_dq: Array


@dataclass(frozen=True)
class Model:
    """Everything the engine needs, built once from a validated scenario.

    Attributes
    ----------
    scenario
        The scenario.
    plant, loads, law
        Plant matrices, load schedule and primary control law.
    layout
        Addresses of the closed-loop state ``[x; z]`` (plant, then controller blocks).
    T_s
        Control sample time [s].
    n_samples
        Number of control samples ``N = round(horizon / T_s)``; the run covers
        ``t_0 = 0 ... t_N``.
    stride
        Output stride (store ``k = 0, stride, 2 stride, ...``).
    updates
        Secondary updates in time order; ``updates[0]`` is the one at ``t = 0``, whose
        references define the initial steady state.
    apply_k
        Sample from which each update's references apply.
    """

    scenario: Scenario
    plant: Plant
    loads: LoadSet
    law: ControlLaw
    layout: StateLayout
    T_s: float
    n_samples: int
    stride: int
    updates: tuple[SecondaryRecord, ...]
    apply_k: NDArray[np.int64]

    @property
    def size(self) -> int:
        """Closed-loop state size ``nx + nz``."""
        return self.layout.size

    @property
    def scale(self) -> Array:
        """Per-unit base of each closed-loop state [V or A (or V s, A s for integrators)]."""
        pu = self.plant.pu
        parts = [self.plant.scale]
        for unit in self.law.units:
            parts.append(np.full(self.plant.n, pu.v_base if unit == "v" else pu.i_base))
        out: Array = np.concatenate(parts)
        return out

    def reference_index(self, k: NDArray[np.int64]) -> NDArray[np.int64]:
        """Index of the update whose references are in effect at samples ``k``."""
        idx = np.searchsorted(self.apply_k, k, side="right") - 1
        out: NDArray[np.int64] = np.maximum(idx, 0).astype(np.int64)
        return out

    def references(self, k: NDArray[np.int64]) -> Array:
        """Bus-voltage references ``[v_d*; v_q*]`` [V] at samples ``k``, shape ``(len, 2n)``."""
        v = np.stack([u.v_ref_dq for u in self.updates])[self.reference_index(k)]
        out: Array = np.concatenate([v[..., 0], v[..., 1]], axis=-1) * self.plant.pu.v_base
        return out

    def breakpoints(self) -> list[int]:
        """Samples where the closed-loop map changes: load events and reference updates."""
        pts = {0, self.n_samples}
        pts.update(k for k in load_breakpoints(self.scenario) if k < self.n_samples)
        pts.update(int(k) for k in self.apply_k if 0 < k < self.n_samples)
        return sorted(pts)


def _default_secondary(sc: Scenario) -> tuple[Any, Sequence[float]]:
    from mgsim.secondary import SecondaryController, update_times

    return SecondaryController(sc), list(update_times(sc))


def build_model(
    sc: Scenario,
    secondary: Callable[[Scenario], tuple[Any, Sequence[float]]] | None = None,
) -> Model:
    """Assemble the model of a validated scenario.

    Parameters
    ----------
    sc
        The scenario.
    secondary
        Optional factory returning ``(controller, update times)``; the controller's
        ``update(time, p_load)`` returns a :class:`SecondaryRecord`. Defaults to
        :mod:`mgsim.secondary`.
    """
    plant = build_plant(sc)
    loads = build_loads(sc, plant.topology.bus_ids)
    law = build_control_law(plant, sc.controller, sc.simulation.T_s)
    layout = StateLayout(list(plant.layout.blocks))
    for name in law.blocks:
        layout.add(name, "DG", plant.topology.dg_ids)
    T_s = sc.simulation.T_s
    controller, times = (secondary or _default_secondary)(sc)
    updates = []
    for t in sorted(times):
        k = sample_index(float(t), T_s)
        p, _ = loads.powers(np.array([k]))
        updates.append(controller.update(float(t), p[0]))
    if not updates or updates[0].time != 0.0:
        raise ValueError("the secondary control must provide an update at t = 0")
    apply_k = np.array([sample_index(u.apply_time, T_s) for u in updates], dtype=np.int64)
    order = np.argsort(apply_k, kind="stable")
    return Model(
        scenario=sc,
        plant=plant,
        loads=loads,
        law=law,
        layout=layout,
        T_s=T_s,
        n_samples=sample_index(sc.simulation.horizon, T_s),
        stride=sc.simulation.output_stride,
        updates=tuple(updates[i] for i in order),
        apply_k=apply_k[order],
    )
