"""Measurements and the sampled closed-loop map of plant + loads + control law.

With linear loads (constant impedance or constant current) the closed loop over one sample
is the affine map ``X_{k+1} = Phi X_k + c`` of ``X = [x; z]``, written homogeneously as
``[X; 1] -> Phi~ [X; 1]`` with ``Phi~ = [[Phi, c], [0, 1]]``. The engines use its increment
``Phi~ - I`` (:func:`closed_loop_increment`), computed without forming ``Phi``
(:mod:`mgsim.engine.propagate` says why).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.control.base import MeasurementIndex
from mgsim.engine.limiter_law import limited_output
from mgsim.model.load_branches import branch_admittances, branch_terms
from mgsim.physics.discretize import (
    dq_rotation,
    dq_rotation_generator,
    exponential_hold,
    hold_integral,
)
from mgsim.schedule.network import SWITCHES

Array = NDArray[np.float64]


def ref_angle(model: Model, ref: Array) -> Array:
    """Reference angles [rad] from references ``[v_d*; v_q*]`` (phase of constant-current
    loads), batched over leading axes."""
    n = model.plant.n
    out: Array = np.arctan2(ref[..., n:], ref[..., :n])
    return out


def measure(model: Model, x: Array, p: Array, q: Array, ref: Array) -> Array:
    """Measurement vectors ``y = [x; i_L; di_L/dt; r]`` for plant states ``x`` (batched).

    Parameters
    ----------
    model
        The model.
    x
        Plant states [SI], shape ``(k, nx)``.
    p, q
        Load settings [pu], shape ``(k, n)``.
    ref
        References ``[v_d*; v_q*]`` [V], shape ``(k, 2n)``.
    """
    pl = model.plant
    sv = pl.layout.span("v_od", "v_oq")
    v = x[:, sv]
    angle = ref_angle(model, ref)
    i_l = model.loads.current(v, p, q, angle)
    xdot = x @ pl.net.A.T + i_l @ pl.net.B_L.T
    groups = branch_groups(model, p, q)
    for rows, A_b, M_b in groups:  # switch level: the reactive loads' branch states
        i_l[rows] += x[rows] @ M_b.T
        xdot[rows] += x[rows] @ A_b.T
    vdot = xdot[:, sv]
    di = model.loads.current_rate(v, vdot, p, q)
    for rows, _, M_b in groups:
        di[rows] += xdot[rows] @ M_b.T
    y: Array = np.concatenate([x, i_l, di, ref], axis=1)
    return y


def branch_groups(model: Model, p: Array, q: Array) -> list[tuple[NDArray[np.intp], Array, Array]]:
    """The reactive loads' branch terms (:func:`mgsim.model.load_branches.branch_terms`)
    per group of rows with one load setting ``p, q`` [pu] ``(k, n)``: ``(rows, A_b,
    M_b)``; none without branches."""
    pl, loads = model.plant, model.loads
    branches = pl.branches
    if branches is None or not loads.branches.any():
        return []
    settings = np.concatenate([p, q], axis=1)
    unique, inverse = np.unique(settings, axis=0, return_inverse=True)
    out = []
    for g, row in enumerate(unique):
        y = branch_admittances(row[: pl.n], row[pl.n :], branches.at, loads.s_base, loads.v_rated)
        A_b, M_b = branch_terms(pl.layout, pl.C_bus, branches, y)
        out.append((np.flatnonzero(inverse.ravel() == g).astype(np.intp), A_b, M_b))
    return out


def control_output(model: Model, y: Array, z: Array) -> Array:
    """Inverter voltages ``u = D y + D_z z`` [V], batched; with inverter limits, the
    limited law's (:func:`mgsim.engine.limiter_law.limited_output`)."""
    if model.limits is not None and model.law.stage is not None:
        limited: Array = limited_output(model, y, z).u
        return limited
    out: Array = y @ model.law.D.T + z @ model.law.D_z.T
    return out


def network_groups(model: Model, ks: NDArray[np.int64]) -> list[tuple[Model, NDArray[np.intp]]]:
    """The samples ``ks`` grouped by the network in effect: ``(model there, positions in
    ks)``, one group when nothing switches."""
    if not model.schedule.changes_network():
        return [(model, np.arange(len(ks), dtype=np.intp))]
    cuts = sorted({c.k for c in model.schedule.switches(SWITCHES)})
    era = np.searchsorted(np.asarray(cuts, dtype=np.int64), ks, side="right")
    out = []
    for e in np.unique(era):
        rows = np.flatnonzero(era == e).astype(np.intp)
        out.append((model.at(int(ks[rows[0]])), rows))
    return out


