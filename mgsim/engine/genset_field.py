"""The gensets' part of the plant's vector field: their rates, the sub-transient voltages
that drive their stator branches, and its Jacobian.

The network with the gensets is ``dx/dt = A_cl x + B_u u + e + N(x)``: ``A_cl`` the linear
network with its loads (:func:`mgsim.engine.closed_loop.load_terms`), ``u`` the inverter
voltages (zero in a genset's columns, it has no law) and ``N`` the gensets' nonlinear part:
on a genset's states its rates (:meth:`mgsim.physics.network_genset.NetworkGenset.rates`,
per unit per second), on its stator branch ``B_u e'' V_base`` (its ``e''`` in the place of an
inverter voltage). ``N`` of a genset reads only its own states, its branch current and its bus
voltage, so its Jacobian (:meth:`GensetField.jacobian`, central differences) has only those
columns. :func:`linearized` puts that Jacobian into the plant's ``A``: the model of the
linearization, which every linear tool (maps, eigenvalues) takes as it is.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.physics.backend import dense
from mgsim.physics.exp_rosenbrock import fd_jacobian

Array = NDArray[np.float64]
Index = NDArray[np.intp]

DIFFERENCE_STEP = 1e-6
"""Central-difference step of the Jacobian, relative to each state's per-unit base."""


@dataclass(frozen=True)
class _Unit:
    """Where one genset sits: its states, its branch current, its bus voltage, its inputs."""

    states: Index
    current: Index
    voltage: Index
    inputs: Index
    current_base: float

    @property
    def reads(self) -> Index:
        """Every state its part of the field reads."""
        return np.concatenate([self.states, self.current, self.voltage]).astype(np.intp)


class GensetField:
    """The gensets' part ``N(x)`` of a model's plant field (module docstring), in SI."""

    def __init__(self, model: Model) -> None:
        pl = model.plant
        rotors = pl.gensets
        assert rotors is not None, "a model with gensets"
        lay, n = pl.layout, pl.n
        topo = pl.topology
        self.rotors = rotors
        self.nx = pl.nx
        self.scale = pl.scale
        self.B_u = np.asarray(dense(pl.net.B_u))
        bases = rotors.current_base()
        self.units = [
            _Unit(
                states=idx,
                current=np.array([lay.index(a, topo.dg_ids[k]) for a in ("i_ad", "i_aq")]),
                voltage=np.array([lay.index(a, topo.bus_ids[k]) for a in ("v_od", "v_oq")]),
                inputs=np.array([k, n + k], dtype=np.intp),
                current_base=float(bases[g]),
            )
            for g, (k, idx) in enumerate(zip(rotors.at, rotors.indices(lay), strict=True))
        ]

    def terminal(self, x: Array, g: int) -> tuple[complex, complex]:
        """Genset ``g``'s terminal voltage and stator current [pu, machine base, common
        frame] at the plant state ``x`` [SI]."""
        u = self.units[g]
        v = complex(x[u.voltage[0]], x[u.voltage[1]]) / self.rotors.v_base
        return v, complex(x[u.current[0]], x[u.current[1]]) / u.current_base

    def sub_transient(self, x: Array) -> list[tuple[Array, complex]]:
        """Each genset's ``(rates [pu/s], e'' [pu, common frame])`` at the plant state ``x``."""
        out = []
        for g, (unit, at) in enumerate(zip(self.rotors.units, self.units, strict=True)):
            v, i = self.terminal(x, g)
            out.append(unit.rates(x[at.states], i, v))
        return out

    def __call__(self, x: Array) -> Array:
        """``N(x)`` [SI rates] at the plant state ``x`` [SI]."""
        out = np.zeros(self.nx)
        v_b = self.rotors.v_base
        for g, (rates, e) in zip(self.units, self.sub_transient(x), strict=True):
            out[g.states] = rates
            out += self.B_u[:, g.inputs] @ np.array([e.real, e.imag]) * v_b
        return out

    def voltages(self, x: Array) -> Array:
        """The gensets' branch voltages ``e'' V_base`` [V] at plant states ``x`` ``(k, nx)``:
        ``(k, 2 n_gensets)``, the d components then the q components."""
        x = np.atleast_2d(x)
        rows = [[e for _, e in self.sub_transient(row)] for row in x]
        e = np.array(rows, dtype=np.complex128).reshape(len(x), len(self.units))
        out: Array = np.concatenate([e.real, e.imag], axis=1) * self.rotors.v_base
        return out

    def jacobian(self, x: Array) -> Array:
        """``dN/dx`` [SI] at ``x`` by central differences (:data:`DIFFERENCE_STEP`), over the
        states ``N`` reads only."""
        cols = np.unique(np.concatenate([g.reads for g in self.units]))
        return fd_jacobian(self, x, self.scale, DIFFERENCE_STEP, cols.tolist())


def linearized(model: Model, X: Array) -> Model:
    """The model linearized at the closed-loop state ``X`` [SI] (an operating point): the
    gensets' Jacobian in the plant's ``A`` and their ``N(x0) - J x0`` left out, so the
    linear tools see the small-signal model about ``X``."""
    pl = model.plant
    J = GensetField(model).jacobian(X[: pl.nx])
    net = dataclasses.replace(pl.net, A=np.asarray(dense(pl.net.A)) + J)
    return dataclasses.replace(model, plant=dataclasses.replace(pl, net=net), networks={})
