"""The switch-level path (``simulation.model: switching``): the sampled controllers on PWM
bridges, the network exact between switching instants.

At each control sample ``t_k`` the plant state (kept as stationary-frame space vectors) is
turned into the common dq frame at ``theta_k = omega_n t_k``; the primary law runs on it
unchanged (with its limiters, if any) and gives the dq inverter voltages; the modulator
(:class:`mgsim.physics.pwm.Modulator`) turns them into the legs' switching instants over
the sample in closed form; and the network advances exactly through them in modal
coordinates (:class:`mgsim.engine.stationary.ModalPlant`). No step-size control, no event
search. The stored states are the dq states at the samples, like the averaged model's, so
metrics, figures and ``mgsim compare`` read them the same way; the waveforms inside the
carrier periods come from :mod:`mgsim.switching_outputs`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import branch_groups, load_terms, measure, ref_angle
from mgsim.engine.limiter_law import limited_output, limited_update
from mgsim.engine.stationary import (
    ModalPlant,
    StationaryNetwork,
    stationary_network,
    vector_positions,
)
from mgsim.engine.steady import steady_state
from mgsim.engine.switching_cpl import (
    Collocation,
    collocation,
    load_response,
    load_waveform,
    solve,
)
from mgsim.model.load_branches import branch_admittances, steady_branch_states
from mgsim.physics.pwm import PHASES, Modulator, dead_time_edges
from mgsim.schedule.schedule import Segment

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]

CACHE_ENTRIES = 64
"""Prepared load settings kept per network (a ramp makes one per sample)."""

DEAD_TIME_PASSES = 4
"""Passes of the dead-time correction per sample: the currents at the commanded edges are
evaluated with the edges shifted by the previous pass, until the shifts stop changing."""


Settings = tuple[Array, Array, Array]
"""``(p, q, ref)`` of one sample: load settings [pu] and references [V]."""


@dataclass(frozen=True)
class Prepared:
    """One network, load setting and reference: the modal plant, the affine measurements of
    the linear loads and, with constant-power loads, their collocation."""

    plant: ModalPlant
    My: Array
    my: Array
    cpl: Collocation | None = None
    settings: Settings | None = None


def modulator(model: Model) -> Modulator:
    """The model's modulator (``simulation.switching``)."""
    sw = model.scenario.simulation.switching
    carriers = sw.carriers(model.T_s)
    phase = 0.5 if sw.angle == "mid_carrier" else 0.0
    return Modulator(carriers, model.T_s / carriers, model.plant.pu.omega, phase, sw.modulation)


def dc_links(model: Model) -> Array:
    """DC-link voltage of each inverter [V]."""
    return np.full(model.plant.n, model.scenario.simulation.switching.V_dc)


def prepare(model: Model, network: StationaryNetwork, settings: Settings) -> Prepared:
    """The modal plant and the measurement map of one sample with its load settings and
    references ``(p, q, ref)``."""
    p, q, ref = settings
    loads = model.loads
    Y, i0 = loads.linear_part(p, q, ref_angle(model, ref))
    groups = branch_groups(model, p[None], q[None])  # the reactive loads' branches, if any
    branches = (groups[0][1], groups[0][2]) if groups else None
    _, e, My, my = load_terms(model, Y, i0, ref, branches)
    plant = network.modal(Y, e, branches[0] if branches else None)
    if not loads.nonlinear:
        return Prepared(plant, My, my)
    buses = np.flatnonzero(loads.model == 2).astype(np.intp)
    power = (p[buses] * loads.s_base, q[buses] * loads.s_base)
    substeps = model.scenario.simulation.switching.load_substeps
    return Prepared(plant, My, my, collocation(plant, network, buses, power, substeps), settings)


