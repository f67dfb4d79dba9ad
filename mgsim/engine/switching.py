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

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import load_terms, ref_angle
from mgsim.engine.limiter_law import limited_output, limited_update
from mgsim.engine.stationary import ModalPlant, modal_plant
from mgsim.physics.pwm import Modulator
from mgsim.schedule.schedule import Segment

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]

CACHE_ENTRIES = 64
"""Prepared load settings kept per network (a ramp makes one per sample)."""


@dataclass(frozen=True)
class Prepared:
    """One network, load setting and reference: the modal plant and the affine law."""

    plant: ModalPlant
    My: Array
    my: Array


def modulator(model: Model) -> Modulator:
    """The model's modulator (``simulation.switching``)."""
    sw = model.scenario.simulation.switching
    carriers = sw.carriers(model.T_s)
    phase = 0.5 if sw.angle == "mid_carrier" else 0.0
    return Modulator(carriers, model.T_s / carriers, model.plant.pu.omega, phase, sw.modulation)


def dc_links(model: Model) -> Array:
    """DC-link voltage of each inverter [V]."""
    return np.full(model.plant.n, model.scenario.simulation.switching.V_dc)


def prepare(model: Model, k: int) -> Prepared:
    """The modal plant and the measurement map of sample ``k`` (its loads and references)."""
    ks = np.array([k])
    p, q = model.loads.powers(ks)
    ref = model.references(ks)[0]
    Y, i0 = model.loads.linear_terms(p[0], q[0], ref_angle(model, ref))
    A_cl, e, My, my = load_terms(model, Y, i0, ref)
    pl = model.plant
    plant = modal_plant(A_cl, pl.net.B_u, e, pl.layout, pl.n, pl.pu.omega, model.T_s)
    return Prepared(plant, My, my)


def control(model: Model, prep: Prepared, x: Array, z: Array) -> tuple[Array, Array]:
    """The law's dq inverter voltages [V] and next controller states at one sample."""
    y = prep.My @ x + prep.my
    law = model.law
    if model.limits is not None and law.stage is not None:
        out = limited_output(model, y[None], z[None])
        return out.u[0], limited_update(model, y[None], z[None], out)[0]
    u: Array = law.D @ y + law.D_z @ z
    z1: Array = law.F @ y + law.F_z @ z
    return u, z1


class SwitchingPath:
    """The switch-level path of one network (see the module docstring)."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.modulator = modulator(model)
        self.v_dc = dc_links(model)
        self.cache: dict[bytes, Prepared] = {}

    def prepared(self, k: int) -> Prepared:
        """:func:`prepare` of sample ``k``, cached by its loads and references."""
        model = self.model
        ks = np.array([k])
        p, q = model.loads.powers(ks)
        key = p.tobytes() + q.tobytes() + model.references(ks).tobytes()
        found = self.cache.get(key)
        if found is None:
            if len(self.cache) >= CACHE_ENTRIES:
                self.cache.clear()
            found = self.cache[key] = prepare(model, k)
        return found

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
        row, n = 0, model.plant.n
        prep = self.prepared(k0)  # loads and references are constant unless the segment ramps
        for k in range(k0, k1):
            if seg.ramp:
                prep = self.prepared(k)
            theta = omega * k * T_s
            u, z = control(model, prep, x, z)
            on, off, _ = self.modulator.edges(u[:n] + 1j * u[n:], theta, self.v_dc)
            zeta = prep.plant.advance(prep.plant.to_modal(x, theta), theta, on, off, self.v_dc)
            x = prep.plant.to_dq(zeta, omega * (k + 1) * T_s)
            if row < len(keep) and keep[row] == k + 1:
                rec[row, :nx] = x / scale[:nx]
                rec[row, nx:-1] = z / scale[nx:]
                row += 1
        X1 = np.append(np.concatenate([x, z]) / scale, 1.0)
        return rec, X1
