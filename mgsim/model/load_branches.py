"""Reactive constant-impedance loads at switch level: series RL or RC branches with states.

The averaged model's constant-impedance load is the static dq admittance ``g + j(-b)`` of
its power at rated voltage, exact at the fundamental. In the stationary frame a static
admittance with ``b != 0`` would shift every harmonic by the fundamental's phase, so at
switch level (``simulation.model: switching``) a load with ``Q != 0`` becomes the series
branch with the same impedance at ``f_nominal``: ``Z = 1 / (g - j b) = R + j X``. For
``X > 0`` (inductive) it is ``R`` in series with ``L = X / omega``, its state the branch
current ``i_r``. For ``X < 0`` (capacitive) it is ``R`` in series with ``C = -1 / (omega
X)``, its state the capacitor voltage ``v_c``; the branch current is ``(v - v_c) / R``. The
load's settings (``P``, ``Q`` over the schedule) give ``R, L`` or ``R, C`` per sample; the
branch's current is the bus's load current, which the controllers measure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.model.components import Equations
from mgsim.model.layout import StateLayout
from mgsim.physics import loads as ph
from mgsim.scenario.pwm import reactive_settings
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]
Index = NDArray[np.intp]


@dataclass(frozen=True)
class LoadBranches:
    """The series branches of the reactive loads of a switch-level model.

    Attributes
    ----------
    ids
        Bus ids of the branches (bus order).
    at
        Bus index of each branch.
    inductive
        Whether each is an RL branch (else RC).
    omega
        Frame frequency [rad/s].
    """

    ids: tuple[str, ...]
    at: Index
    inductive: NDArray[np.bool_]
    omega: float
    kind: str = "load"
    stamps_first: bool = False

    def blocks(self) -> list[tuple[str, str, tuple[str, ...], str]]:
        """``(d block, q block, owners, base)`` of the RL and of the RC branches present."""
        rl = tuple(i for i, ind in zip(self.ids, self.inductive, strict=True) if ind)
        rc = tuple(i for i, ind in zip(self.ids, self.inductive, strict=True) if not ind)
        out = []
        if rl:
            out.append(("i_rd", "i_rq", rl, "i"))
        if rc:
            out.append(("v_cd", "v_cq", rc, "v"))
        return out

    def declare(self, layout: StateLayout) -> None:
        """States ``i_rd, i_rq`` per RL branch [A] and ``v_cd, v_cq`` per RC branch [V]."""
        for d, q, owners, base in self.blocks():
            layout.add(d, self.kind, owners, base=base)
            layout.add(q, self.kind, owners, base=base)

    def stamp(self, eq: Equations) -> None:
        """The frame rotation only: the branch parameters follow the load's settings
        (:func:`branch_terms`)."""
        for d, q, _, _ in self.blocks():
            eq.rotate(d, q, self.omega)

    def energy(self, x: Array, layout: StateLayout) -> Array:
        """Not counted [J]: the branch's inductance or capacitance follows the load's
        settings, which a state alone does not give."""
        return np.zeros(np.atleast_2d(x).shape[0])


def build_branches(sc: Scenario, bus_ids: tuple[str, ...], omega: float) -> LoadBranches | None:
    """The branches of a switch-level scenario's reactive constant-impedance loads (None
    for the averaged model or without such loads); RL where the reactive power is positive,
    RC where negative (the rules refuse a sign change and a purely capacitive load)."""
    if sc.simulation.model != "switching":
        return None
    found = reactive_settings(sc)
    ids = tuple(b for b in bus_ids if b in found)
    if not ids:
        return None
    at = np.array([bus_ids.index(b) for b in ids], dtype=np.intp)
    inductive = np.array([max((q for _, q in found[b]), key=abs) > 0 for b in ids], dtype=np.bool_)
    return LoadBranches(ids, at, inductive, omega)


def series_impedance(g: Array, b: Array) -> tuple[Array, Array]:
    """``R, X`` [ohm] of ``1 / (g - j b)`` (0 where the admittance is 0)."""
    den = g**2 + b**2
    safe = np.where(den > 0, den, 1.0)
    return np.where(den > 0, g / safe, 0.0), np.where(den > 0, b / safe, 0.0)


def branch_terms(
    layout: StateLayout, C_bus: Array, branches: LoadBranches, y: tuple[Array, Array]
) -> tuple[Array, Array]:
    """The branches' terms at one load setting: ``A_delta`` ``(nx, nx)`` [1/s] added to the
    plant and the load-current map ``M`` ``(2 nb, nx)`` [A per unit state] (``i_L = M x``
    at the branch buses).

    Parameters
    ----------
    layout
        The plant layout.
    C_bus
        Node capacitance of each bus [F].
    branches
        The branches.
    y
        ``(g, b)`` [S] of each branch's load at this setting.
    """
    nx, nb = layout.size, len(C_bus)
    A = np.zeros((nx, nx))
    M = np.zeros((2 * nb, nx))
    R, X = series_impedance(*y)
    w = branches.omega
    for k, (bus, ident) in enumerate(zip(branches.at, branches.ids, strict=True)):
        for axis, (vo, rd, cd) in enumerate((("v_od", "i_rd", "v_cd"), ("v_oq", "i_rq", "v_cq"))):
            v = int(layout.indices(vo)[bus])
            if X[k] == 0 and R[k] == 0:
                continue  # no load at this setting: the branch is idle
            if branches.inductive[k]:
                i = layout.index(rd, ident)
                L = X[k] / w
                A[i, i] -= R[k] / L
                A[i, v] += 1.0 / L
                A[v, i] -= 1.0 / C_bus[bus]
                M[axis * nb + bus, i] = 1.0
            else:
                c = layout.index(cd, ident)
                C = -1.0 / (w * X[k])
                rate = 1.0 / (R[k] * C)
                A[c, v] += rate
                A[c, c] -= rate
                A[v, v] -= 1.0 / (R[k] * C_bus[bus])
                A[v, c] += 1.0 / (R[k] * C_bus[bus])
                M[axis * nb + bus, v] = 1.0 / R[k]
                M[axis * nb + bus, c] = -1.0 / R[k]
    return A, M


def steady_branch_states(
    layout: StateLayout, branches: LoadBranches, y: tuple[Array, Array], x: Array
) -> Array:
    """``x`` with each branch at its fundamental steady state for the bus voltages in ``x``
    (the averaged model's load current ``(g - j b) v``): ``i_r`` for RL, ``v_c = v - R i``
    for RC."""
    out = x.copy()
    g, b = y
    R, _ = series_impedance(g, b)
    vd, vq = x[layout.indices("v_od")], x[layout.indices("v_oq")]
    for k, (bus, ident) in enumerate(zip(branches.at, branches.ids, strict=True)):
        v = vd[bus] + 1j * vq[bus]
        i = (g[k] - 1j * b[k]) * v
        if branches.inductive[k]:
            out[layout.index("i_rd", ident)], out[layout.index("i_rq", ident)] = i.real, i.imag
        else:
            c = v - R[k] * i
            out[layout.index("v_cd", ident)], out[layout.index("v_cq", ident)] = c.real, c.imag
    return out


def branch_admittances(
    p: Array, q: Array, at: Index, s_base: float, v_rated: float
) -> tuple[Array, Array]:
    """``(g, b)`` [S] of the loads at the branch buses ``at`` for settings ``p, q`` [pu]."""
    g, b = ph.admittance(p[at] * s_base, q[at] * s_base, v_rated)
    return np.asarray(g), np.asarray(b)
