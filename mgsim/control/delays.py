"""Transport delays on the primary consensus term, exact: shift registers of the messages.

With a delay of ``d`` samples on the link between DGs ``i`` and ``j``, DG ``i`` evaluates its
consensus term with its own error now and its neighbour's ``d`` samples old::

    sum_j a_ij (e_i(k) - e_j(k - d_ij))

A law built on the measurements ``y`` and the received messages ``w`` (``i* = K y + G w``,
:mod:`mgsim.control.consensus_fbl`) is closed here with the registers that hold what every
receiver got: per directed delayed link ``j -> i`` and message component, ``d`` states::

    s_1(k+1) = m_j(y_k),   s_l(k+1) = s_(l-1)(k),   w_ij(k) = s_d(k) = m_j(y_(k-d))

so the loop stays one linear sampled system (``mgsim eig`` sees the delay). The messages
are the sender's voltage error ``e_j = v_oj - v_oj*`` and, where the law differentiates
``i*`` along the model ('analytic'), its rate ``de_j/dt`` along the model at the sender's
sample (the rate of a delayed term is the delayed rate). Before the first sample the
registers hold the steady state, as every controller state does.

Register states are owned by the receiving DG: block ``rx_<component>``, one state per
link direction and age, named ``"DG1<DG2@3"`` (DG1 received from DG2, 3 samples old).
They keep shifting while a link is failed (its weight is zero then): when it is restored
the receiver holds what was sent in the last ``d`` samples, as a channel that kept
carrying the messages would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.control.base import ControlLaw, MeasurementIndex
from mgsim.model.plant import Plant
from mgsim.physics.backend import Backend, Matrix

COMPONENTS = ("e_d", "e_q", "de_d", "de_q")
"""Message components: the voltage error, then its rate along the model (d, q)."""


@dataclass(frozen=True)
class DelayedLinks:
    """The directed links with a delay: receiver ``i``, sender ``j``, delay [samples]."""

    receiver: NDArray[np.intp]
    sender: NDArray[np.intp]
    delay: NDArray[np.intp]

    @property
    def count(self) -> int:
        """Number of directed delayed links."""
        return int(self.receiver.size)


def delayed_links(plant: Plant) -> DelayedLinks:
    """The directed links of ``plant.topology.comm_delay`` with a delay, receiver-major."""
    i, j = np.nonzero(plant.topology.comm_delay > 0)
    return DelayedLinks(
        i.astype(np.intp), j.astype(np.intp), plant.topology.comm_delay[i, j].astype(np.intp)
    )


def owner_dg(owner: str) -> str:
    """The DG that owns a controller state: itself, or a register's receiver
    (``"DG1<DG2@3"`` -> ``"DG1"``)."""
    return owner.split("<", 1)[0]


def local_weights(plant: Plant, links: DelayedLinks, factor: float) -> Matrix:
    """``A_del (x) I_2``: the consensus weights of the delayed directions [1/s], which the
    Laplacian of the undelayed law must not apply to current neighbour errors."""
    n = plant.n
    a = np.zeros((n, n))
    a[links.receiver, links.sender] = plant.topology.a_ij[links.receiver, links.sender] * factor
    mx = Backend(plant.sparse)
    return mx.kron_eye2(mx.from_dense(a))


def received_gain(plant: Plant, links: DelayedLinks, factor: float, sign: float) -> Matrix:
    """``G``, shape ``(2n, 2 links)``: the received errors ``[e_d; e_q]`` of every delayed
    link in ``i*`` of eq (14), ``-s C_i a_ij`` (the neighbour part of ``s C Lap(a) e``)."""
    n, m = plant.n, links.count
    a = plant.topology.a_ij[links.receiver, links.sender] * factor
    gain = -sign * plant.C_f[links.receiver] * a
    rows = np.concatenate([links.receiver, n + links.receiver])
    cols = np.arange(2 * m)
    return Backend(plant.sparse).from_entries(rows, cols, np.tile(gain, 2), (2 * n, 2 * m))


def message_rows(plant: Plant, links: DelayedLinks, rates: bool) -> Matrix:
    """The messages of every delayed link from the measurements, shape ``(c links, ny)``:
    ``e_j = v_oj - v_oj*`` (d, then q) and, with ``rates``, ``de_j/dt = (A x + B_L i_L)``
    rows of ``v_oj`` (the reference is constant between updates)."""
    n, nx, m = plant.n, plant.nx, links.count
    mi = MeasurementIndex(nx, n)
    mx = Backend(plant.sparse)
    lay = plant.layout
    v_cols = [lay.indices("v_od")[links.sender], lay.indices("v_oq")[links.sender]]
    r_cols = [mi.ref.start + links.sender, mi.ref.start + n + links.sender]
    rows = np.arange(m)
    parts = [
        mx.from_entries(
            np.concatenate([rows, rows]),
            np.concatenate([v, r]),
            np.concatenate([np.ones(m), -np.ones(m)]),
            (m, mi.size),
        )
        for v, r in zip(v_cols, r_cols, strict=True)
    ]
    if rates:
        zeros = mx.zeros(m, 4 * n)
        for v in v_cols:
            pick = mx.from_entries(rows, v, np.ones(m), (m, nx))
            parts.append(mx.hstack([pick @ plant.net.A, pick @ plant.net.B_L, zeros]))
    return mx.vstack(parts)


def _register_maps(
    mx: Backend, links: DelayedLinks, components: int
) -> tuple[Matrix, Matrix, NDArray[np.intp]]:
    """``(S, P, first)``: the shift ``s+ = S s`` (before the new message), the read-out
    ``w = P s``, and the state receiving each message (``first``)."""
    per = int(links.delay.sum())
    size = components * per
    starts = np.concatenate([[0], np.cumsum(links.delay)[:-1]])
    first = np.concatenate([c * per + starts for c in range(components)]).astype(np.intp)
    last = first + np.tile(links.delay, components) - 1
    shifted = np.setdiff1d(np.arange(size), first)
    S = mx.from_entries(shifted, shifted - 1, np.ones(shifted.size), (size, size))
    P = mx.from_entries(np.arange(last.size), last, np.ones(last.size), (last.size, size))
    return S, P, first


def register_owners(plant: Plant, links: DelayedLinks) -> tuple[str, ...]:
    """Owner names of one register block: ``"receiver<sender@age"`` per state."""
    ids = plant.topology.dg_ids
    return tuple(
        f"{ids[i]}<{ids[j]}@{age}"
        for i, j, d in zip(links.receiver, links.sender, links.delay, strict=True)
        for age in range(1, int(d) + 1)
    )


def close_with_registers(law: ControlLaw, plant: Plant, links: DelayedLinks) -> ControlLaw:
    """The law on ``[y; w]`` (``law.D``, ``law.F`` with the message columns last) closed
    with the registers: a law on ``y`` alone with ``c`` more blocks ``rx_<component>``.

    The number of message components ``c`` is read off the extra columns (2: errors, 4:
    errors and rates); the messages themselves come from :func:`message_rows`.
    """
    mx = Backend(plant.sparse)
    ny = MeasurementIndex(plant.nx, plant.n).size
    components = (int(law.D.shape[1]) - ny) // links.count
    messages = message_rows(plant, links, rates=components == 4)
    S, P, first = _register_maps(mx, links, components)
    size = int(S.shape[0])
    Q = mx.from_entries(first, np.arange(first.size), np.ones(first.size), (size, first.size))
    Q = Q @ messages
    D_y, D_w = mx.columns(law.D, np.arange(ny)), mx.columns(law.D, np.arange(ny, law.D.shape[1]))
    F_y, F_w = mx.columns(law.F, np.arange(ny)), mx.columns(law.F, np.arange(ny, law.F.shape[1]))
    nz = law.nz
    owners = register_owners(plant, links)
    blocks = tuple(f"rx_{c}" for c in COMPONENTS[:components])
    base_owners = law.owners or tuple(plant.topology.dg_ids for _ in law.blocks)
    return ControlLaw(
        law.kind,
        D_y,
        mx.hstack([law.D_z, D_w @ P]),
        mx.vstack([F_y, Q]),
        mx.block([[law.F_z, F_w @ P], [mx.zeros(size, nz), S]]),
        law.blocks + blocks,
        law.units + ("v",) * components,
        base_owners + (owners,) * components,
    )