def averaged_start(model: Model) -> Array:
    """The averaged model's steady state ``[x; z]`` [SI] of a switch-level model: its
    reactive loads' branches (if any) at their fundamental steady state
    (:func:`mgsim.model.load_branches.steady_branch_states`), the rest the averaged fixed
    point with those loads as the averaged model's static admittances."""
    loads, branches = model.loads, model.plant.branches
    if branches is None or not loads.branches.any():
        return steady_state(model)
    static = dataclasses.replace(model, loads=dataclasses.replace(loads, branch=None), networks={})
    X0 = steady_state(static)
    p, q = loads.powers(np.array([0]))
    y = branch_admittances(p[0], q[0], branches.at, loads.s_base, loads.v_rated)
    nx = model.plant.nx
    X0[:nx] = steady_branch_states(model.plant.layout, branches, y, X0[:nx])
    return X0


def control(model: Model, prep: Prepared, x: Array, z: Array) -> tuple[Array, Array]:
    """The law's dq inverter voltages [V] and next controller states at one sample."""
    if prep.settings is not None:  # constant-power loads: the measurements are not affine
        p, q, ref = prep.settings
        y = measure(model, x[None], p[None], q[None], ref[None])[0]
    else:
        y = prep.My @ x + prep.my
    law = model.law
    if model.limits is not None and law.stage is not None:
        out = limited_output(model, y[None], z[None])
        return out.u[0], limited_update(model, y[None], z[None], out)[0]
    u: Array = law.D @ y + law.D_z @ z
    z1: Array = law.F @ y + law.F_z @ z
    return u, z1


def with_dead_time(
    plant: ModalPlant, zeta: CArray, theta: float, edges: tuple[Array, Array], v_dc: Array,
    dead_time: float, rows: NDArray[np.intp],
) -> tuple[Array, Array]:  # fmt: skip
    """The legs' pulses ``(on, off)`` of one sample with the dead time applied
    (:func:`mgsim.physics.pwm.dead_time_edges`): the phase currents at the commanded edges
    come from the exact solution with the edges shifted so far (:data:`DEAD_TIME_PASSES`)."""
    on, off = edges
    n = len(rows)
    shifted = (on, off)
    times = np.concatenate([on.ravel(), off.ravel()])
    every = np.arange(n)
    for _ in range(DEAD_TIME_PASSES):
        s = plant.waveform(zeta, theta, *shifted, v_dc, times) @ plant.V.T[:, rows]  # (E, n)
        half = s.reshape(2, n, 3, -1, n)[:, every, :, :, every]  # each DG's own current
        phase = np.real(np.moveaxis(half, 0, 1) * PHASES[None, None, :, None])  # (2, n, 3, c)
        found = dead_time_edges(on, off, phase[0], phase[1], dead_time)
        if all(np.array_equal(a, b) for a, b in zip(found, shifted, strict=True)):
            break
        shifted = found
    return shifted