def outputs(
    model: Model, ks: NDArray[np.int64], X: Array, p: Array, q: Array, ref: Array
) -> tuple[Array, Array]:
    """``(y, u)`` at the samples ``ks`` from the SI states ``X = [x; z]`` (one row each),
    each sample measured and controlled by the model of its network (a tripped line's
    plant, a failed link's law); a genset's ``u`` is the sub-transient voltage behind its
    stator."""
    nx = model.plant.nx
    y = np.empty((len(ks), MeasurementIndex(nx, model.plant.n).size))
    u = np.empty((len(ks), 2 * model.plant.n))
    for there, rows in network_groups(model, ks):
        y[rows] = measure(there, X[rows, :nx], p[rows], q[rows], ref[rows])
        u[rows] = control_output(there, y[rows], X[rows, nx:])
    rotors = model.plant.gensets
    if rotors is not None and len(ks):  # a genset's branch voltage is its e''
        from mgsim.engine.genset_field import GensetField

        cols = np.concatenate([rotors.at, model.plant.n + rotors.at])
        u[:, cols] = GensetField(model).voltages(X[:, :nx])
    return y, u


def with_identity(delta: Array) -> Array:
    """``I + delta``: the map of an increment (a new array)."""
    out = delta.copy()
    out[np.diag_indices(out.shape[-1])] += 1.0
    return out


def fixed_point(delta: Array) -> Array:
    """The fixed point ``X* = Phi X* + c`` of a homogeneous map given by its increment
    ``delta = Phi~ - I``: the solve of ``-(Phi - I) X* = c``.

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``Phi - I`` is singular.
    """
    N = delta.shape[-1] - 1
    out: Array = np.asarray(np.linalg.solve(-delta[:N, :N], delta[:N, N]), dtype=np.float64)
    return out


def closed_loop_map(model: Model, p: Array, q: Array, ref: Array) -> Array:
    """``Phi~`` of the sampled closed loop: ``I +`` :func:`closed_loop_increment`."""
    return with_identity(closed_loop_increment(model, p, q, ref))


def closed_loop_increment(model: Model, p: Array, q: Array, ref: Array) -> Array:
    """``Phi~ - I`` of the sampled closed loop for one set of loads and references.

    Parameters
    ----------
    model
        A model without constant-power loads.
    p, q
        Load settings [pu], shape ``(n,)``, held over the sample.
    ref
        References ``[v_d*; v_q*]`` [V], shape ``(2n,)``.

    Returns
    -------
    NDArray
        ``(N+1, N+1)`` with ``N = nx + nz``, its last row zero.
    """
    Y, i0 = model.loads.linear_terms(p, q, ref_angle(model, ref))
    return sampled_increment(model, plant_terms(model, Y, i0, ref))


LoadTerms = tuple[Array, Array, Array, Array]
"""``(A_cl, e, M_y, m_y)``: plant with the loads closed in, ``dx/dt = A_cl x + B_u u + e``,
and the measurements ``y = M_y x + m_y``."""


@dataclass(frozen=True)
class PlantTerms:
    """The plant + loads over one sample with the inverter voltage held,
    ``x_{k+1} = x_k + Psi (A_cl x_k + e) + B_d u_k``, and the measurements
    ``y = M_y x + m_y``.

    Attributes
    ----------
    psi
        ``integral_0^T_s exp(A_cl tau) dtau`` [s] (:func:`mgsim.physics.discretize.hold_integral`).
    A_cl, e
        The plant with the loads closed in, ``dx/dt = A_cl x + B_u u + e`` [SI].
    B_d
        The held voltage's input matrix over the sample [SI].
    held_in_dq
        ``B_d = Psi B_u`` (the rotating-frame hold): the sampled loop's increment is then
        ``Psi`` times its rate, formed in continuous time (:func:`sampled_increment`).
    M_y, m_y
        The measurements (:func:`load_terms`).
    """

    psi: Array
    A_cl: Array
    e: Array
    B_d: Array
    held_in_dq: bool
    M_y: Array
    m_y: Array

    def step(self, x: Array, u: Array) -> Array:
        """The plant state [SI] at the end of the sample from ``x`` with ``u`` [V] held."""
        out: Array = x + (self.psi @ (self.A_cl @ x + self.e) + self.B_d @ u)
        return out


def load_terms(
    model: Model, Y: Array, i0: Array, ref: Array, branches: tuple[Array, Array] | None = None
) -> LoadTerms:
    """The plant with the loads ``i_L = Y v + i_0`` [S, A] closed in, and the measurements
    ``y = [x; i_L; di_L/dt; r]`` as an affine function of ``x`` (exact rate: ``v`` does not
    depend on ``u`` directly). At switch level, ``branches = (A_b, M_b)`` of one load
    setting (:func:`branch_groups`) adds the reactive loads' branches."""
    pl, n, nx = model.plant, model.plant.n, model.plant.nx
    mi = MeasurementIndex(nx, n)
    S_v = np.zeros((2 * n, nx))
    S_v[:, pl.layout.span("v_od", "v_oq")] = np.eye(2 * n)
    Yx = Y @ S_v
    A_cl = pl.net.A + pl.net.B_L @ Yx
    if branches is not None:
        A_cl = A_cl + branches[0]
        Yx = Yx + branches[1]
    e = pl.net.B_L @ i0
    My = np.zeros((mi.size, nx))
    my = np.zeros(mi.size)
    My[mi.x] = np.eye(nx)
    My[mi.i_load] = Yx
    My[mi.di_load] = Yx @ A_cl
    my[mi.i_load] = i0
    my[mi.di_load] = Yx @ e
    my[mi.ref] = ref
    return A_cl, e, My, my


InputHold = tuple[Array, Array] | None
"""``(W, R)`` of a voltage held in the stationary frame, ``None`` for the rotating-frame hold:
over sample ``k`` the inverter voltage is ``u(t_k + tau) = exp(W tau) R u_k`` [V], with
``W`` [1/s] the backward rotation of the dq frame and ``R`` the angle advance of the
command (the identity without ``simulation.hold_compensation``)."""


def input_hold(model: Model) -> InputHold:
    """How the model's sampled inverter voltage moves over a sample (``simulation.hold``).

    ``rotating_frame``: constant in dq (``None``). ``stationary_frame``: constant in abc, so
    in dq ``du/dt = W u`` with :func:`mgsim.physics.discretize.dq_rotation_generator` at
    ``omega_n``; ``hold_compensation: half_sample`` advances the command by
    ``omega_n T_s / 2`` at the sample (``R``), so the held voltage's sample average lies
    along it.
    """
    sim = model.scenario.simulation
    if sim.hold == "rotating_frame":
        return None
    n, omega = model.plant.n, model.plant.pu.omega
    W = dq_rotation_generator(n, omega)
    angle = 0.5 * omega * model.T_s if sim.hold_compensation == "half_sample" else 0.0
    return W, dq_rotation(n, angle)


def plant_terms(model: Model, Y: Array, i0: Array, ref: Array) -> PlantTerms:
    """:func:`load_terms` over one sample (:func:`mgsim.physics.discretize.hold_integral`),
    the inverter voltage held as :func:`input_hold` says (the stationary-frame hold's input
    matrix from one augmented matrix exponential)."""
    A_cl, e, My, my = load_terms(model, Y, i0, ref)
    B_u = model.plant.net.B_u
    psi = hold_integral(A_cl, model.T_s)
    hold = input_hold(model)
    if hold is None:
        return PlantTerms(psi, A_cl, e, psi @ B_u, True, My, my)
    W, R = hold
    _, Bd = exponential_hold(A_cl, B_u, W, model.T_s)
    return PlantTerms(psi, A_cl, e, Bd @ R, False, My, my)


def sampled_map(model: Model, terms: PlantTerms) -> Array:
    """``Phi~`` of plant terms closed with the model's sampled control law."""
    return with_identity(sampled_increment(model, terms))


def sampled_increment(model: Model, terms: PlantTerms) -> Array:
    """``Phi~ - I`` of plant terms closed with the model's sampled control law (its last
    row zero).

    With the rotating-frame hold the plant rows are ``Psi`` times the closed loop's rate
    ``[A_cl + B_u D M_y, B_u D_z, B_u D m_y + e]``, formed in continuous time, where the
    law's cancellations (the feedback linearization's) are exact; formed after the
    discretization they would cancel rounded products instead (docs/engine.md, "Round-off
    along the slow modes")."""
    law, nx, B_u = model.law, model.plant.nx, model.plant.net.B_u
    N = nx + law.nz
    u_of = np.zeros((B_u.shape[1], N + 1))  # the held voltage as a function of [X; 1]
    u_of[:, :nx] = law.D @ terms.M_y
    u_of[:, nx:N] = law.D_z
    u_of[:, N] = law.D @ terms.m_y
    rate = np.zeros((nx, N + 1))
    rate[:, :nx] = terms.A_cl
    rate[:, N] = terms.e
    out = np.zeros((N + 1, N + 1))
    if terms.held_in_dq:
        out[:nx] = terms.psi @ (rate + B_u @ u_of)
    else:
        out[:nx] = terms.psi @ rate + terms.B_d @ u_of
    out[nx:N, :nx] = law.F @ terms.M_y
    out[nx:N, nx:N] = law.F_z - np.eye(law.nz)
    out[nx:N, N] = law.F @ terms.m_y
    return out


def to_scaled(model: Model, phi: Array) -> Array:
    """A homogeneous map (or generator) of ``[X; 1]`` [SI] acting on the per-unit scaled
    state ``[X / scale; 1]`` instead."""
    sc = np.append(model.scale, 1.0)
    out: Array = phi * (sc[None, :] / sc[:, None])
    return out


def affine_load_increment(model: Model, Y: Array, i0: Array, ref: Array) -> Array:
    """``Phi~ - I`` of the sampled closed loop with the loads ``i_L = Y v + i_0`` [S, A] (see
    :func:`closed_loop_increment`); also used with the linearization of constant-power
    loads."""
    return sampled_increment(model, plant_terms(model, Y, i0, ref))