class SwitchingPath:
    """The switch-level path of one network (see the module docstring)."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.modulator = modulator(model)
        self.v_dc = dc_links(model)
        self.cache: dict[bytes, Prepared] = {}
        self.dead_time = model.scenario.simulation.switching.dead_time
        self.rows = vector_positions(model.plant.layout, model.plant.nx, "i_ad")
        net = model.plant.net
        self.network = stationary_network(
            net.A, net.B_u, net.B_L, model.plant.layout, model.plant.pu.omega, model.T_s
        )

    def pulses(
        self, prep: Prepared, zeta: CArray, theta: float, u: Array
    ) -> tuple[Array, Array, NDArray[np.bool_]]:
        """The legs' pulses ``(on, off)`` [s] of the sample starting at modal state ``zeta``
        and angle ``theta`` for the dq command ``u`` [V], and the carriers that clip."""
        n = self.model.plant.n
        on, off, clipped = self.modulator.edges(u[:n] + 1j * u[n:], theta, self.v_dc)
        if self.dead_time > 0:
            on, off = with_dead_time(
                prep.plant, zeta, theta, (on, off), self.v_dc, self.dead_time, self.rows
            )
        return on, off, clipped

    def settings(self, k0: int, k1: int) -> list[Settings]:
        """``(p, q, ref)`` of the samples ``k0 .. k1 - 1``."""
        ks = np.arange(k0, k1, dtype=np.int64)
        p, q = self.model.loads.powers(ks)
        ref = self.model.references(ks)
        return list(zip(p, q, ref, strict=True))

    def prepared(self, k: int, settings: Settings | None = None) -> Prepared:
        """:func:`prepare` of sample ``k`` (its settings, computed if not given), cached by
        its loads and references."""
        found = settings if settings is not None else self.settings(k, k + 1)[0]
        key = b"".join(a.tobytes() for a in found)
        prep = self.cache.get(key)
        if prep is None:
            if len(self.cache) >= CACHE_ENTRIES:
                self.cache.clear()
            prep = self.cache[key] = prepare(self.model, self.network, found)
        return prep

    def step(self, prep: Prepared, zeta: CArray, theta: float, on: Array, off: Array) -> CArray:
        """The modal state at the end of the sample that starts at ``zeta``, angle ``theta``,
        with the legs' pulses ``on, off`` (constant-power loads by collocation)."""
        if prep.cpl is None:
            return prep.plant.advance(zeta, theta, on, off, self.v_dc)
        return self._collocated(prep, zeta, theta, on, off)[-1][0]

    def _collocated(
        self, prep: Prepared, zeta: CArray, theta: float, on: Array, off: Array
    ) -> list[tuple[CArray, float, CArray]]:
        """Through the sub-intervals of the collocation: ``(modal state at its start, its
        start [s], its node currents)`` of each, then ``(end state, T, empty)``."""
        c = prep.cpl
        assert c is not None
        out = []
        start, inverse = 0.0, None
        for _ in range(c.substeps):
            free = prep.plant.waveform(zeta, theta, on, off, self.v_dc, c.times(start), start)
            W, inverse = solve(c, (free @ prep.plant.V.T)[:, c.v_o[c.buses]], inverse)
            out.append((zeta, start, W))
            zeta = free[-1] + load_response(c, W)
            start += c.T
        out.append((zeta, start, np.zeros((0, 0), dtype=complex)))
        return out

    def inside(
        self, prep: Prepared, zeta: CArray, theta: float, on: Array, off: Array, tau: Array
    ) -> CArray:
        """Modal states at the instants ``tau`` [s] inside the sample, ``(instants, m)``."""
        if prep.cpl is None:
            return prep.plant.waveform(zeta, theta, on, off, self.v_dc, tau)
        c, plant = prep.cpl, prep.plant
        out = np.empty((len(tau), len(zeta)), dtype=complex)
        parts = self._collocated(prep, zeta, theta, on, off)[:-1]
        which = np.minimum((tau / c.T).astype(int), len(parts) - 1)
        for s, (z0, start, W) in enumerate(parts):
            rows = np.flatnonzero(which == s)
            t = tau[rows]
            free = plant.waveform(z0, theta, on, off, self.v_dc, t, start)
            out[rows] = free + load_waveform(c, plant.lam, W, t - start)
        return out

    def advance(self, X: Array, seg: Segment, stored: NDArray[np.int64]) -> tuple[Array, Array]:
        """Advance the scaled homogeneous state through one segment (or a chunk of one)."""
        model = self.model
        nx, scale = model.plant.nx, model.scale
        state = X[:-1] * scale
        x, z = state[:nx], state[nx:]
        k0, k1 = seg.first, seg.last
        keep = stored[(stored > k0) & (stored <= k1)]
        rec = np.empty((len(keep), len(X)))
        rec[:, -1] = 1.0
        omega, T_s = model.plant.pu.omega, model.T_s
        row = 0
        ramp = self.settings(k0, k1) if seg.ramp else None  # else constant over the segment
        prep = self.prepared(k0, ramp[0] if ramp else None)
        for k in range(k0, k1):
            if ramp is not None:
                prep = self.prepared(k, ramp[k - k0])
            theta = omega * k * T_s
            u, z = control(model, prep, x, z)
            zeta = prep.plant.to_modal(x, theta)
            on, off, _ = self.pulses(prep, zeta, theta, u)
            zeta = self.step(prep, zeta, theta, on, off)
            x = prep.plant.to_dq(zeta, omega * (k + 1) * T_s)
            if row < len(keep) and keep[row] == k + 1:
                rec[row, :nx] = x / scale[:nx]
                rec[row, nx:-1] = z / scale[nx:]
                row += 1
        X1 = np.append(np.concatenate([x, z]) / scale, 1.0)
        return rec, X1
